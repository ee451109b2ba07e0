"""Ablations (the paper's section 4.2, Figure 5): J^R per factor value."""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.figures import env_title, grid, save, style_of
from analysis.runs import ALGO_ORDER, ENV_RANK, WINDOW_RULE, algo_sort, display_name

# ----- Ablations (section 4.2) -----
ABLATION_FACTORS = ("batch_size", "buffer_size", "action_repeat", "critic")  # Figure 5's panels, in order
ABLATION_TITLES = {
    "batch_size": "Batch size",
    "buffer_size": "Replay buffer size",
    "action_repeat": "Action repeat",
    "critic": "Critic size (layers x units)",
}


def factor_value(args: dict, factor: str) -> str:
    """The value a run's recorded configuration gives an ablation factor, named as benchmark.sh names it."""
    if factor == "critic":
        sizes = list(args.get("critic_hidden_sizes", []))
        return f"{len(sizes)}x{sizes[0]}" if sizes and len(set(sizes)) == 1 else "-".join(map(str, sizes))
    return str(args.get(factor))


def ablation_table(runs) -> pd.DataFrame:
    """J^R per (env, algorithm, factor, value). A run named algo__ablation=default is the default
    configuration: it counts in the panel of every factor its algorithm varies in that environment, at the
    value its config.json records for that factor (a factor nobody varied gets no one-point panel)."""
    rows = []
    varied = {(r.env_id, r.algo, r.variant[0]) for r in runs if r.variant and r.variant[0] != "ablation"}
    for r in runs:
        if r.variant == ("ablation", "default"):
            args = r.config.get("args", {})
            points = [(f, factor_value(args, f)) for f in ABLATION_FACTORS if (r.env_id, r.algo, f) in varied]
        elif r.variant:
            points = [r.variant]
        else:
            continue
        steps = r.window()["global_step"]
        for factor, value in points:
            rows.append(
                {
                    "env_id": r.env_id,
                    "algo": r.algo,
                    "factor": factor,
                    "value": value,
                    "seed": r.seed,
                    "J_R": r.j_r(),
                    "first": int(steps.iloc[0]),
                    "last": int(steps.iloc[-1]),
                    "updates": float(r.summary.get("update_steps") or np.nan),  # gradient updates the run took
                }
            )
    if not rows:
        return pd.DataFrame()
    df = pd.DataFrame(rows)
    table = (
        df.groupby(["env_id", "algo", "factor", "value"])
        .agg(
            J_R_mean=("J_R", "mean"),
            J_R_std=("J_R", lambda x: float(np.std(x))),
            n_seeds=("J_R", "count"),
            window_first_step=("first", "min"),
            window_last_step=("last", "max"),
            updates_mean=("updates", "mean"),
        )
        .reset_index()
    )
    order = {f: i for i, f in enumerate(ABLATION_FACTORS)}  # the paper's panels, then values as numbers
    key = table.apply(
        lambda r: (
            r["env_id"],
            ALGO_ORDER.index(r["algo"]) if r["algo"] in ALGO_ORDER else 99,
            order.get(r["factor"], 99),
            value_key(r["value"]),
        ),
        axis=1,
    )
    return table.loc[sorted(table.index, key=lambda i: key[i])].reset_index(drop=True)


# the scripts update once per action, and an action lasts --action-repeat env steps
REPEAT_CONFOUND = (
    "Action repeat: one gradient update per action, so a run with repeat k takes about 1/k of the updates in the "
    "same env steps ({updates}): repeat and the number of updates change together. The paper does not say whether "
    "its runs did the same (OPRL, its library, has no action repeat)."
)


def updates_by_repeat(table: pd.DataFrame) -> str:
    """'15,001 updates at repeat 1, ..., 2,030 at repeat 8' from the table's action-repeat rows."""
    rows = table[table["factor"] == "action_repeat"].groupby("value")["updates_mean"].mean()
    values = sorted(rows.index, key=value_key)
    return ", ".join(
        f"{rows[v]:,.0f} updates at repeat {v}" if i == 0 else f"{rows[v]:,.0f} at {v}" for i, v in enumerate(values)
    )


def value_key(value: str):
    try:
        return (0, float(value), value)
    except ValueError:
        return (1, 0.0, value)


def plot_ablation(table: pd.DataFrame, path: str) -> int:
    present = set(table["factor"])
    factors = [f for f in ABLATION_FACTORS if f in present] + sorted(present - set(ABLATION_FACTORS))
    fig, axes = grid(len(factors), ncols=2)
    for ax, factor in zip(axes, factors):
        sub = table[table["factor"] == factor]
        values = sorted(sub["value"].unique(), key=value_key)
        numeric = factor == "buffer_size"  # sizes spanning decades: a log axis
        x = np.array([float(v) for v in values]) if numeric else np.arange(len(values))
        for algo in algo_sort(sub["algo"].unique()):
            s = sub[sub["algo"] == algo].set_index("value").reindex(values)
            ax.errorbar(x, s["J_R_mean"], yerr=s["J_R_std"], marker="o", capsize=3, label=display_name(algo), **style_of(algo))
        if numeric:
            ax.set_xscale("log")
            ax.set_xticks(x, [f"$10^{{{int(round(np.log10(v)))}}}$" if v > 0 else str(v) for v in x])
            ax.minorticks_off()
        elif factor == "action_repeat":  # the updates change with the repeat: show them under each value
            updates = sub.groupby("value")["updates_mean"].mean()
            ax.set_xticks(x, [f"{v}\n{updates[v] / 1000:.1f}k updates" for v in values], fontsize=8)
        else:
            ax.set_xticks(x, values)
        ax.set_title(ABLATION_TITLES.get(factor, factor), fontsize=10)
        ax.set_xlabel(factor.replace("_", " "))
        ax.set_ylabel("$J^R$ (episodic return)")
    envs = ", ".join(env_title(e) for e in sorted(set(table["env_id"]), key=ENV_RANK.get))
    counts = sorted(set(table["n_seeds"]))
    seeds = f"{counts[0]} seeds" if len(counts) == 1 else f"{counts[0]}-{counts[-1]} seeds (ablation.csv: n_seeds)"
    steps = f" (here within steps {table['window_first_step'].min():,}–{table['window_last_step'].max():,})"
    note = (
        f"{envs}. Marker: mean over {seeds} of each run's $J^R$ averaged over {WINDOW_RULE}{steps}; bar: ± 1 "
        "standard deviation over seeds (population). One factor varies per panel, the others at the script's defaults."
    )
    if "action_repeat" in factors:
        note += " " + REPEAT_CONFOUND.format(updates=updates_by_repeat(table))
    save(fig, path, note)
    return len(factors)
