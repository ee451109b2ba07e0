"""The report: every table, figure and text of an output folder, and its README.md."""

from __future__ import annotations

import json
import os
import shlex
import sys
from collections import Counter

import pandas as pd

from analysis.ablation import (
    ABLATION_FACTORS,
    ABLATION_TITLES,
    REPEAT_CONFOUND,
    ablation_seeds,
    ablation_table,
    fastest_costs,
    plot_ablation,
    plot_ablation_cost,
    plot_ablation_curves,
    reading_verdicts,
    still_runs,
    updates_by_repeat,
)
from analysis.aggregates import (
    aggregate,
    few_runs_caution,
    normalized_scores,
    normalizers,
    per_env_statistics,
    plot_aggregates,
)
from analysis.claims import COST_RULE, PIVOT_RULES, ablation_claims_text, claims_text, table1_claims_text
from analysis.figures import by_env_algo, plot_curves
from analysis.forks import forks_table, forks_text, plot_multiplier
from analysis.offpolicy import (
    comparable_reading,
    compute_table,
    efficiency_reading,
    family_costs,
    family_groups,
    outperform_reading,
    paper_row,
    paper_values,
    seed_values,
    thesis_pairs,
    thesis_verdict,
)
from analysis.onoff import onoff_costs, plot_onoff, written
from analysis.runs import (
    ENV_CODE,
    ENV_FAMILY,
    ENV_RANK,
    NOT_SETTINGS_OR_SEED,
    PAPER_SCALE,
    RETURN_THRESHOLD,
    ROOT,
    WINDOW_RULE,
    algo_sort,
    display_name,
    paper_steps,
    stack_of_table,
)
from analysis.table1 import agreement, comparison_text, paper_comparison, scale_caveat, table1, table1_text


# ----- The report -----
def shown_path(path: str) -> str:
    """A path as the outputs name it: relative to the repository when inside it (no machine's absolute paths)."""
    rel = os.path.relpath(os.path.abspath(path), ROOT)
    return path if rel.startswith("..") else rel


def hyperparameter_tables(runs) -> str:
    out = []
    for algo in algo_sort({r.algo for r in runs}):
        configs = [r.config for r in runs if r.algo == algo]
        # runs_dir is left out: it names a folder on the machine that ran them, and the report stands beside its runs
        keys = [k for k in configs[0].get("args", {}) if k != "runs_dir"]
        out.append(f"### {display_name(algo)} ({len(configs)} runs)\n\n| field | value |\n|---|---|")
        for k in keys:
            values = list(dict.fromkeys(json.dumps(shown_arg(k, c.get("args", {}).get(k))) for c in configs))
            out.append(f"| {k} | {' / '.join(values) if len(values) <= 4 else 'varies (' + str(len(values)) + ')'} |")
        versions = list(dict.fromkeys(json.dumps(c.get("packages", {}), sort_keys=True) for c in configs))
        out.append(
            "\nPackages: " + "; ".join(", ".join(f"{k} {v}" for k, v in json.loads(v).items()) for v in versions) + "\n"
        )
        out.append(f"Ran on: {machines(configs)}\n")
    configs = [r.config for r in runs]
    asked = [c for c in configs if c.get("args", {}).get("cuda") and (c.get("machine") or {}).get("device") == "cpu"]
    if asked:  # --cuda is a request: the device a run really used is its "Ran on"
        out.insert(
            0,
            f"`cuda: true` below is the scripts' default request for a GPU; {len(asked)} of the {len(configs)} runs "
            "found none and ran on the CPU, as each table's 'Ran on' line records.\n",
        )
    return "\n".join(out)


