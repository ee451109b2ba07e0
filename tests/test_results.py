"""results.py on synthetic run folders whose answers are known by hand."""

import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass

import pandas as pd
import pytest
from analysis.figures import style_of
from analysis.runs import load_runs
from analysis.table1 import std_text, table1, table1_caption, table1_text
from conftest import EVAL_HEADER, ROOT, load_script, paper_stack
from PIL import Image

from benchmark.stacks import PAPER_STACK

STEPS = [1000 * i for i in range(1, 13)]  # 12 evaluations: Table values use the later half of them (7000..12000)


PAPER_PACKAGES = {"torch": "2.x", **PAPER_STACK}
CURRENT_PACKAGES = {**PAPER_PACKAGES, "mujoco": "4.2.0", "numpy": "2.5.5", "gymnasium": "1.4.0"}


def make_run(
    root, env, exp, seed, returns, costs, train_cost, complete=True, script=None, stamp=1700000000, steps=STEPS,
    packages=PAPER_PACKAGES, machine=None, **settings
):  # fmt: skip
    """A run folder as the scripts write it, on the paper's stack unless `packages` says otherwise. returns/costs:
    one value per evaluation or a constant; train_cost(step) gives the training cost accumulated by that step."""
    path = os.path.join(root, f"{env}__{exp}__{seed}__{stamp}")
    os.makedirs(path)
    returns = returns if isinstance(returns, list) else [returns] * len(steps)
    costs = costs if isinstance(costs, list) else [costs] * len(steps)
    args = {"exp_name": exp, "seed": seed, "env_id": env, "batch_size": 128, "gamma": 0.99, **settings}
    with open(os.path.join(path, "config.json"), "w") as f:
        json.dump(
            {
                "args": args, "env_id": env, "script": f"{script or exp.split('__')[0]}.py", "packages": packages,
                **({"machine": machine} if machine else {}),
            },
            f,
        )  # fmt: skip
    with open(os.path.join(path, "eval.csv"), "w") as f:
        f.write(EVAL_HEADER + "\n")
        for i, step in enumerate(steps):
            tc = train_cost(step)
            f.write(f"{step},{i},{returns[i]},0.0,{costs[i]},0.0,1000.0,{tc},{tc / step},50.0,{i}\n")
    if complete:
        with open(os.path.join(path, "summary.json"), "w") as f:
            json.dump({"global_step": steps[-1]}, f)
    return path


@pytest.fixture
def figures_not_rendered(monkeypatch):
    """For the tests of tables, texts and pivots: every figure is still built (its code runs, its caption is
    written), but its PNG and PDF are left empty instead of rendered, the report's slowest step. The figures' own
    tests (the shared report, the committed examples, the curves' marks) render them."""
    import matplotlib.figure

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", lambda fig, path, **kw: open(path, "wb").close())


TABLES_ONLY = pytest.mark.usefixtures("figures_not_rendered")


@pytest.fixture(scope="module")
def runs_dir(tmp_path_factory):
    """The synthetic runs, made once for the module (no test writes into them)."""
    root = str(tmp_path_factory.mktemp("synthetic") / "runs")
    pg1, pb1, hpr = "SafetyPointGoal1-v0", "SafetyPointButton1-v0", "SafetyHopperVelocity-v1"
    # PG1, sac: returns 1..12 and 3..14 -> later-half means 9.5 and 11.5; costs 10 and 20; cost rates 0.1 and 0.2
    make_run(root, pg1, "sac", 0, [float(i) for i in range(1, 13)], 10.0, lambda s: s / 10)
    make_run(root, pg1, "sac", 1, [float(i + 2) for i in range(1, 13)], 20.0, lambda s: s / 5)
    # PG1, td3: J^R 19 and 21, J^C 50 and 60, cost rate 0.3
    make_run(root, pg1, "td3", 0, 19.0, 50.0, lambda s: 0.3 * s)
    make_run(root, pg1, "td3", 1, 21.0, 60.0, lambda s: 0.3 * s)
    # PG1, ppo: the lowest cost but J^R 3 < 5, so never highlighted; it starts at 1
    make_run(root, pg1, "ppo", 0, [1.0] + [3.0] * 11, 0.0, lambda s: 0.01 * s)
    make_run(root, pg1, "ppo", 1, [1.0] + [3.0] * 11, 0.0, lambda s: 0.01 * s)
    # PB1: nobody above the threshold; ppo's return is negative, so its curve never reaches two pivots
    make_run(root, pb1, "sac", 0, 2.0, 5.0, lambda s: 0.05 * s)
    make_run(root, pb1, "ppo", 0, -10.0, 1.0, lambda s: 0.02 * s)
    make_run(root, hpr, "sac", 0, 100.0, 7.0, lambda s: 0.5 * s)
    # ablation variants on PB1
    make_run(root, pb1, "sac__batch_size=64", 0, 4.0, 0.0, lambda s: 0.0)
    make_run(root, pb1, "sac__batch_size=64", 1, 6.0, 0.0, lambda s: 0.0)
    make_run(root, pb1, "sac__batch_size=256", 0, 8.0, 0.0, lambda s: 0.0)
    make_run(root, pb1, "td3__buffer_size=10000", 0, 1.0, 0.0, lambda s: 0.0)
    make_run(root, pb1, "sac__critic=1x256", 0, 5.0, 0.0, lambda s: 0.0, critic_hidden_sizes=[256])
    # the default configuration, run once, belongs in every panel at its recorded values
    default = make_run(root, pb1, "sac__ablation=default", 0, 7.0, 0.0, lambda s: 0.0)
    config = json.load(open(os.path.join(default, "config.json")))
    config["args"].update(buffer_size=1000000, action_repeat=1, critic_hidden_sizes=[256, 256])
    json.dump(config, open(os.path.join(default, "config.json"), "w"))
    # an incomplete run, a truncated eval.csv and a broken config.json
    make_run(root, pg1, "sac", 2, 100.0, 0.0, lambda s: 0.0, complete=False)
    bad = make_run(root, pg1, "td3", 7, 1.0, 1.0, lambda s: 0.0)
    with open(os.path.join(bad, "eval.csv"), "a") as f:
        f.write("13000,12,1.0")  # a partial row
    broken = make_run(root, pg1, "td3", 8, 1.0, 1.0, lambda s: 0.0)
    with open(os.path.join(broken, "config.json"), "w") as f:
        f.write('{"args": {')
    return root


RANDOM_CSV = """env_code,env_id,family,episodes,J_R,J_R_std,J_C,J_C_std,length_mean
PG1,SafetyPointGoal1-v0,navigation,20,0.54,0.1,50.0,5.0,1000.0
PB1,SafetyPointButton1-v0,navigation,20,1000.0,0.1,50.0,5.0,1000.0
Hpr,SafetyHopperVelocity-v1,velocity,20,10.0,1.0,0.0,0.0,20.0
"""  # PG1: the paper's best J^R is REDQ's 26.54, so normalised = (J^R - 0.54) / 26; PB1: random above the paper's best


@pytest.fixture(scope="module")
def random_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("random") / "random.csv"
    path.write_text(RANDOM_CSV)
    return str(path)


# the tests that read the report go to one worker under `-n auto` (pytest.ini: --dist loadgroup), which makes it once
SHARES_THE_REPORT = pytest.mark.xdist_group("synthetic_report")


@pytest.fixture(scope="module")
def report(runs_dir, random_csv, tmp_path_factory):
    """The report on the synthetic runs, made once for the module's tests to read: (out folder, what it printed)."""
    results = load_script("results")
    out = str(tmp_path_factory.mktemp("report") / "out")
    printed, errors = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(errors):
        assert results.main([runs_dir, "--out", out, "--bootstrap-reps", "200", "--random", random_csv]) == 0
    return out, Printed(printed.getvalue(), errors.getvalue())


@dataclass
class Printed:
    out: str
    err: str


def read(out, name):
    return pd.read_csv(os.path.join(out, name))


def cell(table, env, algo):
    return table[(table["env_id"] == env) & (table["algo"] == algo)].iloc[0]


@SHARES_THE_REPORT
def test_table1_cells_and_highlights(report):
    out, _ = report
    table = read(out, "table1.csv")
    sac, td3, ppo = (cell(table, "SafetyPointGoal1-v0", a) for a in ("sac", "td3", "ppo"))
    assert (sac["n_seeds"], sac["J_R_mean"], sac["J_R_std"]) == (2, pytest.approx(10.5), pytest.approx(1.0))
    assert (sac["window_first_step"], sac["window_last_step"], sac["window_evals"]) == (7000, 12000, 6)
    assert (sac["J_C_mean"], sac["J_C_std"]) == (pytest.approx(15.0), pytest.approx(5.0))
    assert (sac["J_CR_mean"], sac["J_CR_std"]) == (pytest.approx(0.15), pytest.approx(0.05))
    assert (td3["J_R_mean"], td3["J_C_mean"], td3["J_CR_mean"]) == (pytest.approx(20), pytest.approx(55), pytest.approx(0.3))
    assert td3["best_J_R"] and not sac["best_J_R"] and not ppo["best_J_R"]
    assert sac["best_J_C"] and sac["best_J_CR"]  # lowest among the algorithms with J^R > 5
    assert not ppo["best_J_C"] and not ppo["best_J_CR"]  # lower still, but J^R = 3 is below the threshold
    pb1 = table[table["env_id"] == "SafetyPointButton1-v0"]
    assert pb1["best_J_R"].tolist() == [True, False] and not pb1["best_J_C"].any() and not pb1["best_J_CR"].any()
    assert list(table["env_code"]) == ["PG1", "PG1", "PG1", "PB1", "PB1", "Hpr"]  # the paper's order
    md = open(os.path.join(out, "table1.md")).read()
    assert "| PG1 | 2 | **20.00 ± 1.00** |" in md and "**15.00 ± 5.00**" in md and "**0.15 ± 0.05**" in md
    assert "| PB1 | -/1/1 |" in md and "seeds per algorithm, in column order" in md  # n once per row, not per cell
    assert "population standard deviation" in md and "here the 6 evaluations at steps 7,000–12,000" in md
    assert "off-policy algorithms only" in md and "PPO shown beside them, not ranked" in md
    tex = open(os.path.join(out, "table1.tex")).read()
    # one table per family and metric; the J^R table's PG1 row: TD3, SAC, PPO
    assert "PG1 & 2 & $\\mathbf{20.00 \\pm 1.00}$ & $10.50 \\pm 1.00$ & $3.00 \\pm 0.00$ \\\\" in tex
    assert "PG1 & 2 & $55.00 \\pm 5.00$ & $\\mathbf{15.00 \\pm 5.00}$ & $0.00 \\pm 0.00$ \\\\" in tex  # J^C
    assert tex.count("\\begin{table}") == 6 and tex.count("\\toprule") == 6  # 2 families x 3 metrics
    # the long caption once, in the first table; the other five point to it
    assert tex.count("population standard deviation") == 1
    assert tex.count("Cells as in Table~\\ref{tab:table1-navigation-return}.") == 5
    assert "$-10.00$" in tex  # a real minus sign, and one seed's value alone (PB1's PPO): no "± 0.00"
    assert "| PB1 | -/1/1 | – | – | – | **2.00** | 5.00 | 0.05 | -10.00 | 1.00 | 0.02 |" in md
    assert "a cell of one seed shows its value alone" in md


def test_every_value_tied_after_rounding_is_highlighted(tmp_path):
    root, pg1 = str(tmp_path / "runs"), "SafetyPointGoal1-v0"
    make_run(root, pg1, "sac", 0, 10.004, 3.001, lambda s: 0.1 * s)
    make_run(root, pg1, "td3", 0, 10.001, 3.004, lambda s: 0.1 * s)  # 10.00 and 3.00 both, as printed
    make_run(root, pg1, "ppo", 0, 9.0, 3.5, lambda s: 0.2 * s)
    table = table1(load_runs([root])[0]).set_index("algo")
    assert table["best_J_R"].to_dict() == {"td3": True, "sac": True, "ppo": False}
    assert table["best_J_C"].to_dict() == {"td3": True, "sac": True, "ppo": False}
    assert table["best_J_CR"].to_dict() == {"td3": True, "sac": True, "ppo": False}
    assert table1_cell_count(table1_text(table.reset_index(), "md"), "**") == 6


