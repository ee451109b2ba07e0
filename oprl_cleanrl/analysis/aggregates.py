"""Aggregates over environments with rliable: normalised J^R, intervals, profiles, probability of improvement."""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
import pandas as pd

from analysis.figures import figure, save, steps_axis, style_of
from analysis.runs import ENV_CODE, ENV_RANK, algo_sort, display_name


# ----- Aggregate statistics (rliable) -----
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


def probability_of_improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """rliable's P(X > Y) (metrics.probability_of_improvement: per environment, the Mann-Whitney U of X's runs
    against Y's over the number of pairs, 0.5 where both hold the same scores; then the mean over environments),
    with U counted directly: the pairs where X's run scores above Y's, ties counting half. The same floats as
    rliable's (U is a whole or half number either way), without a scipy call per environment and resample: the
    bootstrap calls it `reps` times per pair, and those calls were most of a report's time."""
    beats = (scores_x[:, None, :] > scores_y[None, :, :]).sum(axis=(0, 1))
    ties = (scores_x[:, None, :] == scores_y[None, :, :]).sum(axis=(0, 1))
    pairs = scores_x.shape[0] * scores_y.shape[0]
    per_env = [
        0.5 if np.array_equal(scores_x[:, m], scores_y[:, m]) else (beats[m] + 0.5 * ties[m]) / pairs
        for m in range(scores_x.shape[1])
    ]
    return np.mean(per_env)


def iqm_per_step(curves: np.ndarray) -> np.ndarray:
    """rliable's IQM (metrics.aggregate_iqm: scipy's 25% trimmed mean over all runs x environments) at every step
    of `curves` (runs x environments x steps), in one call: each step's scores are one contiguous row, trimmed
    and averaged as the 1-d array rliable takes, so the floats are the same."""
    import scipy.stats

    rows = np.ascontiguousarray(np.moveaxis(curves, -1, 0).reshape(curves.shape[-1], -1))
    return scipy.stats.trim_mean(rows, 0.25, axis=1)


def score_distribution(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """rliable's score distribution (library.score_distributions: at each threshold, the fraction of run x
    environment scores above it), for all thresholds in one comparison instead of a Python call per threshold."""
    return (scores.reshape(-1, 1) > taus).mean(axis=0)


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
        p_point, p_ci = rly.get_interval_estimates(pairs, probability_of_improvement, reps=reps)
        poi = [
            {
                "algo_x": k.split(",")[0],
                "algo_y": k.split(",")[1],
                "p_x_beats_y": np.asarray(p_point[k]).item(),  # a (1,) array: numpy 2.5 refuses float() of it
                "ci_low": np.asarray(p_ci[k][0]).item(),
                "ci_high": np.asarray(p_ci[k][1]).item(),
            }
            for k in pairs
        ]
    curve_rows = []
    for a, curve in scores.curves.items():
        if not curve.shape[-1]:
            continue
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
    algos = list(scores.final)
    names = {a: display_name(a) for a in algos}
    style = FigureStyle(algos, names, {names[a]: style_of(a)["color"] for a in algos}, runs_note(scores), reps)
    written = [plot_intervals(aggregates, style, out), plot_profiles(scores, style, out)]
    if not poi.empty:
        written.append(plot_improvement(poi, style, out))
    if not curves.empty:
        written.append(plot_sample_efficiency(curves, style, out))
    return written


@dataclass
class FigureStyle:
    """What the four aggregate figures share: the algorithms in order, their names and colours, the runs note."""

    algos: list
    names: dict
    colors: dict
    over: str  # "n runs x m environments ...", for the notes
    reps: int  # bootstrap resamples
    label: str = "normalised $J^R$"


def plot_intervals(aggregates: pd.DataFrame, style: FigureStyle, out) -> str:
    """Interval estimates as rliable draws them (a bar per CI, a tick at the point estimate), in this project's sizes."""
    from matplotlib.ticker import MaxNLocator

    algos, names, colors, label, over, reps = style.algos, style.names, style.colors, style.label, style.over, style.reps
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
        ax.use_sticky_edges = False  # a bar's base would otherwise sit on the frame (no margin at a bar's edge)
        ax.margins(x=0.15)
    note = (
        f"Over {over}. Bar: 95% stratified-bootstrap CI ({reps} resamples); tick: the point estimate. IQM: mean of the "
        "middle 50% of all run x environment scores; mean and median: over environments of each environment's mean "
        "over runs (rliable's definitions, so the median is not the median of runs)."
    )
    save(fig, out("aggregate_intervals.png"), note, legend=False)
    return "aggregate_intervals.png"


def plot_profiles(scores: Scores, style: FigureStyle, out) -> str:
    """Performance profiles: the fraction of run x environment scores above each threshold."""
    from rliable import library as rly
    from rliable import plot_utils

    algos, names, colors, label, over, reps = style.algos, style.names, style.colors, style.label, style.over, style.reps
    # thresholds from below the lowest score, so that every profile starts at 1 (all runs above), to above 1
    low = min(0.0, min(s.min() for s in scores.final.values()))
    high = max(1.0, max(s.max() for s in scores.final.values()))
    taus = np.linspace(low - 0.05 * (high - low), high, 81)
    profiles, profile_cis = rly.create_performance_profile(
        {names[a]: scores.final[a] for a in algos}, taus, custom_profile_func=score_distribution, reps=reps
    )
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
    return "performance_profile.png"


def plot_improvement(poi: pd.DataFrame, style: FigureStyle, out) -> str:
    """Probability of improvement P(X > Y) for each pair, with its CI."""
    names, colors, over = style.names, style.colors, style.over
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
    return "probability_of_improvement.png"


def plot_sample_efficiency(curves: pd.DataFrame, style: FigureStyle, out) -> str:
    """IQM of the normalised J^R at each evaluation step every run shares, with its CI."""
    names, label, over = style.names, style.label, style.over
    fig, axes = figure(5, 3.8)
    ax = axes[0][0]
    for a in style.algos:
        c = curves[curves["algo"] == a]
        line = style_of(a)
        ax.plot(c["global_step"], c["iqm"], label=names[a], **line)
        ax.fill_between(c["global_step"], c["ci_low"], c["ci_high"], alpha=0.2, color=line["color"], linewidth=0)
    steps_axis(ax)
    ax.set_ylabel(f"IQM of {label}")
    note = f"Over {over}. Line: IQM at each evaluation step every run shares; band: 95% stratified-bootstrap CI."
    save(fig, out("sample_efficiency.png"), note)
    return "sample_efficiency.png"
