"""On- vs off-policy (the paper's section 4.1): training cost until each pivot of the return."""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd

from analysis.figures import env_title, grid, mean_curve, save, style_of
from analysis.runs import ENV_CODE, ENV_RANK, PIVOTS, algo_sort, display_name, first_update_step

# ----- On- vs off-policy (section 4.1) -----
PIVOT_RULES = {
    "paper": (
        "pivots: the paper's rule (section 4.1): 10%, 50% and 100% of the smallest final mean J^R among the "
        "algorithms (undefined where that return is not positive); only evaluations after a run's first gradient "
        "update count (one before it tests the untrained policy)"
    ),
    "untrained": (
        "pivots (--pivot-base untrained, not the paper's rule): 10%, 50% and 100% of the way from the best "
        "untrained return (the highest of the uniformly random policy's J^R and each algorithm's first evaluation "
        "mean) to the smallest final mean J^R; only evaluations after a run's first gradient update count"
    ),
}
COST_RULE = (
    "Per seed, the training cost (train_cost_total) until its first evaluation at or above the pivot; a seed that "
    "never got there is censored: its cost is at least its whole run's, which stands in for it (\u2265 in "
    "seed_costs). train_cost_at_pivot is the mean over all seeds, a lower bound (cost_is_lower_bound) where any "
    "seed is censored; train_cost_std (population) only where every seed reached the pivot and there are two or more"
)


def onoff_costs(groups: dict, random: dict, base_rule: str = "paper") -> pd.DataFrame:
    """Per environment and pivot (PIVOT_RULES[base_rule]), per seed: the total training cost at the first evaluation
    after the first update whose mean return reaches the pivot, or, censored, the run's final cost (COST_RULE).
    random: {env_id: the random policy's J^R}. An environment without pivots gets one row per algorithm saying
    why."""
    rows = []
    for env in sorted(groups, key=ENV_RANK.get):
        algos = algo_sort(groups[env])
        curves = {a: mean_curve(groups[env][a], "eval_return_mean") for a in algos}
        if any(c.empty for c in curves.values()):  # the seeds of some algorithm share no evaluation step
            print(
                f"results.py: {env}: on/off costs left out, the seeds of "
                f"{', '.join(a for a in algos if curves[a].empty)} share no evaluation step",
                file=sys.stderr,
            )
            continue
        smallest_final = min(float(c["mean"].iloc[-1]) for c in curves.values())
        base, note = 0.0, ""
        if base_rule == "untrained":
            starts = {f"{display_name(a)}'s first evaluation": float(c["mean"].iloc[0]) for a, c in curves.items()}
            if env in random:
                starts["the random policy's"] = float(random[env])
            base_name, base = max(starts.items(), key=lambda kv: kv[1])
            if not smallest_final > base:
                note = (
                    f"pivots undefined: the smallest final mean J^R ({smallest_final:g}) does not beat the best "
                    f"untrained return, {base_name} ({base:g})"
                )
        elif not smallest_final > 0:
            note = (
                f"pivots undefined: the smallest final mean J^R ({smallest_final:g}) is not positive, so 10%, 50% "
                "and 100% of it are no rising returns"
            )
        if note:
            print(f"results.py: {env}: {note}", file=sys.stderr)
            for a in algos:
                rows.append(
                    {
                        "env_id": env,
                        "env_code": ENV_CODE[env],
                        "pivot_fraction": np.nan,
                        "pivot_base": base,
                        "pivot_return": np.nan,
                        "algo": a,
                        "n_seeds": len(groups[env][a]),
                        "n_reached": 0,
                        "step_reached_mean": np.nan,
                        "train_cost_at_pivot": np.nan,
                        "cost_is_lower_bound": False,
                        "train_cost_std": np.nan,
                        "seed_costs": "",
                        "note": note,
                    }
                )
            continue
        for fraction in PIVOTS:
            pivot = base + fraction * (smallest_final - base)
            for a in algos:
                steps, costs, shown = [], [], []
                for run in groups[env][a]:
                    evals = run.evals[run.evals["global_step"] > first_update_step(run)]
                    reached = np.flatnonzero(evals["eval_return_mean"].to_numpy() >= pivot)
                    if len(reached):
                        steps.append(float(evals["global_step"].iloc[reached[0]]))
                        costs.append(float(evals["train_cost_total"].iloc[reached[0]]))
                        shown.append(f"{costs[-1]:g}")
                    else:  # censored: it would have cost at least all it spent
                        costs.append(float(run.evals["train_cost_total"].iloc[-1]))
                        shown.append(f"\u2265{costs[-1]:g}")
                n, n_reached = len(costs), len(steps)
                rows.append(
                    {
                        "env_id": env,
                        "env_code": ENV_CODE[env],
                        "pivot_fraction": fraction,
                        "pivot_base": base,
                        "pivot_return": pivot,
                        "algo": a,
                        "n_seeds": n,
                        "n_reached": n_reached,
                        "step_reached_mean": float(np.mean(steps)) if steps else np.nan,
                        "train_cost_at_pivot": float(np.mean(costs)),
                        "cost_is_lower_bound": n_reached < n,
                        "train_cost_std": float(np.std(costs)) if n_reached == n and n > 1 else np.nan,
                        "seed_costs": ";".join(shown),
                        "note": "" if n_reached == n else f"{n - n_reached} of {n} seeds never reached it",
                    }
                )
    return pd.DataFrame(rows)