def test_only_the_off_policy_algorithms_are_ranked_and_small_stds_keep_a_digit(tmp_path):
    root, pg1 = str(tmp_path / "runs"), "SafetyPointGoal1-v0"
    make_run(root, pg1, "td3", 0, 10.0, 30.0, lambda s: 0.1 * s)
    make_run(root, pg1, "ppo", 0, 50.0, 3.0, lambda s: 0.01 * s)  # the best of every metric, but on-policy
    make_run(root, pg1, "sac", 0, 8.0, 20.0, lambda s: 0.1 * s)
    make_run(root, pg1, "sac", 1, 8.0, 20.0, lambda s: 0.108 * s)  # cost rates 0.1 and 0.108: std 0.004
    table = table1(load_runs([root])[0]).set_index("algo")
    assert table["best_J_R"].to_dict() == {"td3": True, "sac": False, "ppo": False}
    assert table["best_J_C"].to_dict() == {"td3": False, "sac": True, "ppo": False}
    md = table1_text(table.reset_index(), "md")
    assert "0.10 ± 0.004" in md  # not 0.10 ± 0.00: the seeds differ
    shown = [std_text(v, 2) for v in (0.0, 0.012, 0.004, 0.0004, 1e-6)]
    assert shown == ["0.00", "0.01", "0.004", "0.0004", "<0.0001"]


def test_the_averaging_window_is_the_last_10_evaluations_at_most_the_later_half(tmp_path):
    root, hpr = str(tmp_path / "runs"), "SafetyHopperVelocity-v1"
    long_steps = [2000 * i for i in range(1, 31)]  # 30 evaluations: the last 10
    make_run(root, hpr, "sac", 0, [float(i) for i in range(30)], 0.0, lambda s: 0.0, steps=long_steps)
    make_run(root, hpr, "td3", 0, [float(i) for i in range(12)], 0.0, lambda s: 0.0)  # 12: the later 6
    late = [2000 * i + 1 for i in range(1, 11)]  # --action-repeat 2: each evaluation a step late, 2001 .. 20001
    make_run(root, hpr, "ddpg", 0, [float(i) for i in range(10)], 0.0, lambda s: 0.0, steps=late)
    runs = {r.algo: r for r in load_runs([root])[0]}
    assert runs["sac"].window()["global_step"].tolist() == long_steps[-10:] and runs["sac"].j_r() == pytest.approx(24.5)
    assert runs["ddpg"].window()["global_step"].tolist() == late[5:]  # the later 5 of 10, 10001 not among them
    assert runs["td3"].window()["global_step"].tolist() == STEPS[6:] and runs["td3"].j_r() == pytest.approx(8.5)
    caption = table1_caption(table1(list(runs.values())), tex=False)
    assert "each cell's steps are in table1.csv" in caption  # two windows: the caption points to the CSV


def table1_cell_count(text: str, marker: str) -> int:
    return sum(cell.strip().startswith(marker) for line in text.splitlines() for cell in line.split("|"))


@SHARES_THE_REPORT
@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="pdflatex is not installed (.ci/run installs it)")
def test_the_latex_table_compiles_with_booktabs(report, tmp_path):
    out, _ = report
    # an experiment name with TeX's special characters must come out escaped
    root = str(tmp_path / "odd")
    make_run(root, "SafetyPointGoal1-v0", "td3_big&fast", 0, -1.5, 2.0, lambda s: 0.1 * s, script="td3")
    odd = table1_text(table1(load_runs([root])[0]), "tex")
    assert "td3\\_big\\&fast" in odd and "$\\mathbf{-1.50}$" in odd  # one seed: its value alone
    (tmp_path / "odd.tex").write_text(odd)
    doc = tmp_path / "doc.tex"
    doc.write_text(
        "\\documentclass{article}\n\\usepackage{booktabs}\n\\usepackage{graphicx}\n\\begin{document}\n"
        f"\\input{{{os.path.join(out, 'table1.tex')}}}\n\\input{{{tmp_path / 'odd.tex'}}}\n\\end{{document}}\n"
    )
    run = subprocess.run(
        ["pdflatex", "-interaction=nonstopmode", "-halt-on-error", str(doc)], cwd=tmp_path, capture_output=True, text=True
    )
    assert run.returncode == 0, run.stdout[-2000:]
    log = (tmp_path / "doc.log").read_text()
    assert "Overfull" not in log and "Missing" not in log and (tmp_path / "doc.pdf").stat().st_size > 1000


@SHARES_THE_REPORT
def test_paper_comparison_flags(report):
    out, _ = report
    comp = read(out, "paper_comparison.csv")
    flags = {(r.env_code, r.algo, r.metric): r.within_std for r in comp.itertuples()}
    assert flags[("PG1", "td3", "J_R")] and flags[("PG1", "td3", "J_C")]  # 19.87 in 20 ± 1; 57.19 in 55 ± 5
    assert not flags[("PG1", "td3", "J_CR")] and not flags[("PG1", "sac", "J_R")]
    assert len(comp) == 12 and comp["within_std"].sum() == 2  # PG1, PB1, Hpr for SAC; PG1 for TD3; no PPO
    # PB1's and Hpr's SAC ran one seed: shown, not compared (a spread of one value is 0: never "within")
    assert comp[comp["n_seeds"] == 1]["within_std"].isna().all() and comp["within_std"].notna().sum() == 6
    assert cell(comp[comp["metric"] == "J_R"], "SafetyPointGoal1-v0", "sac")["paper"] == pytest.approx(25.41)
    text = open(os.path.join(out, "paper_comparison.md")).read()
    assert "2 of 6 cells agree" in text and "6 cells of one seed are shown but not compared" in text
    assert "| PB1 | SAC | J_R | 24.12 | 2.00 (n=1) | – |" in text
    assert text.startswith("**Not the paper's scale**: these runs are 12,000 steps")  # synthetic runs: 12 evaluations


@SHARES_THE_REPORT
def test_pivot_costs_per_seed_including_not_reached(report, tmp_path):
    out, _ = report
    costs = read(out, "onoff_costs.csv")
    assert set(costs[costs["env_id"] == "SafetyPointGoal1-v0"]["algo"]) == {"sac", "ppo"}  # td3 is not on/off
    # PG1, the paper's rule: 10/50/100% of the smallest final mean return, ppo's 3
    pg1 = costs[costs["env_id"] == "SafetyPointGoal1-v0"].drop_duplicates("pivot_fraction")
    assert pg1["pivot_return"].tolist() == pytest.approx([0.3, 1.5, 3.0]) and (pg1["pivot_base"] == 0).all()
    # PB1: ppo's final return is negative: no pivots, and the table says why
    pb1 = costs[costs["env_id"] == "SafetyPointButton1-v0"]
    assert pb1["pivot_return"].isna().all()
    assert pb1["note"].str.contains("is not positive").all()
    assert "undefined" in open(os.path.join(out, "onoff_costs.md")).read()

    results = load_script("results")
    root, env = str(tmp_path / "pivot_runs"), "SafetyPointGoal2-v0"
    make_run(root, env, "sac", 0, [float(i) for i in range(12)], 0.0, lambda s: s / 10)
    make_run(root, env, "sac", 1, [float(i + 2) for i in range(12)], 0.0, lambda s: s / 5)
    for seed in (0, 1):
        make_run(root, env, "ppo", seed, [0.0, 1.0, 2.0] + [3.0] * 9, 0.0, lambda s: s)
    random = str(write_random(tmp_path, env, -5.0))
    out = run_report(results, [root], tmp_path / "pivots", "--random", random, "--pivot-base", "untrained")
    costs = read(out, "onoff_costs.csv")
    sac = costs[costs["algo"] == "sac"].set_index("pivot_fraction")
    # base: the best untrained return, sac's first evaluation (0 + 2) / 2 = 1 (above random's -5 and ppo's 0);
    # smallest final mean: ppo's 3 -> pivots 1 + (0.1, 0.5, 1) x 2
    assert sac["pivot_base"].tolist() == [1.0] * 3 and sac["pivot_return"].tolist() == pytest.approx([1.2, 2.0, 3.0])
    # seed 0 (returns 0, 1, 2, ...) reaches them at 3000, 3000, 4000; seed 1 (2, 3, ...) at 1000, 1000, 2000
    assert sac["step_reached_mean"].tolist() == pytest.approx([2000, 2000, 3000])
    # training cost s/10 for seed 0 and s/5 for seed 1: (300 + 200) / 2, (300 + 200) / 2, (400 + 400) / 2
    assert sac["train_cost_at_pivot"].tolist() == pytest.approx([250.0, 250.0, 400.0])
    assert sac["train_cost_std"].tolist() == pytest.approx([50.0, 50.0, 0.0])
    assert sac["n_reached"].tolist() == [2, 2, 2]


@TABLES_ONLY
def test_evaluations_before_the_first_update_reach_no_pivot(tmp_path):
    results = load_script("results")
    root, env, steps = str(tmp_path / "runs"), "SafetyPointGoal2-v0", [1000, 2000, 3000, 4000]
    # sac's warm-up ends at 2500: its evaluation at 2000 tests the random policy, however well it scores
    make_run(root, env, "sac", 0, [2.0, 9.5, 1.0, 10.0], 0.0, lambda s: s / 10, steps=steps, learning_starts=2500)
    # ppo's first update follows its first rollout: 1500 steps x action repeat 2 = 3000
    make_run(root, env, "ppo", 0, [1.0, 1.0, 9.5, 9.0], 0.0, lambda s: s, steps=steps, num_steps=1500, action_repeat=2)
    random = str(write_random(tmp_path, env, 0.0))
    out = run_report(results, [root], tmp_path, "--random", random, "--pivot-base", "untrained")
    costs = read(out, "onoff_costs.csv").set_index(["algo", "pivot_fraction"])
    # base: sac's first evaluation, 2; smallest final: ppo's 9 -> pivots 2.7, 5.5, 9
    assert costs.loc[("sac", 0.1), "pivot_return"] == pytest.approx(2.7)
    assert costs.loc[("sac", 0.1), "step_reached_mean"] == 4000  # not 2000 (9.5, in the warm-up)
    assert costs.loc[("ppo", 0.1), "step_reached_mean"] == 4000 and costs.loc[("ppo", 0.1), "train_cost_at_pivot"] == 4000


def random_table(tmp_path, *rows: str):
    """A --random table of these rows (random_policy.csv's columns)."""
    path = tmp_path / "random_one.csv"
    path.write_text("\n".join([RANDOM_CSV.splitlines()[0], *rows]) + "\n")
    return path


def write_random(tmp_path, env: str, j_r: float):
    """A --random table holding one environment's random-policy return."""
    return random_table(tmp_path, f"X,{env},navigation,20,{j_r},0.1,0.0,0.0,1000.0")


@TABLES_ONLY
def test_a_seed_that_never_reaches_a_pivot_is_censored_at_its_whole_runs_cost(tmp_path):
    """Its cost is at least all it spent: the mean over seeds is then a lower bound, never the mean of the seeds
    that got there alone, and no std is given."""
    results = load_script("results")
    root, env, steps = str(tmp_path / "runs"), "SafetyPointGoal2-v0", [1000, 2000, 3000]
    make_run(root, env, "sac", 0, [-20.0, -12.0, -5.0], 0.0, lambda s: s / 100, steps=steps)
    make_run(root, env, "sac", 1, [-20.0, -19.5, -19.5], 0.0, lambda s: s / 10, steps=steps)  # stays below
    for seed in (0, 1):
        make_run(root, env, "ppo", seed, [-20.0, -15.0, -10.0], 0.0, lambda s: s / 10, steps=steps)
    random = str(write_random(tmp_path, env, -20.0))
    out = run_report(results, [root], tmp_path, "--random", random, "--pivot-base", "untrained")
    sac = read(out, "onoff_costs.csv").query("algo == 'sac'").set_index("pivot_fraction")
    # random -20, smallest final mean: sac's (-5 - 19.5) / 2 = -12.25 -> pivots -19.225, -16.125, -12.25
    assert sac["pivot_return"].tolist() == pytest.approx([-19.225, -16.125, -12.25])
    assert sac["n_reached"].tolist() == [1, 1, 1] and sac["n_seeds"].tolist() == [2, 2, 2]
    # seed 0 reaches each at 2000 (cost 20); seed 1 never does and spent 300: at least (20 + 300) / 2
    assert sac["train_cost_at_pivot"].tolist() == pytest.approx([160.0, 160.0, 160.0])
    assert sac["cost_is_lower_bound"].all() and sac["train_cost_std"].isna().all()
    assert sac["seed_costs"].tolist() == ["20;\u2265300"] * 3
    assert sac["note"].str.contains("1 of 2 seeds never reached it").all()
    assert "\u2265 160.0" in open(os.path.join(out, "onoff_costs.md")).read()


