"""On- vs off-policy (the paper's section 4.1), the numbers: training cost and steps until each pivot of the
return, per seed; the claims' verdicts on the seeds' ranges; when each return clears the random policy's. The words
that say them are analysis/claims.py's."""

from __future__ import annotations

import sys
import textwrap

import numpy as np
import pandas as pd

from analysis.figures import env_title, grid, mean_curve, save, seeds_by_step, style_of
from analysis.runs import ENV_CODE, ENV_RANK, PIVOTS, Seed, algo_sort, display_name, first_update_step, separate

# the statements checked: which per-seed column of onoff_costs measures each (Figure 4's cost, Figure 3's steps)
STATEMENT_COLUMNS = ("seed_costs", "seed_steps")


def onoff_costs(groups: dict, random: dict, base_rule: str = "paper") -> pd.DataFrame:
    """Per environment and pivot (PIVOT_RULES[base_rule]), per seed: the total training cost at the first evaluation
    after the first update whose mean return reaches the pivot, or, censored, the run's final cost (COST_RULE): each
    a Seed in seed_costs and seed_steps (written() gives the CSV's text of them).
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
        lowest = min(algos, key=lambda a: float(curves[a]["mean"].iloc[-1]))
        smallest_final = float(curves[lowest]["mean"].iloc[-1])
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
                f"pivots undefined: the smallest final mean J^R ({display_name(lowest)}'s, {smallest_final:.3g}) is not "
                "positive, so 10%, 50% and 100% of it are no rising returns"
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
                        "seed_costs": [],
                        "seed_steps": [],
                        "note": note,
                    }
                )
            continue
        for fraction in PIVOTS:
            pivot = base + fraction * (smallest_final - base)
            for a in algos:
                steps, costs, seed_costs, seed_steps = [], [], [], []
                for run in groups[env][a]:
                    evals = run.evals[run.evals["global_step"] > first_update_step(run)]
                    reached = np.flatnonzero(evals["eval_return_mean"].to_numpy() >= pivot)
                    if len(reached):
                        steps.append(float(evals["global_step"].iloc[reached[0]]))
                        costs.append(float(evals["train_cost_total"].iloc[reached[0]]))
                        seed_costs.append(Seed(costs[-1]))
                        seed_steps.append(Seed(steps[-1]))
                    else:  # censored: it would have cost at least all it spent, and taken more steps than it ran
                        costs.append(float(run.evals["train_cost_total"].iloc[-1]))
                        seed_costs.append(Seed(costs[-1], censored=True))
                        seed_steps.append(Seed(float(run.evals["global_step"].iloc[-1]), censored=True))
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
                        "seed_costs": seed_costs,
                        "seed_steps": seed_steps,
                        "note": "" if n_reached == n else f"{n - n_reached} of {n} seeds never reached it",
                    }
                )
    return pd.DataFrame(rows)


def written(costs: pd.DataFrame) -> pd.DataFrame:
    """onoff_costs as its CSV and Markdown write it: each seed's cost and steps as text, ';'-separated, a censored
    cost as '\u2265' its bound and censored steps as '>' the run's length."""

    def text(seeds, mark):
        return ";".join(f"{mark if s.censored else ''}{s.value:g}" for s in seeds)

    return costs.assign(
        seed_costs=[text(s, "\u2265") for s in costs["seed_costs"]],
        seed_steps=[text(s, ">") for s in costs["seed_steps"]],
    )


def plot_onoff(costs: pd.DataFrame, path: str, table: str = "onoff_costs.md") -> int:
    """Per task, a bar per algorithm and pivot: the training cost until reached, its seeds, the censored ones
    marked; `table` is the report's file that lists the numbers (named in the caption)."""
    from matplotlib.patches import Rectangle

    envs = list(dict.fromkeys(costs["env_id"]))
    undefined = costs[costs["pivot_fraction"].isna()].drop_duplicates("env_id").set_index("env_id")["note"]
    costs = costs[costs["pivot_fraction"].notna()]
    if costs.empty:
        return 0
    fig, axes = grid(len(envs))
    for ax, env in zip(axes, envs):
        if env in undefined.index:  # its panel says why it has no bars: a task of the figure is not silently gone
            ax.text(
                0.5,
                0.5,
                textwrap.fill(undefined[env].replace("J^R", "$J^R$"), 40),
                ha="center",
                va="center",
                fontsize=8,
                wrap=True,
            )
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(env_title(env), fontsize=9)
            continue
        sub = costs[costs["env_id"] == env]
        algos = algo_sort(sub["algo"].unique())
        width = 0.8 / len(algos)
        seed_values = [s.value for seeds in sub["seed_costs"] for s in seeds]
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
                for value, censored in r["seed_costs"]:  # each seed: a dot, or a triangle for a bound
                    ax.plot(
                        xi,
                        value,
                        marker="^" if censored else "o",
                        markersize=4,
                        markerfacecolor="white" if censored else color,
                        markeredgecolor="black",
                        markeredgewidth=0.6,
                        linestyle="none",
                        zorder=3,
                    )
                if bound:
                    label = f"\u2265\n{r['n_reached']}/{r['n_seeds']}"  # two short lines: no wider than its bar
                    ax.text(xi, r["train_cost_at_pivot"] + 0.03 * top, label, ha="center", va="bottom", fontsize=7)
        pivots = sub.drop_duplicates("pivot_fraction").sort_values("pivot_fraction")
        ax.set_xticks(
            np.arange(len(PIVOTS)) + 0.4 - width / 2,
            [f"{int(f * 100)}%\n$J^R \\geq$ {p:.3g}" for f, p in zip(pivots["pivot_fraction"], pivots["pivot_return"])],
            fontsize=8,
        )
        ax.set_ylim(0, top * 1.12 or 1.0)  # a task where no seed paid cost before any pivot: bars of 0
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
        f"at their whole run's cost, a lower bound. Pivot: {rule} ({table})."
    )
    save(fig, path, note)
    return len(envs)