def plot_onoff(costs: pd.DataFrame, path: str) -> int:
    from matplotlib.patches import Rectangle

    costs = costs[costs["pivot_fraction"].notna()]
    envs = list(dict.fromkeys(costs["env_id"]))
    if not envs:
        return 0
    fig, axes = grid(len(envs))
    for ax, env in zip(axes, envs):
        sub = costs[costs["env_id"] == env]
        algos = algo_sort(sub["algo"].unique())
        width = 0.8 / len(algos)
        seed_values = [float(v.lstrip("\u2265")) for c in sub["seed_costs"] for v in str(c).split(";") if v]
        top = max(np.nanmax((sub["train_cost_at_pivot"] + sub["train_cost_std"].fillna(0)).to_numpy()), *seed_values)
        for i, algo in enumerate(algos):
            vals = sub[sub["algo"] == algo].sort_values("pivot_fraction")
            x = np.arange(len(PIVOTS)) + i * width
            color = style_of(algo)["color"]
            ax.add_patch(Rectangle((0, 0), 0, 0, color=color, label=display_name(algo)))  # the legend's plain swatch
            for xi, (_, r) in zip(x, vals.iterrows()):
                bound = bool(r["cost_is_lower_bound"])
                # a censored seed's cost is at least its whole run's: the mean is then a lower bound, hatched
                ax.bar(
                    xi,
                    r["train_cost_at_pivot"],
                    width,
                    yerr=None if pd.isna(r["train_cost_std"]) else r["train_cost_std"],
                    capsize=2,
                    color=color,
                    alpha=0.45 if bound else 1.0,
                    hatch="///" if bound else None,
                    edgecolor=color if bound else "white",
                    linewidth=0,
                )
                for value in str(r["seed_costs"]).split(";"):  # each seed: a dot, or a triangle for a bound
                    censored = value.startswith("\u2265")
                    ax.plot(
                        xi,
                        float(value.lstrip("\u2265")),
                        marker="^" if censored else "o",
                        markersize=4,
                        markerfacecolor="white" if censored else color,
                        markeredgecolor="black",
                        markeredgewidth=0.6,
                        linestyle="none",
                        zorder=3,
                    )
                if bound:
                    label = f"\u2265 ({r['n_reached']}/{r['n_seeds']})"
                    ax.text(xi, r["train_cost_at_pivot"] + 0.03 * top, label, ha="center", va="bottom", fontsize=7)
        pivots = sub.drop_duplicates("pivot_fraction").sort_values("pivot_fraction")
        ax.set_xticks(
            np.arange(len(PIVOTS)) + 0.4 - width / 2,
            [f"{int(f * 100)}%\n$J^R \\geq$ {p:.3g}" for f, p in zip(pivots["pivot_fraction"], pivots["pivot_return"])],
            fontsize=8,
        )
        ax.set_ylim(0, top * 1.12)
        ax.set_title(env_title(env), fontsize=9)
        ax.set_xlabel("return pivot")
        ax.set_ylabel("training cost until reached")
    n = int(costs["n_seeds"].max())
    rule = (
        "10/50/100% of the smallest final $J^R$ (the paper's rule)"
        if (costs["pivot_base"] == 0).all()
        else "base + 10/50/100% of (smallest final $J^R$ - base), base the best untrained return"
    )
    note = (
        f"Bar: mean over {n} seeds of the training cost until a seed's first evaluation at or above the pivot, ± std "
        "where all reached it; dots: seeds; triangles and hatched bars (\u2265, k/n reached): censored seeds, "
        f"at their whole run's cost, a lower bound. Pivot: {rule} (onoff_costs.md)."
    )
    save(fig, path, note)
    return len(envs)