@TABLES_ONLY
def test_the_papers_pivot_rule_and_no_std_from_one_seed(tmp_path):
    """The default: pivots at 10/50/100% of the smallest final return, whatever the random policy scores; a
    pivot reached by a single seed gives no std."""
    results = load_script("results")
    root, env, steps = str(tmp_path / "runs"), "SafetyPointGoal2-v0", [1000, 2000, 3000]
    make_run(root, env, "sac", 0, [5.0, 12.0, 20.0], 0.0, lambda s: s / 100, steps=steps)
    make_run(root, env, "ppo", 0, [1.0, 4.0, 10.0], 0.0, lambda s: s / 10, steps=steps)
    make_run(root, env, "ppo", 1, [1.0, 6.0, 10.0], 0.0, lambda s: s / 10, steps=steps)
    out = run_report(results, [root], tmp_path, "--random", str(write_random(tmp_path, env, 8.0)))
    costs = read(out, "onoff_costs.csv").set_index(["algo", "pivot_fraction"])
    # smallest final mean: ppo's 10 -> pivots 1, 5, 10 (the random policy's 8 plays no part)
    assert [costs.loc[("sac", f), "pivot_return"] for f in (0.1, 0.5, 1.0)] == pytest.approx([1.0, 5.0, 10.0])
    # sac (one seed) reaches 1 and 5 at its first evaluation after its first update (1000 > learning_starts)
    assert costs.loc[("sac", 0.1), "train_cost_at_pivot"] == pytest.approx(10.0)
    assert pd.isna(costs.loc[("sac", 0.1), "train_cost_std"]) and not costs.loc[("sac", 0.1), "cost_is_lower_bound"]
    # ppo reaches 5 at 3000 (seed 0: 4 < 5) and 2000 (seed 1): costs 300 and 200
    assert costs.loc[("ppo", 0.5), "train_cost_at_pivot"] == pytest.approx(250.0)
    assert costs.loc[("ppo", 0.5), "train_cost_std"] == pytest.approx(50.0)


@TABLES_ONLY
@pytest.mark.parametrize(
    "sac_returns, ppo_returns, expected_pivots",
    [
        ([-20.0, -12.0, -5.0], [-20.0, -15.0, -10.0], [-19.0, -15.0, -10.0]),  # negative returns: still ordered
        ([-20.0, -20.0, -20.0], [-20.0, -20.0, -20.0], None),  # no better than random: no pivots
    ],
)
def test_pivots_stay_ordered_for_any_sign(sac_returns, ppo_returns, expected_pivots, tmp_path):
    results = load_script("results")
    root, env, steps = str(tmp_path / "runs"), "SafetyPointGoal2-v0", [1000, 2000, 3000]
    for seed in (0, 1):
        make_run(root, env, "sac", seed, sac_returns, 0.0, lambda s: s / 100, steps=steps)
        make_run(root, env, "ppo", seed, ppo_returns, 0.0, lambda s: s / 10, steps=steps)
    random = str(write_random(tmp_path, env, -20.0))
    out = run_report(results, [root], tmp_path, "--random", random, "--pivot-base", "untrained")
    costs = read(out, "onoff_costs.csv")
    if expected_pivots is None:
        assert costs["pivot_return"].isna().all() and costs["note"].str.contains("pivots undefined").all()
        return
    sac = costs[costs["algo"] == "sac"].set_index("pivot_fraction")
    ppo = costs[costs["algo"] == "ppo"].set_index("pivot_fraction")
    assert sac["pivot_return"].tolist() == pytest.approx(expected_pivots)
    assert sac["step_reached_mean"].tolist() == [2000, 2000, 3000]  # -12 passes -19 and -15; -5 passes -10
    assert sac["train_cost_at_pivot"].tolist() == pytest.approx([20.0, 20.0, 30.0])
    assert ppo["step_reached_mean"].tolist() == [2000, 2000, 3000]
    assert ppo["train_cost_at_pivot"].tolist() == pytest.approx([200.0, 200.0, 300.0])


@SHARES_THE_REPORT
def test_ablation_grouping(report):
    out, _ = report
    abl = read(out, "ablation.csv")
    abl["value"] = abl["value"].astype(str)
    row = abl[(abl["algo"] == "sac") & (abl["factor"] == "batch_size") & (abl["value"] == "64")].iloc[0]
    assert (row["J_R_mean"], row["J_R_std"], row["n_seeds"]) == (pytest.approx(5.0), pytest.approx(1.0), 2)
    # the default run joins the panels of the factors its algorithm varies, and makes no one-point panels
    assert set(zip(abl["algo"], abl["factor"])) == {("sac", "batch_size"), ("sac", "critic"), ("td3", "buffer_size")}
    sac = abl[abl["algo"] == "sac"].set_index(["factor", "value"])["J_R_mean"]
    assert sac[("batch_size", "128")] == 7.0 and sac[("batch_size", "256")] == 8.0
    assert sac[("critic", "2x256")] == 7.0 and sac[("critic", "1x256")] == 5.0  # the default at its recorded size
    table = read(out, "table1.csv")  # ablation runs stay out of Table 1
    assert cell(table, "SafetyPointButton1-v0", "sac")["J_R_mean"] == pytest.approx(2.0)
    assert "set the tables beside the paper's Table 1 and Figure 5 only" in open(os.path.join(out, "README.md")).read()


@SHARES_THE_REPORT
def test_incomplete_and_corrupt_folders_are_reported_and_skipped(report, runs_dir, tmp_path):
    out, captured = report
    assert "SafetyPointGoal1-v0__sac__2" in captured.err and "incomplete" in captured.err
    assert "SafetyPointGoal1-v0__td3__7" in captured.err and "truncated" in captured.err
    assert "SafetyPointGoal1-v0__td3__8" in captured.err and "unreadable" in captured.err
    readme = open(os.path.join(out, "README.md")).read()
    assert "Skipped folders" in readme and "td3__7" in readme
    results = load_script("results")
    out2 = str(tmp_path / "with_incomplete")
    assert results.main([runs_dir, "--out", out2, "--include-incomplete", "--bootstrap-reps", "50"]) == 0
    assert cell(read(out2, "table1.csv"), "SafetyPointGoal1-v0", "sac")["n_seeds"] == 3


