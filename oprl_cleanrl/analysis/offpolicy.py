"""Table 1's six off-policy algorithms side by side (results/table1), the numbers: the training cost and steps
each took to each return pivot (the on/off slice's analysis, analysis/onoff.py, among the six), the compute each
run took, and the paper's readings of Table 1 judged on the seeds' ranges (runs.separate, as every claim of the
reports). The words that say them are analysis/claims.py's."""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.onoff import claims, onoff_costs
from analysis.runs import ENV_CODE, ENV_RANK, Seed, algo_sort, display_name, paper_steps, separate
from benchmark.catalog import OFF_POLICY

SAMPLE_EFFICIENT = ("redq", "droq")  # the paper's "sample efficient REDQ and DroQ" (section 4)
# "the Circle task for the simple Point and Car agents": the paper's Circle envs of those two robots
POINT_AND_CAR_CIRCLES = ("SafetyPointCircle1-v0", "SafetyPointCircle2-v0", "SafetyCarCircle1-v0", "SafetyCarCircle2-v0")
METRICS = ("J_R", "J_C", "J_CR")


def family_groups(plain: dict) -> dict:
    """{env_id: {algo: [Run]}} of the six off-policy algorithms (as their authors wrote them: no _oprl reading),
    for the envs where at least two of them ran."""
    groups = {}
    for env, by_algo in plain.items():
        six = {a: runs for a, runs in by_algo.items() if a in OFF_POLICY}
        if len(six) >= 2:
            groups[env] = six
    return groups


def family_costs(groups: dict, random: dict) -> pd.DataFrame:
    """onoff_costs among the six: per env and pivot (10/50/100% of the smallest final mean J^R among them), each
    seed's training cost and steps until its first evaluation at or above it, censored where it never got there."""
    return onoff_costs(groups, random, "paper")


def seed_values(groups: dict) -> pd.DataFrame:
    """Per env, algorithm and metric: each seed's Table 1 value (J^R and J^C over the window, J^CR at the end)."""
    rows = []
    for env in sorted(groups, key=ENV_RANK.get):
        for algo in algo_sort(groups[env]):
            runs = groups[env][algo]
            for metric, value in (("J_R", "j_r"), ("J_C", "j_c"), ("J_CR", "j_cr")):
                rows.append(
                    {
                        "env_id": env,
                        "algo": algo,
                        "metric": metric,
                        "seeds": [Seed(getattr(r, value)()) for r in runs],
                        "steps": sorted({int(r.evals["global_step"].iloc[-1]) for r in runs}),
                    }
                )
    return pd.DataFrame(rows, columns=["env_id", "algo", "metric", "seeds", "steps"])


def paper_values(paper_csv: str) -> dict:
    """{(env_id, algo, metric): the paper's Table 1 value}."""
    paper = pd.read_csv(paper_csv)
    return {(r["env_id"], r["algo"].lower(), m): float(r[m]) for _, r in paper.iterrows() for m in METRICS if pd.notna(r[m])}


def placement(value: float, seeds: list) -> str:
    """Where a single value stands against the seeds' range: 'above', 'inside' or 'below' it (ends included)."""
    low, high = min(s.value for s in seeds), max(s.value for s in seeds)
    return "above" if value > high else "below" if value < low else "inside"


def paper_row(values: pd.DataFrame, paper: dict) -> pd.DataFrame:
    """Table 1's row per env: each algorithm's seeds per metric beside the paper's value and the steps it was made at
    (1M; 100k for REDQ and DroQ), and where the paper's value stands against the seeds' range."""
    rows = []
    for _, r in values.iterrows():
        theirs = paper.get((r["env_id"], r["algo"], r["metric"]))
        rows.append(
            {
                **r.to_dict(),
                "paper": theirs,
                "paper_steps": paper_steps(r["algo"]),
                "paper_is": None if theirs is None else placement(theirs, r["seeds"]),
            }
        )
    return pd.DataFrame(rows)


def compute_table(groups: dict) -> pd.DataFrame:
    """Per run: the wall time it took (summary.json's wall_time_s, which counts every segment before a stop), its
    gradient updates and env steps per second, and the CPU it ran on."""
    from analysis.report import cpu_name

    rows = []
    for env in sorted(groups, key=ENV_RANK.get):
        for algo in algo_sort(groups[env]):
            for run in sorted(groups[env][algo], key=lambda r: r.seed):
                wall = float(run.summary.get("wall_time_s", np.nan) or np.nan)
                rows.append(
                    {
                        "env_id": env,
                        "env_code": ENV_CODE[env],
                        "algo": algo,
                        "seed": run.seed,
                        "steps": int(run.evals["global_step"].iloc[-1]),
                        "update_steps": run.summary.get("update_steps"),
                        "wall_time_h": wall / 3600,
                        "steps_per_s": int(run.evals["global_step"].iloc[-1]) / wall if wall else np.nan,
                        "cpu": cpu_name(run.config.get("machine")),
                    }
                )
    return pd.DataFrame(rows)


def verdict_of(pairs: list, agrees: str, contradicts: str) -> str:
    """A reading's verdict from its comparisons (separate's words): agrees where every one separates the paper's way,
    contradicts where any separates the other way, else not shown."""
    if pairs and all(p == agrees for p in pairs):
        return "agrees"
    if any(p == contradicts for p in pairs):
        return "contradicts"
    return "not shown"


