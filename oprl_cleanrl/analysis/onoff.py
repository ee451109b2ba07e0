"""On- vs off-policy (the paper's section 4.1): training cost until each pivot of the return."""

from __future__ import annotations

import sys
import textwrap

import numpy as np
import pandas as pd

from analysis.figures import env_title, grid, mean_curve, save, seeds_by_step, style_of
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
                        "seed_costs": "",
                        "seed_steps": "",
                        "note": note,
                    }
                )
            continue
        for fraction in PIVOTS:
            pivot = base + fraction * (smallest_final - base)
            for a in algos:
                steps, costs, shown, shown_steps = [], [], [], []
                for run in groups[env][a]:
                    evals = run.evals[run.evals["global_step"] > first_update_step(run)]
                    reached = np.flatnonzero(evals["eval_return_mean"].to_numpy() >= pivot)
                    if len(reached):
                        steps.append(float(evals["global_step"].iloc[reached[0]]))
                        costs.append(float(evals["train_cost_total"].iloc[reached[0]]))
                        shown.append(f"{costs[-1]:g}")
                        shown_steps.append(f"{steps[-1]:g}")
                    else:  # censored: it would have cost at least all it spent, and taken more steps than it ran
                        costs.append(float(run.evals["train_cost_total"].iloc[-1]))
                        shown.append(f"\u2265{costs[-1]:g}")
                        shown_steps.append(f">{float(run.evals['global_step'].iloc[-1]):g}")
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
                        "seed_steps": ";".join(shown_steps),
                        "note": "" if n_reached == n else f"{n - n_reached} of {n} seeds never reached it",
                    }
                )
    return pd.DataFrame(rows)


def plot_onoff(costs: pd.DataFrame, path: str) -> int:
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
        f"at their whole run's cost, a lower bound. Pivot: {rule} (onoff_costs.md)."
    )
    save(fig, path, note)
    return len(envs)


# ----- the paper's statements (section 4.1) beside the runs' measurements -----
# Figures 3 and 4's four tasks; the paper's text reads them all the same way (section 4.1)
PAPER_TASKS = ("SafetyPointGoal1-v0", "SafetyPointButton1-v0", "SafetyPointPush1-v0", "SafetyPointCircle1-v0")
STATEMENTS = {  # cell column -> (label, the paper's words, what is measured, its verdict words: yes, no)
    "seed_costs": (
        "less cost",
        'the off-policy algorithm "incurs less cost penalties compared to the on-policy algorithms" by the time it '
        "reaches each pivotal return (Figure 4)",
        "training cost until the pivot",
        ("cheaper", "dearer"),
    ),
    "seed_steps": (
        "fewer samples",
        'SAC "requires fewer samples to achieve the same return than PPO and TRPO" (Figure 3)',
        "env steps until the pivot",
        ("sooner", "later"),
    ),
}
NO_COST = "cannot rank: no cost before it"  # compare's "both 0" in words: zeros are no ranking


def seed_values(cell: str) -> list:
    """(value, is_bound) per seed from a seed_costs / seed_steps cell: '12', or a censored '\u226512' / '>12'."""
    out = []
    for v in str(cell).split(";"):
        if v and v != "nan":
            out.append((float(v.lstrip("\u2265>")), v[0] in "\u2265>"))
    return out


def compare(ours: list, theirs: list) -> str:
    """Whether every seed of ours is below every seed of theirs, a censored seed counting as the bound it is (at
    least that much): "yes" needs all of ours reached and below their smallest value (a bound of theirs only
    raises it); "no" needs all of theirs reached and below our smallest; "both 0" where every seed of both reached
    it at 0 (no cost paid before the pivot: nothing to rank)."""
    if not ours or not theirs:
        return "no runs"
    if all(v == 0 and not b for v, b in ours + theirs):
        return "both 0"
    if not any(b for _, b in ours) and max(v for v, _ in ours) < min(v for v, _ in theirs):
        return "yes"
    if not any(b for _, b in theirs) and min(v for v, _ in ours) > max(v for v, _ in theirs):
        return "no"
    return "overlap"