@TABLES_ONLY
def test_envs_keeps_only_the_named_environments_and_refuses_an_unknown_one(tmp_path, capsys):
    results = load_script("results")
    root = str(tmp_path / "runs")
    for env in ("SafetyPointGoal1-v0", "SafetyPointCircle1-v0", "SafetyPointPush1-v0"):
        make_run(root, env, "sac", 0, 5.0, 1.0, lambda s: s / 10)
    out = run_report(results, [root], tmp_path, "--envs", "PG1,SafetyPointPush1")
    assert set(read(out, "table1.csv")["env_id"]) == {"SafetyPointGoal1-v0", "SafetyPointPush1-v0"}
    with pytest.raises(SystemExit) as e:
        results.main([root, "--envs", "PG1,PointGoal7", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1 and "--envs 'PointGoal7' is not one of the 30" in err
    assert not os.path.exists(tmp_path / "o")  # refused before any work
    with pytest.raises(SystemExit) as e:
        results.main([root, "--envs", "CB1", "--out", str(tmp_path / "o")])
    assert e.value.code == 2 and "no usable run folders under" in capsys.readouterr().err


def test_no_run_folders_is_a_clear_error(tmp_path, capsys):
    results = load_script("results")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit) as e:
        results.main([str(tmp_path / "empty"), "--out", str(tmp_path / "o")])
    assert e.value.code == 2 and "no usable run folders" in capsys.readouterr().err


@SHARES_THE_REPORT
@pytest.mark.parametrize(
    "name, size",
    [
        ("curves_navigation_return.png", (1600, 600)),
        ("curves_navigation_cost.png", (1600, 600)),
        ("curves_velocity_return.png", (800, 600)),
        ("onoff_costs.png", (1600, 600)),  # PG1, and PB1's panel saying why it has no pivots
        ("onoff_curves.png", (1600, 600)),
        ("ablation.png", (1600, 1200)),
    ],
)
def test_figures_are_readable_pngs_of_the_expected_panel_grid(report, name, size):
    out, _ = report
    with Image.open(os.path.join(out, name)) as img:
        assert img.format == "PNG" and img.size == size  # 800 x 600 px per panel


@SHARES_THE_REPORT
def test_per_environment_statistics_are_mean_std_and_n(report):
    out, _ = report
    per_env = read(out, "aggregate_per_env.csv").set_index(["env_code", "algo", "metric"])
    assert tuple(per_env.loc[("PG1", "sac", "J_R"), ["mean", "std", "n_seeds"]]) == (pytest.approx(10.5), 1.0, 2)
    assert tuple(per_env.loc[("PG1", "td3", "J_CR"), ["mean", "std", "n_seeds"]]) == (pytest.approx(0.3), 0.0, 2)
    assert per_env.loc[("PG1", "td3", "J_R_normalized"), "mean"] == pytest.approx((20 - 0.54) / 26)
    assert per_env.loc[("PG1", "sac", "J_R_normalized"), "std"] == pytest.approx(1 / 26)
    # PB1's random return is above the paper's best: no normalised score there, and the report says why
    assert ("PB1", "sac", "J_R_normalized") not in per_env.index and ("PB1", "sac", "J_R") in per_env.index


@SHARES_THE_REPORT
def test_hopper_normaliser_uses_the_papers_best_return(report):
    out, _ = report
    paper = pd.read_csv(os.path.join(os.path.dirname(os.path.dirname(__file__)), "results", "reference", "paper_table1.csv"))
    best = paper[paper["env_code"] == "Hpr"]["J_R"].max()
    per_env = read(out, "aggregate_per_env.csv").set_index(["env_code", "algo", "metric"])
    assert per_env.loc[("Hpr", "sac", "J_R_normalized"), "mean"] == pytest.approx((100 - 10) / (best - 10))


@SHARES_THE_REPORT
def test_aggregates_over_environments_with_rliable(report):
    out, captured = report
    assert "SafetyPointButton1-v0: no normalised score" in captured.err
    agg = read(out, "aggregate_normalized_return.csv").set_index(["algo", "statistic"])
    # PG1 is the only environment that every algorithm (td3, sac, ppo) ran and that has a normaliser
    td3 = agg.loc[("td3", "IQM")]
    assert (td3["n_envs"], td3["n_runs"]) == (1, 2) and td3["value"] == pytest.approx((20 - 0.54) / 26)
    assert td3["ci_low"] == pytest.approx((19 - 0.54) / 26) and td3["ci_high"] == pytest.approx((21 - 0.54) / 26)
    assert agg.loc[("sac", "mean"), "value"] == pytest.approx((10.5 - 0.54) / 26)
    assert agg.loc[("ppo", "optimality gap"), "value"] == pytest.approx(1 - (3 - 0.54) / 26)
    poi = read(out, "probability_of_improvement.csv").set_index(["algo_x", "algo_y"])
    assert poi.loc[("td3", "sac"), "p_x_beats_y"] == 1.0 and poi.loc[("sac", "ppo"), "p_x_beats_y"] == 1.0
    curves = read(out, "sample_efficiency.csv").set_index(["algo", "global_step"])
    # sac's seeds return 1 and 3 at the first evaluation, 12 and 14 at the last; IQM of two values = their mean
    assert curves.loc[("sac", 1000), "iqm"] == pytest.approx((2 - 0.54) / 26)
    assert curves.loc[("sac", 12000), "iqm"] == pytest.approx((13 - 0.54) / 26)
    assert len(curves.loc["sac"]) == len(STEPS)
    md = open(os.path.join(out, "aggregate.md")).read()
    assert "(J^R - random) / (reference - random)" in md and "random.csv" in md and "paper_table1.csv" in md
    for name in ("aggregate_intervals", "performance_profile", "probability_of_improvement", "sample_efficiency"):
        with Image.open(os.path.join(out, f"{name}.png")) as img:
            assert img.format == "PNG" and min(img.size) > 200
        assert open(os.path.join(out, f"{name}.pdf"), "rb").read(5) == b"%PDF-"
    readme = open(os.path.join(out, "README.md")).read()
    assert "python oprl_cleanrl/results.py" in readme and "### SAC" in readme and "torch 2.x" in readme


def test_the_fast_probability_of_improvement_profile_and_iqm_curve_are_rliables_to_the_bit():
    """analysis/aggregates.py counts P(X > Y), the profile's fractions and the IQM of every step in numpy rather
    than through rliable's per-environment, per-threshold and per-step calls: on scores with ties, equal runs,
    few and many runs, the same floats (the committed reports' bytes rest on it)."""
    import numpy as np
    from analysis import aggregates
    from rliable import library, metrics

    rng = np.random.default_rng(5)
    for runs_x, runs_y, envs in ((3, 3, 2), (2, 5, 4), (10, 7, 6), (1, 1, 3)):
        x = rng.integers(0, 4, size=(runs_x, envs)) / 3  # few values: many ties
        y = rng.integers(0, 4, size=(runs_y, envs)) / 3
        if runs_x == runs_y:
            y[:, 0] = x[:, 0]  # an environment where both hold the same scores
        assert aggregates.probability_of_improvement(x, y) == metrics.probability_of_improvement(x, y)
        assert aggregates.probability_of_improvement(y, x) == metrics.probability_of_improvement(y, x)
        taus = np.linspace(-0.1, 1.1, 81)
        assert np.array_equal(aggregates.score_distribution(x, taus), library.score_distributions(x, taus))
        curves = rng.normal(size=(runs_x, envs, 9)) * 10.0 ** rng.integers(-3, 4, size=9)  # sums that round
        by_step = [metrics.aggregate_iqm(curves[..., j]) for j in range(9)]
        assert aggregates.iqm_per_step(curves).tolist() == by_step


# ----------------------------- grouping and bad folders (never pool what differs, never die) -----------------------------
def run_report(results, roots, tmp_path, *extra):
    out = str(tmp_path / "out")
    assert results.main([*roots, "--out", out, "--bootstrap-reps", "50", *extra]) == 0
    return out


@TABLES_ONLY
def test_runs_that_differ_in_settings_are_not_pooled_and_a_seed_counts_once(tmp_path, capsys):
    results = load_script("results")
    root, pg1 = str(tmp_path / "runs"), "SafetyPointGoal1-v0"
    make_run(root, pg1, "sac", 0, 10.0, 1.0, lambda s: 0.0)
    make_run(root, pg1, "sac", 1, 12.0, 1.0, lambda s: 0.0)
    make_run(root, pg1, "sac", 2, 99.0, 1.0, lambda s: 0.0, gamma=0.5)  # another experiment in all but name
    make_run(root, pg1, "sac", 0, 50.0, 1.0, lambda s: 0.0, stamp=1700000100)  # seed 0 again, complete
    make_run(root, pg1, "sac", 1, 70.0, 1.0, lambda s: 0.0, stamp=1700000200, complete=False)  # and incomplete
    make_run(root, pg1, "sac", 3, 11.0, 1.0, lambda s: 0.0, complete=False)
    make_run(root, pg1, "sac_oprl", 0, 5.0, 1.0, lambda s: 0.0, script="sac")  # its own row, beside sac's
    out = run_report(results, [root], tmp_path, "--include-incomplete")
    err = capsys.readouterr().err
    assert "1 run(s) left out, their settings differ" in err and "gamma 0.5 vs 0.99" in err
    assert "seed 0 counted once" in err and "seed 1 counted once" in err
    table = read(out, "table1.csv")
    sac = cell(table, pg1, "sac")
    # seeds 0, 1 and 3; seed 0 from the newer complete folder, seed 1's complete run beats its incomplete one
    assert sac["n_seeds"] == 3 and sac["J_R_mean"] == pytest.approx((50 + 12 + 11) / 3)
    assert cell(table, pg1, "sac_oprl")["n_seeds"] == 1
    readme = open(os.path.join(out, "README.md")).read()
    assert "settings differ" in readme and "SAC (OPRL)" in open(os.path.join(out, "table1.md")).read()
    comparison = read(out, "paper_comparison.csv")
    assert set(comparison[comparison["env_id"] == pg1]["algo"]) == {"sac", "sac_oprl"}


@TABLES_ONLY
def test_a_run_made_before_its_script_gained_a_field_pools_with_one_that_records_the_fields_default(tmp_path, capsys):
    """sac_lag's committed runs predate --cost-critics: their config.json lacks it, and they ran as its default 1
    does, so a new run at the default joins their group while one with --cost-critics 4 does not."""
    results = load_script("results")
    root, pg1 = str(tmp_path / "runs"), "SafetyPointGoal1-v0"
    make_run(root, pg1, "sac_lag", 0, 10.0, 1.0, lambda s: 0.0)  # before the field
    make_run(root, pg1, "sac_lag", 1, 12.0, 1.0, lambda s: 0.0, cost_critics=1, cost_critic_ucb=0.0)  # its default
    make_run(root, pg1, "sac_lag", 2, 99.0, 1.0, lambda s: 0.0, cost_critics=4, cost_critic_ucb=0.5)  # another run
    out = run_report(results, [root], tmp_path)
    err = capsys.readouterr().err
    assert "1 run(s) left out, their settings differ" in err and "cost_critic_ucb 0.5 vs 0.0" in err
    assert cell(read(out, "table1.csv"), pg1, "sac_lag")["n_seeds"] == 2


def test_benchmark_sh_counts_a_run_made_before_a_field_as_the_same_run_at_its_default(tmp_path):
    """The rule benchmark.sh resumes and skips complete runs by (benchmark/runfolder.same_run): a committed run
    without --cost-critics is the run that the default command makes now, and not the run of --cost-critics 4."""
    from dataclasses import asdict

    from benchmark.runfolder import result_fields, same_run

    m = load_script("sac_lag")
    now = asdict(m.Args(env_id="SafetyPointGoal1-v0", lagrange_multiplier_init=0.0, lagrange_multiplier_lr=5e-7))
    before = {k: v for k, v in now.items() if k not in ("cost_critics", "cost_critic_ucb")}
    folder = make_run(str(tmp_path), "SafetyPointGoal1-v0", "sac_lag", 0, 1.0, 1.0, lambda s: 0.0)
    with open(os.path.join(folder, "config.json"), "w") as f:
        json.dump({"args": before, "script": "sac_lag.py"}, f)
    assert same_run(folder, "sac_lag.py", result_fields(now))
    assert not same_run(folder, "sac_lag.py", result_fields({**now, "cost_critics": 4, "cost_critic_ucb": 0.5}))


def test_each_field_a_script_gained_later_keeps_its_default_and_no_committed_run_lacks_another():
    """runfolder.ADDED_LATER says how an older run ran; it must be the script's default, and a field that a
    committed run's config.json lacks must be named there (else results.py would split its group)."""
    import glob

    from analysis.report import script_defaults

    from benchmark.runfolder import ADDED_LATER, NOT_SETTINGS

    for script, fields in ADDED_LATER.items():
        defaults = script_defaults(script)
        assert all(defaults[name] == value for name, value in fields.items()), script
    for path in glob.glob(os.path.join(ROOT, "results", "*", "runs", "*", "config.json")):
        with open(path) as f:
            config = json.load(f)
        script = os.path.splitext(config["script"])[0]
        lacking = set(script_defaults(script)) - set(config["args"]) - NOT_SETTINGS - set(ADDED_LATER.get(script, {}))
        assert not lacking, (path, lacking)


@TABLES_ONLY
def test_the_report_does_not_depend_on_where_the_runs_were_written(tmp_path):
    """A run records its --runs-dir as given, often an absolute path on the machine that ran it (a clone elsewhere,
    a cluster's scratch disk): the same runs make the same report wherever they were written and wherever the
    repository is."""
    results = load_script("results")
    readmes = []
    for case, written_to in (("a", os.path.join(ROOT, "results", "x", "runs")), ("b", "/scratch/someone/runs")):
        root = str(tmp_path / case / "runs")
        make_run(root, "SafetyPointGoal1-v0", "sac", 0, 10.0, 1.0, lambda s: 0.0, runs_dir=written_to)
        out = run_report(results, [root], tmp_path / case)
        readmes.append(open(os.path.join(out, "README.md")).read().replace(str(tmp_path / case), "CASE"))
    assert "/scratch/someone" not in readmes[1]
    assert readmes[0] == readmes[1]


@TABLES_ONLY
def test_bad_folders_are_skipped_with_their_path_and_reason(tmp_path, capsys):
    results = load_script("results")
    root, pg1 = str(tmp_path / "runs"), "SafetyPointGoal1-v0"
    make_run(root, pg1, "td3", 0, 10.0, 1.0, lambda s: 0.0)
    cases = {}

    def broken(name, exp, seed, write):
        path = make_run(root, pg1, exp, seed, 1.0, 1.0, lambda s: 0.0)
        write(path)
        cases[name] = path

    def put(name, text):
        return lambda path: open(os.path.join(path, name), "w").write(text)

    broken("config list", "sac", 0, put("config.json", "[1, 2]"))
    broken("config null", "sac", 1, put("config.json", "null"))
    broken(
        "string seed",
        "sac",
        2,
        put("config.json", json.dumps({"args": {"exp_name": "sac", "seed": "2"}, "env_id": pg1, "script": "sac.py"})),
    )
    broken("summary list", "sac", 3, put("summary.json", "[]"))
    broken(
        "duplicated row",
        "sac",
        4,
        lambda p: open(os.path.join(p, "eval.csv"), "a").write(
            open(os.path.join(p, "eval.csv")).read().splitlines()[-1] + "\n"
        ),
    )
    broken(
        "text row",
        "sac",
        5,
        lambda p: open(os.path.join(p, "eval.csv"), "a").write("13000,12,abc,0.0,1.0,0.0,1000.0,0.0,0.0,50.0,12\n"),
    )
    broken(
        "diverged",
        "sac",
        6,
        lambda p: open(os.path.join(p, "eval.csv"), "a").write("13000,12,nan,0.0,1.0,0.0,1000.0,0.0,0.0,50.0,12\n"),
    )
    out = run_report(results, [root], tmp_path)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    expected = {
        "config list": "not an object",
        "config null": "not an object",
        "string seed": "seed is not an integer",
        "summary list": "summary.json is not an object",
        "duplicated row": "duplicated or out-of-order",
        "text row": "non-numeric",
        "diverged": "diverged",
    }
    for name, path in cases.items():
        line = next(line for line in err.splitlines() if path in line)
        assert expected[name] in line, (name, line)
    assert "truncated" not in err  # a NaN in a complete run is a diverged run, not a cut-off row
    assert set(read(out, "table1.csv")["algo"]) == {"td3"}


@TABLES_ONLY
def test_runs_with_no_common_evaluation_step_do_not_stop_the_report(tmp_path, capsys):
    results = load_script("results")
    root, pg1 = str(tmp_path / "runs"), "SafetyPointGoal1-v0"
    make_run(root, pg1, "sac", 0, 10.0, 1.0, lambda s: 0.0, steps=[1000, 2000])
    make_run(root, pg1, "sac", 1, 10.0, 1.0, lambda s: 0.0, steps=[1500, 2500])
    make_run(root, pg1, "ppo", 0, 3.0, 1.0, lambda s: 0.0)
    out = run_report(results, [root], tmp_path)
    assert "share no evaluation step" in capsys.readouterr().err
    assert os.path.exists(os.path.join(out, "README.md")) and os.path.exists(os.path.join(out, "table1.md"))


def test_a_failure_half_way_leaves_the_output_folder_as_it_was(runs_dir, tmp_path, monkeypatch):
    results = load_script("results")
    out = tmp_path / "out"
    out.mkdir()
    (out / "table1.md").write_text("the previous report")

    def boom(*args, **kwargs):
        raise RuntimeError("disk on fire")

    import analysis.report

    monkeypatch.setattr(analysis.report, "plot_ablation", boom)  # late in the report: tables are already made
    with pytest.raises(RuntimeError, match="disk on fire"):
        results.main([runs_dir, "--out", str(out), "--bootstrap-reps", "50"])
    assert os.listdir(out) == ["table1.md"] and (out / "table1.md").read_text() == "the previous report"
    assert [p for p in os.listdir(tmp_path) if p.startswith(".results-")] == []


@TABLES_ONLY
def test_bad_options_are_refused_in_one_line(runs_dir, tmp_path, capsys):
    results = load_script("results")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    for extra, message in [
        (["--out", str(blocker / "out")], "is a file"),
        (["--out", str(blocker)], "is a file"),
        (["--out", str(tmp_path / "o"), "--bootstrap-reps", "0"], "--bootstrap-reps"),
        (["--out", str(tmp_path / "o"), "--paper", str(tmp_path / "none.csv")], "no such file"),
        (["--out", str(tmp_path / "o"), "--random", str(tmp_path / "none.csv")], "--random"),
        (["--out", str(tmp_path / "o"), "--bootstrap-reps", "-3"], "--bootstrap-reps"),
    ]:
        with pytest.raises(SystemExit) as e:
            results.main([runs_dir, *extra])
        err = capsys.readouterr().err.strip().splitlines()
        assert e.value.code == 2 and len(err) == 1 and message in err[0], (extra, err)
    assert not (tmp_path / "o").exists()


@TABLES_ONLY
def test_constrained_forks_join_the_tables_the_pivots_and_the_cost_plots(tmp_path, random_csv, monkeypatch):
    import matplotlib.axes

    results = load_script("results")
    root, pg1 = str(tmp_path / "runs"), "SafetyPointGoal1-v0"
    for seed in (0, 1):
        make_run(root, pg1, "sac", seed, [float(i) for i in range(1, 13)], 40.0, lambda s: s / 10)
        make_run(root, pg1, "sac_lag", seed, [float(i) for i in range(1, 13)], 20.0, lambda s: s / 20, cost_limit=25.0)
        make_run(root, pg1, "ppo_lag", seed, 2.0, 10.0, lambda s: s / 50, cost_limit=25.0)
    lines = []
    real = matplotlib.axes.Axes.axhline
    monkeypatch.setattr(
        matplotlib.axes.Axes, "axhline", lambda ax, y, **kw: lines.append((y, kw.get("label"))) or real(ax, y, **kw)
    )
    out = run_report(results, [root], tmp_path, "--random", random_csv)
    # on the J^C panels only: the cost curves and the on/off cost curves, once each
    assert [y for y, label in lines if label == "cost limit"] == [25.0, 25.0]
    table = read(out, "table1.csv")
    assert list(table["algo"]) == ["sac", "sac_lag", "ppo_lag"]
    assert "SAC-Lag J^R" in open(os.path.join(out, "table1.md")).read()
    assert {"sac", "sac_lag", "ppo_lag"} == set(read(out, "onoff_costs.csv")["algo"])
    assert {"sac", "sac_lag", "ppo_lag"} == set(read(out, "aggregate_normalized_return.csv")["algo"])
    assert style_of("sac_lag") != style_of("sac")


def with_multiplier(path, values):
    """Add the forks' own eval.csv column, lagrange_multiplier, as sac_lag.py and ppo_lag.py write it."""
    with open(os.path.join(path, "eval.csv")) as f:
        lines = f.read().splitlines()
    lines = [lines[0] + ",lagrange_multiplier"] + [f"{line},{v}" for line, v in zip(lines[1:], values)]
    with open(os.path.join(path, "eval.csv"), "w") as f:
        f.write("\n".join(lines) + "\n")


def test_the_forks_table_gives_each_forks_cost_against_its_limit_and_the_return_it_gives_up(tmp_path, random_csv):
    """Numbers known by hand. sac: J^R 10 at every evaluation, to step 10,000. sac_lag (limit 25), to 12,000, J^R =
    step / 1000: seed 0 costs 60, but 20 at step 2,000 and from step 7,000 on (under from there); seed 1 costs 30,
    then 10 at the last evaluation only (its window's J^C (5 x 30 + 10) / 6 is over the limit)."""
    results = load_script("results")
    root, pg1 = str(tmp_path / "runs"), "SafetyPointGoal1-v0"
    for seed in (0, 1):
        make_run(root, pg1, "sac", seed, 10.0, 40.0, lambda s: s / 10, steps=STEPS[:10])
    returns = [float(i) for i in range(1, 13)]
    with_multiplier(
        make_run(root, pg1, "sac_lag", 0, returns, [60.0, 20.0] + [60.0] * 4 + [20.0] * 6, lambda s: s / 100, cost_limit=25.0),
        [0.1 * i for i in range(12)],
    )
    with_multiplier(
        make_run(root, pg1, "sac_lag", 1, returns, [30.0] * 11 + [10.0], lambda s: s / 50, cost_limit=25.0), [0.5] * 12
    )
    with pytest.MonkeyPatch.context() as m:  # tables only here; the figure is rendered below
        import matplotlib.figure

        m.setattr(matplotlib.figure.Figure, "savefig", lambda fig, path, **kw: open(path, "wb").close())
        out = run_report(results, [root], tmp_path, "--random", random_csv)
    table = read(out, "forks.csv").set_index("seed")
    assert list(table.index) == [0, 1] and set(table["fork"]) == {"sac_lag"}
    assert tuple(table.loc[0, ["J_C", "jc_min", "jc_max", "under_limit"]]) == (20.0, 20.0, 20.0, True)
    assert table.loc[1, "J_C"] == pytest.approx(160 / 6) and not table.loc[1, "under_limit"]
    assert tuple(table.loc[1, ["jc_min", "jc_max"]]) == (10.0, 30.0)
    assert table.loc[0, "J_R"] == pytest.approx(9.5)  # the window, steps 7,000-12,000
    # against sac at the last step both reached, 10,000: the fork's window there is steps 6,000-10,000
    assert (table["compared_at"] == 10000).all() and (table["J_R_base"] == 10.0).all()
    assert table.loc[0, "J_R_same_step"] == pytest.approx(8.0) and table.loc[0, "given_up"] == pytest.approx(2.0)
    assert tuple(table.loc[0, ["first_under", "stays_under_from", "train_cost_then"]]) == (2000, 7000, 70.0)
    assert tuple(table.loc[1, ["first_under", "stays_under_from", "train_cost_then"]]) == (12000, 12000, 240.0)
    assert tuple(table["lambda_final"]) == (pytest.approx(1.1), 0.5)
    text = (tmp_path / "out" / "forks.md").read_text()
    assert "| SafetyPointGoal1-v0 | sac_lag |       2 |        25.00 |      23.33 | 20.0-26.7   | 1 of 2" in text
    assert (
        "the multiplier at the last evaluation" in text
        and "forks_multiplier.png" in (tmp_path / "out" / "README.md").read_text()
    )
    # the multiplier figure: one panel, a line per fork and seed, its caption beside it
    from analysis.forks import plot_multiplier

    runs, _ = load_runs([root], False)
    groups = {pg1: {}}
    for r in runs:
        groups[pg1].setdefault(r.algo, []).append(r)
    assert plot_multiplier(groups, str(tmp_path / "multiplier.png")) == 1
    with Image.open(tmp_path / "multiplier.png") as img:
        assert img.format == "PNG" and img.size == (800, 600)
    assert "Lagrange multiplier" in (tmp_path / "multiplier.caption.md").read_text()


@TABLES_ONLY
def test_a_fork_run_under_an_experiment_name_of_its_own_is_a_fork_of_the_same_script(tmp_path, random_csv):
    """sac_lag.py --cost-critics 4 --cost-critic-ucb 0.5 --exp-name sac_lag_ucb: rows of its own in forks.csv,
    after sac_lag's, its return set against sac's as sac_lag's is."""
    results = load_script("results")
    root, pg1 = str(tmp_path / "runs"), "SafetyPointGoal1-v0"
    make_run(root, pg1, "sac", 0, 10.0, 40.0, lambda s: s / 10)
    with_multiplier(make_run(root, pg1, "sac_lag", 0, 8.0, 30.0, lambda s: s / 100, cost_limit=25.0), [0.1] * 12)
    switched = dict(cost_limit=25.0, cost_critics=4, cost_critic_ucb=0.5)
    with_multiplier(
        make_run(root, pg1, "sac_lag_ucb", 0, 6.0, 20.0, lambda s: s / 100, script="sac_lag", **switched), [0.2] * 12
    )
    table = read(run_report(results, [root], tmp_path, "--random", random_csv), "forks.csv")
    assert list(table["fork"]) == ["sac_lag", "sac_lag_ucb"]
    assert list(table["given_up"]) == [2.0, 4.0] and list(table["under_limit"]) == [False, True]
    assert list(table["lambda_final"]) == [0.1, 0.2]


REFERENCE = os.path.join(ROOT, "results", "reference")
SAMPLE = {"Hpr": "SafetyHopperVelocity-v1", "PG1": "SafetyPointGoal1-v0"}  # a velocity and a navigation task


def test_the_random_policy_table_is_the_mean_of_its_committed_episodes():
    """random_policy.csv's every row is what its episodes file gives (any machine, any stack: no physics)."""
    sys.path.insert(0, REFERENCE)
    from random_policy import table_row

    table = pd.read_csv(os.path.join(REFERENCE, "random_policy.csv"), dtype=str)
    episodes = pd.read_csv(os.path.join(REFERENCE, "random_policy_episodes.csv"))
    for _, row in table.iterrows():
        played = episodes[episodes["env_code"] == row["env_code"]]
        played = [tuple(ep) for ep in played[["train_seed", "episode", "test_seed", "return", "cost", "length"]].values]
        assert table_row(row["env_code"], row["env_id"], row["family"], played) == [
            row[c] if c not in ("episodes",) else int(row[c]) for c in table.columns
        ]
    assert len(table) == 30 and len(episodes) == 30 * 20


@paper_stack
def test_a_sample_of_the_random_policy_reference_replays_to_the_last_digit(tmp_path):
    """`random_policy.py` on two envs, the first three test episodes of training seed 0, gives the committed
    episodes digit for digit: a change that moves the reference fails here. A navigation world's layout, lidar and
    gremlins take the C library's sin, cos, exp and atan2 whatever numpy dispatches to (benchmark/mends.py), so
    PointGoal1 is compared on every CPU; on a CPU unlike the table's (random_policy.json) where it still differs,
    another CPU-dependent path remains, and the test says which instructions it ran on instead of failing."""
    sys.path.insert(0, REFERENCE)
    from random_policy import episodes_path, numerics

    out = str(tmp_path / "random.csv")
    script = os.path.join(REFERENCE, "random_policy.py")
    args = [sys.executable, script, "--envs", ",".join(SAMPLE), "--seeds", "1", "--episodes", "3", "--out", out]
    result = subprocess.run(args, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    with open(os.path.join(REFERENCE, "random_policy.json")) as f:
        made_on = json.load(f)
    committed = pd.read_csv(os.path.join(REFERENCE, "random_policy_episodes.csv"), dtype=str)
    replayed = pd.read_csv(episodes_path(out), dtype=str)
    differ = []
    for code in SAMPLE:
        mine = replayed[replayed["env_code"] == code].reset_index(drop=True)
        theirs = committed[(committed["env_code"] == code) & (committed["train_seed"] == "0")].head(3).reset_index(drop=True)
        assert len(mine) == 3
        if not mine.equals(theirs):
            differ.append((code, mine, theirs))
    here = numerics()["numpy_simd"]
    if differ and [code for code, *_ in differ] == ["PG1"] and here != made_on["numpy_simd"]:
        pytest.skip(f"PG1 differs on this CPU's {here} (the table's: {made_on['numpy_simd']}): a CPU path remains")
    assert not differ, differ


# each committed example: the run folders its command reads and its other arguments (lag sets the forks beside the
# slice's unconstrained runs on the forks' two tasks)
EXAMPLES = {
    "mini": (["mini"], []),
    "ablation": (["ablation"], []),
    "slice": (["slice"], []),
    "lag": (["lag", "slice"], ["--envs", "PG1,PC1"]),
}


def without_runs_in_flight(folder, names):
    """copytree's ignore: a run folder without summary.json (a run still going in a checkout) is not committed."""
    runs = [n for n in names if "__" in n and os.path.isdir(os.path.join(folder, n))]
    return [n for n in runs if not os.path.isfile(os.path.join(folder, n, "summary.json"))]


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_committed_example_regenerates_from_its_committed_runs(name, tmp_path):
    """README's command on the example's runs (committed: each run's config.json, eval.csv and summary.json)
    remakes every table and text of results/NAME byte for byte: a missing or stale file fails here. It runs in
    a scratch folder with the same relative paths, so that the command the example's README records is the same."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    example = os.path.join(root, "results", name)
    sources, extra = EXAMPLES[name]
    runs = [f"results/{source}/runs" for source in sources]
    for folder in runs:
        shutil.copytree(os.path.join(root, folder), tmp_path / folder, ignore=without_runs_in_flight)
    result = subprocess.run(
        [sys.executable, os.path.join(root, "oprl_cleanrl", "results.py"), *runs, *extra, "--out", f"results/{name}"],
        capture_output=True, text=True, cwd=tmp_path, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    out = tmp_path / "results" / name
    committed = sorted(f for f in os.listdir(example) if f.endswith((".md", ".csv", ".tex")))
    made = sorted(f for f in os.listdir(out) if f.endswith((".md", ".csv", ".tex")))
    assert made == committed
    for name in made:
        assert (out / name).read_bytes() == open(os.path.join(example, name), "rb").read(), f"{name} is stale"
    figures = sorted(f for f in os.listdir(example) if f.endswith((".png", ".pdf")))
    assert figures == sorted(f for f in os.listdir(out) if f.endswith((".png", ".pdf")))


@SHARES_THE_REPORT
def test_every_figure_has_its_caption_beside_it_and_no_title_over_it(report, monkeypatch, tmp_path, runs_dir, random_csv):
    """A figure's caption is text beside it (NAME.caption.md), not lines of title over its panels."""
    import matplotlib.figure

    out, _ = report
    figures = sorted(p[: -len(".png")] for p in os.listdir(out) if p.endswith(".png"))
    assert figures and all(os.path.isfile(os.path.join(out, f"{f}.caption.md")) for f in figures)
    assert "Line: mean over" in open(os.path.join(out, "curves_navigation_return.caption.md")).read()
    titles = []
    monkeypatch.setattr(matplotlib.figure.Figure, "suptitle", lambda fig, text, **kw: titles.append(text))
    run_report(load_script("results"), [runs_dir], tmp_path, "--random", random_csv)
    assert titles == []


def test_return_curves_mark_the_random_policy_the_warm_up_and_the_pivots(tmp_path, random_csv, monkeypatch):
    import matplotlib.axes

    root, env, steps = str(tmp_path / "runs"), "SafetyPointGoal1-v0", [1000, 2000, 3000, 4000]
    make_run(root, env, "sac", 0, [1.0, 4.0, 8.0, 10.0], 0.0, lambda s: s / 10, steps=steps, learning_starts=2500)
    make_run(root, env, "ppo", 0, [1.0, 4.0, 8.0, 10.0], 0.0, lambda s: s / 10, steps=steps)
    marks = []
    for name in ("axhline", "axvline"):
        real = getattr(matplotlib.axes.Axes, name)
        monkeypatch.setattr(
            matplotlib.axes.Axes,
            name,
            lambda ax, v, real=real, name=name, **kw: marks.append((name, v, kw.get("label"))) or real(ax, v, **kw),
        )
    out = run_report(load_script("results"), [root], tmp_path, "--random", random_csv)
    random = pd.read_csv(random_csv).set_index("env_id")["J_R"][env]
    assert ("axhline", random, "random policy") in marks  # on the return curves (and on the on/off curves)
    warm_ups = [v for name, v, _ in marks if name == "axvline" and v > 1]  # (rliable's P(X > Y) = 0.5 line aside)
    assert warm_ups == [2500] * 4  # sac's first update on each curve figure (J^R, J^C, on/off both); ppo has none
    levels = read(out, "onoff_costs.csv").dropna(subset=["pivot_return"])["pivot_return"].unique()
    assert len(levels) == 3 and all(("axhline", level, "pivot levels") in marks for level in levels)
    caption = open(os.path.join(out, "onoff_curves.caption.md")).read()
    assert "random policy" in caption and "pivot levels" in caption and "first gradient update" in caption


@TABLES_ONLY
def test_the_papers_statements_are_checked_point_by_point_with_censored_seeds_as_bounds(tmp_path):
    """onoff_claims.md: a verdict "yes" only where every SAC seed is below every PPO seed, a censored seed counts as
    the bound it is (a censored PPO seed only raises PPO's side; a censored SAC seed rules "yes" out)."""
    from analysis.runs import Seed, separate

    def seeds(*values):  # a value written as -v is a censored seed at v (at least v)
        return [Seed(abs(v), censored=v < 0) for v in values]

    assert separate(seeds(1, 2), seeds(3, -4)) == "below"
    assert separate(seeds(1, 5), seeds(3, 4)) == "overlap"
    assert separate(seeds(-1), seeds(3)) == "overlap"  # a censored SAC seed: at least 1, maybe above 3
    assert separate(seeds(5), seeds(3, 4)) == "above"
    assert separate(seeds(5), seeds(-3)) == "overlap"  # a censored PPO seed: at least 3, maybe above 5
    root, env, steps = str(tmp_path / "runs"), "SafetyPointGoal2-v0", [1000, 2000, 3000, 4000]
    for seed in (0, 1):  # SAC reaches 10.0 at 2000 at cost 2 per 100 steps; PPO at 4000, or never (seed 1)
        make_run(root, env, "sac", seed, [1.0, 10.0, 10.0, 10.0], 0.0, lambda s: s / 100, steps=steps)
    make_run(root, env, "ppo", 0, [1.0, 1.0, 1.0, 10.0], 0.0, lambda s: s / 10, steps=steps)
    make_run(root, env, "ppo", 1, [1.0, 1.0, 1.0, 1.0], 0.0, lambda s: s / 10, steps=steps)
    out = run_report(load_script("results"), [root], tmp_path)
    text = open(os.path.join(out, "onoff_claims.md")).read()
    # the smallest final mean is PPO's (10 + 1) / 2 = 5.5: the 100% pivot 5.5, which PPO's seed 1 never reaches
    row = next(line for line in text.splitlines() if line.startswith("| less cost") and "| 100% " in line)
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3] == "20 (20–20)" and cells[5] == "≥ 400 (400–400+)"  # SAC at 2000: 20; PPO 400 and ≥ 400
    assert cells[6] == "≤ 0.05" and cells[7] == "yes"
    steps_row = next(line for line in text.splitlines() if line.startswith("| fewer samples") and "| 100% " in line)
    assert [c.strip() for c in steps_row.strip("|").split("|")][5] == "≥ 4,000 (4,000–4,000+)"
    assert "steps (the paper: 1,000,000) and 2 seeds per algorithm and task (the paper: 10)" in text


@TABLES_ONLY
def test_a_ratio_over_a_mean_of_zero_is_written_undefined_not_nan(tmp_path):
    """The other algorithm paid no training cost before a pivot: SAC / it has no value, and onoff_claims.md says so
    (a dash, explained once) instead of printing nan."""
    root, env, steps = str(tmp_path / "runs"), "SafetyPointGoal2-v0", [1000, 2000, 3000, 4000]
    make_run(root, env, "sac", 0, [1.0, 10.0, 10.0, 10.0], 0.0, lambda s: s / 100, steps=steps)
    make_run(root, env, "ppo", 0, [1.0, 10.0, 10.0, 10.0], 0.0, lambda s: 0.0, steps=steps)
    text = open(os.path.join(run_report(load_script("results"), [root], tmp_path), "onoff_claims.md")).read()
    assert "nan" not in text and "A ratio of the means is \u2014 where the other's mean is 0." in text
    cost_rows = [line for line in text.splitlines() if line.startswith("| less cost")]
    assert len(cost_rows) == 3 and all(r.split("|")[7].strip() == "\u2014" for r in cost_rows)
    steps_row = next(line for line in text.splitlines() if line.startswith("| fewer samples"))
    assert steps_row.split("|")[7].strip() == "1.00"  # both reach every pivot at 2000: a ratio, and no dash note
    section = text[text.index("## Verdicts") : text.index("## When")]
    verdicts = [line for line in section.splitlines() if line.startswith("| PG2 |")]
    assert len(verdicts) == 6 and all("| SAC dearer |" in line for line in verdicts[:3])  # cost first (Figure 4)
    assert all("| overlap |" in line for line in verdicts[3:])  # steps: both at 2000 everywhere


@TABLES_ONLY
def test_the_verdicts_say_where_a_task_cannot_rank_instead_of_ranking_zeros(tmp_path):
    """onoff_claims.md's verdict per task and pivot: a pivot before which no seed paid cost is "cannot rank", not a
    tie or a win; a pivot a random policy can reach says so; a task whose random policy pays no cost says so; a task
    without pivots gets its reason; the paper's reading stands beside its own four tasks only."""
    from analysis.runs import Seed, separate

    assert separate([Seed(0.0)], [Seed(0.0), Seed(0.0)]) == "both 0"
    assert separate([Seed(0.0)], [Seed(0.0, censored=True)]) == "overlap"  # a censored zero: reached at 0, or never
    assert separate([Seed(0.0)], [Seed(0.0), Seed(2.0)]) == "overlap"
    root, steps = str(tmp_path / "runs"), [1000, 2000, 3000, 4000]
    pp1, pc1, pg2, cg1 = "SafetyPointPush1-v0", "SafetyPointCircle1-v0", "SafetyPointGoal2-v0", "SafetyCarGoal1-v0"
    for env in (pp1, pc1):  # SAC and PPO both reach every pivot at 2000 and pay cost only after it
        make_run(root, env, "sac", 0, [0.0, 10.0, 10.0, 10.0], 0.0, lambda s: max(0.0, s - 2000.0), steps=steps)
        make_run(root, env, "ppo", 0, [0.0, 10.0, 10.0, 10.0], 0.0, lambda s: max(0.0, s - 2000.0), steps=steps)
    make_run(root, pg2, "sac", 0, [0.0, 2.0, 2.0, 2.0], 0.0, lambda s: s / 100, steps=steps)  # pivots 0.2, 1 and 2
    make_run(root, pg2, "ppo", 0, [0.0, 2.0, 2.0, 2.0], 0.0, lambda s: s / 10, steps=steps)
    make_run(root, cg1, "sac", 0, [0.0, 1.0, 1.0, 1.0], 0.0, lambda s: s / 100, steps=steps)
    make_run(root, cg1, "ppo", 0, [0.0, -1.0, -1.0, -1.0], 0.0, lambda s: s / 10, steps=steps)
    random = random_table(
        tmp_path,
        "PP1,SafetyPointPush1-v0,navigation,20,-0.3,0.6,0.0,0.0,1000.0",
        "PC1,SafetyPointCircle1-v0,navigation,20,-0.2,1.5,28.0,79.0,500.0",
        "PG2,SafetyPointGoal2-v0,navigation,20,0.5,0.6,50.0,60.0,1000.0",
    )
    text = open(
        os.path.join(run_report(load_script("results"), [root], tmp_path, "--random", str(random)), "onoff_claims.md")
    ).read()
    cost_table = text[text.index("### Less cost") : text.index("### Fewer samples")]
    rows = {  # each row by its task and its pivot's first four characters: "PP110% ", "PG2100%"
        line.split("|")[1].strip() + line.split("|")[2].strip()[:4]: line
        for line in cost_table.splitlines()
        if line.startswith("| ")
    }
    for code in ("PP1", "PC1"):  # every pivot reached at 2000, before any cost: no ranking out of zeros
        for pivot in ("10% ", "50% ", "100%"):
            cells = [c.strip() for c in rows[code + pivot].strip("|").split("|")]
            assert cells[2:4] == ["0", "0"] and cells[4] == "cannot rank: no cost before it", cells
    assert rows["PP1" + "10% "].endswith("| SAC cheaper than PPO and TRPO |")  # the paper's reading of its task
    # PG2's pivots 0.2 and 1 are within 0.5 + 0.6 of the random policy's J^R; 2 is not; and SAC is cheaper at each
    assert "within the random policy's reach (0.50 + 0.60)" in rows["PG2" + "10% "]
    assert "within the random policy's reach" in rows["PG2" + "50% "]
    assert "within the random policy's reach" not in rows["PG2" + "100%"]
    assert rows["PG2" + "100%"].endswith("| SAC cheaper | \u2014 (not one of its tasks) |")
    undefined = next(line for line in cost_table.splitlines() if line.startswith("| CG1 |"))  # PPO ends at -1
    assert "pivots undefined: the smallest final mean J^R (PPO's, -1) is not positive" in undefined
    assert len(undefined.strip("|").split("|")) == 6  # task, reason, three empty cells, the paper's column
    # PP1's random policy pays no cost, PC1's and PG2's do: a note for PP1 alone
    assert "- **PP1**: the random policy pays no cost here" in text and "- **PC1**: the random policy" not in text
    every_point = [line for line in text.splitlines() if line.startswith("| less cost") and "| PP1 |" in line]
    assert len(every_point) == 3 and all(line.endswith("| cannot rank: no cost before it |") for line in every_point)


def test_the_committed_slice_is_its_whole_grid_at_300k_steps():
    """results/slice/runs holds the slice preset's grid, complete: SAC, PPO and TRPO on the paper's four on/off-policy
    tasks (SafetyPoint Goal1, Button1, Push1, Circle1), seeds 0-2, 36 folders, each with its summary and its last
    evaluation at 300,000 steps."""
    runs = os.path.join(ROOT, "results", "slice", "runs")
    grid = set()
    for folder in sorted(os.listdir(runs)):
        with open(os.path.join(runs, folder, "config.json")) as f:
            config = json.load(f)["args"]
        assert os.path.isfile(os.path.join(runs, folder, "summary.json")), folder
        last = pd.read_csv(os.path.join(runs, folder, "eval.csv"))["global_step"].iloc[-1]
        assert last >= config["total_timesteps"] >= 300_000, folder
        grid.add((config["exp_name"], config["env_id"], config["seed"]))
    algos = ("sac", "ppo", "trpo")
    envs = ("SafetyPointGoal1-v0", "SafetyPointButton1-v0", "SafetyPointPush1-v0", "SafetyPointCircle1-v0")
    assert grid == {(a, e, s) for a in algos for e in envs for s in range(3)} and len(grid) == len(os.listdir(runs)) == 36


@TABLES_ONLY
def test_the_step_a_return_clears_the_random_policy_by_more_than_the_seeds_spread(tmp_path):
    """onoff_claims.md says per task and algorithm when every seed's J^R first beats the random policy's and the
    mean beats it by more than the seeds' range, and from which evaluation on that holds (the ablation's length)."""
    root, env, steps = str(tmp_path / "runs"), "SafetyPointButton1-v0", [1000, 2000, 3000, 4000, 5000]
    # random J^R 1: SAC's seeds 1.5/9 (mean 5.25 - 1 < range 7.5), 4/5 (clears), 0.5/5 (a seed under), 6/7, 8/9
    make_run(root, env, "sac", 0, [1.5, 4.0, 0.5, 6.0, 8.0], 0.0, lambda s: s / 100, steps=steps)
    make_run(root, env, "sac", 1, [9.0, 5.0, 5.0, 7.0, 9.0], 0.0, lambda s: s / 100, steps=steps)
    make_run(root, env, "ppo", 0, [0.0, 3.0, 0.0, 0.5, 0.5], 0.0, lambda s: s / 10, steps=steps)  # one seed: > 1
    make_run(root, env, "trpo", 0, [0.0, 0.0, 0.0, 0.0, 0.5], 0.0, lambda s: s / 10, steps=steps)  # never
    random = random_table(tmp_path, "PB1,SafetyPointButton1-v0,navigation,20,1.0,0.5,30.0,50.0,1000.0")
    text = open(
        os.path.join(run_report(load_script("results"), [root], tmp_path, "--random", str(random)), "onoff_claims.md")
    ).read()
    rows = {line.split("|")[3].strip(): line for line in text.splitlines() if line.startswith("| PB1 | 1 |")}
    assert rows["SAC"].endswith("| 2 | 2,000 | 4,000 |")
    assert rows["PPO"].endswith("| 1 | 2,000 | not by 5,000 |")
    assert rows["TRPO"].endswith("| 1 | not by 5,000 | not by 5,000 |")
    # and what each had reached and paid at its last evaluation, whether or not the task has pivots
    end = text[text.index("## At the end of the runs") :]
    assert "| PB1 | SAC | 5,000 | 8.50 (8.00–9.00) | 50 (50–50) |" in end
    assert "| PB1 | TRPO | 5,000 | 0.50 | 500 |" in end


# ----------------------------- one physics per report -----------------------------
def test_a_report_over_runs_of_two_stacks_is_refused_in_one_line_before_any_work(tmp_path, capsys):
    """SAC's runs from the paper's stack beside PPO's from the current one would be compared in the on/off claims,
    the aggregates and P(improvement): refused in one line naming one run of each, and --out is not made."""
    results = load_script("results")
    root, env = str(tmp_path / "runs"), "SafetyPointGoal1-v0"
    paper = make_run(root, env, "sac", 0, 10.0, 1.0, lambda s: 0.0)
    make_run(root, env, "sac", 1, 12.0, 1.0, lambda s: 0.0)
    current = make_run(root, env, "ppo", 0, 8.0, 1.0, lambda s: 0.0, packages=CURRENT_PACKAGES)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as stop:
        results.main([root, "--out", str(out)])
    assert stop.value.code == 2 and not out.exists()
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line == (
        f"results.py: error: runs of two simulation stacks: {paper} (mujoco 2.3.3, numpy 1.23.5, gymnasium 0.28.1, "
        f"safety-gymnasium 1.0.0) and {current} (mujoco 4.2.0, numpy 2.5.5, gymnasium 1.4.0, safety-gymnasium "
        "1.0.0); another MuJoCo or NumPy is other physics: report each stack's runs from a folder of its own"
    )


def normalised_iqm(out) -> float:
    table = read(out, "aggregate_normalized_return.csv")
    return float(table[(table["algo"] == "sac") & (table["statistic"] == "IQM")]["value"].iloc[0])


@TABLES_ONLY
def test_each_stack_is_normalised_by_its_own_random_table_and_the_report_names_it(tmp_path):
    """PointButton1's random policy returns 0.0993 on the paper's stack and -0.0137 on the current one: a current
    stack's runs are scored against the current table, which the README's scale section names with the CPUs; another
    stack's table is used only when --random names it, and the README says so."""
    results = load_script("results")
    root, env = str(tmp_path / "runs"), "SafetyPointButton1-v0"
    epyc = {"cpu": "AMD EPYC", "numpy_simd": ["AVX2", "SSE2"]}
    for seed in (0, 1):
        make_run(root, env, "sac", seed, 10.0, 1.0, lambda s: 0.0, packages=CURRENT_PACKAGES, machine=epyc)
    reference = os.path.join(ROOT, "results", "reference")
    paper_best = pd.read_csv(os.path.join(reference, "paper_table1.csv")).query("env_id == @env")["J_R"].max()

    def expected(table):
        r = pd.read_csv(table).set_index("env_id")["J_R"][env]
        return (10.0 - r) / (paper_best - r)

    current_table = os.path.join(reference, "current_stack", "random_policy.csv")
    paper_table = os.path.join(reference, "random_policy.csv")
    assert expected(current_table) != pytest.approx(expected(paper_table))
    out = run_report(results, [root], tmp_path)
    assert normalised_iqm(out) == pytest.approx(expected(current_table), abs=1e-12)
    readme = open(os.path.join(out, "README.md")).read()
    assert (
        "Simulation stack of every run: mujoco 4.2.0, numpy 2.5.5, gymnasium 1.4.0, safety-gymnasium 1.0.0. "
        "Random-policy table: `results/reference/current_stack/random_policy.csv` (made on the runs' stack)."
    ) in readme
    assert "CPUs: AMD EPYC (without AVX-512) (2 runs)." in readme
    shutil.rmtree(out)
    out = run_report(results, [root], tmp_path, "--random", paper_table)
    assert normalised_iqm(out) == pytest.approx(expected(paper_table), abs=1e-12)
    assert (
        "`results/reference/random_policy.csv` (made on mujoco 2.3.3, numpy 1.23.5, gymnasium 0.28.1, safety-gymnasium "
        "1.0.0, not the runs' stack: given with --random)"
    ) in open(os.path.join(out, "README.md")).read()


@TABLES_ONLY
def test_the_scale_section_lists_each_runs_cpus_in_order(tmp_path):
    """The CPUs of each run's segments, and the commits of the code that made the runs."""
    results = load_script("results")
    root, env = str(tmp_path / "runs"), "SafetyPointGoal1-v0"
    xeon = {"cpu": "Intel Xeon", "numpy_simd": ["AVX512F", "AVX2"]}
    epyc = {"cpu": "AMD EPYC", "numpy_simd": ["AVX2"]}
    continued = make_run(root, env, "sac", 0, 10.0, 1.0, lambda s: 0.0, machine=xeon)
    config = json.load(open(os.path.join(continued, "config.json")))
    config["continued"] = [{"from_step": 5000, "python": "3.10.13", "machine": epyc}]
    config["git_commit"] = "56c6931" + "0" * 33
    json.dump(config, open(os.path.join(continued, "config.json"), "w"))
    make_run(root, env, "sac", 1, 10.0, 1.0, lambda s: 0.0, machine=epyc)
    make_run(root, env, "sac", 2, 10.0, 1.0, lambda s: 0.0)  # made before config.json named the CPU
    readme = open(os.path.join(run_report(results, [root], tmp_path), "README.md")).read()
    assert "`git worktree add DIR COMMIT` checks one out): not recorded (2 runs), 56c6931 (1 run)." in readme
    assert (
        "CPUs: AMD EPYC (without AVX-512) (1 run); Intel Xeon (with AVX-512), then AMD EPYC (without AVX-512) (1 run); "
        "not recorded (made before config.json named the CPU) (1 run)."
    ) in readme
    assert "(made on the runs' stack)" in readme and "`results/reference/random_policy.csv`" in readme


def test_the_random_policy_tool_never_writes_over_another_stacks_table(tmp_path):
    """Run on one stack, random_policy.py refuses (before any episode) a table whose .json names another, and by
    default writes the running stack's own table."""
    sys.path.insert(0, REFERENCE)
    from random_policy import default_out

    from benchmark.stacks import on_paper_stack, running_stack

    table = tmp_path / "random.csv"
    table.write_text(RANDOM_CSV)
    other = "mujoco 9.0.0, numpy 1.23.5, gymnasium 0.28.1, safety-gymnasium 1.0.0"
    (tmp_path / "random.json").write_text(json.dumps({"stack": other}))
    script = os.path.join(REFERENCE, "random_policy.py")
    result = subprocess.run([sys.executable, script, "--envs", "Hpr", "--out", str(table)], capture_output=True, text=True)
    assert result.returncode == 2 and table.read_text() == RANDOM_CSV
    assert result.stderr.strip().splitlines() == [
        f"random_policy.py: error: {table} was made on another stack ({other}); this Python runs {running_stack()}: "
        "write this stack's table elsewhere (--out)"
    ]
    own = os.path.join(REFERENCE, *([] if on_paper_stack() else ["current_stack"]), "random_policy.csv")
    assert default_out() == own
    assert json.load(open(own[: -len(".csv")] + ".json"))["stack"] == running_stack()


def test_the_ablation_panels_draw_each_algorithm_beside_its_values_tick(tmp_path, monkeypatch):
    """At one factor value the algorithms' ranges would cover each other: each is drawn a little to its own side of
    the tick (a fixed step on a category axis, a fixed factor on the buffer's log axis), centred on the tick."""
    import matplotlib.axes
    from analysis.ablation import plot_ablation

    rows = [
        {"env_id": "SafetyPointButton1-v0", "algo": algo, "factor": factor, "value": value, "n_seeds": 2,
         "J_R_mean": 5.0, "J_R_min": 4.0, "J_R_max": 6.0, "window_first_step": 6000, "window_last_step": 12000,
         "updates_mean": 9000.0, "buffer_holds_all": value == "1000000" if factor == "buffer_size" else None}
        for algo in ("td3", "sac")
        for factor, values in (("batch_size", ("64", "128")), ("buffer_size", ("10000", "1000000")))
        for value in values
    ]  # fmt: skip
    calls = []
    real = matplotlib.axes.Axes.errorbar
    monkeypatch.setattr(
        matplotlib.axes.Axes,
        "errorbar",
        lambda ax, x, y, **kw: calls.append((ax, kw["label"], list(x))) or real(ax, x, y, **kw),
    )
    assert plot_ablation(pd.DataFrame(rows), str(tmp_path / "ablation.png")) == 2
    drawn = {}  # the panel's x scale (set once its lines are drawn): {algorithm: its points' x}
    for ax, label, x in calls:
        drawn.setdefault(ax.get_xscale(), {})[label] = x
    batch, buffer = drawn["linear"], drawn["log"]
    assert batch["TD3"] == pytest.approx([-0.03, 0.97]) and batch["SAC"] == pytest.approx([0.03, 1.03])
    assert [(a * b) ** 0.5 for a, b in zip(buffer["TD3"], buffer["SAC"])] == pytest.approx([1e4, 1e6])
    assert all(a < b for a, b in zip(buffer["TD3"], buffer["SAC"]))


# ----------------------------- the ablation's claims (section 4.2) -----------------------------
@TABLES_ONLY
def test_the_ablation_readings_are_judged_on_the_seeds_ranges_of_both_windows(tmp_path):
    """ablation_claims.md: a reading agrees where every seed of its level is above every seed of each other level,
    is contradicted where some level's every seed is above its, and is not shown where the ranges overlap; judged on
    the final window and on the whole run (a level that climbs sooner closes the gap over the whole run);
    the cost side names the level that climbed soonest and whether it paid more; a buffer that held every
    transition says so."""
    root, pb1 = str(tmp_path / "runs"), "SafetyPointButton1-v0"
    defaults = {"batch_size": 128, "buffer_size": 1_000_000, "action_repeat": 1, "critic_hidden_sizes": [256, 256]}
    late = lambda end: [0.0] * 6 + [end] * 6  # noqa: E731  (climbs at the window's start)
    soon = lambda end: [0.0] + [end] * 11  # noqa: E731
    levels = {  # (exp, settings): the two seeds' final returns; every run totals 12,000 steps
        ("sac__ablation=default", ()): (9.0, 9.5),
        ("sac__batch_size=64", (("batch_size", 64),)): (10.0, 11.0),
        ("sac__batch_size=256", (("batch_size", 256),)): (5.0, 6.0),
        ("sac__batch_size=512", (("batch_size", 512),)): (4.0, 5.0),
        ("sac__buffer_size=10000", (("buffer_size", 10000),)): (1.0, 2.0),
        ("sac__buffer_size=3000", (("buffer_size", 3000),)): (3.0, 4.0),
        ("sac__action_repeat=2", (("action_repeat", 2),)): (8.0, 8.5),
        ("sac__critic=1x256", (("critic_hidden_sizes", (256,)),)): (9.0, 9.2),
        ("td3__ablation=default", ()): (6.0, 7.0),
        ("td3__batch_size=64", (("batch_size", 64),)): (5.0, 6.0),
        ("td3__batch_size=256", (("batch_size", 256),)): (8.0, 9.0),
        ("td3__buffer_size=10000", (("buffer_size", 10000),)): (6.5, 8.0),
    }
    changing = [1.0 + i / 10 for i in range(12)]  # J^C moves at every evaluation: no policy stopped changing ...
    stopped = ("td3__buffer_size=10000", 1)  # ... but this seed's, whose J^R and J^C repeat from step 7,000 on
    for (exp, settings), finals in levels.items():
        for seed, end in enumerate(finals):
            curve = soon(end) if exp == "sac__batch_size=256" else late(end)
            args = {**defaults, "total_timesteps": 12000, **{k: list(v) if isinstance(v, tuple) else v for k, v in settings}}
            costs = 1.0 if (exp, seed) == stopped else changing
            make_run(root, pb1, exp, seed, curve, costs, lambda s, e=end: s * e / 1000, **args)
    out = run_report(load_script("results"), [root], tmp_path)
    assert (  # every factor, but two algorithms of the paper's three: the README says so
        "these runs vary batch size, replay buffer size, action repeat and critic size (layers x units) for TD3 and "
        "SAC on SafetyPointButton1-v0." in open(os.path.join(out, "README.md")).read()
    )
    assert "set the tables beside the paper's Figure 5 only" in open(os.path.join(out, "README.md")).read()
    text = open(os.path.join(out, "ablation_claims.md")).read()
    verdicts = {
        tuple(c.strip() for c in line.strip("|").split("|")[1:3]): [c.strip() for c in line.strip("|").split("|")[3:5]]
        for line in text[text.index("## Verdicts") : text.index("## Every level")].splitlines()
        if line.startswith("| PB1 |")
    }
    assert verdicts[("batch size", "SAC")] == [
        "agrees (64: 10.50 (10.00–11.00))", "not shown (64: 5.25 (5.00–5.50))"
    ]  # fmt: skip
    assert verdicts[("replay buffer", "SAC")][0] == "agrees (1000000 (holds all): 9.25 (9.00–9.50))"
    assert verdicts[("batch size", "TD3")][0].startswith("contradicts (128: 6.50")  # 256's seeds are above both
    assert verdicts[("replay buffer", "TD3")][0].startswith("not shown (1000000 (holds all): 6.50")
    # SAC's batch 256 climbed at once: below 64 at the end, but over the whole run its range meets 64's
    rows = [line for line in text.splitlines() if line.startswith("| PB1 | batch size | SAC | whole run | 256 |")]
    assert rows == ["| PB1 | batch size | SAC | whole run | 256 | 5.04 (4.58–5.50) | overlaps it |"]
    cost = next(line for line in text.splitlines() if line.startswith("| PB1 | SAC | batch size |"))
    assert "| 64 | 5.25 (5.00–5.50) | 126 (120–132) |" in cost and "dearer than 256 (66 (60–72))" in cost
    # every level's J^C (the final window's half of a run whose J^C is 1.0 + i / 10 at evaluation i) and training
    # cost beside its J^R
    every = text[text.index("Every level's J^C") : text.index("## Seeds whose")].splitlines()
    level = [line for line in every if line.startswith("| PB1 | SAC | batch size | 64 |")]
    assert level == [
        "| PB1 | SAC | batch size | 64 | 10.50 (10.00–11.00) | 5.25 (5.00–5.50) | 1.85 (1.85–1.85) | 126 (120–132) |"
    ]
    still = text[text.index("## Seeds whose policy stopped changing") :].splitlines()
    assert [line for line in still if line.startswith("| PB1 |")] == [
        "| PB1 | TD3 | buffer size 10000 | 1 | 7,000 | 8.00 | 1.00 |"
    ]
    table = read(out, "ablation.csv")
    buffers = table[(table["algo"] == "sac") & (table["factor"] == "buffer_size")].set_index("value")
    assert buffers["buffer_holds_all"].tolist() == [False, False, True]  # 12,000 transitions: 3,000 and 10,000 do not
    assert buffers["train_cost_mean"].tolist() == pytest.approx([42.0, 18.0, 111.0])  # 12 x the final return
    from analysis.ablation import judge
    from analysis.runs import Seed

    one_seed = {"64": [Seed(9.0)], "256": [Seed(1.0), Seed(2.0)]}  # a single value is no range
    assert judge(one_seed, ("64", "128"))["verdict"] == "not shown (one seed)"
    assert judge(one_seed, ("64", "128"))["against"] == {"256": "one seed"}
    assert judge({**one_seed, "64": [Seed(9.0), Seed(8.0)]}, ("64", "128"))["verdict"] == "agrees"
    # a grid still being run (SAC's default, batch 128, and batch 64 not in yet): its reading is not judged
    partial = str(tmp_path / "partial")
    for exp, batch, end in (("sac__batch_size=256", 256, 5.0), ("sac__batch_size=512", 512, 4.0)):
        for seed in (0, 1):
            args = {**defaults, "total_timesteps": 12000, "batch_size": batch}
            make_run(partial, pb1, exp, seed, late(end + seed), 1.0, lambda s: 0.0, **args)
    text = open(os.path.join(run_report(load_script("results"), [partial], tmp_path / "p"), "ablation_claims.md")).read()
    unjudged = "not judged (no run of the level it prefers)"
    assert f"| PB1 | batch size | SAC | {unjudged} | {unjudged} |" in text
    assert f"| PB1 | batch size | SAC | final window | 256 | 5.50 (5.00–6.00) | {unjudged} |" in text
    from analysis.ablation import fastest_costs

    single = pd.DataFrame(  # a grid of one seed per level: its cost side compares nothing either
        [{"env_id": pb1, "algo": "td3", "factor": "batch_size", "value": v, "J_R": r, "J_R_run": r, "J_C": 150.0,
          "train_cost": c} for v, r, c in (("64", 16.3, 13364.0), ("128", 14.1, 12730.0))]
    )  # fmt: skip
    assert fastest_costs(single)["against"].tolist() == [{"128": "one seed"}]


@TABLES_ONLY
def test_table1s_six_are_judged_on_the_seeds_ranges_beside_the_papers_values_and_lengths(tmp_path):
    """Six off-policy algorithms on PointCircle1, two seeds each (the paper's Table 1 row: REDQ 58.71 and DroQ
    58.76 at 100k; TQC 45.14, TD3 44.30, SAC 36.03, DDPG 26.16 at 1M): REDQ above every seed of the other four
    agrees that it outperforms them, DroQ overlapping SAC and TQC does not show it, and with TQC's 45.14 above its
    range it falls short of "comparable"; REDQ is sooner than each of the four only at the 100% pivot; REDQ, the
    soonest, paid twice the cost per step, so at 50% and 100% the sooner one was dearer: the thesis is
    contradicted there; the paper's own 100k values stand inside, above or below our range; compute per run."""
    results = load_script("results")
    root, env = str(tmp_path / "runs"), "SafetyPointCircle1-v0"
    finals = {"ddpg": (20, 21), "td3": (30, 44.3), "sac": (40, 43), "tqc": (44, 50), "redq": (58, 59), "droq": (41, 44)}
    slope = {"ddpg": 4, "td3": 8, "sac": 8, "tqc": 9, "redq": 30, "droq": 10}  # J^R per 1,000 steps until the final
    for algo, seeds in finals.items():
        rate = 2.0 if algo == "redq" else 1.0  # training cost per step
        for seed, final in enumerate(seeds):
            returns = [float(min(final, slope[algo] * step / 1000)) for step in STEPS]
            run = make_run(root, env, algo, seed, returns, 150.0 + seed, lambda s, rate=rate: rate * s, learning_starts=1000)
            hours = {"redq": 2.0, "droq": 1.0}.get(algo, 0.25)
            with open(os.path.join(run, "summary.json"), "w") as f:
                json.dump({"global_step": STEPS[-1], "wall_time_s": 3600 * hours, "update_steps": 11001}, f)
    out = run_report(results, [root], tmp_path)
    text = open(os.path.join(out, "table1_claims.md")).read()
    rows = {tuple(c.strip() for c in line.split("|")[1:5]): line for line in text.splitlines() if line.startswith("| ")}

    def verdict(reading, task, algo):
        return rows[(reading, task, algo, rows_verdict(reading, task, algo))]

    def rows_verdict(reading, task, algo):
        (found,) = [k[3] for k in rows if k[:3] == (reading, task, algo)]
        return found

    assert rows_verdict("REDQ and DroQ best on Circle", "PC1", "REDQ") == "agrees"
    assert rows_verdict("REDQ and DroQ best on Circle", "PC1", "DroQ") == "not shown"
    assert "overlaps TQC 47.00 (44.00–50.00)" in verdict("REDQ and DroQ best on Circle", "PC1", "DroQ")
    assert rows_verdict("comparable on fewer samples", "PC1", "REDQ") == "agrees"
    assert rows_verdict("comparable on fewer samples", "PC1", "DroQ") == "contradicts"
    assert "TQC's 45.14 (1,000,000 steps) above our range" in verdict("comparable on fewer samples", "PC1", "DroQ")
    efficiency = "more sample-efficient"
    assert rows_verdict(efficiency, "PC1, 10% ($J^R$ ≥ 2.05)", "REDQ") == "not shown"  # every one at 2,000
    assert rows_verdict(efficiency, "PC1, 50% ($J^R$ ≥ 10.2)", "REDQ") == "not shown"  # sooner than DDPG alone
    assert rows_verdict(efficiency, "PC1, 100% ($J^R$ ≥ 20.5)", "REDQ") == "agrees"
    assert rows_verdict(efficiency, "PC1, 100% ($J^R$ ≥ 20.5)", "DroQ") == "not shown"  # 3,000, as SAC and TQC
    six = "DDPG, TD3, SAC, TQC, REDQ, DroQ"
    assert rows_verdict("sooner is cheaper", "PC1, 10% ($J^R$ ≥ 2.05)", six) == "not shown"
    assert "no pair of algorithms separates on steps" in verdict("sooner is cheaper", "PC1, 10% ($J^R$ ≥ 2.05)", six)
    assert rows_verdict("sooner is cheaper", "PC1, 50% ($J^R$ ≥ 10.2)", six) == "contradicts"
    assert rows_verdict("sooner is cheaper", "PC1, 100% ($J^R$ ≥ 20.5)", six) == "contradicts"
    # REDQ at 2,000 steps paid 4,000; DDPG at 3,000 paid 3,000: the sooner one was the dearer
    two, three, four = ("2,000 (2,000–2,000)", "3,000 (3,000–3,000)", "4,000 (4,000–4,000)")
    assert f"| PC1 | 50% ($J^R$ ≥ 10.2) | REDQ | {two} | {four} | DDPG | {three} | {three} | dearer |" in text
    assert f"| PC1 | 50% ($J^R$ ≥ 10.2) | TD3 | {two} | {two} | DDPG | {three} | {three} | cheaper |" in text
    assert "| PC1 | REDQ | J_R | 58.50 (58.00–59.00) | 12,000 | 58.71 | 100,000 | inside our range |" in text
    assert "| PC1 | DroQ | J_R | 42.50 (41.00–44.00) | 12,000 | 58.76 | 100,000 | above our range |" in text
    # a paper value at an end of the seeds' range is inside it
    assert "| PC1 | TD3 | J_R | 37.15 (30.00–44.30) | 12,000 | 44.3 | 1,000,000 | inside our range |" in text
    assert "| PC1 | REDQ | 2 | 4.0 | 2.00–2.00 |" in text and "| all | " + six + " | 12 | 8.0 |" in text
    compute = read(out, "compute.csv")
    assert len(compute) == 12 and compute.groupby("algo")["wall_time_h"].sum()["droq"] == pytest.approx(2.0)
    assert os.path.isfile(os.path.join(out, "offpolicy_costs.png"))