def scale_text(runs) -> str:
    """Steps, evaluation schedule, seeds and wall time per experiment, and whether that is the paper's scale."""
    rows, off_scale = [], set()
    for exp in algo_sort({r.exp_name for r in runs}):
        group = [r for r in runs if r.exp_name == exp]
        args = [r.config.get("args", {}) for r in group]
        values = {k: sorted({a.get(k) for a in args}, key=str) for k in ("total_timesteps", "eval_freq", "eval_episodes")}
        seeds = {r.seed for r in group}
        budget = paper_steps(group[0].script)
        for key, paper in (("total_timesteps", budget), ("eval_freq", 2000), ("eval_episodes", 10)):
            if values[key] != [paper]:
                off_scale.add(key)
        wall = sum(float(r.summary.get("wall_time_s", 0) or 0) for r in group)
        rows.append(
            {
                "experiment": exp,
                "runs": len(group),
                "envs": len({r.env_id for r in group}),
                "seeds per env": "/".join(
                    map(str, sorted({sum(r.env_id == e for r in group) for e in {r.env_id for r in group}}))
                ),
                "steps": " / ".join(f"{v:,}" if isinstance(v, int) else str(v) for v in values["total_timesteps"]),
                "evaluate every": " / ".join(map(str, values["eval_freq"])),
                "test episodes": " / ".join(map(str, values["eval_episodes"])),
                "wall time (h, all runs)": round(wall / 3600, 2),
            }
        )
        if len(seeds) < (PAPER_SCALE["ablation_seeds"] if group[0].variant else PAPER_SCALE["seeds"]):
            off_scale.add("seeds")
    text = pd.DataFrame(rows).to_markdown(index=False) + "\n"
    ablations = [r for r in runs if r.variant]
    if off_scale:
        beside = in_words(["Table 1"] * (len(ablations) < len(runs)) + ["Figure 5"] * bool(ablations))
        text += (
            "\n**Not the paper's scale** (it runs 1,000,000 steps, 100,000 for REDQ and DroQ, 10 test episodes every "
            f"2,000 steps, 10 seeds, 4 in its ablations; these differ in: {', '.join(sorted(off_scale))}): set the "
            f"tables beside the paper's {beside} only as a check of the pipeline and of early learning.\n"
        )
    factors = [f for f in ABLATION_FACTORS if any(r.variant[0] == f for r in ablations)]
    paper_grid = {r.env_id for r in ablations} == {"SafetyPointButton1-v0"} and {r.algo for r in ablations} == {
        "td3", "sac", "tqc"}  # fmt: skip
    if ablations and (len(factors) < len(ABLATION_FACTORS) or not paper_grid):
        algos = in_words([display_name(a) for a in algo_sort({r.algo for r in ablations})])
        envs = in_words(sorted({r.env_id for r in ablations}, key=ENV_RANK.get))
        text += (
            "\n**Not the paper's ablation**: its Figure 5 varies batch size, buffer size, action repeat and critic size "
            "for TD3, SAC and TQC on SafetyPointButton1-v0 (4 seeds, 1,000,000 steps); these runs vary "
            f"{in_words([ABLATION_TITLES[f].lower() for f in factors]) or 'nothing'} for {algos} on {envs}.\n"
        )
    return text + changed_defaults(runs)


def in_words(items: list) -> str:
    """["a", "b", "c"] -> "a, b and c"."""
    return " and ".join([", ".join(items[:-1]), items[-1]] if len(items) > 2 else items)


def script_defaults(script: str) -> dict:
    """The defaults of a script's Args, as config.json would record them ({} where the script is not here)."""
    import dataclasses

    from benchmark.catalog import SCRIPTS_DIR, load_script

    path = os.path.join(SCRIPTS_DIR, f"{script}.py")
    if not os.path.isfile(path):
        return {}
    module = load_script(path)
    fields = dataclasses.fields(module.Args)
    return {f.name: json.loads(json.dumps(f.default)) for f in fields if f.default is not dataclasses.MISSING}


