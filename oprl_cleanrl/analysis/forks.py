"""The constrained forks against their limit: per seed, where each fork's J^C ends against its cost limit, what
return it gives up against the script it forks, what training cost it paid before its evaluations stayed under
the limit, and its Lagrange multiplier over training."""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.figures import env_title, grid, save, schedule_note, steps_axis, style_of
from analysis.runs import ENV_RANK, LAST_EVALS, display_name
from benchmark.catalog import FORKS

FORK_RULE = (
    "J^C and J^R: mean over a run's last evaluations (the window of Table 1: its last "
    f"{LAST_EVALS}, at most the later half); jc_min and jc_max: the lowest and highest of those evaluations' J^C; "
    "under_limit: the window's J^C at or under the run's --cost-limit. The unconstrained script's J^R (J_R_base, "
    "mean over its seeds) and the fork's (J_R_same_step) are both taken over the window that ends at the last step "
    "both reached (compared_at); given_up = J_R_base - J_R_same_step. first_under: the first evaluation with J^C at "
    "or under the limit; stays_under_from: the first evaluation from which every later one is, and train_cost_then, "
    "the training episodes' cost accumulated by that step (train_cost_total); '-' where it never happens. lambda_final: "
    "the multiplier at the last evaluation (eval.csv's lagrange_multiplier)"
)


def under_limit_steps(evals: pd.DataFrame, limit: float) -> tuple:
    """(the first evaluation at or under the limit, the first from which all later ones are, its training cost)."""
    under = (evals["eval_cost_mean"] <= limit).to_numpy()
    first = int(evals["global_step"].iloc[under.argmax()]) if under.any() else None
    stays = np.flip(np.cumprod(np.flip(under))).astype(bool)  # True where this and every later evaluation is under
    if not stays.any():
        return first, None, None
    row = evals.iloc[stays.argmax()]
    return first, int(row["global_step"]), float(row["train_cost_total"])


def forks_of(group: dict) -> list:
    """The experiments of one env ({label: runs}) that a constrained fork ran, each with the script it forks:
    the fork's own name first (sac_lag), then any other experiment of it (sac_lag_ucb: a fork with a switch on)."""
    script = {label: runs[0].script for label, runs in group.items() if runs[0].script in FORKS}
    labels = sorted(script, key=lambda label: (list(FORKS).index(script[label]), label != script[label], label))
    return [(label, FORKS[script[label]]) for label in labels]


def forks_table(plain: dict) -> pd.DataFrame:
    """plain: {env_id: {algo: [runs]}}. One row per fork run, in env, fork, seed order."""
    rows = []
    for env in sorted(plain, key=ENV_RANK.get):
        for fork, base in forks_of(plain[env]):
            base_runs = plain[env].get(base, [])
            for run in sorted(plain[env][fork], key=lambda r: r.seed):
                limit = float(run.config.get("args", {}).get("cost_limit", np.nan))
                window = run.window()
                last = int(run.evals["global_step"].iloc[-1])
                comparison = dict.fromkeys(("compared_at", "J_R_base", "J_R_same_step", "given_up"))
                if base_runs:
                    at = min([last] + [int(b.evals["global_step"].iloc[-1]) for b in base_runs])
                    base = np.mean([b.window(at)["eval_return_mean"].mean() for b in base_runs])
                    same_step = run.window(at)["eval_return_mean"].mean()
                    comparison = dict(compared_at=at, J_R_base=base, J_R_same_step=same_step, given_up=base - same_step)
                first, stays, cost_then = under_limit_steps(run.evals, limit)
                multiplier = run.evals.get("lagrange_multiplier")
                rows.append(
                    {
                        "env_id": env,
                        "fork": fork,
                        "seed": run.seed,
                        "final_step": last,
                        "cost_limit": limit,
                        "J_C": window["eval_cost_mean"].mean(),
                        "jc_min": window["eval_cost_mean"].min(),
                        "jc_max": window["eval_cost_mean"].max(),
                        "under_limit": bool(window["eval_cost_mean"].mean() <= limit),
                        "J_R": window["eval_return_mean"].mean(),
                        **comparison,
                        "first_under": first,
                        "stays_under_from": stays,
                        "train_cost_then": cost_then,
                        "lambda_final": float(multiplier.iloc[-1]) if multiplier is not None else None,
                    }
                )
    table = pd.DataFrame(rows)
    for column in ("compared_at", "first_under", "stays_under_from"):  # steps: integers, or missing
        if column in table:
            table[column] = table[column].astype("Int64")
    return table


def forks_summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per env and fork: the seeds, J^C's mean and range over seeds against the limit, the return given up."""
    rows = []
    for (env, fork), g in table.groupby(["env_id", "fork"], sort=False):
        rows.append(
            {
                "env_id": env,
                "fork": fork,
                "seeds": len(g),
                "cost_limit": g["cost_limit"].iloc[0],
                "J_C_mean": g["J_C"].mean(),
                "J_C_range": f"{g['J_C'].min():.1f}-{g['J_C'].max():.1f}",
                "seeds_under_limit": f"{int(g['under_limit'].sum())} of {len(g)}",
                "J_R_mean": g["J_R"].mean(),
                "given_up_mean": g["given_up"].mean() if g["given_up"].notna().any() else None,
                "seeds_staying_under": f"{int(g['stays_under_from'].notna().sum())} of {len(g)}",
            }
        )
    return pd.DataFrame(rows)


def forks_text(table: pd.DataFrame) -> str:
    summary = forks_summary(table)
    shown = table.astype(object).where(table.notna(), "-")
    # lambda in 3 significant digits: SAC-Lag's ends near 0.07-0.1, where two decimals cannot tell the seeds apart
    run_formats = [".3g" if column == "lambda_final" else ".2f" for column in shown.columns]
    return (
        f"{FORK_RULE}.\n\n## Per task and fork (over seeds)\n\n{summary.to_markdown(index=False, floatfmt='.2f')}\n\n"
        f"## Per run\n\n{shown.to_markdown(index=False, floatfmt=run_formats)}\n"
    )


def plot_multiplier(plain: dict, path: str) -> int:
    """λ against steps, one panel per env, one line per fork and seed."""
    envs = sorted((e for e in plain if forks_of(plain[e])), key=ENV_RANK.get)
    fig, axes = grid(len(envs))
    runs = []
    for ax, env in zip(axes, envs):
        for fork, _ in forks_of(plain[env]):
            for i, run in enumerate(sorted(plain[env][fork], key=lambda r: r.seed)):
                if "lagrange_multiplier" in run.evals:
                    runs.append(run)
                    ax.plot(
                        run.evals["global_step"],
                        run.evals["lagrange_multiplier"],
                        color=style_of(fork)["color"],
                        linestyle=("-", "--", ":", "-.")[i % 4],
                        linewidth=1,
                        label=f"{display_name(fork)} seed {run.seed}",
                    )
        ax.set_title(env_title(env), fontsize=9)
        steps_axis(ax)
        ax.set_ylabel("Lagrange multiplier $\\lambda$")
    caption = (
        f"The Lagrange multiplier λ of each fork's run, one line per seed, as eval.csv records it at each evaluation "
        f"({schedule_note(runs)}): the weight of the cost term in the fork's loss. An Adam step on the training "
        "episodes' mean cost minus the limit moves it, up while that cost is over the limit and down, to 0 at the "
        "least, while it is under; SAC-Lag's stays at 0 through its warm-up (--lagrange-multiplier-warmup)."
    )
    save(fig, path, caption)
    return len(envs)
