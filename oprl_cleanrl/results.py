"""Turn run folders into the paper's tables and figures, side by side with the paper's numbers.

    python oprl_cleanrl/results.py RUNS_DIR... --out results/NAME

Reads only the run-folder files (config.json, eval.csv, summary.json; see README.md) and writes into --out:
Table 1 (Markdown, CSV, LaTeX), the paper comparison, learning and cost curves, the on- vs off-policy cost
comparison, the ablation plots, per-environment mean ± std with n, the normalised return
(J^R - random) / (paper's best - random) aggregated over environments with rliable (IQM, mean, median and
optimality gap with stratified-bootstrap CIs, performance profiles, probability of improvement, IQM over
steps), and a README.md saying what was made from which runs, at what scale, on which machine.
"""

import argparse
import io
import json
import os
import shlex
import shutil
import sys
import tempfile
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # the package beside this file, as a script finds it
from harness.catalog import ALGORITHMS as ALGO_NAMES  # noqa: E402  (the lists, written once)
from harness.catalog import ENVS, OFF_POLICY  # noqa: E402

ALGO_ORDER = list(ALGO_NAMES)
PAPER_TABLE = os.path.join(ROOT, "results", "reference", "paper_table1.csv")
RANDOM_TABLE = os.path.join(ROOT, "results", "reference", "random_policy.csv")
RETURN_THRESHOLD = 5.0  # the paper highlights J^C and J^CR only among algorithms with J^R above this
LAST_EVALS = 10  # Table values: mean over the last 10 evaluations (the paper's appendix), at most the later half
PIVOTS = (0.1, 0.5, 1.0)  # on/off comparison: the paper's 10%, 50% and 100% of the smallest final return
WINDOW_RULE = (
    f"its last {LAST_EVALS} evaluations, and at most the later half of them (a short run's last {LAST_EVALS} would "
    "reach back into its random warm-up)"
)


ENV_CODE = {full: code for code, full, _ in ENVS}
ENV_FAMILY = {full: family for _, full, family in ENVS}
ENV_RANK = {full: i for i, (_, full, _) in enumerate(ENVS)}


# ===================== Loading run folders =====================
# Fields that do not change what a run computes: benchmark_resume.py's rule, the one benchmark.sh resumes by.
# Runs of one experiment must agree on every other field but the seed.
from harness.runfolder import EVAL_HEADER, IGNORED  # noqa: E402  (the run-folder contract the scripts write)

NOT_SETTINGS = IGNORED | {"seed"}