def changed_defaults(runs) -> str:
    """The settings the runs gave other than their script's defaults (besides the scale above, the env and the
    experiment's name): what a reader must know to set these runs beside the paper's."""
    skip = NOT_SETTINGS_OR_SEED | {"exp_name", "env_id", "total_timesteps", "eval_freq", "eval_episodes", "load_model"}
    changed = {}  # (script, field, value, default) -> experiments
    for script in sorted({r.script for r in runs}):
        defaults = script_defaults(script)
        for r in runs:
            if r.script != script:
                continue
            varied = {"critic": "critic_hidden_sizes"}.get(r.variant[0], r.variant[0]) if r.variant else None
            for key, value in r.config.get("args", {}).items():
                default = defaults.get(key, value)
                if key not in skip and key != varied and default is not None and value != default:
                    changed.setdefault((script, key, json.dumps(value), json.dumps(default)), set()).add(r.exp_name)
    if not changed:
        return ""
    lines = [
        f"- {display_name(script)}: `{key}` {value} (the script's default: {default}) in "
        f"{', '.join(f'`{e}`' for e in algo_sort(exps))}"
        for (script, key, value, default), exps in sorted(changed.items())
    ]
    return "\nSettings other than the scripts' defaults:\n\n" + "\n".join(lines) + "\n"


def shown_arg(key: str, value):
    """A recorded argument as the README shows it: paths relative to the repository, not one machine's."""
    return shown_path(value) if key == "load_model" and isinstance(value, str) and value else value


def machines(configs) -> str:
    """The machines the runs recorded (config.json's "machine": the device really used, not --cuda's request)."""
    seen = {}
    for c in configs:
        m = c.get("machine")
        if not isinstance(m, dict):
            key = "not recorded (runs made before config.json recorded the machine)"
        else:
            threads = m.get("torch_threads")
            key = f"{m.get('device')}, {threads} torch thread{'s' * (threads != 1)}, {m.get('cpus')} CPUs, {m.get('platform')}"
        seen[key] = seen.get(key, 0) + 1
    return "; ".join(f"{key} ({n} run{'s' * (n != 1)})" for key, n in seen.items())


def report(args, argv, runs, skipped, folder: str):
    """Every output the runs allow, written into `folder`, then its README.md listing what was made."""
    import matplotlib

    matplotlib.use("Agg")  # files only, no screen; before anything (rliable's plots) imports pyplot
    out = lambda name: os.path.join(folder, name)  # noqa: E731
    reference = pd.read_csv(args.random).set_index("env_id")  # the random policy's row per env
    random = reference["J_R"].to_dict()  # {env_id: the random policy's J^R}
    table = table1(runs)
    plain = by_env_algo([r for r in runs if r.variant is None])  # the runs that are no ablation variant
    made = [
        *write_table1(table, runs, args, out),
        *write_curves(plain, random, out),
        *write_onoff(plain, reference, args, out),
        *write_family(plain, reference, args, out),
        *write_ablation(runs, out),
        *write_aggregates(table, plain, random, args, out),
        *write_forks(plain, out),
    ]
    write_readme(runs, skipped, made, argv, out, provenance_text(runs, args))


def write_table1(table, runs, args, out) -> list:
    """Table 1 in three formats, and the paper's numbers beside it."""
    if table.empty:
        return []
    table.to_csv(out("table1.csv"), index=False)
    with open(out("table1.md"), "w") as f:
        f.write(table1_text(table, "md"))
    with open(out("table1.tex"), "w") as f:
        f.write(table1_text(table, "tex"))
    made = [
        "Table 1: `table1.md`, `table1.csv`, `table1.tex` (mean ± std over seeds of J^R and J^C averaged over "
        f"{WINDOW_RULE}, and of J^CR at the final step; bold, among the off-policy algorithms: max J^R, min J^C "
        f"and J^CR among those with J^R > {RETURN_THRESHOLD:g})"
    ]
    comp = paper_comparison(table, args.paper)
    if not comp.empty:
        comp.to_csv(out("paper_comparison.csv"), index=False)
        with open(out("paper_comparison.md"), "w") as f:
            f.write(comparison_text(comp, scale_caveat(runs)))
        agree, compared = agreement(comp)
        made.append(
            "The paper side by side: `paper_comparison.md`, `paper_comparison.csv` "
            + (f"({agree} of {compared} cells within one std)" if compared else "(every cell one seed: none compared yet)")
        )
    return made