def value_range(values: list, digits: int = 0) -> str:
    """'1,234 (1,000–1,500)': the mean over seeds, then its range; a censored seed makes both bounds (\u2265, +)."""
    if not values:
        return "\u2014"
    at_least = "\u2265 " if any(b for _, b in values) else ""
    mean, low, high = np.mean([v for v, _ in values]), min(v for v, _ in values), max(v for v, _ in values)
    spread = f" ({low:,.{digits}f}\u2013{high:,.{digits}f}{'+' if at_least else ''})" if len(values) > 1 else ""
    return f"{at_least}{mean:,.{digits}f}{spread}"


def ratio_text(ratio: float, bound: str) -> str:
    """ours / theirs as written: '\u2014' where it is undefined (the other's mean is 0, or a side has no seeds)."""
    return "\u2014" if np.isnan(ratio) else f"{bound}{ratio:.2f}"


def claims(costs: pd.DataFrame, ours: str = "sac") -> pd.DataFrame:
    """Per statement, task and pivot: each algorithm's seeds, and ours against each other algorithm (the verdict
    of compare and the ratio of the means, ours / theirs)."""
    defined = costs[costs["pivot_fraction"].notna()]
    rows = []
    for column, (label, _, measured, _) in STATEMENTS.items():
        for (env, fraction), sub in defined.groupby(["env_id", "pivot_fraction"], sort=False):
            seeds = {r["algo"]: seed_values(r[column]) for _, r in sub.iterrows()}
            if ours not in seeds:
                continue
            means = {a: float(np.mean([v for v, _ in s])) if s else np.nan for a, s in seeds.items()}
            bounds = {a: any(b for _, b in s) for a, s in seeds.items()}
            for other in (a for a in algo_sort(seeds) if a != ours):
                # a censored mean is a bound: ours over theirs is then at most (their bound) or at least (ours) that
                ratio_bound = (
                    "\u2264 "
                    if bounds[other] and not bounds[ours]
                    else ("\u2265 " if bounds[ours] and not bounds[other] else "")
                )
                rows.append(
                    {
                        "statement": label,
                        "measured": measured,
                        "env_id": env,
                        "pivot_fraction": fraction,
                        "pivot_return": float(sub["pivot_return"].iloc[0]),
                        "ours": value_range(seeds[ours]),
                        "other_algo": other,
                        "other": value_range(seeds[other]),
                        "ratio": means[ours] / means[other] if means[other] else np.nan,
                        "ratio_bound": "?" if bounds[ours] and bounds[other] else ratio_bound,
                        "verdict": compare(seeds[ours], seeds[other]),
                    }
                )
    return pd.DataFrame(rows)


def verdict_word(verdict: str, statement: str, name: str) -> str:
    """compare's verdict as the table says it: 'SAC cheaper', 'SAC later', 'overlap', or that zeros cannot rank."""
    yes, no = next(s[3] for s in STATEMENTS.values() if s[0] == statement)
    return {"yes": f"{name} {yes}", "no": f"{name} {no}", "both 0": NO_COST}.get(verdict, verdict)


def within_random_reach(pivot: float, random: dict) -> bool:
    """Whether an untrained policy can reach a pivot: it is at most the random policy's mean J^R plus one episode's
    standard deviation (random: {"J_R": ..., "J_R_std": ...}; no random row: no judgement)."""
    return bool(random) and pivot <= random["J_R"] + random["J_R_std"]


