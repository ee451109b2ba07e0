"""Table 1 (Markdown, CSV, LaTeX) and the paper's numbers side by side."""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.runs import ENV_CODE, ENV_FAMILY, ENV_RANK, RETURN_THRESHOLD, WINDOW_RULE, algo_sort, display_name, paper_steps
from benchmark.catalog import OFF_POLICY


# ----- Table 1 and the paper side by side -----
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


def fmt(mean, std, digits, n_seeds, pm="±"):
    """mean ± std; one seed's value alone (a spread over one seed is no spread, and 0.00 would read as one)."""
    return f"{mean:.{digits}f}" if n_seeds == 1 else f"{mean:.{digits}f} {pm} {std_text(std, digits)}"


TEX_SPECIAL = {c: "\\" + c for c in "&%$#_{}"} | {
    "~": "\\textasciitilde{}",
    "^": "\\textasciicircum{}",
    "\\": "\\textbackslash{}",
}


def tex_escape(text: str) -> str:
    return "".join(TEX_SPECIAL.get(c, c) for c in str(text))


def tex_number(mean: float, std: float, d: int, n_seeds: int, bold: bool) -> str:
    """A cell in math mode: a real minus sign, \\pm (not for one seed), and bold math for the highlighted cells."""
    body = fmt(mean, std, d, n_seeds, pm="\\pm")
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
        f"a standard deviation below the shown decimals is given to its first digit"
        f"{'; a cell of one seed shows its value alone' if 1 in counts else ''}. Bold, {scope}: the highest "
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
                    text = fmt(r[f"{metric}_mean"], r[f"{metric}_std"], d, r["n_seeds"])
                    cells.append(f"**{text}**" if r[f"best_{metric}"] else text)
                else:
                    cells.append(tex_number(r[f"{metric}_mean"], r[f"{metric}_std"], d, r["n_seeds"], r[f"best_{metric}"]))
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
    within one standard deviation of this run's mean (not asked of one seed's value: it has no spread)."""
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
                        "within_std": bool(abs(p[metric] - mean) <= std) if m["n_seeds"] > 1 else None,
                    }
                )
    return pd.DataFrame(
        rows, columns=["env_code", "env_id", "algo", "metric", "paper", "mean", "std", "n_seeds", "within_std"]
    )


def agreement(comp: pd.DataFrame) -> tuple:
    """(cells whose paper value lies within one std, cells compared): one seed's cells are not compared."""
    asked = comp["within_std"].dropna()
    return int(asked.astype(bool).sum()), len(asked)


def scale_caveat(runs) -> str:
    """The line that opens a text set beside the paper's numbers when the runs are shorter than the paper's."""
    short = set()
    for r in runs:
        steps = r.config.get("args", {}).get("total_timesteps", int(r.evals["global_step"].max()))
        if isinstance(steps, int) and steps < paper_steps(r.script):
            short.add(steps)
    if not short:
        return ""
    return (
        f"**Not the paper's scale**: these runs are {' / '.join(f'{s:,}' for s in sorted(short))} steps, the paper's "
        "1,000,000 (100,000 for REDQ and DroQ). A value far from the paper's here says little about the "
        "implementation; read this as a check of the pipeline and of early learning.\n\n"
    )


def comparison_text(comp: pd.DataFrame, caveat: str = "") -> str:
    """The paper's cells beside this run's, at the paper's decimals (Table 1's: digits())."""
    lines = ["| Env | Algo | Metric | Paper | This run (mean ± std) | Paper within spread |", "|---|---|---|---|---|---|"]
    for _, r in comp.iterrows():
        lines.append(
            f"| {r['env_code']} | {display_name(r['algo'])} | {r['metric']} | {r['paper']:g} | "
            f"{fmt(r['mean'], r['std'], digits(r['env_id'], r['metric']), r['n_seeds'])} (n={r['n_seeds']}) | "
            f"{'–' if pd.isna(r['within_std']) else 'yes' if r['within_std'] else 'no'} |"
        )
    agree, compared = agreement(comp)
    summary = (
        f"{agree} of {compared} cells agree: the paper's value lies within one std of this run's mean.\n"
        if compared
        else "No cell is compared yet: each is one seed's value.\n"
    )
    if compared < len(comp):
        summary += f"{len(comp) - compared} cells of one seed are shown but not compared (one value has no spread).\n"
    asked = comp[comp["within_std"].notna()].astype({"within_std": bool})
    per_metric = asked.groupby("metric")["within_std"].agg(["sum", "count"])
    summary += "".join(f"- {m}: {int(r['sum'])} of {int(r['count'])}\n" for m, r in per_metric.iterrows())
    return caveat + summary + "\n" + "\n".join(lines) + "\n"