def write_curves(plain: dict, random: dict, out) -> list:
    """Learning and cost curves, one figure per env family and metric."""
    made = []
    for family in ("navigation", "velocity"):
        groups = {e: g for e, g in plain.items() if ENV_FAMILY[e] == family}
        for column, label, tag in (
            ("eval_return_mean", "$J^R$ (episodic return)", "return"),
            ("eval_cost_mean", "$J^C$ (episodic cost)", "cost"),
        ):
            if groups:
                n = plot_curves(groups, column, label, out(f"curves_{family}_{tag}.png"), random)
                made.append(f"Curves: `curves_{family}_{tag}.png` and `.pdf` ({n} panel{'s' * (n != 1)})")
    return made


def write_onoff(plain: dict, reference: pd.DataFrame, args, out) -> list:
    """Section 4.1: training cost until each pivot, for the envs with an on- and an off-policy algorithm."""
    made = []
    random = reference["J_R"].to_dict()
    onoff = {e: {a: rs for a, rs in g.items() if a in ("sac", "ppo", "trpo", "sac_lag", "ppo_lag")} for e, g in plain.items()}
    onoff = {e: g for e, g in onoff.items() if {"sac", "sac_lag"} & set(g) and {"ppo", "trpo", "ppo_lag"} & set(g)}
    costs = onoff_costs(onoff, random, args.pivot_base) if onoff else pd.DataFrame()
    if not costs.empty:
        as_text = written(costs)
        as_text.to_csv(out("onoff_costs.csv"), index=False)
        with open(out("onoff_costs.md"), "w") as f:
            rule = PIVOT_RULES[args.pivot_base]
            random_note = f" (random: `{shown_path(args.random)}`)" if args.pivot_base == "untrained" else ""
            f.write(f"{COST_RULE}. {rule[0].upper()}{rule[1:]}{random_note}.\n\n")
            shown = [
                "undefined" if pd.isna(f) else ("\u2265 " if bound else "") + f"{c:.1f}"
                for f, c, bound in zip(costs["pivot_fraction"], costs["train_cost_at_pivot"], costs["cost_is_lower_bound"])
            ]
            f.write(as_text.assign(train_cost_at_pivot=shown).to_markdown(index=False) + "\n")
        n = plot_onoff(costs, out("onoff_costs.png"))
        levels = costs.dropna(subset=["pivot_return"]).drop_duplicates(["env_id", "pivot_fraction"])
        pivots = {e: list(zip(g["pivot_fraction"], g["pivot_return"])) for e, g in levels.groupby("env_id")}
        plot_curves(onoff, "eval_return_mean", "$J^R$ (episodic return)", out("onoff_curves.png"), random, pivots)
        plot_curves(onoff, "eval_cost_mean", "$J^C$ (episodic cost)", out("onoff_cost_curves.png"))
        made.append(
            "On- vs off-policy: `onoff_costs.md`, `onoff_costs.csv`, "
            f"`onoff_costs.png` ({n} panel{'s' * (n != 1)}), `onoff_curves.png` ($J^R$, Figure 3), "
            "`onoff_cost_curves.png` ($J^C$)"
        )
        claims = claims_text(costs, onoff, reference[["J_R", "J_R_std", "J_C"]].to_dict("index"))
        if claims:
            with open(out("onoff_claims.md"), "w") as f:
                f.write(claims)
            made.append("The paper's on/off statements beside these runs, point by point: `onoff_claims.md`")
    return made