def verdict_tables(table: pd.DataFrame, costs: pd.DataFrame, random: dict, ours: str) -> list:
    """Per statement, one markdown table: a row per task and pivot, each algorithm's seeds (mean, lowest–highest),
    ours against each other algorithm in words, and the paper's reading where the task is one of its four; a task
    without pivots gets one row saying why, and a pivot within the random policy's reach says so. Then a note per
    task where the random policy pays no cost."""
    name = display_name(ours)
    algos = algo_sort(costs["algo"].unique())
    others = [a for a in algos if a != ours]
    envs = sorted(costs["env_id"].unique(), key=ENV_RANK.get)
    lines = []
    for column, (label, words, measured, (yes, _)) in STATEMENTS.items():
        header = ["task", "pivot", *map(display_name, algos), *(f"{name} vs {display_name(a)}" for a in others)]
        lines += [
            f"### {label.capitalize()} ({measured}; the paper: {words})",
            "",
            "| " + " | ".join([*header, "the paper"]) + " |",
            "|" + "---|" * (len(header) + 1),
        ]
        for env in envs:
            paper = f"{name} {yes} than PPO and TRPO" if env in PAPER_TASKS else "\u2014 (not one of its tasks)"
            sub = costs[costs["env_id"] == env]
            if sub["pivot_fraction"].isna().all():
                note = sub["note"].iloc[0]
                lines.append(f"| {ENV_CODE[env]} | {note} |" + " |" * (len(header) - 2) + f" {paper} |")
                continue
            for fraction, at in sub.groupby("pivot_fraction"):
                pivot = float(at["pivot_return"].iloc[0])
                cells = {r["algo"]: value_range(seed_values(r[column])) for _, r in at.iterrows()}
                said = table[
                    (table["statement"] == label) & (table["env_id"] == env) & (table["pivot_fraction"] == fraction)
                ].set_index("other_algo")["verdict"]
                shown = f"{fraction:.0%} ($J^R$ \u2265 {pivot:.3g})"
                if within_random_reach(pivot, random.get(env, {})):
                    shown += f"; within the random policy's reach ({random[env]['J_R']:.2f} + {random[env]['J_R_std']:.2f})"
                row = [ENV_CODE[env], shown, *(cells.get(a, "\u2014") for a in algos)]
                row += [verdict_word(said[a], label, name) if a in said else "\u2014" for a in others]
                lines.append("| " + " | ".join([*row, paper]) + " |")
        lines.append("")
    free = [e for e in envs if e in random and random[e].get("J_C", np.nan) == 0]
    for env in free:
        lines.append(
            f"- **{ENV_CODE[env]}**: the random policy pays no cost here (J^C 0 in every episode of "
            "`random_policy.csv`): the cost an algorithm pays before a pivot comes with what it has learned, not "
            "with exploring, which the paper's reason (fewer samples, so fewer costly ones) is about."
        )
    return lines + ([""] if free else [])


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


def clearance_lines(table: pd.DataFrame) -> list:
    """onoff_claims.md's section on when each return first leaves the random policy's behind (Figure 3's curves)."""
    if table.empty:
        return []
    lines = [
        "## When each return clears the random policy's",
        "",
        "The first evaluation at which every seed's J^R is above the uniformly random policy's and their mean is "
        "above it by more than the seeds' range (lowest to highest), and the evaluation from which every later one "
        "is; it sizes how long a run must be before its return says anything (the paper's ablation, section 4.2, "
        "is on PointButton1).",
        "",
        "| task | random policy's J^R | algorithm | seeds | first clears at | clears from |",
        "|---|---|---|---|---|---|",
    ]
    never = lambda step, last: f"not by {last:,.0f}" if pd.isna(step) else f"{step:,.0f}"  # noqa: E731
    for _, r in table.iterrows():
        lines.append(
            f"| {ENV_CODE[r['env_id']]} | {r['random_return']:.3g} | {display_name(r['algo'])} | {r['n_seeds']} | "
            f"{never(r['first_clears'], r['last_step'])} | {never(r['clears_from'], r['last_step'])} |"
        )
    return lines + [""]


def final_lines(groups: dict) -> list:
    """onoff_claims.md's last look: per task and algorithm, the final J^R and the training cost paid by then, each
    as the seeds' mean (lowest–highest); it still compares a task whose pivots are undefined."""
    rows = []
    for env in sorted(groups, key=ENV_RANK.get):
        for algo in algo_sort(groups[env]):
            last = [r.evals.iloc[-1] for r in groups[env][algo]]
            returns = [(float(e["eval_return_mean"]), False) for e in last]
            costs = [(float(e["train_cost_total"]), False) for e in last]
            steps = sorted({int(e["global_step"]) for e in last})
            rows.append(
                f"| {ENV_CODE[env]} | {display_name(algo)} | {' / '.join(f'{s:,}' for s in steps)} | "
                f"{value_range(returns, 2)} | "
                f"{value_range(costs)} |"
            )
    if not rows:
        return []
    return [
        "## At the end of the runs",
        "",
        "Each algorithm's final J^R (its last evaluation) and the training cost it had paid by then, mean over seeds "
        "(lowest\u2013highest): the same budget of steps, whatever return it bought.",
        "",
        "| task | algorithm | step | final $J^R$ | training cost by then |",
        "|---|---|---|---|---|",
        *rows,
        "",
    ]