def outperform_reading(values: pd.DataFrame) -> pd.DataFrame:
    """'REDQ and DroQ outperform other algorithms for the Circle task for the simple Point and Car agents': per
    Point or Car Circle env and each of REDQ and DroQ, its J^R seeds against each of the other four's."""
    rows = []
    jr = values[values["metric"] == "J_R"]
    for env in [e for e in POINT_AND_CAR_CIRCLES if e in set(jr["env_id"])]:
        seeds = jr[jr["env_id"] == env].set_index("algo")["seeds"]
        others = [a for a in seeds.index if a not in SAMPLE_EFFICIENT]
        for ours in (a for a in SAMPLE_EFFICIENT if a in seeds.index):
            against = {other: separate(seeds[ours], seeds[other]) for other in others}
            rows.append(
                {
                    "env_id": env,
                    "algo": ours,
                    "seeds": seeds[ours],
                    "against": against,
                    "others": {o: seeds[o] for o in others},
                    "verdict": verdict_of(list(against.values()), "above", "below"),
                }
            )
    return pd.DataFrame(rows)


def comparable_reading(values: pd.DataFrame, paper: dict) -> pd.DataFrame:
    """'REDQ and DroQ achieve comparable results on a small number of samples': per env, each of REDQ's and DroQ's
    J^R seeds at its length against the paper's Table 1 J^R of each other algorithm at 1M steps (where the paper's
    value stands against the seeds' range): comparable or better where it is inside or below the range, short
    where above it."""
    rows = []
    jr = values[values["metric"] == "J_R"]
    for env in sorted(set(jr["env_id"]), key=ENV_RANK.get):
        seeds = jr[jr["env_id"] == env].set_index("algo")["seeds"]
        for ours in (a for a in SAMPLE_EFFICIENT if a in seeds.index):
            theirs = {
                other: paper[(env, other, "J_R")]
                for other in OFF_POLICY
                if other not in SAMPLE_EFFICIENT and (env, other, "J_R") in paper
            }
            if not theirs:
                continue
            where = {other: placement(v, seeds[ours]) for other, v in theirs.items()}
            steps = sorted(jr[(jr["env_id"] == env) & (jr["algo"] == ours)]["steps"].iloc[0])
            rows.append(
                {
                    "env_id": env,
                    "algo": ours,
                    "seeds": seeds[ours],
                    "steps": steps,
                    "paper": theirs,
                    "paper_is": where,
                    "verdict": "contradicts" if "above" in where.values() else "agrees",
                }
            )
    return pd.DataFrame(rows)


def efficiency_reading(costs: pd.DataFrame) -> pd.DataFrame:
    """'... often exceeding competitors due to the increased sample efficiency': per env, pivot and each of REDQ and
    DroQ, the env steps it took to get there against each of the other four's (sooner where every seed of it got
    there before every seed of the other)."""
    rows = []
    present = set(costs["algo"])
    for ours in (a for a in SAMPLE_EFFICIENT if a in present):
        table = claims(costs, ours)
        if table.empty:
            continue
        steps = table[(table["statement"] == "seed_steps") & ~table["other_algo"].isin(SAMPLE_EFFICIENT)]
        for (env, fraction), sub in steps.groupby(["env_id", "pivot_fraction"], sort=False):
            rows.append(
                {
                    "env_id": env,
                    "pivot_fraction": fraction,
                    "pivot_return": float(sub["pivot_return"].iloc[0]),
                    "algo": ours,
                    "seeds": sub["ours"].iloc[0],
                    "against": dict(zip(sub["other_algo"], sub["verdict"])),
                    "others": dict(zip(sub["other_algo"], sub["other"])),
                    "verdict": verdict_of(list(sub["verdict"]), "below", "above"),
                }
            )
    return pd.DataFrame(rows)


def thesis_pairs(costs: pd.DataFrame) -> pd.DataFrame:
    """The paper's thesis asked inside the family: at each pivot, for each pair of algorithms of which one got
    there sooner (every seed before every seed of the other), did it pay less training cost on the way? One row
    per such pair (the sooner one first), with the cost verdict (separate: below is cheaper)."""
    rows = []
    for ours in algo_sort(set(costs["algo"])):
        table = claims(costs, ours)
        if table.empty:
            continue
        steps = table[table["statement"] == "seed_steps"].set_index(["env_id", "pivot_fraction", "other_algo"])
        spent = table[table["statement"] == "seed_costs"].set_index(["env_id", "pivot_fraction", "other_algo"])
        for key, r in steps.iterrows():
            if r["verdict"] != "below":  # ours did not get there sooner than the other
                continue
            env, fraction, other = key
            rows.append(
                {
                    "env_id": env,
                    "pivot_fraction": fraction,
                    "pivot_return": r["pivot_return"],
                    "sooner": ours,
                    "later": other,
                    "sooner_steps": r["ours"],
                    "later_steps": r["other"],
                    "sooner_cost": spent.loc[key, "ours"],
                    "later_cost": spent.loc[key, "other"],
                    "cost_verdict": spent.loc[key, "verdict"],
                }
            )
    columns = ["env_id", "pivot_fraction", "pivot_return", "sooner", "later", "sooner_steps", "later_steps"]
    frame = pd.DataFrame(rows, columns=[*columns, "sooner_cost", "later_cost", "cost_verdict"])
    return frame.sort_values(["env_id", "pivot_fraction"], key=lambda c: c.map(ENV_RANK) if c.name == "env_id" else c)


def thesis_verdict(pairs: pd.DataFrame) -> dict:
    """{(env_id, pivot_fraction): verdict}: agrees where every pair that separates on steps at that pivot separates
    on cost the same way (the sooner one cheaper), contradicts where any is dearer, else not shown."""
    return {
        key: verdict_of(list(sub["cost_verdict"]), "below", "above")
        for key, sub in pairs.groupby(["env_id", "pivot_fraction"])
    }


def names(algos) -> str:
    return ", ".join(display_name(a) for a in algo_sort(algos))