def write_family(plain: dict, reference: pd.DataFrame, args, out) -> list:
    """Table 1's six off-policy algorithms, where two or more ran on one task: the training cost and steps each took
    to each return pivot (the on/off analysis among them), the compute each run took, and the paper's readings of
    Table 1 judged on the seeds' ranges."""
    groups = family_groups(plain)
    if not groups:
        return []
    costs = family_costs(groups, reference["J_R"].to_dict())
    compute = compute_table(groups)
    compute.to_csv(out("compute.csv"), index=False)
    made = [
        "Compute: `compute.csv` (per run of the six off-policy algorithms: wall time, gradient updates, env steps "
        "per second, CPU)"
    ]
    if not costs.empty:
        written(costs).to_csv(out("offpolicy_costs.csv"), index=False)
        n = plot_onoff(costs, out("offpolicy_costs.png"), "table1_claims.md")
        made.append(
            "Among the six off-policy algorithms, the training cost until each return pivot (the on/off analysis): "
            f"`offpolicy_costs.csv`, `offpolicy_costs.png` ({n} panel{'s' * (n != 1)})"
        )
    values = seed_values(groups)
    paper = paper_values(args.paper)
    readings = {
        "outperform": outperform_reading(values),
        "comparable": comparable_reading(values, paper),
        "efficiency": efficiency_reading(costs) if not costs.empty else pd.DataFrame(),
    }
    pairs = thesis_pairs(costs) if not costs.empty else pd.DataFrame()
    text = table1_claims_text(
        values, paper_row(values, paper), costs, readings, pairs, thesis_verdict(pairs) if len(pairs) else {}, compute
    )
    with open(out("table1_claims.md"), "w") as f:
        f.write(text)
    made.append(
        "The paper's readings of Table 1 beside these runs, Table 1's row beside the paper's with each value's length, "
        "the pivots' training costs among the six and each run's compute: `table1_claims.md`"
    )
    return made


def write_ablation(runs, out) -> list:
    """Section 4.2: J^R, J^C and training cost per value of each ablated factor, the climb per value, and the
    paper's readings judged on the seeds' ranges."""
    made = []
    seeds = ablation_seeds(runs)
    abl = ablation_table(seeds)
    if not abl.empty:
        abl.to_csv(out("ablation.csv"), index=False)
        with open(out("ablation.md"), "w") as f:
            f.write(
                f"J^R and J^C of each run averaged over {WINDOW_RULE}; J_R_run: its J^R averaged over every evaluation "
                "(how soon it climbed); train_cost: the training cost it paid by its last evaluation; mean, lowest and "
                "highest over its n_seeds seeds (J_R_std: population std). The default configuration (a run named "
                "ALGO__ablation=default) is the default value of every factor its algorithm varies. updates_mean: the "
                "gradient updates a run took (summary.json's update_steps), mean over seeds; buffer_holds_all: the "
                "buffer held every transition the run stored (one per action)."
                + (
                    f" {REPEAT_CONFOUND.format(updates=updates_by_repeat(abl))}"
                    if "action_repeat" in set(abl["factor"])
                    else ""
                )
                + "\n\n"
                + abl.to_markdown(index=False)
                + "\n"
            )
        n = plot_ablation(abl, out("ablation.png"))
        plot_ablation_cost(abl, out("ablation_cost.png"))
        curves = plot_ablation_curves(runs, out("ablation_curves.png"))
        made.append(
            f"Ablations: `ablation.md`, `ablation.csv`, `ablation.png` ({n} panel{'s' * (n != 1)}: $J^R$, Figure 5), "
            f"`ablation_cost.png` (training cost and $J^C$), `ablation_curves.png` ({curves} panels: the climb per value)"
        )
        text = ablation_claims_text(reading_verdicts(seeds), fastest_costs(seeds), abl, still_runs(runs))
        if text:
            with open(out("ablation_claims.md"), "w") as f:
                f.write(text)
            made.append("The paper's ablation readings beside these runs, per algorithm: `ablation_claims.md`")
    return made