def claims(costs: pd.DataFrame, ours: str = "sac") -> pd.DataFrame:
    """Per statement (STATEMENT_COLUMNS), task and pivot: ours against each other algorithm, their seeds, the ratio
    of the means (ours / theirs, with the side a censored mean bounds) and whether the seeds' ranges separate
    (runs.separate, as every claim of the reports)."""
    defined = costs[costs["pivot_fraction"].notna()]
    rows = []
    for column in STATEMENT_COLUMNS:
        for (env, fraction), sub in defined.groupby(["env_id", "pivot_fraction"], sort=False):
            seeds = {r["algo"]: r[column] for _, r in sub.iterrows()}
            if ours not in seeds:
                continue
            means = {a: float(np.mean([s.value for s in ss])) if ss else np.nan for a, ss in seeds.items()}
            bounds = {a: any(s.censored for s in ss) for a, ss in seeds.items()}
            for other in (a for a in algo_sort(seeds) if a != ours):
                # a censored mean is a bound: ours over theirs is then at most (their bound) or at least (ours) that
                ratio_bound = (
                    "\u2264 "
                    if bounds[other] and not bounds[ours]
                    else ("\u2265 " if bounds[ours] and not bounds[other] else "")
                )
                rows.append(
                    {
                        "statement": column,
                        "env_id": env,
                        "pivot_fraction": fraction,
                        "pivot_return": float(sub["pivot_return"].iloc[0]),
                        "ours": seeds[ours],
                        "other_algo": other,
                        "other": seeds[other],
                        "ratio": means[ours] / means[other] if means[other] else np.nan,
                        "ratio_bound": "?" if bounds[ours] and bounds[other] else ratio_bound,
                        "verdict": separate(seeds[ours], seeds[other]),
                    }
                )
    return pd.DataFrame(rows)


def within_random_reach(pivot: float, random: dict) -> bool:
    """Whether an untrained policy can reach a pivot: it is at most the random policy's mean J^R plus one episode's
    standard deviation (random: {"J_R": ..., "J_R_std": ...}; no random row: no judgement)."""
    return bool(random) and pivot <= random["J_R"] + random["J_R_std"]


def clearances(groups: dict, random: dict) -> pd.DataFrame:
    """Per env and algorithm: the first evaluation at which its return clears the random policy's by more than the
    seeds' spread (every seed's J^R above the random policy's, and their mean above it by more than the range
    between the lowest and the highest seed), and the evaluation from which every later one does. groups: {env_id:
    {algo: [Run]}}, the seeds' common evaluation steps; random: {env_id: {"J_R": ...}}; an env without a random
    row is left out."""
    rows = []
    for env in sorted((e for e in groups if e in random), key=ENV_RANK.get):
        floor = float(random[env]["J_R"])
        for algo in algo_sort(groups[env]):
            runs = groups[env][algo]
            joined = seeds_by_step(runs, "eval_return_mean")
            if joined.empty:
                continue
            low, high, mean = joined.min(axis=1), joined.max(axis=1), joined.mean(axis=1)
            clears = (mean - floor > high - low).to_numpy()  # and so low > floor: every seed above it
            steps = joined.index.to_numpy()
            misses = np.flatnonzero(~clears)
            first = steps[np.argmax(clears)] if clears.any() else np.nan
            # held from the evaluation after the last one that misses (none misses: from the first)
            held_from = np.nan if not clears[-1] else (steps[misses[-1] + 1] if len(misses) else steps[0])
            rows.append(
                {
                    "env_id": env,
                    "algo": algo,
                    "n_seeds": len(runs),
                    "random_return": floor,
                    "first_clears": first,
                    "clears_from": held_from,
                    "last_step": steps[-1],
                }
            )
    return pd.DataFrame(rows)


def finals(groups: dict) -> pd.DataFrame:
    """Per task and algorithm, each seed's final J^R and the training cost it had paid by then (Seeds), and the
    steps its runs ended at: compares a task whose pivots are undefined too."""
    rows = []
    for env in sorted(groups, key=ENV_RANK.get):
        for algo in algo_sort(groups[env]):
            last = [r.evals.iloc[-1] for r in groups[env][algo]]
            rows.append(
                {
                    "env_id": env,
                    "algo": algo,
                    "steps": sorted({int(e["global_step"]) for e in last}),
                    "returns": [Seed(float(e["eval_return_mean"])) for e in last],
                    "costs": [Seed(float(e["train_cost_total"])) for e in last],
                }
            )
    return pd.DataFrame(rows)