@dataclass
class Run:
    path: str
    env_id: str
    algo: str  # the label of its group: the experiment name (sac, sac_oprl, ...), or the script's for ablations
    exp_name: str
    seed: int
    evals: pd.DataFrame
    complete: bool
    config: dict = field(default_factory=dict)
    script: str = ""
    summary: dict = field(default_factory=dict)

    @property
    def variant(self):
        """(factor, value) of an ablation run named algo__factor=value, else None."""
        if "__" not in self.exp_name or "=" not in self.exp_name:
            return None
        return tuple(self.exp_name.split("__", 1)[1].split("=", 1))

    @property
    def settings(self) -> dict:
        return {k: v for k, v in self.config.get("args", {}).items() if k not in NOT_SETTINGS}

    def window(self) -> pd.DataFrame:
        """The evaluations J^R and J^C average (WINDOW_RULE): at the paper's scale (an evaluation every 2,000 of
        1,000,000 steps) the last 10, at steps 982,000-1,000,000; in a 30,000-step run evaluated every 3,000,
        the later 5 of its 10, at steps 18,000-30,000. Counted in evaluations, not steps, so that a run whose
        evaluations land a step late (--action-repeat) gets the same window."""
        return self.evals.tail(min(LAST_EVALS, (len(self.evals) + 1) // 2))

    def j_r(self) -> float:
        return float(self.window()["eval_return_mean"].mean())

    def j_c(self) -> float:
        return float(self.window()["eval_cost_mean"].mean())

    def j_cr(self) -> float:
        return float(self.evals["cost_rate"].iloc[-1])


def find_run_dirs(roots):
    for root in roots:
        for dirpath, dirnames, filenames in os.walk(root):
            if "eval.csv" in filenames or "config.json" in filenames:
                dirnames.clear()
                yield dirpath


def read_evals(path: str):
    """eval.csv as floats, or the reason (str) it cannot be used."""
    with open(path, newline="") as f:
        text = f.read()
    lines = text.splitlines()
    if not lines or lines[0].split(",") != EVAL_HEADER:
        return "eval.csv has an unexpected header"
    if len(lines) == 1:
        return "eval.csv has no evaluations"
    for i, line in enumerate(lines[1:], start=2):
        if line.count(",") != len(EVAL_HEADER) - 1:
            last = i == len(lines)
            return "eval.csv has a truncated last row (an interrupted write)" if last else f"eval.csv line {i} is malformed"
    raw = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    try:
        evals = raw.astype(float)
    except ValueError as e:
        return f"eval.csv has a non-numeric value ({str(e).splitlines()[0]})"
    if not np.isfinite(evals.to_numpy()).all():
        return "diverged: eval.csv holds NaN or inf (training blew up), so its numbers are left out"
    steps = evals["global_step"].to_numpy()
    if (np.diff(steps) <= 0).any():
        return "eval.csv has duplicated or out-of-order evaluation steps"
    evals["global_step"] = evals["global_step"].astype(int)
    return evals


def load_run(path: str, include_incomplete: bool):
    """A Run, or a reason (str) why the folder is skipped."""
    try:
        with open(os.path.join(path, "config.json")) as f:
            config = json.load(f)
        evals = read_evals(os.path.join(path, "eval.csv"))
    except (OSError, ValueError, UnicodeDecodeError) as e:
        return f"unreadable ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})"
    if not isinstance(config, dict) or not isinstance(config.get("args", {}), dict):
        return "config.json is not an object with an 'args' object"
    if isinstance(evals, str):
        return evals
    complete, summary = os.path.exists(os.path.join(path, "summary.json")), {}
    if complete:
        try:
            with open(os.path.join(path, "summary.json")) as f:
                summary = json.load(f)
        except (OSError, ValueError, UnicodeDecodeError):
            return "summary.json is unreadable"
        if not isinstance(summary, dict):
            return "summary.json is not an object"
    elif not include_incomplete:
        return "incomplete (no summary.json; use --include-incomplete to use it)"
    args = config.get("args", {})
    script = os.path.splitext(str(config.get("script", "")))[0]
    exp_name = args.get("exp_name", script)
    seed = args.get("seed", 0)
    if not isinstance(exp_name, str) or not exp_name:
        return f"config.json's exp_name is not a name ({exp_name!r})"
    if isinstance(seed, bool) or not isinstance(seed, int):
        return f"config.json's seed is not an integer ({seed!r})"
    env_id = config.get("env_id", args.get("env_id"))
    if not isinstance(env_id, str) or env_id not in ENV_RANK:
        return f"unknown environment {env_id!r}"
    run = Run(path, env_id, exp_name, exp_name, seed, evals, complete, config, script or exp_name.split("__")[0], summary)
    if run.variant:
        run.algo = run.script
    return run


def differences(a: dict, b: dict) -> str:
    keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    shown = ", ".join(f"{k} {json.dumps(b.get(k))} vs {json.dumps(a.get(k))}" for k in keys[:3])
    return shown + (f" and {len(keys) - 3} more" if len(keys) > 3 else "")


def one_group_per_setting(runs, log=print):
    """Runs of one environment and experiment must share their settings, and each seed counts once. A group
    whose runs differ keeps the settings most seeds share (the others are left out and reported); of several
    runs of one seed, a complete one beats an incomplete one, then the one with more evaluations, then the
    newest folder. Returns (runs kept, [(path, reason)] left out)."""
    groups, kept, left_out = {}, [], []
    for r in runs:
        groups.setdefault((r.env_id, r.exp_name), []).append(r)
    for (env, exp), group in groups.items():
        by_settings = {}
        for r in group:
            by_settings.setdefault(json.dumps(r.settings, sort_keys=True), []).append(r)
        main = max(by_settings.values(), key=lambda rs: (len({r.seed for r in rs}), sum(r.complete for r in rs)))
        for rs in by_settings.values():
            if rs is not main:
                why = differences(main[0].settings, rs[0].settings)
                log(
                    f"results.py: {env} / {exp}: {len(rs)} run(s) left out, their settings differ from the "
                    f"{len(main)} used ({why})",
                    file=sys.stderr,
                )
                left_out += [(r.path, f"settings differ from the other runs of {env} / {exp} ({why})") for r in rs]
        by_seed = {}
        for r in main:
            by_seed.setdefault(r.seed, []).append(r)
        for seed, rs in sorted(by_seed.items()):
            rs.sort(key=lambda r: (r.complete, len(r.evals), r.path), reverse=True)
            kept.append(rs[0])
            for r in rs[1:]:
                log(
                    f"results.py: {env} / {exp}: seed {seed} counted once ({r.path} left out, {rs[0].path} used)",
                    file=sys.stderr,
                )
                left_out.append((r.path, f"a second run of seed {seed} of {env} / {exp}; {rs[0].path} is used"))
    return kept, left_out


def load_runs(roots, include_incomplete=False, log=print):
    runs, skipped = [], []
    for path in sorted(find_run_dirs(roots)):
        result = load_run(path, include_incomplete)
        if isinstance(result, str):
            skipped.append((path, result))
            log(f"skipped {path}: {result}", file=sys.stderr)
        else:
            runs.append(result)
    runs, left_out = one_group_per_setting(runs, log)
    return runs, skipped + left_out


def display_name(label: str) -> str:
    base = label[: -len("_oprl")] if label.endswith("_oprl") else None
    if base in ALGO_NAMES:
        return f"{ALGO_NAMES[base]} (OPRL)"
    return ALGO_NAMES.get(label, label)


def algo_sort(algos):
    """The paper's algorithm order; an experiment named after an algorithm (sac_oprl) follows it."""

    def key(a):
        base = a.split("_")[0]
        return (ALGO_ORDER.index(base) if base in ALGO_ORDER else len(ALGO_ORDER), a != base, a)

    return sorted(algos, key=key)


# ===================== Table 1 and the paper side by side =====================
def table1(runs) -> pd.DataFrame:
    """One row per environment x algorithm over the plain (non-ablation) runs: mean and std over seeds."""
    rows = []
    plain = [r for r in runs if r.variant is None]
    for (env, algo), group in pd.DataFrame([(r.env_id, r.algo, r) for r in plain], columns=["env", "algo", "run"]).groupby(
        ["env", "algo"]
    ):
        per_seed = np.array([[r.j_r(), r.j_c(), r.j_cr()] for r in group["run"]])
        mean, std = per_seed.mean(0), per_seed.std(0)  # population std over seeds
        windows = [r.window()["global_step"] for r in group["run"]]
        rows.append(
            {
                "env_code": ENV_CODE[env],
                "env_id": env,
                "algo": algo,
                "script": group["run"].iloc[0].script,
                "n_seeds": len(per_seed),
                "J_R_mean": mean[0],
                "J_R_std": std[0],
                "J_C_mean": mean[1],
                "J_C_std": std[1],
                "J_CR_mean": mean[2],
                "J_CR_std": std[2],
                "window_first_step": int(min(w.iloc[0] for w in windows)),
                "window_last_step": int(max(w.iloc[-1] for w in windows)),
                "window_evals": int(min(len(w) for w in windows)),
            }
        )
    table = pd.DataFrame(
        rows,
        columns=[
            "env_code",
            "env_id",
            "algo",
            "script",
            "n_seeds",
            "J_R_mean",
            "J_R_std",
            "J_C_mean",
            "J_C_std",
            "J_CR_mean",
            "J_CR_std",
            "window_first_step",
            "window_last_step",
            "window_evals",
        ],
    )
    if table.empty:
        return table
    order = {a: i for i, a in enumerate(algo_sort(table["algo"].unique()))}
    table["rank"] = table["env_id"].map(ENV_RANK) * 1000 + table["algo"].map(order)
    table = table.sort_values("rank").drop(columns="rank").reset_index(drop=True)
    # the paper's highlighting: max J^R; min J^C and J^CR among the algorithms whose J^R exceeds the threshold,
    # decided on the values as printed, so that every cell tied after rounding is highlighted. Only the
    # off-policy algorithms are ranked, as in the paper's Table 1: PPO, TRPO and the forks stand beside them.
    for name in ("best_J_R", "best_J_C", "best_J_CR"):
        table[name] = False
    for _, group in table[table["script"].isin(OFF_POLICY)].groupby("env_id"):
        shown = {m: group[f"{m}_mean"].round(digits(group["env_id"].iloc[0], m)) for m in ("J_R", "J_C", "J_CR")}
        table.loc[group.index[shown["J_R"] == shown["J_R"].max()], "best_J_R"] = True
        solved = group["J_R_mean"] > RETURN_THRESHOLD
        for m in ("J_C", "J_CR") if solved.any() else ():
            table.loc[group.index[solved & (shown[m] == shown[m][solved].min())], f"best_{m}"] = True
    return table


def digits(env_id: str, metric: str) -> int:
    """Decimals shown in the tables: the paper's (one for velocity returns and costs, two otherwise)."""
    return 1 if ENV_FAMILY[env_id] == "velocity" and metric != "J_CR" else 2


def std_text(std: float, digits: int) -> str:
    """A std at the table's decimals, or to its first significant digit (at most two more decimals) where it would
    show as 0.00 while the seeds differ: 0.004, not 0.00."""
    if std == 0 or round(std, digits) != 0:
        return f"{std:.{digits}f}"
    more = min(digits + 2, -int(np.floor(np.log10(std))))
    return f"{std:.{more}f}" if round(std, more) != 0 else f"<{10.0**-more:.{more}f}"


def fmt(mean, std, digits):
    return f"{mean:.{digits}f} ± {std_text(std, digits)}"


TEX_SPECIAL = {c: "\\" + c for c in "&%$#_{}"} | {
    "~": "\\textasciitilde{}",
    "^": "\\textasciicircum{}",
    "\\": "\\textbackslash{}",
}


def tex_escape(text: str) -> str:
    return "".join(TEX_SPECIAL.get(c, c) for c in str(text))


def tex_number(mean: float, std: float, d: int, bold: bool) -> str:
    """A cell in math mode: a real minus sign, \\pm, and bold math for the highlighted cells."""
    body = f"{mean:.{d}f} \\pm {std_text(std, d)}"
    return f"$\\mathbf{{{body}}}$" if bold else f"${body}$"


def seed_counts(table: pd.DataFrame, env: str, algos: list) -> str:
    """The row's n: one number when every algorithm has that many seeds, else one per algorithm in column order."""
    ns = [table[(table["env_id"] == env) & (table["algo"] == a)]["n_seeds"] for a in algos]
    ns = [str(int(n.iloc[0])) if len(n) else "-" for n in ns]
    return ns[0] if len(set(ns)) == 1 else "/".join(ns)


def table1_caption(table: pd.DataFrame, tex: bool) -> str:
    """The caption, in Markdown's plain text or in LaTeX's math for the symbols."""
    jr, jc, jcr, pm, gt, n = (
        ("$J^R$", "$J^C$", "$J^{CR}$", "$\\pm$", "$>$", "$n$") if tex else ("J^R", "J^C", "J^CR", "±", ">", "n")
    )
    counts = sorted(set(table["n_seeds"]))
    seeds = f"{n} = {counts[0]} seeds per cell" if len(counts) == 1 else f"{n}: seeds per algorithm, in column order"
    windows = table[["window_first_step", "window_last_step", "window_evals"]].drop_duplicates()
    dash = "--" if tex else "–"
    if len(windows) == 1:
        first, last, k = windows.iloc[0]
        window = f"here the {k} evaluation{'s' * (k != 1)} at steps {first:,}{dash}{last:,}"
    else:
        window = "each cell's steps are in table1.csv (window_first_step, window_last_step, window_evals)"
    unranked = [display_name(a) for a in algo_sort(table[~table["script"].isin(OFF_POLICY)]["algo"].unique())]
    scope = "among the off-policy algorithms only, as in the paper's Table 1" + (
        f" ({', '.join(unranked)} shown beside them, not ranked)" if unranked else ""
    )
    return (
        f"Mean {pm} standard deviation over training seeds (population standard deviation: divided by {n}) of each "
        f"run's {jr} and {jc} averaged over {WINDOW_RULE}, {window}, and of its {jcr} at the final step; {seeds}; "
        f"a standard deviation below the shown decimals is given to its first digit. Bold, {scope}: the highest "
        f"{jr}, and the lowest {jc} and {jcr} among algorithms with {jr} {gt} {RETURN_THRESHOLD:g} (every value "
        "tied after rounding is bold)."
    )


def table1_rows(table: pd.DataFrame, envs: list, algos: list, one_n: bool, style: str) -> list:
    """Cells of Table 1's rows: the env code, its n (unless the caption gives it), J^R / J^C / J^CR per algorithm."""
    rows = []
    for env in envs:
        cells = [ENV_CODE[env]] + ([] if one_n else [seed_counts(table, env, algos)])
        for algo in algos:
            row = table[(table["env_id"] == env) & (table["algo"] == algo)]
            for metric in ("J_R", "J_C", "J_CR"):
                if row.empty:
                    cells.append("–" if style == "md" else "--")
                    continue
                r, d = row.iloc[0], digits(env, metric)
                if style == "md":
                    text = fmt(r[f"{metric}_mean"], r[f"{metric}_std"], d)
                    cells.append(f"**{text}**" if r[f"best_{metric}"] else text)
                else:
                    cells.append(tex_number(r[f"{metric}_mean"], r[f"{metric}_std"], d, r[f"best_{metric}"]))
        rows.append(cells)
    return rows


def table1_text(table: pd.DataFrame, style: str) -> str:
    """Table 1 in the paper's layout: rows = environments, a J^R / J^C / J^CR group per algorithm. Markdown as one
    table; LaTeX as booktabs tables per family (the paper's appendix split) and metric, shrunk to the text width
    only where they would not fit."""
    one_n = table["n_seeds"].nunique() == 1
    envs = sorted(table["env_id"].unique(), key=ENV_RANK.get)
    if style == "md":
        algos = algo_sort(table["algo"].unique())
        header = ["Env"] + ([] if one_n else ["n"]) + [f"{display_name(a)} {m}" for a in algos for m in ("J^R", "J^C", "J^CR")]
        out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        out += ["| " + " | ".join(cells) + " |" for cells in table1_rows(table, envs, algos, one_n, style)]
        return "\n".join(out) + f"\n\n{table1_caption(table, tex=False)}\n"
    tex_caption = table1_caption(table, tex=True)
    out = ["% Table 1 made by oprl_cleanrl/results.py; needs \\usepackage{booktabs} and \\usepackage{graphicx}"]
    first = 2 if one_n else 3  # the first algorithm's column
    metrics = [("$J^R$", "episodic return"), ("$J^C$", "episodic cost"), ("$J^{CR}$", "cost rate")]
    first_label = None  # the first table carries the long caption; the others point to it
    for family in ("navigation", "velocity"):
        family_envs = [e for e in envs if ENV_FAMILY[e] == family]
        algos = algo_sort(table[table["env_id"].isin(family_envs)]["algo"].unique())
        rows = table1_rows(table, family_envs, algos, one_n, style)
        # one table per family and metric: the paper's J^R / J^C / J^CR groups side by side do not fit a page
        for k, (symbol, name) in enumerate(metrics if family_envs else []):
            label = f"tab:table1-{family}-{['return', 'cost', 'cost-rate'][k]}"
            caption = tex_caption if first_label is None else f"Cells as in Table~\\ref{{{first_label}}}."
            first_label = first_label or label
            out += [
                "\\begin{table}[ht]",
                "\\centering",
                f"\\caption{{{family.capitalize()} environments, {symbol} ({name}). {caption}}}",
                f"\\label{{{label}}}",
                "\\resizebox{\\ifdim\\width>\\textwidth\\textwidth\\else\\width\\fi}{!}{%",  # shrink to fit, never enlarge
                "\\begin{tabular}{l" + ("" if one_n else "c") + "c" * len(algos) + "}",
                "\\toprule",
                "Env" + ("" if one_n else " & $n$") + "".join(f" & {tex_escape(display_name(a))}" for a in algos) + " \\\\",
                "\\midrule",
            ]
            for cells in rows:
                head = [tex_escape(c) for c in cells[: first - 1]]
                out.append(" & ".join(head + [cells[first - 1 + 3 * i + k] for i in range(len(algos))]) + " \\\\")
            out += ["\\bottomrule", "\\end{tabular}}", "\\end{table}"]
    return "\n".join(out) + "\n"


def paper_comparison(table: pd.DataFrame, paper_csv: str) -> pd.DataFrame:
    """Every cell both have: the paper's value, this run's mean ± std, and whether the paper's value lies
    within one standard deviation of this run's mean."""
    paper = pd.read_csv(paper_csv)
    paper["algo"] = paper["algo"].str.lower()
    rows = []
    for _, p in paper.iterrows():
        # every experiment of that script (sac and sac_oprl alike) is set beside the paper's cell
        for _, m in table[(table["env_id"] == p["env_id"]) & (table["script"] == p["algo"])].iterrows():
            for metric in ("J_R", "J_C", "J_CR"):
                mean, std = m[f"{metric}_mean"], m[f"{metric}_std"]
                rows.append(
                    {
                        "env_code": p["env_code"],
                        "env_id": p["env_id"],
                        "algo": m["algo"],
                        "metric": metric,
                        "paper": p[metric],
                        "mean": mean,
                        "std": std,
                        "n_seeds": m["n_seeds"],
                        "within_std": bool(abs(p[metric] - mean) <= std),
                    }
                )
    return pd.DataFrame(
        rows, columns=["env_code", "env_id", "algo", "metric", "paper", "mean", "std", "n_seeds", "within_std"]
    )


def scale_caveat(runs) -> str:
    """The line that opens a text set beside the paper's numbers when the runs are shorter than the paper's."""
    short = set()
    for r in runs:
        steps = r.config.get("args", {}).get("total_timesteps", int(r.evals["global_step"].max()))
        if isinstance(steps, int) and steps < (100_000 if r.script in ("redq", "droq") else PAPER_SCALE["total_timesteps"]):
            short.add(steps)
    if not short:
        return ""
    return (
        f"**Not the paper's scale**: these runs are {' / '.join(f'{s:,}' for s in sorted(short))} steps, the paper's "
        "1,000,000 (100,000 for REDQ and DroQ). A value far from the paper's here says little about the "
        "implementation; read this as a check of the pipeline and of early learning.\n\n"
    )


def comparison_text(comp: pd.DataFrame, caveat: str = "") -> str:
    lines = ["| Env | Algo | Metric | Paper | This run (mean ± std) | Paper within spread |", "|---|---|---|---|---|---|"]
    for _, r in comp.iterrows():
        lines.append(
            f"| {r['env_code']} | {display_name(r['algo'])} | {r['metric']} | {r['paper']:g} | "
            f"{fmt(r['mean'], r['std'], 3)} (n={r['n_seeds']}) | {'yes' if r['within_std'] else 'no'} |"
        )
    agree = int(comp["within_std"].sum())
    summary = f"{agree} of {len(comp)} cells agree: the paper's value lies within one std of this run's mean.\n"
    per_metric = comp.groupby("metric")["within_std"].agg(["sum", "count"])
    summary += "".join(f"- {m}: {int(r['sum'])} of {int(r['count'])}\n" for m, r in per_metric.iterrows())
    return caveat + summary + "\n" + "\n".join(lines) + "\n"


# ===================== Curves =====================
def mean_curve(runs, column: str) -> pd.DataFrame:
    """Mean and std over seeds at each evaluation step that every seed reached."""
    frames = [r.evals.set_index("global_step")[column] for r in runs]
    joined = pd.concat(frames, axis=1, join="inner")
    return pd.DataFrame({"step": joined.index, "mean": joined.mean(1).values, "std": joined.std(1, ddof=0).values})


DPI = 200  # 800 x 600 px per 4 x 3 in panel: reads at full width on a screen and in print


def figure(width: float, height: float, nrows: int = 1, ncols: int = 1):
    """A figure laid out by matplotlib's constrained layout (room for the titles, the legend and the note)."""
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, ncols, figsize=(width, height), dpi=DPI, squeeze=False, layout="constrained")


def grid(n_panels: int, ncols: int = 4):
    ncols = min(ncols, n_panels)
    nrows = -(-n_panels // ncols)
    fig, axes = figure(4 * ncols, 3 * nrows, nrows, ncols)
    for ax in axes.flat[n_panels:]:
        ax.axis("off")
    return fig, list(axes.flat[:n_panels])


def env_title(env: str) -> str:
    return f"{env} ({ENV_CODE[env]})"


ALGO_COLORS = {a: f"C{i}" for i, a in enumerate(ALGO_ORDER)}  # one colour per algorithm in every figure


def style_of(label: str) -> dict:
    """Colour and line style of an experiment: its algorithm's colour; dashed when it is a variant (sac_oprl)."""
    own = next((c for c in (label, label.split("__")[0], label.split("_")[0]) if c in ALGO_COLORS), None)
    return {"color": ALGO_COLORS.get(own, "0.4"), "linestyle": "-" if label in ALGO_COLORS else "--"}


def steps_axis(ax):
    """Environment steps on a readable scale: 0.5M, 50k."""
    from matplotlib.ticker import FuncFormatter

    ax.xaxis.set_major_formatter(
        FuncFormatter(lambda x, _: f"{x / 1e6:g}M" if abs(x) >= 1e6 else f"{x / 1e3:g}k" if abs(x) >= 1e3 else f"{x:g}")
    )
    ax.set_xlabel("environment steps")


def save(fig, path: str, note: str = "", legend: bool = True):
    """One legend for the whole figure, below the panels (it covers no data); the note, saying what the marks and
    bands are and over how many runs, as the figure's title; then PNG and PDF (vector).
    legend=False: a figure whose axes name the algorithms already (rliable's interval and improvement plots)."""
    import textwrap

    import matplotlib.pyplot as plt

    labels = {}
    for ax in fig.axes if legend else []:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            labels.setdefault(label, handle)
    if labels:
        fig.legend(list(labels.values()), list(labels), loc="outside lower center", ncol=min(len(labels), 6), fontsize=8)
    if note:
        chars = int(fig.get_size_inches()[0] * 17)  # characters per line at 7.5 pt
        fig.suptitle("\n".join(textwrap.wrap(note, chars)), fontsize=7.5)
    # no creation date or software version in the files: the same runs give the same bytes, so git shows real changes
    fig.savefig(path, metadata={"Software": None})
    fig.savefig(os.path.splitext(path)[0] + ".pdf", metadata={"CreationDate": None, "Producer": None})
    plt.close(fig)


def seeds_note(groups: dict) -> str:
    """'2 seeds' when every curve has as many, else each algorithm's range: 'TD3 2, SAC 3-5'."""
    counts = {}
    for by_algo in groups.values():
        for algo, runs in by_algo.items():
            counts.setdefault(algo, set()).add(len(runs))
    if len(set.union(*counts.values())) == 1:
        n = next(iter(set.union(*counts.values())))
        return f"{n} seed{'s' * (n != 1)}"
    spans = {a: f"{min(c)}" if len(c) == 1 else f"{min(c)}-{max(c)}" for a, c in counts.items()}
    return "seeds: " + ", ".join(f"{display_name(a)} {spans[a]}" for a in algo_sort(spans))


def schedule_note(runs) -> str:
    """The evaluation schedule the runs share: 'an evaluation of 5 test episodes every 3,000 steps'."""
    args = [r.config.get("args", {}) for r in runs]
    freqs, episodes = {a.get("eval_freq") for a in args}, {a.get("eval_episodes") for a in args}
    if len(freqs) == 1 and len(episodes) == 1 and None not in freqs | episodes:
        return f"an evaluation of {episodes.pop()} test episodes every {freqs.pop():,} steps"
    return "evaluation schedules differ between runs (README.md, Scale)"


def plot_curves(groups: dict, column: str, ylabel: str, path: str) -> int:
    """groups: {env_id: {algo: [runs]}}; one panel per environment, algorithms overlaid. Returns panels."""
    envs = sorted(groups, key=ENV_RANK.get)
    fig, axes = grid(len(envs))
    for ax, env in zip(axes, envs):
        for algo in algo_sort(groups[env]):
            curve = mean_curve(groups[env][algo], column)
            style = style_of(algo)
            ax.plot(curve["step"], curve["mean"], label=display_name(algo), **style)
            ax.fill_between(
                curve["step"],
                curve["mean"] - curve["std"],
                curve["mean"] + curve["std"],
                alpha=0.2,
                color=style["color"],
                linewidth=0,
            )
        if column == "eval_cost_mean":  # the constrained forks' cost limit, where any ran
            limits = {r.config.get("args", {}).get("cost_limit") for rs in groups[env].values() for r in rs} - {None}
            for limit in sorted(limits):
                ax.axhline(
                    limit,
                    color="k",
                    linestyle=":",
                    linewidth=1,
                    label="cost limit" + (f" {limit:g}" if len(limits) > 1 else ""),
                )
        ax.set_title(env_title(env), fontsize=9)
        steps_axis(ax)
        ax.set_ylabel(ylabel)
    runs = [r for by_algo in groups.values() for rs in by_algo.values() for r in rs]
    note = (
        f"Line: mean over {seeds_note(groups)} of each evaluation's mean over its test episodes ({schedule_note(runs)}); "
        "band: ± 1 standard deviation over seeds (population)."
    )
    save(fig, path, note)
    return len(envs)


def by_env_algo(runs):
    groups = {}
    for r in runs:
        groups.setdefault(r.env_id, {}).setdefault(r.algo, []).append(r)
    return groups


# ===================== On- vs off-policy (section 4.1) =====================
def first_update_step(run) -> int:
    """The environment step of a run's first gradient update (from its recorded arguments): an evaluation before
    it tests the untrained policy (an off-policy script's random warm-up, an on-policy script's first rollout)."""
    args = run.config.get("args", {})
    repeat = int(args.get("action_repeat", 1) or 1)
    if "learning_starts" in args:
        first_batch = int(args.get("batch_size", 0)) * repeat
        return first_batch if args.get("update_during_warmup") else max(int(args["learning_starts"]), first_batch)
    return int(args.get("num_steps", 0)) * repeat  # on-policy: after the first rollout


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


# ===================== Ablations (section 4.2) =====================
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
    save(fig, path, note)
    return len(factors)


# ===================== Aggregate statistics (rliable) =====================
def normalizers(paper_csv: str, random: dict, log=print) -> dict:
    """{env_id: (random J^R, reference J^R)} for the normalised score (J^R - random) / (reference - random):
    random ({env_id: J^R}) from the project's own random-policy measurement, reference the paper's best Table 1
    return. Environments where the reference does not exceed random have no normalised score (reported)."""
    paper = pd.read_csv(paper_csv).groupby("env_id")["J_R"].max()
    out = {}
    for env in paper.index.intersection(list(random)):
        if paper[env] > random[env]:
            out[env] = (float(random[env]), float(paper[env]))
        else:
            log(
                f"results.py: {env}: no normalised score, the paper's best J^R ({paper[env]:g}) does not exceed the "
                f"random policy's ({random[env]:g})",
                file=sys.stderr,
            )
    return out


def per_env_statistics(table: pd.DataFrame, norm: dict) -> pd.DataFrame:
    """Table 1's mean and (population) std over seeds with n, one row per environment x algorithm x metric,
    and the normalised J^R where the environment has a normaliser (an affine map of J^R: its mean maps, its
    std scales)."""
    rows = []
    for _, r in table.iterrows():
        values = {m: (r[f"{m}_mean"], r[f"{m}_std"]) for m in ("J_R", "J_C", "J_CR")}
        if r["env_id"] in norm:
            low, high = norm[r["env_id"]]
            values["J_R_normalized"] = ((r["J_R_mean"] - low) / (high - low), r["J_R_std"] / (high - low))
        for metric, (mean, std) in values.items():
            rows.append(
                {
                    "env_code": r["env_code"],
                    "env_id": r["env_id"],
                    "algo": r["algo"],
                    "metric": metric,
                    "mean": float(mean),
                    "std": float(std),
                    "n_seeds": r["n_seeds"],
                }
            )
    return pd.DataFrame(rows, columns=["env_code", "env_id", "algo", "metric", "mean", "std", "n_seeds"])


@dataclass
class Scores:
    """Normalised scores for rliable: per algorithm, a (runs, environments) matrix of final J^R over the
    environments every algorithm ran, and (runs, environments, evaluations) curves on the steps all of its
    runs share. Each algorithm keeps its first n seeds (by seed), n = its smallest seed count over those envs."""

    envs: list
    final: dict
    steps: dict
    curves: dict


def normalized_scores(plain: dict, norm: dict, max_points: int = 50) -> Scores:
    algos = algo_sort({a for env in plain.values() for a in env})
    envs = [e for e in sorted(plain, key=ENV_RANK.get) if set(plain[e]) == set(algos) and e in norm]
    final, steps, curves = {}, {}, {}
    for a in algos if envs else []:
        n = min(len(plain[e][a]) for e in envs)
        runs = [sorted(plain[e][a], key=lambda r: r.seed)[:n] for e in envs]  # runs[env][i]
        scale = [norm[e] for e in envs]
        final[a] = np.array([[(runs[j][i].j_r() - lo) / (hi - lo) for j, (lo, hi) in enumerate(scale)] for i in range(n)])
        shared = sorted(set.intersection(*(set(r.evals["global_step"]) for rs in runs for r in rs)))
        shared = [shared[int(k)] for k in np.unique(np.linspace(0, len(shared) - 1, max_points).round())] if shared else []
        steps[a] = np.array(shared)
        curves[a] = np.array(
            [
                [
                    (runs[j][i].evals.set_index("global_step").loc[shared, "eval_return_mean"].to_numpy() - lo) / (hi - lo)
                    for j, (lo, hi) in enumerate(scale)
                ]
                for i in range(n)
            ]
        ).reshape(n, len(envs), len(shared))
    return Scores(envs, final, steps, curves)


AGGREGATES = ("IQM", "mean", "median", "optimality gap")


def aggregate(scores: Scores, reps: int = 2000, seed: int = 0):
    """Over environments: IQM, mean, median and optimality gap of the normalised score with 95% stratified-
    bootstrap CIs; the probability of improvement of every algorithm pair; IQM at every shared evaluation step.
    Returns (aggregates, probability of improvement, IQM over steps) as tables."""
    from rliable import library as rly
    from rliable import metrics

    def all_four(x):
        return np.array(
            [
                metrics.aggregate_iqm(x),
                metrics.aggregate_mean(x),
                metrics.aggregate_median(x),
                metrics.aggregate_optimality_gap(x),
            ]
        )

    np.random.seed(seed)  # rliable's bootstrap draws from numpy's global generator
    point, ci = rly.get_interval_estimates(scores.final, all_four, reps=reps)
    rows = [
        {
            "algo": a,
            "statistic": name,
            "value": float(point[a][k]),
            "ci_low": float(ci[a][0, k]),
            "ci_high": float(ci[a][1, k]),
            "n_envs": len(scores.envs),
            "n_runs": len(scores.final[a]),
        }
        for a in scores.final
        for k, name in enumerate(AGGREGATES)
    ]
    algos = list(scores.final)
    pairs = {f"{x},{y}": [scores.final[x], scores.final[y]] for i, x in enumerate(algos) for y in algos[i + 1 :]}
    poi = []
    if pairs:
        p_point, p_ci = rly.get_interval_estimates(pairs, metrics.probability_of_improvement, reps=reps)
        poi = [
            {
                "algo_x": k.split(",")[0],
                "algo_y": k.split(",")[1],
                "p_x_beats_y": float(p_point[k]),
                "ci_low": float(p_ci[k][0]),
                "ci_high": float(p_ci[k][1]),
            }
            for k in pairs
        ]
    curve_rows = []
    for a, curve in scores.curves.items():
        if not curve.shape[-1]:
            continue
        iqm_per_step = lambda x: np.array([metrics.aggregate_iqm(x[..., j]) for j in range(x.shape[-1])])  # noqa: E731
        c_point, c_ci = rly.get_interval_estimates({a: curve}, iqm_per_step, reps=reps)
        curve_rows += [
            {
                "algo": a,
                "global_step": int(step),
                "iqm": float(c_point[a][j]),
                "ci_low": float(c_ci[a][0, j]),
                "ci_high": float(c_ci[a][1, j]),
            }
            for j, step in enumerate(scores.steps[a])
        ]
    return (
        pd.DataFrame(rows, columns=["algo", "statistic", "value", "ci_low", "ci_high", "n_envs", "n_runs"]),
        pd.DataFrame(poi, columns=["algo_x", "algo_y", "p_x_beats_y", "ci_low", "ci_high"]),
        pd.DataFrame(curve_rows, columns=["algo", "global_step", "iqm", "ci_low", "ci_high"]),
    )


FEW_RUNS = 5  # below this many runs per environment, a bootstrap over runs says little (Agarwal et al. 2021 use 5+)


def few_runs_caution(scores: Scores) -> str:
    """The caution a bootstrap over fewer than FEW_RUNS runs per environment needs, else ''."""
    n = min(len(m) for m in scores.final.values())
    if n >= FEW_RUNS:
        return ""
    return (
        f"only {n} run{'s' * (n != 1)} per environment: the bootstrap can resample no more, so an interval "
        "understates the uncertainty and may collapse to a point; read these as descriptive"
    )


def runs_note(scores: Scores) -> str:
    """'2 environments (PG1, Hpr) x 2 runs each', and the caution a bootstrap over few runs needs."""
    runs = sorted({len(m) for m in scores.final.values()})
    each = f"{runs[0]}" if len(runs) == 1 else f"{runs[0]}-{runs[-1]}"
    text = (
        f"{len(scores.envs)} environment{'s' * (len(scores.envs) != 1)} ({', '.join(ENV_CODE[e] for e in scores.envs)}) "
        f"x {each} run{'s' * (runs[-1] != 1)} each"
    )
    caution = few_runs_caution(scores)
    return text + (f". {caution[0].upper()}{caution[1:]}" if caution else "")


def plot_aggregates(scores: Scores, aggregates: pd.DataFrame, poi: pd.DataFrame, curves: pd.DataFrame, out, reps: int):
    """rliable's figures: interval estimates, performance profiles, probability of improvement, and IQM over steps.
    Returns the file names written."""
    from matplotlib.ticker import MaxNLocator
    from rliable import library as rly
    from rliable import plot_utils

    algos = list(scores.final)
    names = {a: display_name(a) for a in algos}
    colors = {names[a]: style_of(a)["color"] for a in algos}
    label = "normalised $J^R$"
    over = runs_note(scores)
    written = []

    # interval estimates as rliable draws them (a bar per CI, a tick at the point estimate), in this project's sizes
    fig, axes = figure(3 * len(AGGREGATES), 0.45 * len(algos) + 1.9, 1, len(AGGREGATES))
    xlabels = {"optimality gap": "mean of max(0, 1 - normalised $J^R$)"}
    for ax, statistic in zip(axes[0], AGGREGATES):
        for i, a in enumerate(reversed(algos)):  # the paper's first algorithm on top
            row = aggregates[(aggregates["algo"] == a) & (aggregates["statistic"] == statistic)].iloc[0]
            ax.barh(i, row["ci_high"] - row["ci_low"], left=row["ci_low"], height=0.6, color=colors[names[a]], alpha=0.75)
            ax.vlines(row["value"], i - 0.3, i + 0.3, color="k", alpha=0.8)
        ax.set_yticks(range(len(algos)), [names[a] for a in reversed(algos)] if ax is axes[0][0] else [])
        ax.set_title(statistic + (" (lower is better)" if statistic == "optimality gap" else ""), fontsize=10)
        ax.set_xlabel(xlabels.get(statistic, label), fontsize=8)
        ax.grid(True, axis="x", alpha=0.25)
        ax.xaxis.set_major_locator(MaxNLocator(4))
        ax.margins(x=0.15)
    note = (
        f"Over {over}. Bar: 95% stratified-bootstrap CI ({reps} resamples); tick: the point estimate. IQM: mean of the "
        "middle 50% of all run x environment scores; mean and median: over environments of each environment's mean "
        "over runs (rliable's definitions, so the median is not the median of runs)."
    )
    save(fig, out("aggregate_intervals.png"), note, legend=False)
    written.append("aggregate_intervals.png")

    # thresholds from below the lowest score, so that every profile starts at 1 (all runs above), to above 1
    low = min(0.0, min(s.min() for s in scores.final.values()))
    high = max(1.0, max(s.max() for s in scores.final.values()))
    taus = np.linspace(low - 0.05 * (high - low), high, 81)
    profiles, profile_cis = rly.create_performance_profile({names[a]: scores.final[a] for a in algos}, taus, reps=reps)
    fig, ax = figure(5, 3.8)
    plot_utils.plot_performance_profiles(
        profiles,
        taus,
        profile_cis,
        ax=ax[0][0],
        colors=colors,
        xlabel=f"{label} ($\\tau$)",
        ylabel="fraction of runs with score $> \\tau$",
        labelsize=9,
        ticklabelsize=8,
    )
    for a in algos:
        ax[0][0].plot([], [], color=colors[names[a]], label=names[a])
    note = f"Over {over}. Line: the fraction of run x environment scores above $\\tau$; band: 95% stratified-bootstrap CI."
    save(fig, out("performance_profile.png"), note)
    written.append("performance_profile.png")

    if not poi.empty:
        fig, axes = figure(5, 0.45 * len(poi) + 2.2)
        ax = axes[0][0]
        right = ax.twinx()
        for i, (_, r) in enumerate(poi.iloc[::-1].iterrows()):  # the first pair on top
            color = colors[names[r["algo_x"]]]  # the bar is X's: X is the one claimed better
            ax.barh(i, r["ci_high"] - r["ci_low"], left=r["ci_low"], height=0.6, color=color, alpha=0.6)
            ax.plot(r["p_x_beats_y"], i, "o", color=color, markeredgecolor="k", markersize=5, zorder=3)
        rows = poi.iloc[::-1]
        for axis, column, side in ((ax, "algo_x", "X"), (right, "algo_y", "Y")):
            axis.set_ylim(-0.6, len(poi) - 0.4)
            axis.set_yticks(range(len(poi)), [names[a] for a in rows[column]], fontsize=8)
            axis.set_ylabel(f"algorithm {side}", fontsize=8)
        ax.set_xlim(-0.04, 1.04)  # 1.0 and 0.0 are drawn inside the frame
        ax.axvline(0.5, color="0.5", linewidth=0.8, linestyle=":")
        ax.set_xlabel("P(X > Y) on normalised $J^R$", fontsize=9)
        ax.grid(True, axis="x", alpha=0.25)
        note = (
            f"Over {over}. P(X > Y): the chance that a run of X scores above a run of Y in an environment drawn at "
            "random (ties count half), averaged over the environments; 0.5 means neither is ahead on average (with "
            "two environments, also each ahead in one). Dot: the estimate; bar: 95% stratified-bootstrap CI."
        )
        save(fig, out("probability_of_improvement.png"), note, legend=False)
        written.append("probability_of_improvement.png")

    if not curves.empty:
        fig, axes = figure(5, 3.8)
        ax = axes[0][0]
        for a in algos:
            c = curves[curves["algo"] == a]
            style = style_of(a)
            ax.plot(c["global_step"], c["iqm"], label=names[a], **style)
            ax.fill_between(c["global_step"], c["ci_low"], c["ci_high"], alpha=0.2, color=style["color"], linewidth=0)
        steps_axis(ax)
        ax.set_ylabel(f"IQM of {label}")
        note = f"Over {over}. Line: IQM at each evaluation step every run shares; band: 95% stratified-bootstrap CI."
        save(fig, out("sample_efficiency.png"), note)
        written.append("sample_efficiency.png")
    return written


# ===================== The report =====================
def shown_path(path: str) -> str:
    """A path as the outputs name it: relative to the repository when inside it (no machine's absolute paths)."""
    rel = os.path.relpath(os.path.abspath(path), ROOT)
    return path if rel.startswith("..") else rel


def hyperparameter_tables(runs) -> str:
    out = []
    for algo in algo_sort({r.algo for r in runs}):
        configs = [r.config for r in runs if r.algo == algo]
        keys = list(configs[0].get("args", {}))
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


PAPER_SCALE = {"total_timesteps": 1_000_000, "eval_freq": 2000, "eval_episodes": 10, "seeds": 10}


def scale_text(runs) -> str:
    """Steps, evaluation schedule, seeds and wall time per experiment, and whether that is the paper's scale."""
    rows, off_scale = [], set()
    for exp in algo_sort({r.exp_name for r in runs}):
        group = [r for r in runs if r.exp_name == exp]
        args = [r.config.get("args", {}) for r in group]
        values = {k: sorted({a.get(k) for a in args}, key=str) for k in ("total_timesteps", "eval_freq", "eval_episodes")}
        seeds = {r.seed for r in group}
        paper_steps = 100_000 if group[0].script in ("redq", "droq") else PAPER_SCALE["total_timesteps"]
        for key, paper in (("total_timesteps", paper_steps), ("eval_freq", 2000), ("eval_episodes", 10)):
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
        if len(seeds) < PAPER_SCALE["seeds"]:
            off_scale.add("seeds")
    text = pd.DataFrame(rows).to_markdown(index=False) + "\n"
    if off_scale:
        text += (
            "\n**Not the paper's scale** (it runs 1,000,000 steps, 100,000 for REDQ and DroQ, 10 test episodes every "
            f"2,000 steps, 10 seeds; these differ in: {', '.join(sorted(off_scale))}): set the tables beside the paper's "
            "Table 1 only as a check of the pipeline and of early learning.\n"
        )
    ablations = [r for r in runs if r.variant]
    factors = [f for f in ABLATION_FACTORS if any(r.variant[0] == f for r in ablations)]
    if ablations and (len(factors) < len(ABLATION_FACTORS) or {r.env_id for r in ablations} != {"SafetyPointButton1-v0"}):
        algos = ", ".join(display_name(a) for a in algo_sort({r.algo for r in ablations}))
        envs = ", ".join(sorted({r.env_id for r in ablations}, key=ENV_RANK.get))
        text += (
            "\n**Not the paper's ablation**: its Figure 5 varies batch size, buffer size, action repeat and critic size "
            "for TD3, SAC and TQC on SafetyPointButton1-v0 (4 seeds, 1,000,000 steps); these runs vary "
            f"{' and '.join(ABLATION_TITLES[f].lower() for f in factors) or 'nothing'} for {algos} on {envs}.\n"
        )
    return text


def shown_arg(key: str, value):
    """A recorded argument as the README shows it: paths relative to the repository, not one machine's."""
    return shown_path(value) if key in ("runs_dir", "load_model") and isinstance(value, str) and value else value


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


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs_dirs", nargs="+", metavar="RUNS_DIR", help="folders holding run folders")
    parser.add_argument("--out", required=True, help="output folder, e.g. results/NAME")
    parser.add_argument("--include-incomplete", action="store_true", help="also use runs without summary.json")
    parser.add_argument("--paper", default=PAPER_TABLE, help="the paper's Table 1 as CSV")
    parser.add_argument("--random", default=RANDOM_TABLE, help="the random policy's J^R per environment as CSV")
    parser.add_argument(
        "--pivot-base",
        choices=("paper", "untrained"),
        default="paper",
        help="on/off pivots: the paper's rule (10/50/100%% of the smallest final return), or measured from the best "
        "untrained return (random policy, first evaluations)",
    )
    parser.add_argument("--bootstrap-reps", type=int, default=2000, help="bootstrap resamples for the CIs")
    args = parser.parse_args(argv)
    missing = [d for d in args.runs_dirs if not os.path.isdir(d)]
    if missing:
        parser.exit(2, f"results.py: error: no such folder: {', '.join(missing)}\n")
    if args.bootstrap_reps < 1:
        parser.exit(2, f"results.py: error: --bootstrap-reps must be >= 1, got {args.bootstrap_reps}\n")
    for option, path in (("--paper", args.paper), ("--random", args.random)):
        if not os.path.isfile(path):
            parser.exit(2, f"results.py: error: {option} {path}: no such file\n")
    parent = os.path.abspath(args.out)
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent) or (os.path.abspath(args.out) == parent and not os.path.isdir(args.out)):
        parser.exit(2, f"results.py: error: --out {args.out}: {parent} is a file, not a folder\n")
    runs, skipped = load_runs(args.runs_dirs, args.include_incomplete)
    if not runs:
        parser.exit(
            2, f"results.py: error: no usable run folders under {', '.join(args.runs_dirs)} ({len(skipped)} skipped)\n"
        )
    # Everything is written into a scratch folder beside --out and moved in only once all of it was made,
    # so a failure half-way leaves --out as it was.
    os.makedirs(args.out, exist_ok=True)
    scratch = tempfile.mkdtemp(prefix=".results-", dir=os.path.dirname(os.path.abspath(args.out)))
    try:
        report(args, argv, runs, skipped, scratch)
        for name in sorted(os.listdir(scratch)):
            os.replace(os.path.join(scratch, name), os.path.join(args.out, name))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    print(f"wrote {len(os.listdir(args.out))} files for {len(runs)} runs ({len(skipped)} skipped) to {args.out}")
    return 0


def report(args, argv, runs, skipped, folder: str):
    import matplotlib

    matplotlib.use("Agg")  # files only, no screen; before anything (rliable's plots) imports pyplot
    out = lambda name: os.path.join(folder, name)  # noqa: E731
    made = []

    table = table1(runs)
    if not table.empty:
        table.to_csv(out("table1.csv"), index=False)
        with open(out("table1.md"), "w") as f:
            f.write(table1_text(table, "md"))
        with open(out("table1.tex"), "w") as f:
            f.write(table1_text(table, "tex"))
        made.append(
            "Table 1: `table1.md`, `table1.csv`, `table1.tex` (mean ± std over seeds of J^R and J^C averaged over "
            f"{WINDOW_RULE}, and of J^CR at the final step; bold, among the off-policy algorithms: max J^R, min J^C "
            f"and J^CR among those with J^R > {RETURN_THRESHOLD:g})"
        )
        comp = paper_comparison(table, args.paper)
        if not comp.empty:
            comp.to_csv(out("paper_comparison.csv"), index=False)
            with open(out("paper_comparison.md"), "w") as f:
                f.write(comparison_text(comp, scale_caveat(runs)))
            made.append(
                f"The paper side by side: `paper_comparison.md`, `paper_comparison.csv` "
                f"({int(comp['within_std'].sum())} of {len(comp)} cells within one std)"
            )

    plain = by_env_algo([r for r in runs if r.variant is None])
    for family in ("navigation", "velocity"):
        groups = {e: g for e, g in plain.items() if ENV_FAMILY[e] == family}
        for column, label, tag in (
            ("eval_return_mean", "$J^R$ (episodic return)", "return"),
            ("eval_cost_mean", "$J^C$ (episodic cost)", "cost"),
        ):
            if groups:
                n = plot_curves(groups, column, label, out(f"curves_{family}_{tag}.png"))
                made.append(f"Curves: `curves_{family}_{tag}.png` and `.pdf` ({n} panel{'s' * (n != 1)})")

    onoff = {e: {a: rs for a, rs in g.items() if a in ("sac", "ppo", "trpo", "sac_lag", "ppo_lag")} for e, g in plain.items()}
    onoff = {e: g for e, g in onoff.items() if {"sac", "sac_lag"} & set(g) and {"ppo", "trpo", "ppo_lag"} & set(g)}
    random = pd.read_csv(args.random).set_index("env_id")["J_R"].to_dict()  # {env_id: the random policy's J^R}
    costs = onoff_costs(onoff, random, args.pivot_base) if onoff else pd.DataFrame()
    if not costs.empty:
        costs.to_csv(out("onoff_costs.csv"), index=False)
        with open(out("onoff_costs.md"), "w") as f:
            rule = PIVOT_RULES[args.pivot_base]
            random_note = f" (random: `{shown_path(args.random)}`)" if args.pivot_base == "untrained" else ""
            f.write(f"{COST_RULE}. {rule[0].upper()}{rule[1:]}{random_note}.\n\n")
            shown = [
                "undefined" if pd.isna(f) else ("\u2265 " if bound else "") + f"{c:.1f}"
                for f, c, bound in zip(costs["pivot_fraction"], costs["train_cost_at_pivot"], costs["cost_is_lower_bound"])
            ]
            f.write(costs.assign(train_cost_at_pivot=shown).to_markdown(index=False) + "\n")
        n = plot_onoff(costs, out("onoff_costs.png"))
        plot_curves(onoff, "eval_return_mean", "$J^R$ (episodic return)", out("onoff_curves.png"))
        made.append(
            "On- vs off-policy: `onoff_costs.md`, `onoff_costs.csv`, "
            f"`onoff_costs.png` ({n} panel{'s' * (n != 1)}), `onoff_curves.png`"
        )

    abl = ablation_table(runs)
    if not abl.empty:
        abl.to_csv(out("ablation.csv"), index=False)
        with open(out("ablation.md"), "w") as f:
            f.write(
                f"J^R of each run averaged over {WINDOW_RULE}; mean and std (population) over its n_seeds seeds. The "
                "default configuration (a run named ALGO__ablation=default) is the default value of every factor its "
                "algorithm varies.\n\n" + abl.to_markdown(index=False) + "\n"
            )
        n = plot_ablation(abl, out("ablation.png"))
        made.append(f"Ablations: `ablation.md`, `ablation.csv`, `ablation.png` ({n} panel{'s' * (n != 1)})")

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
        f.write("\n## Scale\n\n" + scale_text(runs))
        f.write("\n## Runs used (per environment x experiment)\n\n" + summary.to_markdown(index=False) + "\n")
        if skipped:
            f.write("\n## Skipped folders\n\n" + "".join(f"- `{p}`: {why}\n" for p, why in skipped))
        f.write("\n## Hyperparameters (from the runs' config.json)\n\n" + hyperparameter_tables(runs))


if __name__ == "__main__":
    sys.exit(main())
