"""Ablations (the paper's section 4.2, Figure 5), the numbers: J^R, J^C and training cost per factor value, the
climb per value, and the paper's four readings judged on the seeds' ranges (runs.separate). The words that say
them are analysis/claims.py's."""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.figures import env_title, grid, save, style_of
from analysis.runs import ALGO_ORDER, ENV_RANK, WINDOW_RULE, Seed, algo_sort, display_name, separate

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


def ablation_points(runs):
    """(run, factor, value) for every ablation run and the panels it belongs in: a variant algo__factor=value in
    its factor's; the default configuration (algo__ablation=default) in every factor its algorithm varies in that
    environment, at the value its config.json records (a factor nobody varied gets no one-point panel)."""
    varied = {(r.env_id, r.algo, r.variant[0]) for r in runs if r.variant and r.variant[0] != "ablation"}
    for r in runs:
        if r.variant == ("ablation", "default"):
            args = r.config.get("args", {})
            yield from ((r, f, factor_value(args, f)) for f in ABLATION_FACTORS if (r.env_id, r.algo, f) in varied)
        elif r.variant:
            yield (r, *r.variant)


def ablation_seeds(runs) -> pd.DataFrame:
    """One row per (env, algorithm, factor, value, seed): the run's J^R and J^C over its final window (WINDOW_RULE),
    its J^R over the whole run (the mean of every evaluation: how soon it climbed as much as where it ended), the
    training cost it paid by its last evaluation, its gradient updates and whether its buffer held every transition
    it stored (one per action: total steps / action repeat). The default configuration counts in every panel of its
    algorithm (ablation_points)."""
    rows = []
    for r, factor, value in ablation_points(runs):
        args = r.config.get("args", {})
        steps = r.window()["global_step"]
        transitions = int(args.get("total_timesteps", 0)) // max(1, int(args.get("action_repeat", 1) or 1))
        rows.append(
            {
                "env_id": r.env_id,
                "algo": r.algo,
                "factor": factor,
                "value": value,
                "seed": r.seed,
                "J_R": r.j_r(),
                "J_R_run": float(r.evals["eval_return_mean"].mean()),
                "J_C": r.j_c(),
                "train_cost": float(r.evals["train_cost_total"].iloc[-1]),
                "first": int(steps.iloc[0]),
                "last": int(steps.iloc[-1]),
                "updates": float(r.summary.get("update_steps") or np.nan),  # gradient updates the run took
                "holds_all": int(args.get("buffer_size", 0) or 0) >= transitions if "buffer_size" in args else None,
            }
        )
    return pd.DataFrame(rows)