def write_aggregates(table, plain: dict, random: dict, args, out) -> list:
    """Per-environment statistics and rliable's aggregates of the normalised J^R."""
    made = []
    if plain:
        norm = normalizers(args.paper, random)
        per_env = per_env_statistics(table, norm)
        per_env.to_csv(out("aggregate_per_env.csv"), index=False)
        scores = normalized_scores(plain, norm)
        normalisation = (
            "normalised J^R = (J^R - random) / (reference - random), with random the uniformly random policy's J^R "
            f"(`{shown_path(args.random)}`, measured by `results/reference/random_policy.py`) and reference "
            f"the best J^R of the paper's Table 1 in that environment (`{shown_path(args.paper)}`)"
        )
        with open(out("aggregate.md"), "w") as f:
            f.write(f"Per environment: mean ± std (population, over seeds) of each run's value, n seeds; {normalisation}.\n\n")
            f.write(per_env.to_markdown(index=False, floatfmt=".4g") + "\n\n")
            if scores.envs:
                aggregates, poi, curves = aggregate(scores, reps=args.bootstrap_reps)
                aggregates.to_csv(out("aggregate_normalized_return.csv"), index=False)
                poi.to_csv(out("probability_of_improvement.csv"), index=False)
                curves.to_csv(out("sample_efficiency.csv"), index=False)
                codes = ", ".join(ENV_CODE[e] for e in scores.envs)
                f.write(
                    f"Across the {len(scores.envs)} environments every algorithm ran ({codes}): "
                    "IQM, mean, median and optimality gap of the normalised J^R with 95% stratified-bootstrap confidence "
                    f"intervals ({args.bootstrap_reps} resamples, rliable), over n_runs seeds per environment. IQM: the "
                    "mean of the middle 50% of all run x environment scores; mean and median: over environments of each "
                    "environment's mean over runs; optimality gap: the mean of max(0, 1 - score).\n\n"
                )
                caution = few_runs_caution(scores)
                if caution:
                    f.write(f"**Few runs**: {caution}.\n\n")
                f.write(aggregates.to_markdown(index=False, floatfmt=".3f") + "\n\n")
                if not poi.empty:
                    f.write("Probability of improvement P(X > Y) on the normalised J^R, with 95% CIs:\n\n")
                    f.write(poi.to_markdown(index=False, floatfmt=".3f") + "\n")
                figures = plot_aggregates(scores, aggregates, poi, curves, out, args.bootstrap_reps)
                made.append(
                    "Aggregates over environments (rliable): `aggregate_normalized_return.csv`, "
                    "`probability_of_improvement.csv`, `sample_efficiency.csv`, "
                    + ", ".join(f"`{name}`" for name in figures)
                    + " (every figure also as PDF)"
                    + f"; {normalisation}"
                )
            else:
                f.write("No aggregate over environments: no environment has runs of every algorithm and a normaliser.\n")
        made.append("Per environment: `aggregate.md`, `aggregate_per_env.csv` (mean ± std over seeds, n)")
    return made


def write_forks(plain: dict, out) -> list:
    """The constrained forks against their cost limit, and their Lagrange multipliers."""
    table = forks_table(plain)
    if table.empty:
        return []
    table.to_csv(out("forks.csv"), index=False)
    with open(out("forks.md"), "w") as f:
        f.write(forks_text(table))
    n = plot_multiplier(plain, out("forks_multiplier.png"))
    return [
        "The constrained forks against their cost limit: `forks.md`, `forks.csv` (per run and per task: J^C against "
        "the limit, the return given up against the script each forks, the training cost before the evaluations "
        f"stayed under the limit); their Lagrange multipliers: `forks_multiplier.png` ({n} panel{'s' * (n != 1)})"
    ]


