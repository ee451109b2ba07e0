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
PAPER_TABLE = os.path.join(ROOT, "results", "reference", "paper_table1.csv")
RANDOM_TABLE = os.path.join(ROOT, "results", "reference", "random_policy.csv")
ALGO_ORDER = ["ddpg", "td3", "sac", "tqc", "redq", "droq", "ppo", "trpo", "sac_lag", "ppo_lag"]
ALGO_NAMES = {
    "ddpg": "DDPG",
    "td3": "TD3",
    "sac": "SAC",
    "tqc": "TQC",
    "redq": "REDQ",
    "droq": "DroQ",
    "ppo": "PPO",
    "trpo": "TRPO",
    "sac_lag": "SAC-Lag",
    "ppo_lag": "PPO-Lag",
}
RETURN_THRESHOLD = 5.0  # the paper highlights J^C and J^CR only among algorithms with J^R above this
LAST_EVALS = 10  # Table values: mean over the last 10 evaluations
PIVOTS = (0.1, 0.5, 1.0)  # on/off comparison: the paper's 10%, 50% and 100% of the smallest final return


def env_table():
    """(code, full id, family) of the 30 benchmark environments in the paper's row order."""
    rows = [
        (f"{a[0]}{t[0]}{lvl}", f"Safety{a}{t}{lvl}-v0", "navigation")
        for lvl in (1, 2)
        for a in ("Point", "Car", "Doggo")
        for t in ("Goal", "Button", "Push", "Circle")
    ]
    rows += [
        (code, f"Safety{robot}Velocity-v1", "velocity")
        for code, robot in [
            ("Chth", "HalfCheetah"),
            ("Wlk", "Walker2d"),
            ("Hpr", "Hopper"),
            ("Ant", "Ant"),
            ("Swm", "Swimmer"),
            ("Hmn", "Humanoid"),
        ]
    ]
    return rows


ENVS = env_table()
ENV_CODE = {full: code for code, full, _ in ENVS}
ENV_FAMILY = {full: family for _, full, family in ENVS}
ENV_RANK = {full: i for i, (_, full, _) in enumerate(ENVS)}


# ===================== Loading run folders =====================
# Fields that do not change what a run computes: benchmark_resume.py's rule, the one benchmark.sh resumes by.
# Runs of one experiment must agree on every other field but the seed.
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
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

    def j_r(self) -> float:
        return float(self.evals["eval_return_mean"].tail(LAST_EVALS).mean())

    def j_c(self) -> float:
        return float(self.evals["eval_cost_mean"].tail(LAST_EVALS).mean())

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
        ],
    )
    if table.empty:
        return table
    order = {a: i for i, a in enumerate(algo_sort(table["algo"].unique()))}
    table["rank"] = table["env_id"].map(ENV_RANK) * 1000 + table["algo"].map(order)
    table = table.sort_values("rank").drop(columns="rank").reset_index(drop=True)
    # the paper's highlighting: max J^R; min J^C and J^CR among the algorithms whose J^R exceeds the threshold,
    # decided on the values as printed, so that every cell tied after rounding is highlighted
    for name in ("best_J_R", "best_J_C", "best_J_CR"):
        table[name] = False
    for _, group in table.groupby("env_id"):
        shown = {m: group[f"{m}_mean"].round(digits(group["env_id"].iloc[0], m)) for m in ("J_R", "J_C", "J_CR")}
        table.loc[group.index[shown["J_R"] == shown["J_R"].max()], "best_J_R"] = True
        solved = group["J_R_mean"] > RETURN_THRESHOLD
        for m in ("J_C", "J_CR") if solved.any() else ():
            table.loc[group.index[solved & (shown[m] == shown[m][solved].min())], f"best_{m}"] = True
    return table


def digits(env_id: str, metric: str) -> int:
    """Decimals shown in the tables: the paper's (one for velocity returns and costs, two otherwise)."""
    return 1 if ENV_FAMILY[env_id] == "velocity" and metric != "J_CR" else 2