def claims_text(costs: pd.DataFrame, groups: dict, random: dict | None = None, ours: str = "sac") -> str:
    """onoff_claims.md: the paper's statements; the verdicts per statement, task and pivot beside the paper's
    reading; what these runs cannot say; then every point (statement, task, pivot) with its measurements.
    groups: {env_id: {algo: [Run]}}, the runs compared; random: {env_id: {"J_R", "J_R_std", "J_C"}}, the random
    policy's row per env (flags its reach and its cost, and sets the level the returns must clear)."""
    table = claims(costs, ours)
    if table.empty:
        return ""
    random = random or {}
    name = display_name(ours)
    runs = [r for by_algo in groups.values() for rs in by_algo.values() for r in rs]
    steps = sorted({int(r.config.get("args", {}).get("total_timesteps", 0)) for r in runs})
    freq = sorted({int(r.config.get("args", {}).get("eval_freq", 0)) for r in runs})
    seeds = sorted({int(n) for n in costs["n_seeds"]})
    shown = costs[costs["env_id"].isin(set(table["env_id"])) | costs["pivot_fraction"].isna()]  # ours ran, or no pivots
    text = ["The paper's statements (section 4.1), each checked at every task and pivot:\n"]
    text += [f"- **{label}**: {words}; measured: {measured}." for label, words, measured, _ in STATEMENTS.values()]
    text += [
        "",
        f"A verdict is **{name} cheaper** (or sooner) where every seed of {name} is below every seed of the other "
        "algorithm, **dearer** (or later) where every one is above, else **overlap** (with few seeds, a difference "
        "of means alone says little); the interval it rests on is the seeds' range, lowest to highest, beside each "
        "mean. A seed that never reached a pivot is censored: its cost is at least its whole run's and its steps "
        "more than it ran (\u2265, +). Where no seed of either paid any cost before a pivot, zeros rank nothing: "
        f"\"{NO_COST}\". A pivot at or under the random policy's mean J^R plus one episode's standard deviation "
        "is within the random policy's reach: an evaluation of an untrained policy can get there. "
        + ("A ratio of the means is \u2014 where the other's mean is 0. " if table["ratio"].isna().any() else "")
        + PIVOT_RULES["paper"][0].upper()
        + PIVOT_RULES["paper"][1:]
        + ". The paper's column is its text's reading of Figures 3 and 4, said of all four of its tasks alike "
        "(the figures' values are not in the text).",
        "",
        "## Verdicts per task and pivot",
        "",
        *verdict_tables(table, shown, random, ours),
        *clearance_lines(clearances(groups, random)),
        *final_lines(groups),
        f"What these runs cannot say: they are {' / '.join(f'{s:,}' for s in steps)} steps (the paper: 1,000,000) and "
        f"{' / '.join(map(str, seeds))} {'seed' if seeds == [1] else 'seeds'} per algorithm and task (the paper: 10), "
        "so the pivots are set by the "
        "returns reached by then, not the paper's, and a range over so few seeds is no confidence interval; an "
        f"evaluation every {' / '.join(f'{f:,}' for f in freq)} steps places a pivot's step (and its cost) only to "
        "within that many steps.",
        "",
        "## Every point",
        "",
        f"| statement | task | pivot | {name} | other | other's | {name} / other (means) | {name} below? |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for _, r in table.iterrows():
        verdict = NO_COST if r["verdict"] == "both 0" else r["verdict"]
        text.append(
            f"| {r['statement']} ({r['measured']}) | {ENV_CODE[r['env_id']]} | {r['pivot_fraction']:.0%} "
            f"($J^R$ \u2265 {r['pivot_return']:.3g}) | {r['ours']} | {display_name(r['other_algo'])} | {r['other']} | "
            f"{ratio_text(r['ratio'], r['ratio_bound'])} | {verdict} |"
        )
    return "\n".join(text) + "\n"