def cpu_name(machine: dict) -> str:
    """A recorded machine's CPU as a report names it: 'AMD EPYC (without AVX-512)'."""
    if not isinstance(machine, dict) or "cpu" not in machine:
        return "not recorded (made before config.json named the CPU)"
    avx512 = any(flag.startswith("AVX512") for flag in machine.get("numpy_simd", []))
    return f"{machine['cpu']} ({'with' if avx512 else 'without'} AVX-512)"


def provenance_text(runs, args) -> str:
    """Where the numbers were made: the runs' one simulation stack, the random-policy table used and its stack,
    the CPUs of the runs (a continued run's segments in order)."""
    stack = runs[0].stack
    table_stack = stack_of_table(args.random)
    if table_stack == stack:
        table_note = "made on the runs' stack"
    elif table_stack is None:
        table_note = "its stack not recorded: given with --random"
    else:
        table_note = f"made on {table_stack}, not the runs' stack: given with --random"
    cpus = {}
    for r in runs:
        segments = [r.config.get("machine"), *(c.get("machine") for c in r.config.get("continued", []))]
        names = []
        for name in map(cpu_name, segments):
            if not names or names[-1] != name:
                names.append(name)
        key = ", then ".join(names)
        cpus[key] = cpus.get(key, 0) + 1
    listed = "; ".join(f"{key} ({n} run{'s' * (n != 1)})" for key, n in sorted(cpus.items()))
    commits = Counter(r.config["git_commit"][:7] if r.config.get("git_commit") else "not recorded" for r in runs)
    code = ", ".join(f"{c} ({n} run{'s' * (n != 1)})" for c, n in sorted(commits.items(), key=lambda kv: (-kv[1], kv[0])))
    return (
        f"\nSimulation stack of every run: {stack}. Random-policy table: `{shown_path(args.random)}` ({table_note}).\n"
        f"\nCPUs: {listed}. Code before e8e96b4 (`benchmark/mends.py`) took a navigation world's sines and cosines "
        "from numpy's vector instructions, so the same run on another CPU had other last digits (docs/evaluation.md); "
        "runs of one stack on different CPUs are equally valid and pooled.\n"
        f"\nCode (each run's config.json `git_commit`; `git worktree add DIR COMMIT` checks one out): {code}.\n"
    )


def write_readme(runs, skipped, made: list, argv, out, provenance: str = ""):
    """README.md: the command, what was made, the scale, the runs used, the skipped folders, the hyperparameters."""
    counts = pd.DataFrame(
        [(r.env_id, r.exp_name, r.seed, int(r.evals["global_step"].iloc[-1]), r.complete) for r in runs],
        columns=["env_id", "exp_name", "seed", "final_step", "complete"],
    )
    summary = (
        counts.groupby(["env_id", "exp_name"])
        .agg(
            runs=("seed", "count"),
            seeds=("seed", lambda s: ",".join(map(str, sorted(s)))),
            final_steps=("final_step", lambda s: ",".join(map(str, sorted(set(s))))),
            incomplete=("complete", lambda c: int((~c).sum())),
        )
        .reset_index()
    )
    command = "python oprl_cleanrl/results.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    with open(out("README.md"), "w") as f:
        f.write(f"# Results from {len(runs)} runs\n\nMade by:\n\n```bash\n{command}\n```\n\n## Outputs\n\n")
        f.write("".join(f"- {m}\n" for m in made))
        f.write("\n## Scale\n\n" + scale_text(runs) + provenance)
        f.write("\n## Runs used (per environment x experiment)\n\n" + summary.to_markdown(index=False) + "\n")
        if skipped:
            f.write("\n## Skipped folders\n\n" + "".join(f"- `{p}`: {why}\n" for p, why in skipped))
        f.write("\n## Hyperparameters (from the runs' config.json)\n\n" + hyperparameter_tables(runs))
