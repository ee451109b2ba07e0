"""What every figure shares (size, colours, titles, the notes under it) and the learning and cost curves."""

from __future__ import annotations

import os

import pandas as pd

from analysis.runs import ALGO_ORDER, ENV_CODE, ENV_RANK, algo_sort, display_name, first_update_step


# ----- Curves -----
def seeds_by_step(runs, column: str) -> pd.DataFrame:
    """One column per seed, one row per evaluation step that every seed reached."""
    return pd.concat([r.evals.set_index("global_step")[column] for r in runs], axis=1, join="inner")


def mean_curve(runs, column: str) -> pd.DataFrame:
    """Mean and std over seeds at each evaluation step that every seed reached."""
    joined = seeds_by_step(runs, column)
    return pd.DataFrame({"step": joined.index, "mean": joined.mean(1).values, "std": joined.std(1, ddof=0).values})


DPI = 200  # a 4 x 3 in curve panel is 800 x 600 px: reads at full width on a screen and in print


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


def save(fig, path: str, caption: str = "", legend: bool = True):
    """One legend for the whole figure, below the panels (it covers no data); then PNG and PDF (vector), and the
    caption, saying what the marks and bands are and over how many runs, beside them as NAME.caption.md (a
    figure's panels carry their own titles; a caption is text for the page the figure goes in).
    legend=False: a figure whose axes name the algorithms already (rliable's interval and improvement plots)."""
    import matplotlib.pyplot as plt

    labels = {}
    for ax in fig.axes if legend else []:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            labels.setdefault(label, handle)
    if labels:
        fig.legend(list(labels.values()), list(labels), loc="outside lower center", ncol=min(len(labels), 4), fontsize=8)
    # no creation date or software version in the files: the same runs give the same bytes, so git shows real changes
    fig.savefig(path, metadata={"Software": None})
    fig.savefig(os.path.splitext(path)[0] + ".pdf", metadata={"CreationDate": None, "Producer": None})
    plt.close(fig)
    if caption:
        with open(os.path.splitext(path)[0] + ".caption.md", "w") as f:
            f.write(caption + "\n")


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


def plot_curves(groups: dict, column: str, ylabel: str, path: str, random=None, pivots=None) -> int:
    """groups: {env_id: {algo: [runs]}}; one panel per environment, algorithms overlaid, each off-policy
    algorithm's end of random warm-up marked. random: {env_id: the random policy's J^R}, drawn on return curves;
    pivots: {env_id: [(fraction, level)]}, the on/off pivot levels. Returns the panels."""
    envs = sorted(groups, key=ENV_RANK.get)
    fig, axes = grid(len(envs))
    marks = []  # what the dotted and dashed lines are, for the caption
    for ax, env in zip(axes, envs):
        for algo in algo_sort(groups[env]):
            runs = groups[env][algo]
            curve = mean_curve(runs, column)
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
            if "learning_starts" in runs[0].config.get("args", {}):  # off-policy: random actions until here
                ax.axvline(first_update_step(runs[0]), color=style["color"], linestyle=":", linewidth=1, alpha=0.8)
                marks.append("warm-up")
        if random and column == "eval_return_mean" and env in random:
            ax.axhline(random[env], color="0.45", linestyle="--", linewidth=1, label="random policy")
            marks.append("random")
        for fraction, level in (pivots or {}).get(env, []):
            ax.axhline(level, color="0.3", linestyle="-.", linewidth=0.8, alpha=0.7, label="pivot levels")
            ax.annotate(
                f"{fraction:.0%}", (1.0, level), xycoords=("axes fraction", "data"), fontsize=7, ha="left", va="center"
            )
            marks.append("pivots")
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
    caption = (
        f"Line: mean over {seeds_note(groups)} of each evaluation's mean over its test episodes ({schedule_note(runs)}); "
        "band: ± 1 standard deviation over seeds (population)."
    )
    if "warm-up" in marks:
        caption += (
            " Dotted vertical line, in an off-policy algorithm's colour: its first gradient update (the end of its "
            "uniformly random warm-up); its evaluations before it test an untrained policy."
        )
    if "random" in marks:
        caption += " Dashed line: the uniformly random policy's J^R (results/reference/random_policy.csv)."
    if "pivots" in marks:
        caption += (
            " Dash-dotted lines: the pivot levels of the on/off cost comparison (10%, 50% and 100% of the smallest final "
            "mean J^R of the algorithms, onoff_costs.md)."
        )
    save(fig, path, caption)
    return len(envs)


def by_env_algo(runs):
    groups = {}
    for r in runs:
        groups.setdefault(r.env_id, {}).setdefault(r.algo, []).append(r)
    return groups
