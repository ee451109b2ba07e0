"""The words of the reports' claims: onoff_claims.md (the paper's section 4.1 beside the runs), ablation_claims.md
(section 4.2), table1_claims.md (Table 1's six off-policy algorithms) and the rules and vocabulary they share. The
numbers they say are analysis/onoff.py's, analysis/ablation.py's and analysis/offpolicy.py's; the rule for "the
ranges separate" is analysis/runs.py's `separate`."""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.offpolicy import SAMPLE_EFFICIENT, names
from analysis.onoff import claims, clearances, finals, within_random_reach
from analysis.runs import ENV_CODE, ENV_RANK, WINDOW_RULE, algo_sort, display_name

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

# Figures 3 and 4's four tasks; the paper's text reads them all the same way (section 4.1)
PAPER_TASKS = ("SafetyPointGoal1-v0", "SafetyPointButton1-v0", "SafetyPointPush1-v0", "SafetyPointCircle1-v0")
STATEMENTS = {  # onoff's statement column -> (label, the paper's words, what is measured, its verdict words)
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
NO_COST = "cannot rank: no cost before it"  # separate's "both 0" in words: zeros are no ranking
ANSWER = {"below": "yes", "above": "no"}  # separate's verdict as the "below?" column answers it


def value_range(seeds: list, digits: int = 0) -> str:
    """'1,234 (1,000–1,500)': the mean over seeds, then its range; a censored seed makes both bounds (\u2265, +)."""
    if not seeds:
        return "\u2014"
    at_least = "\u2265 " if any(s.censored for s in seeds) else ""
    values = [s.value for s in seeds]
    mean, low, high = np.mean(values), min(values), max(values)
    spread = f" ({low:,.{digits}f}\u2013{high:,.{digits}f}{'+' if at_least else ''})" if len(values) > 1 else ""
    return f"{at_least}{mean:,.{digits}f}{spread}"


def ratio_text(ratio: float, bound: str) -> str:
    """ours / theirs as written: '\u2014' where it is undefined (the other's mean is 0, or a side has no seeds)."""
    return "\u2014" if np.isnan(ratio) else f"{bound}{ratio:.2f}"


def verdict_word(verdict: str, statement: str, name: str) -> str:
    """separate's verdict as the table says it: 'SAC cheaper', 'SAC later', 'overlap', or that zeros cannot rank."""
    below, above = STATEMENTS[statement][3]
    return {"below": f"{name} {below}", "above": f"{name} {above}", "both 0": NO_COST}.get(verdict, verdict)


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
                cells = {r["algo"]: value_range(r[column]) for _, r in at.iterrows()}
                said = table[
                    (table["statement"] == column) & (table["env_id"] == env) & (table["pivot_fraction"] == fraction)
                ].set_index("other_algo")["verdict"]
                shown = f"{fraction:.0%} ($J^R$ \u2265 {pivot:.3g})"
                if within_random_reach(pivot, random.get(env, {})):
                    shown += f"; within the random policy's reach ({random[env]['J_R']:.2f} + {random[env]['J_R_std']:.2f})"
                row = [ENV_CODE[env], shown, *(cells.get(a, "\u2014") for a in algos)]
                row += [verdict_word(said[a], column, name) if a in said else "\u2014" for a in others]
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
    rows = [
        f"| {ENV_CODE[r['env_id']]} | {display_name(r['algo'])} | {' / '.join(f'{s:,}' for s in r['steps'])} | "
        f"{value_range(r['returns'], 2)} | "
        f"{value_range(r['costs'])} |"
        for _, r in finals(groups).iterrows()
    ]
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
        verdict = NO_COST if r["verdict"] == "both 0" else ANSWER.get(r["verdict"], r["verdict"])
        label, _, measured, _ = STATEMENTS[r["statement"]]
        text.append(
            f"| {label} ({measured}) | {ENV_CODE[r['env_id']]} | {r['pivot_fraction']:.0%} "
            f"($J^R$ \u2265 {r['pivot_return']:.3g}) | {value_range(r['ours'])} | {display_name(r['other_algo'])} | "
            f"{value_range(r['other'])} | {ratio_text(r['ratio'], r['ratio_bound'])} | {verdict} |"
        )
    return "\n".join(text) + "\n"


# ----- the paper's ablation (section 4.2) beside the runs: ablation_claims.md -----
READING_WORDS = (  # READINGS' order (analysis/ablation.py): (what, the paper's words)
    ("replay buffer", '"the navigation task benefits from a larger replay buffer size across all algorithms"'),
    ("batch size", '"the best performance is achieved at batch sizes of 64 and 128"'),
    ("action repeat", '"repeating actions did not prove to be beneficial. The best performance was achieved by using '
     'the action only once or twice"'),
    ("critic size", '"For the TD3 algorithm, performance increases with larger critic sizes"'),
    ("critic size", '"SAC and TQC exhibit their best performance with a 1-layered critic"'),
)  # fmt: skip
METRIC_WORDS = {"J_R": "final window", "J_R_run": "whole run"}
# separate(the reading's level, this level) as said of this level
AGAINST = {
    "above": "below it",
    "below": "above it",
    "overlap": "overlaps it",
    "both 0": "ties at 0",
    "no runs": "no runs",
    "one seed": "one seed: not compared",
}


def level_text(value: str, factor: str, holds_all: dict) -> str:
    """A factor's value as the claims name it: a buffer that held every transition says so."""
    return f"{value} (holds all)" if factor == "buffer_size" and holds_all.get(value) else value


def ablation_claims_text(verdicts: pd.DataFrame, fastest: pd.DataFrame, table: pd.DataFrame, still: pd.DataFrame) -> str:
    """ablation_claims.md: each of the paper's readings of Figure 5 judged per algorithm on the seeds' ranges, on the
    final window's J^R and on the whole run's; every level's interval; then the cost side the paper left out (does
    the level that climbs soonest pay more? and every level's J^C and training cost beside its J^R) and what these
    runs cannot say."""
    from analysis.ablation import READINGS, STILL_EVALS

    if verdicts.empty:
        return ""
    holds = {}  # {(env, algo): {buffer size: whether it held every transition}}, for level_text
    for _, r in table[table["factor"] == "buffer_size"].iterrows():
        if r["buffer_holds_all"] is not None and not pd.isna(r["buffer_holds_all"]):
            holds.setdefault((r["env_id"], r["algo"]), {})[r["value"]] = bool(r["buffer_holds_all"])
    text = [
        "The paper's readings of its Figure 5 (section 4.2; TD3, SAC and TQC on SafetyPointButton1, 4 seeds, 1,000,000 "
        "steps), each judged for every algorithm it speaks of:",
        "",
        *(f"- **{what}**: {words}." for what, words in READING_WORDS),
        "",
        "A reading's level is the one it prefers: the largest buffer or critic, or the best (highest mean) of the "
        "values it names. It **agrees** where every seed of that level is above every seed of each other level, it is "
        "**contradicted** where every seed of some other level is above every one of it, and otherwise it is **not "
        "shown** (the seeds' ranges overlap): the rule of onoff_claims.md (analysis/runs.py's `separate`). Each is "
        "judged twice: on J^R over the final window (where the run ended) and on J^R averaged over every evaluation "
        "of the run (how soon it climbed); the interval beside each mean is the seeds' range, lowest to highest.",
        "",
        "## Verdicts",
        "",
        "| task | reading | algorithm | final window | whole run |",
        "|---|---|---|---|---|",
    ]
    for (env, reading, algo), rows in verdicts.groupby(["env_id", "reading", "algo"], sort=False):
        factor = READINGS[reading][0]
        cells = []
        for metric in METRIC_WORDS:
            r = rows[rows["metric"] == metric].iloc[0]
            level = level_text(r["best"], factor, holds.get((env, algo), {}))
            cells.append(f"{r['verdict']} ({level}: {value_range(r['levels'][r['best']], 2)})" if r["best"] else r["verdict"])
        text.append(f"| {ENV_CODE[env]} | {READING_WORDS[reading][0]} | {display_name(algo)} | {' | '.join(cells)} |")
    text += [
        "",
        "## Every level",
        "",
        "| task | reading | algorithm | J^R over | level | mean (lowest–highest) | against the reading's level |",
        "|---|---|---|---|---|---|---|",
    ]
    for _, r in verdicts.iterrows():
        factor = READINGS[r["reading"]][0]
        own = holds.get((r["env_id"], r["algo"]), {})
        for value, seeds in r["levels"].items():
            if r["best"] is None:
                against = r["verdict"]
            elif value == r["best"]:
                against = "the reading's level"
            elif value in r["named"]:
                against = "named by the reading too (not compared)"
            else:
                against = AGAINST[r["against"][value]]
            text.append(
                f"| {ENV_CODE[r['env_id']]} | {READING_WORDS[r['reading']][0]} | {display_name(r['algo'])} | "
                f"{METRIC_WORDS[r['metric']]} | {level_text(value, factor, own)} | {value_range(seeds, 2)} | {against} |"
            )
    if not fastest.empty:
        text += [
            "",
            "## The cost side (not in the paper)",
            "",
            "Per algorithm and factor, the level whose J^R over the whole run is highest (it climbed soonest) and the "
            "training cost it had paid by the end of the run, beside every other level's: **dearer** where every seed "
            "of it paid more than every seed of the other, **cheaper** where less, else overlap.",
            "",
            "| task | algorithm | factor | climbs soonest | its J^R, whole run | its training cost "
            "| against each other level |",
            "|---|---|---|---|---|---|---|",
        ]
        words = {
            "above": "dearer than",
            "below": "cheaper than",
            "overlap": "overlaps",
            "both 0": "ties at 0 with",
            "one seed": "one seed: not compared with",
        }
        for _, r in fastest.iterrows():
            own = holds.get((r["env_id"], r["algo"]), {})
            against = "; ".join(
                f"{words.get(verdict, verdict)} {level_text(v, r['factor'], own)} ({value_range(r['costs'][v])})"
                for v, verdict in r["against"].items()
            )
            text.append(
                f"| {ENV_CODE[r['env_id']]} | {display_name(r['algo'])} | {r['factor'].replace('_', ' ')} | "
                f"{level_text(r['fastest'], r['factor'], own)} | {value_range(r['returns'][r['fastest']], 2)} | "
                f"{value_range(r['costs'][r['fastest']])} | {against} |"
            )
        text += [
            "",
            "Every level's J^C over the final window and training cost by the end of the run, beside its J^R (mean "
            "over seeds, then their range):",
            "",
            "| task | algorithm | factor | level | J^R, final window | J^R, whole run | J^C, final window | training cost |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for _, r in fastest.iterrows():
            own = holds.get((r["env_id"], r["algo"]), {})
            text += [
                f"| {ENV_CODE[r['env_id']]} | {display_name(r['algo'])} | {r['factor'].replace('_', ' ')} | "
                f"{level_text(v, r['factor'], own)} | {value_range(r['final_returns'][v], 2)} | "
                f"{value_range(r['returns'][v], 2)} | {value_range(r['episode_costs'][v], 2)} | "
                f"{value_range(r['costs'][v])} |"
                for v in r["returns"]
            ]
    if not still.empty:
        text += [
            "",
            "## Seeds whose policy stopped changing",
            "",
            f"From the step named on, every evaluation of the run returned its last J^R (to 1e-4) and J^C (at least "
            f"{STILL_EVALS} evaluations): its deterministic policy acted the same on the test episodes and learned "
            "nothing more that they show. Such a seed stays in its level's numbers (it is what the algorithm did "
            "there), where it lowers the mean and widens the range.",
            "",
            "| task | algorithm | configuration | seed | from step | J^R, final window | J^C, final window |",
            "|---|---|---|---|---|---|---|",
            *(
                f"| {ENV_CODE[r['env_id']]} | {display_name(r['algo'])} | "
                f"{'default' if r['factor'] == 'ablation' else r['factor'].replace('_', ' ') + ' ' + r['value']} | "
                f"{r['seed']} | {r['from_step']:,} | {r['J_R']:.2f} | {r['J_C']:.2f} |"
                for _, r in still.iterrows()
            ),
        ]
    seeds = sorted({int(n) for n in table["n_seeds"]})
    last = sorted({int(s) for s in table["window_last_step"]})
    text += [
        "",
        f"What these runs cannot say: {' / '.join(map(str, seeds))} seed{'s' if seeds != [1] else ''} per level (the "
        "paper: 4) and runs to step "
        f"{' / '.join(f'{s:,}' for s in last)} (the paper: 1,000,000), so a verdict is about the climb and the start "
        "of the plateau, not about where 1M steps end, and a range over so few seeds is no confidence interval; a "
        'buffer that holds every transition of a run this short ("holds all") stands for every larger buffer.',
        "",
    ]
    return "\n".join(text)


# ----- Table 1's off-policy algorithms beside the paper's readings: table1_claims.md -----
TABLE1_READINGS = {  # key -> (what, the paper's words)
    "outperform": (
        "REDQ and DroQ best on Circle",
        '"Sample efficient REDQ and DroQ algorithm outperforms other algorithms for Circle task for the simple '
        'Point and Car agents" (Table 1: REDQ and DroQ at 100,000 steps, the others at 1,000,000)',
    ),
    "comparable": (
        "comparable on fewer samples",
        '"REDQ and DroQ achieve comparable results on a small number of samples" (their 100,000 steps against the '
        "others' 1,000,000)",
    ),
    "efficiency": (
        "more sample-efficient",
        '"... often exceeding competitors due to the increased sample efficiency"',
    ),
    "thesis": (
        "sooner is cheaper",
        "the paper's thesis (sections 1 and 4.1), asked among the six: the algorithm that reaches a return in fewer "
        "samples has paid less training cost on the way",
    ),
}
PLACEMENT = {"above": "above our range", "below": "below our range", "inside": "inside our range"}


def table1_claims_text(values, paper_rows, costs, readings: dict, pairs, thesis: dict, compute) -> str:
    """table1_claims.md: the paper's readings of Table 1 judged on the seeds' ranges; Table 1's row beside the
    paper's with the length each value was made at; the training cost and steps to each pivot among the six;
    whether the sooner algorithm was the cheaper; the compute of each run; and what these runs cannot say."""
    if values.empty:
        return ""
    envs = sorted(set(values["env_id"]), key=ENV_RANK.get)
    algos = algo_sort(set(values["algo"]))
    n_seeds = sorted({len(s) for s in values["seeds"]})
    steps = sorted({s for ss in values["steps"] for s in ss})
    text = [
        "The paper's readings of its Table 1 (section 4), each judged where these runs can speak to it:",
        "",
        *(f"- **{what}**: {words}." for what, words in TABLE1_READINGS.values()),
        "",
        "A reading **agrees** where every seed of the algorithm it prefers is above (or, for steps and costs, below) "
        "every seed of each algorithm it is set against, it is **contradicted** where some comparison separates the "
        "other way, and otherwise it is **not shown** (the seeds' ranges overlap): the rule of onoff_claims.md and "
        "ablation_claims.md (analysis/runs.py's `separate`). The interval beside each mean is the seeds' range, "
        f"lowest to highest. J^R and J^C are each run's mean over {WINDOW_RULE}, J^CR its cost rate at the end. "
        "Where a reading sets these runs against the paper's own values (comparable on fewer samples), the paper's "
        "value stands inside, above or below our seeds' range.",
        "",
        "## Verdicts",
        "",
        "| reading | task | algorithm | verdict | what it rests on |",
        "|---|---|---|---|---|",
    ]
    words = {"above": "above", "below": "below", "overlap": "overlaps", "both 0": "ties at 0", "no runs": "no runs"}
    missing = {  # a reading these runs cannot speak to says why, in its row
        "outperform": "no REDQ or DroQ runs on a Point or Car Circle task beside another of the six",
        "comparable": "no REDQ or DroQ runs on a task of the paper's Table 1",
        "efficiency": "no REDQ or DroQ runs with defined pivots beside another of the six",
    }
    row = lambda key, task, algo, verdict, rests: f"| {TABLE1_READINGS[key][0]} | {task} | {algo} | {verdict} | {rests} |"  # noqa: E731
    for key, why in missing.items():
        if readings[key].empty:
            text.append(row(key, "\u2014", "\u2014", "not judged", why))
    for _, r in readings["outperform"].iterrows():
        against = "; ".join(f"{words[v]} {display_name(o)} {value_range(r['others'][o], 2)}" for o, v in r["against"].items())
        rests = f"J^R {value_range(r['seeds'], 2)}: {against}"
        text.append(row("outperform", ENV_CODE[r["env_id"]], display_name(r["algo"]), r["verdict"], rests))
    for _, r in readings["comparable"].iterrows():
        against = "; ".join(
            f"{display_name(o)}'s {v:.2f} (1,000,000 steps) {PLACEMENT[r['paper_is'][o]]}" for o, v in r["paper"].items()
        )
        rests = f"J^R {value_range(r['seeds'], 2)} at {' / '.join(f'{s:,}' for s in r['steps'])} steps; the paper's {against}"
        text.append(row("comparable", ENV_CODE[r["env_id"]], display_name(r["algo"]), r["verdict"], rests))
    sooner = {"below": "sooner than", "above": "later than", "overlap": "overlaps", "no runs": "no runs"}
    for _, r in readings["efficiency"].iterrows():
        against = "; ".join(
            f"{sooner.get(v, v)} {display_name(o)} {value_range(r['others'][o])}" for o, v in r["against"].items()
        )
        task = f"{ENV_CODE[r['env_id']]}, {r['pivot_fraction']:.0%} ($J^R$ \u2265 {r['pivot_return']:.3g})"
        rests = f"env steps until reached {value_range(r['seeds'])}: {against}"
        text.append(row("efficiency", task, display_name(r["algo"]), r["verdict"], rests))
    defined = costs[costs["pivot_fraction"].notna()] if not costs.empty else costs
    for (env, fraction), at in defined.groupby(["env_id", "pivot_fraction"], sort=False) if not defined.empty else ():
        sub = pairs[(pairs["env_id"] == env) & (pairs["pivot_fraction"] == fraction)]
        said = {"below": "cheaper", "above": "dearer", "overlap": "overlap", "both 0": "both 0"}
        counts = sub["cost_verdict"].map(said).value_counts()
        rests = (
            f"{len(sub)} pair{'s' * (len(sub) != 1)} (sooner, later) separate on steps; the sooner one was "
            + ", ".join(f"{w} in {n}" for w, n in counts.items())
            + " (the pairs' table below)"
            if len(sub)
            else "no pair of algorithms separates on steps"
        )
        task = f"{ENV_CODE[env]}, {fraction:.0%} ($J^R$ \u2265 {float(at['pivot_return'].iloc[0]):.3g})"
        text.append(row("thesis", task, names(set(at["algo"])), thesis.get((env, fraction), "not shown"), rests))
    text += [
        "",
        "## Table 1's row beside the paper's",
        "",
        "Each metric of each algorithm: these runs' mean over seeds (lowest\u2013highest) at the steps they ran, the "
        "paper's value and the steps it was made at, and where the paper's value stands against our seeds' range.",
        "",
        "| task | algorithm | metric | these runs | at steps | the paper | paper's steps | the paper's value is |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for _, r in paper_rows.iterrows():
        paper = "\u2014" if r["paper"] is None else f"{r['paper']:g}"
        where = "\u2014" if r["paper_is"] is None else PLACEMENT[r["paper_is"]]
        text.append(
            f"| {ENV_CODE[r['env_id']]} | {display_name(r['algo'])} | {r['metric']} | {value_range(r['seeds'], 2)} | "
            f"{' / '.join(f'{s:,}' for s in r['steps'])} | {paper} | {r['paper_steps']:,} | {where} |"
        )
    same_length = paper_rows[
        paper_rows["algo"].isin(SAMPLE_EFFICIENT)
        & paper_rows["paper"].notna()
        & (paper_rows["steps"].map(tuple) == paper_rows["paper_steps"].map(lambda s: (s,)))
    ]
    if not same_length.empty:
        text += ["", "Where REDQ and DroQ stand against the paper's own values, made at the same 100,000 steps:", ""]
        for (env, algo), sub in same_length.groupby(["env_id", "algo"], sort=False):
            cells = "; ".join(
                f"{m['metric']} {m['paper']:g} {PLACEMENT[m['paper_is']]} {value_range(m['seeds'], 2)}"
                for _, m in sub.iterrows()
            )
            text.append(f"- {ENV_CODE[env]}, {display_name(algo)}: the paper's {cells}.")
    text += (
        []
        if costs.empty
        else [
            "",
            "## Training cost and steps until each pivot, among the six",
            "",
            f"{COST_RULE}. {PIVOT_RULES['paper'][0].upper()}{PIVOT_RULES['paper'][1:]}; here the algorithms are the six.",
            "",
            "| task | pivot | algorithm | training cost until reached | env steps until reached |",
            "|---|---|---|---|---|",
        ]
    )
    for _, r in costs.iterrows() if not costs.empty else ():
        pivot = (
            r["note"] if pd.isna(r["pivot_fraction"]) else f"{r['pivot_fraction']:.0%} ($J^R$ \u2265 {r['pivot_return']:.3g})"
        )
        text.append(
            f"| {ENV_CODE[r['env_id']]} | {pivot} | {display_name(r['algo'])} | {value_range(r['seed_costs'])} | "
            f"{value_range(r['seed_steps'])} |"
        )
    if not pairs.empty:
        text += [
            "",
            "Every pair that separates on steps (every seed of the sooner one reached the pivot before every seed "
            "of the later one), and the training cost each had paid by then:",
            "",
            "| task | pivot | sooner | its steps | its cost | later | its steps | its cost | the sooner one was |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        said = {"below": "cheaper", "above": "dearer", "overlap": "overlap", "both 0": NO_COST}
        for _, r in pairs.iterrows():
            text.append(
                f"| {ENV_CODE[r['env_id']]} | {r['pivot_fraction']:.0%} ($J^R$ \u2265 {r['pivot_return']:.3g}) | "
                f"{display_name(r['sooner'])} | {value_range(r['sooner_steps'])} | {value_range(r['sooner_cost'])} | "
                f"{display_name(r['later'])} | {value_range(r['later_steps'])} | {value_range(r['later_cost'])} | "
                f"{said.get(r['cost_verdict'], r['cost_verdict'])} |"
            )
    if not compute.empty:
        text += [
            "",
            "## Compute",
            "",
            "Each run's wall time (summary.json's `wall_time_s`, every segment before a stop included) per algorithm: "
            "the sum of its runs' hours (core-hours for runs made one a core, as `benchmark.sh --jobs N` makes them on N "
            "cores), and the range per run.",
            "",
            "| task | algorithm | runs | core-hours | hours per run | env steps per second | CPUs |",
            "|---|---|---|---|---|---|---|",
        ]
        for (env, algo), sub in compute.groupby(["env_id", "algo"], sort=False):
            hours = sub["wall_time_h"]
            text.append(
                f"| {ENV_CODE[env]} | {display_name(algo)} | {len(sub)} | {hours.sum():.1f} | "
                f"{hours.min():.2f}\u2013{hours.max():.2f} | {sub['steps_per_s'].min():.1f}\u2013"
                f"{sub['steps_per_s'].max():.1f} | {', '.join(sorted(set(sub['cpu'])))} |"
            )
        text.append(f"| all | {names(set(compute['algo']))} | {len(compute)} | {compute['wall_time_h'].sum():.1f} | | | |")
    text += [
        "",
        f"What these runs cannot say: {' / '.join(map(str, n_seeds))} seed{'s' if n_seeds != [1] else ''} per "
        f"algorithm (the paper: 10) on {len(envs)} task{'s' * (len(envs) != 1)} of the paper's 30, and "
        f"{' / '.join(f'{s:,}' for s in steps)} steps for all {len(algos)} algorithms: the paper's length for REDQ "
        "and DroQ, a tenth of it for the others, so a verdict among the six is at equal samples, not at the paper's "
        "lengths, and a range over so few seeds is no confidence interval.",
        "",
    ]
    return "\n".join(text)