def ablation_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per (env, algorithm, factor, value), over its seeds (ablation_seeds' rows): J^R over the final window (mean,
    population std, lowest, highest) and over the whole run, J^C over the final window, the training cost paid by
    the last evaluation, the updates, and whether the buffer held all."""
    if df.empty:
        return df
    spread = lambda column: {  # noqa: E731
        f"{column}_mean": (column, "mean"),
        f"{column}_min": (column, "min"),
        f"{column}_max": (column, "max"),
    }
    table = (
        df.groupby(["env_id", "algo", "factor", "value"])
        .agg(
            J_R_mean=("J_R", "mean"),
            J_R_std=("J_R", lambda x: float(np.std(x))),
            J_R_min=("J_R", "min"),
            J_R_max=("J_R", "max"),
            n_seeds=("J_R", "count"),
            **spread("J_R_run"),
            **spread("J_C"),
            **spread("train_cost"),
            window_first_step=("first", "min"),
            window_last_step=("last", "max"),
            updates_mean=("updates", "mean"),
            buffer_holds_all=("holds_all", lambda x: bool(x.all()) if x.notna().all() else None),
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


def buffer_tick(value: float, holds_all: bool) -> str:
    """'$10^{6}$', '$3 \\cdot 10^{4}$'; a buffer that held every transition of its runs says so."""
    exponent = int(np.floor(np.log10(value))) if value > 0 else 0
    mantissa = value / 10**exponent
    tick = f"$10^{{{exponent}}}$" if mantissa == 1 else f"${mantissa:g} \\cdot 10^{{{exponent}}}$"
    return tick + ("\n(holds all)" if holds_all else "")


BESIDE = "Each algorithm is drawn a little beside its value's tick, so that ranges at one value do not hide each other."


def factor_panels(table: pd.DataFrame, panels: list, path: str, note: str, ncols: int) -> int:
    """One panel per (factor, column, y label): per algorithm, the seeds' mean of the column at each of the factor's
    values, and their range (lowest to highest) as the bar."""
    fig, axes = grid(len(panels), ncols=ncols)
    for ax, (factor, column, ylabel) in zip(axes, panels):
        sub = table[table["factor"] == factor]
        values = sorted(sub["value"].unique(), key=value_key)
        numeric = factor == "buffer_size"  # sizes spanning decades: a log axis
        x = np.array([float(v) for v in values]) if numeric else np.arange(len(values))
        algos = algo_sort(sub["algo"].unique())
        for i, algo in enumerate(algos):
            s = sub[sub["algo"] == algo].set_index("value").reindex(values)
            mid = s[f"{column}_mean"]
            bar = np.vstack([mid - s[f"{column}_min"], s[f"{column}_max"] - mid])
            # each algorithm a little to the side of the tick, so that ranges at one value do not hide each other
            shift = i - (len(algos) - 1) / 2
            xs = x * 10 ** (0.03 * shift) if numeric else x + 0.06 * shift
            ax.errorbar(xs, mid, yerr=bar, marker="o", capsize=3, label=display_name(algo), **style_of(algo))
        if numeric:
            ax.set_xscale("log")
            holds = sub.groupby("value")["buffer_holds_all"].agg(lambda h: bool(h.notna().all() and h.astype(bool).all()))
            ax.set_xticks(x, [buffer_tick(xi, holds[v]) for xi, v in zip(x, values)], fontsize=8)
            ax.minorticks_off()
        elif factor == "action_repeat":  # the updates change with the repeat: show them under each value
            updates = sub.groupby("value")["updates_mean"].mean()
            ax.set_xticks(x, [f"{v}\n{updates[v] / 1000:.1f}k updates" for v in values], fontsize=8)
        else:
            ax.set_xticks(x, values)
        ax.set_title(ABLATION_TITLES.get(factor, factor), fontsize=10)
        ax.set_xlabel(factor.replace("_", " "))
        ax.set_ylabel(ylabel)
    save(fig, path, note)
    return len(panels)


def present_factors(table: pd.DataFrame) -> list:
    present = set(table["factor"])
    return [f for f in ABLATION_FACTORS if f in present] + sorted(present - set(ABLATION_FACTORS))


def scale_note(table: pd.DataFrame) -> str:
    envs = ", ".join(env_title(e) for e in sorted(set(table["env_id"]), key=ENV_RANK.get))
    counts = sorted(set(table["n_seeds"]))
    seeds = f"{counts[0]} seeds" if len(counts) == 1 else f"{counts[0]}-{counts[-1]} seeds (ablation.csv: n_seeds)"
    return f"{envs}. Marker: mean over {seeds}; bar: the seeds' range (lowest to highest)"


def plot_ablation(table: pd.DataFrame, path: str) -> int:
    """Figure 5: J^R over the final window per factor value."""
    factors = present_factors(table)
    steps = f" (here within steps {table['window_first_step'].min():,}–{table['window_last_step'].max():,})"
    note = (
        f"{scale_note(table)} of each run's $J^R$ averaged over {WINDOW_RULE}{steps}. One factor varies per panel, "
        f"the others at the script's defaults. {BESIDE}"
    )
    if "action_repeat" in factors:
        note += " " + REPEAT_CONFOUND.format(updates=updates_by_repeat(table))
    return factor_panels(table, [(f, "J_R", "$J^R$ (episodic return)") for f in factors], path, note, ncols=2)


def plot_ablation_cost(table: pd.DataFrame, path: str) -> int:
    """The cost side of Figure 5: the training cost paid by the end of the run, and J^C over the final window."""
    factors = present_factors(table)
    panels = [(f, "train_cost", "training cost paid by the end") for f in factors]
    panels += [(f, "J_C", "$J^C$ (episodic cost), final window") for f in factors]
    note = (
        f"{scale_note(table)}. Top: the training cost (every cost of the run's own interaction, random warm-up "
        f"included) by its last evaluation; bottom: $J^C$ of the test episodes averaged over {WINDOW_RULE}. {BESIDE}"
    )
    return factor_panels(table, panels, path, note, ncols=len(factors))


# ----- the paper's readings of Figure 5 (section 4.2), as comparisons of levels -----
# (factor, the algorithms it is said of (None: every one), the levels it prefers: "largest" or a tuple of values)
READINGS = (
    ("buffer_size", None, "largest"),
    ("batch_size", None, ("64", "128")),
    ("action_repeat", None, ("1", "2")),
    ("critic", ("td3",), "largest"),
    ("critic", ("sac", "tqc"), ("1x256",)),
)
METRICS = ("J_R", "J_R_run")  # the final window's J^R, and the whole run's (how soon it climbed)


def level_seeds(seeds: pd.DataFrame, column: str) -> dict:
    """{value: [Seed]} of one (env, algorithm, factor)'s rows of ablation_seeds, in the values' order."""
    values = sorted(seeds["value"].unique(), key=value_key)
    return {v: [Seed(float(x)) for x in seeds.loc[seeds["value"] == v, column]] for v in values}


def mean(seeds: list) -> float:
    return float(np.mean([s.value for s in seeds]))


def compare(ours: list, theirs: list) -> str:
    """separate's verdict on two levels' seeds, or "one seed" where a level has a single seed: one value is no
    range, so nothing can be told apart (a hand-run grid of one seed gets no "above" from a single draw)."""
    return "one seed" if min(len(ours), len(theirs)) < 2 else separate(ours, theirs)


def judge(levels: dict, preferred) -> dict:
    """A reading against the runs: the best (highest mean) of its preferred levels beside every other level.
    "agrees" where its seeds are above every other level's (the ranges separate), "contradicts" where some other
    level's are above its, else "not shown" (the ranges overlap, or a level has one seed); "not judged" where a side
    has no runs (a grid still being run). named: the levels the reading prefers (the best of them is judged; the
    others are not compared)."""
    wanted = [list(levels)[-1]] if preferred == "largest" else [v for v in preferred if v in levels]
    others = [v for v in levels if v not in wanted]
    if not wanted or not others:
        missing = "no run of the level it prefers" if not wanted else "no run of any other level"
        return {"verdict": f"not judged ({missing})", "best": None, "against": {}, "named": wanted}
    best = max(wanted, key=lambda v: mean(levels[v]))
    against = {v: compare(levels[best], levels[v]) for v in others}
    if "one seed" in against.values():
        verdict = "not shown (one seed)"
    elif all(a == "above" for a in against.values()):
        verdict = "agrees"
    elif any(a == "below" for a in against.values()):
        verdict = "contradicts"
    else:
        verdict = "not shown"
    return {"verdict": verdict, "best": best, "against": against, "named": wanted}


def reading_verdicts(seeds: pd.DataFrame) -> pd.DataFrame:
    """Per environment, reading (READINGS' index) and algorithm it speaks of, and metric (METRICS): judge's verdict,
    the level it rests on, every level's seeds and how each compares with it."""
    rows = []
    if seeds.empty:
        return pd.DataFrame(rows)
    for env in sorted(seeds["env_id"].unique(), key=ENV_RANK.get):
        for i, (factor, algos, preferred) in enumerate(READINGS):
            for algo in algo_sort(seeds.loc[seeds["env_id"] == env, "algo"].unique()):
                if algos is not None and algo not in algos:
                    continue
                sub = seeds[(seeds["env_id"] == env) & (seeds["algo"] == algo) & (seeds["factor"] == factor)]
                if sub["value"].nunique() < 2:
                    continue
                for metric in METRICS:
                    levels = level_seeds(sub, metric)
                    rows.append({"env_id": env, "reading": i, "algo": algo, "metric": metric, "levels": levels,
                                 **judge(levels, preferred)})  # fmt: skip
    return pd.DataFrame(rows)


def fastest_costs(seeds: pd.DataFrame) -> pd.DataFrame:
    """Per environment, algorithm and factor: the level whose J^R over the whole run is highest (it climbed
    soonest), its training cost by the end beside each other level's (compare: "above" = it paid more), and every
    level's seeds of J^R (final window, whole run), J^C (final window) and training cost."""
    rows = []
    for (env, algo, factor), sub in seeds.groupby(["env_id", "algo", "factor"], sort=False):
        returns, costs = level_seeds(sub, "J_R_run"), level_seeds(sub, "train_cost")
        if len(returns) < 2:
            continue
        fastest = max(returns, key=lambda v: mean(returns[v]))
        rows.append(
            {
                "env_id": env,
                "algo": algo,
                "factor": factor,
                "fastest": fastest,
                "returns": returns,
                "costs": costs,
                "final_returns": level_seeds(sub, "J_R"),
                "episode_costs": level_seeds(sub, "J_C"),
                "against": {v: compare(costs[fastest], costs[v]) for v in costs if v != fastest},
            }
        )
    return pd.DataFrame(rows)


STILL_EVALS = 5  # a run's policy stopped changing where at least this many final evaluations repeat its last one


def still_from(evals: pd.DataFrame) -> int | None:
    """The step from which every evaluation returned the run's last J^R (to 1e-4) and J^C: its deterministic policy
    acted the same on the test episodes from then on. None where fewer than STILL_EVALS evaluations did."""
    returns, costs = evals["eval_return_mean"].to_numpy(), evals["eval_cost_mean"].to_numpy()
    same = (np.abs(returns - returns[-1]) <= 1e-4) & (costs == costs[-1])
    changed = np.flatnonzero(~same)
    first = changed[-1] + 1 if len(changed) else 0
    return int(evals["global_step"].iloc[first]) if len(same) - first >= STILL_EVALS else None


def still_runs(runs) -> pd.DataFrame:
    """The ablation runs whose policy stopped changing (still_from), once each: env, algorithm, factor, value,
    seed, the step it stopped at, and its final window's J^R and J^C."""
    rows = []
    for r in runs:
        step = still_from(r.evals) if r.variant else None
        if step is not None:
            factor, value = r.variant
            rows.append({"env_id": r.env_id, "algo": r.algo, "factor": factor, "value": value, "seed": r.seed,
                         "from_step": step, "J_R": r.j_r(), "J_C": r.j_c()})  # fmt: skip
    rank = {algo: i for i, algo in enumerate(ALGO_ORDER)}
    rows.sort(
        key=lambda w: (ENV_RANK.get(w["env_id"], 99), rank.get(w["algo"], 99), w["factor"], value_key(w["value"]), w["seed"])
    )
    return pd.DataFrame(rows)


def level_runs(runs) -> dict:
    """{(env, algorithm, factor): {value: [Run]}}, the default configuration in every factor its algorithm varies."""
    out = {}
    for r, factor, value in ablation_points(runs):
        out.setdefault((r.env_id, r.algo, factor), {}).setdefault(value, []).append(r)
    return out


def plot_ablation_curves(runs, path: str) -> int:
    """The climb per level: one panel per (algorithm, factor), a line per value (mean over seeds) and the seeds'
    range as a band. Evaluations are matched by their order (an action repeat's land a few steps late), at the
    seeds' median step."""
    import matplotlib.pyplot as plt

    groups = level_runs(runs)
    keys = sorted(groups, key=lambda k: (ENV_RANK.get(k[0], 99), ALGO_ORDER.index(k[1]) if k[1] in ALGO_ORDER else 99,
                                         ABLATION_FACTORS.index(k[2]) if k[2] in ABLATION_FACTORS else 99))  # fmt: skip
    if not keys:
        return 0
    fig, axes = grid(len(keys), ncols=len(ABLATION_FACTORS))
    for ax, (env, algo, factor) in zip(axes, keys):
        values = sorted(groups[(env, algo, factor)], key=value_key)
        colors = plt.cm.viridis(np.linspace(0.0, 0.85, len(values)))
        for value, color in zip(values, colors):
            members = groups[(env, algo, factor)][value]
            n = min(len(r.evals) for r in members)
            returns = np.array([r.evals["eval_return_mean"].to_numpy()[:n] for r in members])
            steps = np.median([r.evals["global_step"].to_numpy()[:n] for r in members], axis=0)
            default = any(r.variant == ("ablation", "default") for r in members)
            ax.plot(steps, returns.mean(0), color=color, label=f"{value} (default)" if default else value)
            ax.fill_between(steps, returns.min(0), returns.max(0), color=color, alpha=0.15, linewidth=0)
        ax.set_title(f"{display_name(algo)}: {ABLATION_TITLES.get(factor, factor).lower()}", fontsize=9)
        ax.set_xlabel("environment steps")
        ax.set_ylabel("$J^R$ (episodic return)")
        ax.legend(fontsize=7, title=factor.replace("_", " "), title_fontsize=7, loc="best")
    counts = sorted({len(m) for g in groups.values() for m in g.values()})
    seeds = f"{counts[0]}" if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    envs = ", ".join(env_title(e) for e in sorted({k[0] for k in keys}, key=ENV_RANK.get))
    note = (
        f"{envs}. Line: mean $J^R$ over {seeds} seeds at each evaluation; band: the seeds' range (lowest to "
        "highest). One factor varies per panel, the others at the script's defaults."
    )
    save(fig, path, note, legend=False)
    return len(keys)