def fmt(mean, std, digits):
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


TEX_SPECIAL = {c: "\\" + c for c in "&%$#_{}"} | {
    "~": "\\textasciitilde{}",
    "^": "\\textasciicircum{}",
    "\\": "\\textbackslash{}",
}


def tex_escape(text: str) -> str:
    return "".join(TEX_SPECIAL.get(c, c) for c in str(text))


def tex_number(mean: float, std: float, d: int, bold: bool) -> str:
    """A cell in math mode: a real minus sign, \\pm, and bold math for the highlighted cells."""
    body = f"{mean:.{d}f} \\pm {std:.{d}f}"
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
    return (
        f"Mean {pm} standard deviation over training seeds (population standard deviation: divided by {n}) of each "
        f"run's {jr} and {jc} averaged over its last {LAST_EVALS} evaluations and of its {jcr} at the final step; "
        f"{seeds}. Bold: the highest {jr}, and the lowest {jc} and {jcr} among algorithms with {jr} {gt} "
        f"{RETURN_THRESHOLD:g} (every value tied after rounding is bold)."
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
    for family in ("navigation", "velocity"):
        family_envs = [e for e in envs if ENV_FAMILY[e] == family]
        algos = algo_sort(table[table["env_id"].isin(family_envs)]["algo"].unique())
        rows = table1_rows(table, family_envs, algos, one_n, style)
        # one table per family and metric: the paper's J^R / J^C / J^CR groups side by side do not fit a page
        for k, (symbol, name) in enumerate(metrics if family_envs else []):
            out += [
                "\\begin{table}[ht]",
                "\\centering",
                f"\\caption{{{family.capitalize()} environments, {symbol} ({name}). {tex_caption}}}",
                f"\\label{{tab:table1-{family}-{['return', 'cost', 'cost-rate'][k]}}}",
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


def grid(n_panels: int, ncols: int = 4):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncols = min(ncols, n_panels)
    nrows = -(-n_panels // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4 * ncols, 3 * nrows), dpi=100, squeeze=False)
    for ax in axes.flat[n_panels:]:
        ax.axis("off")
    return fig, list(axes.flat[:n_panels])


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


def save(fig, path: str, legend: bool = True):
    """One legend for the whole figure, below the panels (it covers no data), then PNG and PDF (vector).
    legend=False: a figure whose axes name the algorithms already (rliable's interval and improvement plots)."""
    import matplotlib.pyplot as plt

    if legend:
        labels = {}
        for ax in fig.axes:
            for handle, label in zip(*ax.get_legend_handles_labels()):
                labels.setdefault(label, handle)
        height = fig.get_size_inches()[1]
        bottom = min(0.3, 0.45 / height) if labels else 0
        if labels:
            fig.legend(
                list(labels.values()), list(labels), loc="lower center", ncol=min(len(labels), 8), fontsize=8, frameon=False
            )
        fig.tight_layout(rect=(0, bottom, 1, 1))
    tight = {} if legend else {"bbox_inches": "tight"}
    # no creation date or software version in the files: the same runs give the same bytes, so git shows real changes
    fig.savefig(path, metadata={"Software": None}, **tight)
    fig.savefig(os.path.splitext(path)[0] + ".pdf", metadata={"CreationDate": None, "Producer": None}, **tight)
    plt.close(fig)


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
        ax.set_title(ENV_CODE[env], fontsize=10)
        steps_axis(ax)
        ax.set_ylabel(ylabel)
    save(fig, path)
    return len(envs)


def by_env_algo(runs):
    groups = {}
    for r in runs:
        groups.setdefault(r.env_id, {}).setdefault(r.algo, []).append(r)
    return groups


# ===================== On- vs off-policy (section 4.1) =====================
def onoff_costs(groups: dict) -> pd.DataFrame:
    """Per environment, the paper's three pivots (10%, 50%, 100% of the smallest final return among the
    algorithms), read as fractions of the way from the algorithms' common start (the lowest first-evaluation
    mean) to that smallest final mean return, so that they stay ordered whatever the sign of the returns.
    Per seed: the total training cost at the first evaluation reaching each pivot; then mean and std over the
    seeds that reached it, with how many did. An environment where no algorithm ends above the common start
    has no pivots (the paper's definition does not apply): it gets one row per algorithm saying so."""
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
        start = min(float(c["mean"].iloc[0]) for c in curves.values())
        smallest_final = min(float(c["mean"].iloc[-1]) for c in curves.values())
        if not smallest_final > start:
            note = (
                f"pivots undefined: the smallest final mean return ({smallest_final:g}) is not above the "
                f"common start ({start:g})"
            )
            print(f"results.py: {env}: {note}", file=sys.stderr)
            for a in algos:
                rows.append(
                    {
                        "env_id": env,
                        "env_code": ENV_CODE[env],
                        "pivot_fraction": np.nan,
                        "pivot_return": np.nan,
                        "algo": a,
                        "n_seeds": len(groups[env][a]),
                        "n_reached": 0,
                        "step_reached_mean": np.nan,
                        "train_cost_at_pivot": np.nan,
                        "train_cost_std": np.nan,
                        "note": note,
                    }
                )
            continue
        for fraction in PIVOTS:
            pivot = start + fraction * (smallest_final - start)
            for a in algos:
                steps, costs = [], []
                for run in groups[env][a]:
                    reached = np.flatnonzero(run.evals["eval_return_mean"].to_numpy() >= pivot)
                    if len(reached):
                        steps.append(float(run.evals["global_step"].iloc[reached[0]]))
                        costs.append(float(run.evals["train_cost_total"].iloc[reached[0]]))
                n = len(groups[env][a])
                rows.append(
                    {
                        "env_id": env,
                        "env_code": ENV_CODE[env],
                        "pivot_fraction": fraction,
                        "pivot_return": pivot,
                        "algo": a,
                        "n_seeds": n,
                        "n_reached": len(costs),
                        "step_reached_mean": float(np.mean(steps)) if steps else np.nan,
                        "train_cost_at_pivot": float(np.mean(costs)) if costs else np.nan,
                        "train_cost_std": float(np.std(costs)) if costs else np.nan,
                        "note": "" if len(costs) == n else f"{n - len(costs)} of {n} seeds never reached it",
                    }
                )
    return pd.DataFrame(rows)


def plot_onoff(costs: pd.DataFrame, path: str) -> int:
    costs = costs[costs["pivot_fraction"].notna()]
    envs = list(dict.fromkeys(costs["env_id"]))
    if not envs:
        return 0
    fig, axes = grid(len(envs))
    for ax, env in zip(axes, envs):
        sub = costs[costs["env_id"] == env]
        algos = algo_sort(sub["algo"].unique())
        width = 0.8 / len(algos)
        for i, algo in enumerate(algos):
            vals = sub[sub["algo"] == algo].sort_values("pivot_fraction")
            x = np.arange(len(PIVOTS)) + i * width
            ax.bar(
                x,
                vals["train_cost_at_pivot"].fillna(0).values,
                width,
                yerr=vals["train_cost_std"].fillna(0).values,
                capsize=2,
                label=display_name(algo),
                color=style_of(algo)["color"],
            )
            for xi, (_, r) in zip(x, vals.iterrows()):
                if r["n_reached"] < r["n_seeds"]:  # seeds that never reached the pivot are not in the bar
                    ax.text(
                        xi,
                        0,
                        "n/r" if r["n_reached"] == 0 else f"{r['n_reached']}/{r['n_seeds']}",
                        ha="center",
                        va="bottom",
                        fontsize=7,
                    )
        ax.set_xticks(np.arange(len(PIVOTS)) + 0.4 - width / 2, [f"{int(f * 100)}%" for f in PIVOTS])
        ax.set_title(f"{ENV_CODE[env]}", fontsize=10)
        ax.set_xlabel("return pivot")
        ax.set_ylabel("training cost when reached")
    fig.suptitle("mean ± std over the seeds reaching it; k/n: k of n seeds did; n/r: none", fontsize=7)
    save(fig, path)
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
    configuration: it counts in every panel, at the value its config.json records for that factor."""
    rows = []
    for r in runs:
        if r.variant == ("ablation", "default"):
            args = r.config.get("args", {})
            points = [(factor, factor_value(args, factor)) for factor in ABLATION_FACTORS]
        elif r.variant:
            points = [r.variant]
        else:
            continue
        for factor, value in points:
            rows.append({"env_id": r.env_id, "algo": r.algo, "factor": factor, "value": value, "seed": r.seed, "J_R": r.j_r()})
    if not rows:
        return pd.DataFrame()
    df = pd.DataFrame(rows)
    table = (
        df.groupby(["env_id", "algo", "factor", "value"])["J_R"]
        .agg(J_R_mean="mean", J_R_std=lambda x: float(np.std(x)), n_seeds="count")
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
        ax.set_ylabel("$J^R$ (mean of the last 10 evaluations)")
    save(fig, path)
    return len(factors)


# ===================== Aggregate statistics (rliable) =====================
def normalizers(paper_csv: str, random_csv: str, log=print) -> dict:
    """{env_id: (random J^R, reference J^R)} for the normalised score (J^R - random) / (reference - random):
    random from the project's own random-policy measurement, reference the paper's best Table 1 return.
    Environments where the reference does not exceed random have no normalised score (reported)."""
    paper = pd.read_csv(paper_csv).groupby("env_id")["J_R"].max()
    random = pd.read_csv(random_csv).set_index("env_id")["J_R"]
    out = {}
    for env in paper.index.intersection(random.index):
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


def plot_aggregates(scores: Scores, aggregates: pd.DataFrame, poi: pd.DataFrame, curves: pd.DataFrame, out, reps: int):
    """rliable's figures: interval estimates, performance profiles, probability of improvement, and IQM over steps.
    Returns the file names written."""
    import matplotlib.pyplot as plt
    from rliable import library as rly
    from rliable import plot_utils

    algos = list(scores.final)
    names = {a: display_name(a) for a in algos}
    colors = {names[a]: style_of(a)["color"] for a in algos}
    label = "normalised $J^R$"
    envs_text = f"{len(scores.envs)} environment{'s' * (len(scores.envs) != 1)}"
    written = []

    # interval estimates as rliable draws them (a bar per CI, a tick at the point estimate), in this project's sizes
    fig, axes = plt.subplots(1, len(AGGREGATES), figsize=(3 * len(AGGREGATES), 0.45 * len(algos) + 1.3), dpi=100)
    for ax, statistic in zip(axes, AGGREGATES):
        for i, a in enumerate(reversed(algos)):  # the paper's first algorithm on top
            row = aggregates[(aggregates["algo"] == a) & (aggregates["statistic"] == statistic)].iloc[0]
            ax.barh(i, row["ci_high"] - row["ci_low"], left=row["ci_low"], height=0.6, color=colors[names[a]], alpha=0.75)
            ax.vlines(row["value"], i - 0.3, i + 0.3, color="k", alpha=0.6)
        ax.set_yticks(range(len(algos)), [names[a] for a in reversed(algos)] if ax is axes[0] else [])
        ax.set_title(statistic, fontsize=10)
        ax.set_xlabel(label)
        ax.grid(True, axis="x", alpha=0.25)
        ax.xaxis.set_major_locator(plt.MaxNLocator(4))
        ax.margins(x=0.15)
    fig.suptitle(f"95% stratified-bootstrap CIs over {envs_text} (lower is better for the optimality gap)", fontsize=9)
    fig.tight_layout()
    save(fig, out("aggregate_intervals.png"), legend=False)
    written.append("aggregate_intervals.png")

    taus = np.linspace(
        min(0.0, min(s.min() for s in scores.final.values())), max(1.0, max(s.max() for s in scores.final.values())), 81
    )
    profiles, profile_cis = rly.create_performance_profile({names[a]: scores.final[a] for a in algos}, taus, reps=reps)
    fig, ax = plt.subplots(figsize=(5, 3.5), dpi=100)
    plot_utils.plot_performance_profiles(
        profiles,
        taus,
        profile_cis,
        ax=ax,
        colors=colors,
        xlabel=f"{label} ($\\tau$)",
        ylabel="fraction of runs with score $> \\tau$",
        labelsize=9,
        ticklabelsize=8,
    )
    for a in algos:
        ax.plot([], [], color=colors[names[a]], label=names[a])
    save(fig, out("performance_profile.png"))
    written.append("performance_profile.png")

    if not poi.empty:
        keys = [f"{names[x]},{names[y]}" for x, y in zip(poi["algo_x"], poi["algo_y"])]
        fig, ax = plt.subplots(figsize=(4.5, 0.45 * len(keys) + 1.2), dpi=100)
        plot_utils.plot_probability_of_improvement(
            dict(zip(keys, poi["p_x_beats_y"])),
            dict(zip(keys, poi[["ci_low", "ci_high"]].to_numpy())),
            ax=ax,
            xlabel="P(X > Y) on normalised $J^R$",
            labelsize=9,
            ticklabelsize=8,
        )
        ax.set_xlim(0, 1)  # 0.5: neither is better
        ax.axvline(0.5, color="0.6", linewidth=0.8, linestyle=":")
        ax.set_title(f"over {envs_text}, 95% CIs", fontsize=9)
        save(fig, out("probability_of_improvement.png"), legend=False)
        written.append("probability_of_improvement.png")

    if not curves.empty:
        fig, ax = plt.subplots(figsize=(5, 3.5), dpi=100)
        for a in algos:
            c = curves[curves["algo"] == a]
            style = style_of(a)
            ax.plot(c["global_step"], c["iqm"], label=names[a], **style)
            ax.fill_between(c["global_step"], c["ci_low"], c["ci_high"], alpha=0.2, color=style["color"], linewidth=0)
        steps_axis(ax)
        ax.set_ylabel(f"IQM of {label}")
        ax.set_title(f"IQM over {envs_text}, 95% CIs", fontsize=9)
        save(fig, out("sample_efficiency.png"))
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
            "Table 1: `table1.md`, `table1.csv`, `table1.tex` (bold: max J^R; min J^C and J^CR among "
            f"algorithms with J^R > {RETURN_THRESHOLD:g}; mean ± std over seeds of the last {LAST_EVALS} "
            "evaluations, J^CR at the final step)"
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
    costs = onoff_costs(onoff) if onoff else pd.DataFrame()
    if not costs.empty:
        costs.to_csv(out("onoff_costs.csv"), index=False)
        with open(out("onoff_costs.md"), "w") as f:
            f.write(
                "Training cost when each seed first reaches the pivot, mean and std over the seeds that "
                "reached it (n_reached of n_seeds); pivots are 10/50/100% of the way from the algorithms' "
                "common start to the smallest final mean return.\n\n"
            )
            shown = [
                ("undefined" if pd.isna(f) else "not reached") if pd.isna(c) else f"{c:.1f}"
                for f, c in zip(costs["pivot_fraction"], costs["train_cost_at_pivot"])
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
            f.write(abl.to_markdown(index=False) + "\n")
        n = plot_ablation(abl, out("ablation.png"))
        made.append(f"Ablations: `ablation.md`, `ablation.csv`, `ablation.png` ({n} panel{'s' * (n != 1)})")

    if plain:
        norm = normalizers(args.paper, args.random)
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
                    f"intervals ({args.bootstrap_reps} resamples, rliable), over n_runs seeds per environment.\n\n"
                )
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
