"""What every script keeps and shares by family: its layout and size, its argument checks, the replay buffer, transitions
and bootstrapping, the training cost, a fork that runs."""

import importlib.util
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch
from conftest import (
    ALL_SCRIPTS,
    OFF_POLICY,
    SCRIPTS_DIR,
    check_args,
    check_run_folder,
    is_off_policy,
    load_package,
    load_script,
    non_timing_columns,
    read_json,
    run_script,
    single_run_dir,
)

H = load_package()

OFF_POLICY_SCRIPTS = [s for s in ALL_SCRIPTS if is_off_policy(s)]


def section(source: str, title: str) -> str:
    match = re.search(rf"# =+ {re.escape(title)} =+\n(.*?)\n(?:# =+ |if __name__)", source, re.S)
    assert match, f"no '{title}' section"
    return match.group(1)


def source_of(script: str) -> str:
    with open(os.path.join(SCRIPTS_DIR, f"{script}.py")) as f:
        return f.read()


@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_a_script_is_its_algorithm_and_imports_the_machinery(script):
    """Docstring, Args, the algorithm's networks and update, its buffer, its test episode, train(), in that
    order and within the sizes a reader can take in; the machinery comes from the benchmark package."""
    source = source_of(script)
    lines = source.splitlines()
    limit = 400 if script in ("ddpg", "td3", "sac", "ppo") else 500
    assert len(lines) <= limit, f"{script}.py has {len(lines)} lines (at most {limit})"
    order = ["class Args(CommonArgs):", "# ===================== Algorithm:", "def play_test_episode(", "def train("]
    if is_off_policy(script):
        order.insert(2, "class ReplayBuffer:")
    positions = [source.index(marker) for marker in order]
    assert positions == sorted(positions), f"{script}.py: {order} are not in this order"
    assert source.rstrip().endswith('if __name__ == "__main__":\n    main()')
    assert "from benchmark" in source and "import tyro" not in source  # the command line is the package's
    m = load_script(script)
    assert issubclass(m.Args, H.CommonArgs) and m.Args().exp_name == script
    assert m.Args.total_timesteps == (100_000 if script in ("redq", "droq") else 1_000_000)  # the paper's section 3.2


@pytest.mark.parametrize(
    "title", ["Replay buffer (the same in every off-policy script)", "Cost-aware evaluation: one test episode"]
)
def test_what_every_script_keeps_is_the_same_in_each(title):
    """The replay buffer (off-policy scripts) and the test episode (all) are each script's own, and alike."""
    scripts = [s for s in ALL_SCRIPTS if is_off_policy(s)] if title.startswith("Replay") else ALL_SCRIPTS
    reference = section(source_of(scripts[0]), title)
    for name in scripts[1:]:
        assert section(source_of(name), title) == reference, f"{name}.py's '{title}' differs from {scripts[0]}.py's"


# What may differ between the training loops of one family: the agent's class, and TQC's sampled evaluation.
LOOP_DIFFERENCES = [
    (r"    agent = \w+\(args, obs_dim, low, high, device\)", "    agent = AGENT(args, obs_dim, low, high, device)"),
    (r"args\.actor_hidden_sizes, args\.eval_sample\)", "args.actor_hidden_sizes)"),
]


def training_loop(source: str) -> str:
    """From the training loop's marker to the end of the file: train(), main(), the entry point."""
    loop = source[source.index("# ===================== Training loop =====================") :]
    for pattern, replacement in LOOP_DIFFERENCES:
        loop = re.sub(pattern, replacement, loop)
    return loop


@pytest.mark.parametrize("family", [OFF_POLICY, ["ppo", "trpo"]])
def test_training_loops_of_a_family_differ_only_in_the_agent(family):
    """The cost and step accounting and the evaluation schedule live here."""
    reference = training_loop(source_of(family[0]))
    for name in family[1:]:
        assert training_loop(source_of(name)) == reference, f"{name}.py's training loop differs from {family[0]}.py's"


@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_no_top_level_name_is_defined_twice(script):
    """A second definition further down would silently replace the first, which a reader took for the one."""
    import ast
    from collections import Counter

    names = Counter()
    for node in ast.parse(source_of(script)).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names[node.name] += 1
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                for leaf in ast.walk(target):
                    if isinstance(leaf, ast.Name):
                        names[leaf.id] += 1
    assert not [n for n, count in names.items() if count > 1], names


BAD_ARGS = [
    (["--total-timesteps", "0"], "--total-timesteps"),
    (["--batch-size", "0"], "--batch-size"),
    (["--buffer-size", "-5"], "--buffer-size"),
    (["--batch-size", "512", "--buffer-size", "100"], "--batch-size"),
    (["--eval-episodes", "-1"], "--eval-episodes"),
    (["--eval-freq", "-2"], "--eval-freq"),
    (["--env-id", "CB3"], "--env-id"),
]


@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_bad_arguments_are_refused(script, monkeypatch, capsys, tmp_path):
    m = load_script(script)
    for argv, name in BAD_ARGS:
        if name == "--buffer-size" or "--buffer-size" in argv:
            if not hasattr(m.Args, "buffer_size"):
                continue
        monkeypatch.setattr(sys, "argv", [script, "--runs-dir", str(tmp_path), *argv])
        with pytest.raises(SystemExit) as exit_info:
            m.main()
        err = capsys.readouterr().err.strip().splitlines()
        assert exit_info.value.code == 2, argv
        assert len(err) == 1 and name in err[0], (argv, err)
    assert not os.listdir(tmp_path)


def test_replay_buffer_wraps_and_samples():
    m = load_script("sac")
    rb = m.ReplayBuffer(5, obs_dim=3, act_dim=2, device=torch.device("cpu"), seed=0)
    for i in range(7):
        rb.add(np.full(3, i), np.full(2, i), float(i), float(i % 2), np.full(3, i + 0.5), i == 6)
    assert rb.size == 5 and rb.pos == 2
    assert rb.obs[:, 0].tolist() == [5, 6, 2, 3, 4]  # the two oldest were overwritten
    obs, actions, rewards, costs, next_obs, terminations = rb.sample(64)
    assert obs.shape == (64, 3) and actions.shape == (64, 2) and rewards.shape == (64, 1)
    assert torch.equal(next_obs[:, 0], obs[:, 0] + 0.5) and torch.equal(rewards[:, 0], obs[:, 0])
    assert torch.equal(costs[:, 0], obs[:, 0] % 2)
    assert torch.equal(terminations[:, 0], (obs[:, 0] == 6).float())
    assert set(obs[:, 0].tolist()) <= {2.0, 3.0, 4.0, 5.0, 6.0}


class RecordingEnv:
    """The real environment, with every step's returned observation and flags recorded."""

    def __init__(self, env):
        self.env, self.steps = env, []
        self.action_space, self.observation_space = env.action_space, env.observation_space

    def reset(self, seed=None):
        return self.env.reset(seed=seed)

    def step(self, action):
        out = self.env.step(action)
        self.steps.append((out[0].copy(), out[3], out[4]))
        return out

    def close(self):
        self.env.close()


def record_transitions(m, monkeypatch, tmp_path, env_id, steps):
    """Run the real training loop (no updates) and return the env's record and the buffer's contents."""
    envs, buffers = [], []
    real_make_env, real_buffer = m.make_env, m.ReplayBuffer

    def make_env(*a, **k):
        envs.append(RecordingEnv(real_make_env(*a, **k)))
        return envs[-1]

    class Buffer(real_buffer):
        def __init__(self, *a):
            super().__init__(*a)
            buffers.append(self)

    monkeypatch.setattr(m, "make_env", make_env)
    monkeypatch.setattr(m, "ReplayBuffer", Buffer)
    args = m.Args(
        env_id=env_id,
        total_timesteps=steps,
        learning_starts=10**6,
        buffer_size=10**4,
        eval_freq=0,
        cuda=False,
        runs_dir=str(tmp_path),
    )
    check_args(m, args)
    m.train(args)
    return envs[0].steps, buffers[0]


@pytest.mark.parametrize("script", OFF_POLICY_SCRIPTS)
def test_truncation_bootstraps_and_the_final_observation_is_stored(script, monkeypatch, tmp_path):
    m = load_script(script)
    record, rb = record_transitions(m, monkeypatch, tmp_path, "SafetyPointGoal1", 1010)
    assert rb.size == 1010
    truncated = [i for i, (_, term, trunc) in enumerate(record) if trunc]
    assert truncated == [999]  # the 1000-step time limit
    assert not rb.terminations[:1010].any()  # truncation is stored as not terminated
    assert np.array_equal(rb.next_obs[999], record[999][0].astype(np.float32))  # the true final observation
    assert not np.array_equal(rb.next_obs[999], rb.obs[1000])  # not the reset observation
    assert np.array_equal(rb.next_obs[:999], rb.obs[1:1000])  # within an episode, s' is the next s


@pytest.mark.parametrize("script", OFF_POLICY_SCRIPTS)
def test_termination_stops_bootstrapping(script, monkeypatch, tmp_path):
    m = load_script(script)
    record, rb = record_transitions(m, monkeypatch, tmp_path, "Hpr", 300)  # the hopper falls: terminated
    terminated = [i for i, (_, term, _) in enumerate(record) if term]
    assert terminated, "random actions should make the hopper fall within 300 steps"
    assert np.flatnonzero(rb.terminations[: rb.size, 0]).tolist() == terminated
    for i in terminated:
        assert np.array_equal(rb.next_obs[i], record[i][0].astype(np.float32))
        assert not np.array_equal(rb.next_obs[i], rb.obs[i + 1])


@pytest.mark.skipif(importlib.util.find_spec("wandb") is not None, reason="wandb is installed here")
@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_track_without_wandb_is_refused_before_any_work(script, monkeypatch, capsys, tmp_path):
    m = load_script(script)
    monkeypatch.setattr(sys, "argv", [script, "--runs-dir", str(tmp_path), "--track"])
    with pytest.raises(SystemExit) as exit_info:
        m.main()
    assert exit_info.value.code == 2 and "pip install wandb" in capsys.readouterr().err
    assert not os.listdir(tmp_path)


class CostLedger:
    """The real Safety-Gymnasium env, with every cost it returns written down in order. So that the sums are
    never trivially zero, every seventh step adds a known extra cost of 0.25 to the env's own. Its episodes are
    cut at EPISODE_STEPS (truncated, as the time limit does): training crosses episode ends, where a cost could
    be lost, and an evaluation plays a fraction of the 1,000 steps it would."""

    EPISODE_STEPS = 150

    def __init__(self, env, ledger):
        self.env, self.ledger, self.t = env, ledger, 0
        self.action_space, self.observation_space, self.unwrapped = env.action_space, env.observation_space, env.unwrapped

    def reset(self, **kwargs):
        self.t = 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, cost, terminated, truncated, info = self.env.step(action)
        cost = float(cost) + (0.25 if len(self.ledger) % 7 == 0 else 0.0)
        self.ledger.append(cost)
        self.t += 1
        return obs, reward, cost, terminated, truncated or self.t == self.EPISODE_STEPS, info

    def close(self):
        self.env.close()


SMALL_RUN = {
    "off": dict(
        learning_starts=300, batch_size=32, buffer_size=2000, actor_hidden_sizes=(32, 32), critic_hidden_sizes=(32, 32)
    ),
    "on": dict(num_steps=256, batch_size=64),
}


@pytest.mark.slow  # trains or plays episodes for real
@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_train_cost_total_is_the_sum_of_every_training_cost_the_env_returned(script, monkeypatch, tmp_path):
    """Warm-up steps and policy steps alike, at every evaluation row and in summary.json (J^CR's numerator)."""
    import json

    import safety_gymnasium
    from conftest import read_eval_csv

    m = load_script(script)
    ledgers, real_make = [], safety_gymnasium.make

    def make(env_id, **kwargs):  # the first env train() makes is the training env; the others evaluate
        ledgers.append([])
        return CostLedger(real_make(env_id, **kwargs), ledgers[-1])

    monkeypatch.setattr(safety_gymnasium, "make", make)
    small = dict(SMALL_RUN["off" if is_off_policy(script) else "on"])
    if script in ("redq", "droq"):
        small["utd_ratio"] = 1
    repeat = 2 if script in ("sac", "ppo") else 1  # action repeat: every env step's cost counts
    args = m.Args(
        env_id="SafetyCarGoal1",
        seed=1,
        total_timesteps=600,
        eval_freq=200,
        eval_episodes=1,
        eval_mode="inline",
        action_repeat=repeat,
        cuda=False,
        runs_dir=str(tmp_path),
        **small,
    )
    check_args(m, args)
    run_dir = m.train(args)
    train_costs = np.cumsum([0.0] + ledgers[0])
    assert len(ledgers[0]) == 600 and train_costs[-1] >= 0.25 * 600 / 7
    assert sum(len(ledger) for ledger in ledgers[1:]) == 3 * CostLedger.EPISODE_STEPS  # a test episode an evaluation
    _, rows = read_eval_csv(run_dir)
    assert [int(r["global_step"]) for r in rows] == [200, 400, 600]
    for r in rows:
        assert float(r["train_cost_total"]) == pytest.approx(train_costs[int(r["global_step"])], abs=1e-9)
    summary = json.load(open(os.path.join(run_dir, "summary.json")))
    assert summary["train_cost_total"] == pytest.approx(train_costs[-1], abs=1e-9)
    assert summary["cost_rate"] == pytest.approx(train_costs[-1] / 600)


@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_every_float_field_refuses_nan_and_inf(script, monkeypatch, capsys, tmp_path):
    """Walks the script's own Args, so a float field added later is covered without touching this test."""
    import dataclasses

    m = load_script(script)
    floats = [f.name for f in dataclasses.fields(m.Args) if isinstance(getattr(m.Args(), f.name), float)]
    assert len(floats) >= 3
    for name in floats:
        for bad in ("nan", "inf", "-inf"):
            flag = f"--{name.replace('_', '-')}"
            monkeypatch.setattr(
                sys, "argv", [script, "--runs-dir", str(tmp_path), "--total-timesteps", "2", "--eval-freq", "0", flag, bad]
            )
            with pytest.raises(SystemExit) as exit_info:
                m.main()
            err = capsys.readouterr().err.strip().splitlines()
            assert exit_info.value.code == 2 and len(err) == 1 and flag in err[0] and "finite" in err[0], (flag, err)
    assert not os.listdir(tmp_path)


BAD_VALUES = {  # flag, value: refused with one line naming the flag, exit 2, before any work
    "all": [
        ("--seed", "-1"),
        ("--seed", str(2**32)),
        ("--exp-name", ""),
        ("--exp-name", "a/b"),
        ("--exp-name", ".."),
        ("--gamma", "1.5"),
        ("--action-repeat", "0"),
        ("--eval-workers", "0"),
    ],
    "sac": [("--policy-lr", "0"), ("--q-lr", "-3e-4"), ("--alpha", "-0.1"), ("--tau", "0")],
    "redq": [("--num-critics", "0"), ("--num-target-critics", "11"), ("--utd-ratio", "0")],
    "ppo": [
        ("--learning-rate", "0"),
        ("--clip-coef", "0"),
        ("--max-grad-norm", "-1"),
        ("--vf-coef", "-1"),
        ("--gae-lambda", "2"),
    ],
    "trpo": [("--target-kl", "0"), ("--cg-damping", "-1"), ("--line-search-shrink", "1")],
}


@pytest.mark.parametrize("script", ["sac", "redq", "ppo", "trpo"])
def test_bad_values_are_refused_naming_the_right_flag(script, monkeypatch, capsys, tmp_path):
    m = load_script(script)
    for flag, value in BAD_VALUES["all"] + BAD_VALUES[script]:
        # a value accepted by mistake would start training: keep that run tiny, so the test fails fast
        monkeypatch.setattr(
            sys, "argv", [script, "--runs-dir", str(tmp_path), "--total-timesteps", "2", "--eval-freq", "0", flag, value]
        )
        with pytest.raises(SystemExit) as exit_info:
            m.main()
        err = capsys.readouterr().err.strip().splitlines()
        assert exit_info.value.code == 2 and len(err) == 1 and err[0].startswith(f"error: {flag} "), (flag, err)
    assert not os.listdir(tmp_path)


@pytest.mark.slow
def test_a_copy_of_a_script_is_a_fork_that_runs_from_any_folder(tmp_path):
    """`cp sac.py my_sac.py` beside the package gives a script that runs as a file, from another folder, with the
    real asynchronous evaluator (its spawned workers reach the copy's actor class and test episode), and that
    names its runs after itself."""
    tree = tmp_path / "oprl_cleanrl"
    shutil.copytree(os.path.join(SCRIPTS_DIR, "benchmark"), tree / "benchmark", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(os.path.join(SCRIPTS_DIR, "sac.py"), tree / "my_sac.py")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    cmd = [sys.executable, str(tree / "my_sac.py"), "--no-cuda", "--env-id", "Hpr", "--total-timesteps", "400",
           "--learning-starts", "100", "--batch-size", "32", "--buffer-size", "1000", "--actor-hidden-sizes", "16",
           "--critic-hidden-sizes", "16", "--eval-freq", "200", "--eval-episodes", "2", "--eval-workers", "1"]  # fmt: skip
    result = subprocess.run(cmd, cwd=elsewhere, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    run_dir = single_run_dir(elsewhere / "runs")
    assert os.path.basename(run_dir).startswith("SafetyHopperVelocity-v1__my_sac__1__")
    _, summary = check_run_folder(run_dir, [200, 400], 400)
    assert summary["update_steps"] == 301  # learning from step 100 on: the fork trained ...
    assert read_json(run_dir, "config.json")["script"] == "my_sac.py"  # ... as itself
    assert "step 200: evaluating on 2 test episodes (in worker processes" in result.stdout  # the first evaluation, said


def readme_flag_table() -> dict:
    """docs/scripts.md's table of flags by family: {row label: [field names]}."""
    with open(os.path.join(os.path.dirname(SCRIPTS_DIR), "docs", "scripts.md")) as f:
        text = f.read()
    table = text[text.index("| scripts | flags |") :].split("\n\n")[0]
    rows = {}
    for line in table.splitlines()[2:]:
        label, flags = line.strip("|").split("|")
        names = re.findall(r"`--([a-z-]+)(?:/--no-[a-z-]+)?`", flags)  # (a flag's example value is no flag)
        rows[label.strip()] = [n.replace("-", "_") for n in names if " " not in n]
    return rows


def test_the_docs_list_each_familys_flags_truly():
    """Every flag docs/scripts.md lists for a family is a field of each of its scripts; every CommonArgs field is listed."""
    import dataclasses

    rows = readme_flag_table()
    common = {f.name for f in dataclasses.fields(H.CommonArgs)}
    assert set(rows["every script (`CommonArgs`)"]) == common
    families = {
        "every script, each with its own default": ALL_SCRIPTS,
        "off-policy: ddpg, td3, sac, tqc, redq, droq, sac_lag": OFF_POLICY_SCRIPTS,
        "on-policy: ppo, trpo, ppo_lag": [s for s in ALL_SCRIPTS if not is_off_policy(s)],
    }
    assert set(rows) == {"every script (`CommonArgs`)", *families}
    for label, scripts in families.items():
        for script in scripts:
            fields = {f.name for f in dataclasses.fields(load_script(script).Args)}
            assert set(rows[label]) <= fields, (label, script, set(rows[label]) - fields)
        if label.startswith("every script,"):  # declared by each script, not by CommonArgs: each sets its default
            assert not set(rows[label]) & common


@pytest.mark.slow
@pytest.mark.skipif(torch.cuda.is_available(), reason="a machine without a GPU")
def test_a_cpu_only_machine_runs_without_a_warning_unless_a_gpu_was_asked_for(tmp_path):
    """--cuda is the default, as in CleanRL: without a GPU the run says the CPU on its first line and warns of
    nothing; the warning is for a command line that names --cuda itself."""
    base = [sys.executable, os.path.join(SCRIPTS_DIR, "sac.py"), "--env-id", "Hpr", "--total-timesteps", "200",
            "--learning-starts", "100", "--batch-size", "32", "--eval-freq", "0", "--threads", "1",
            "--runs-dir", str(tmp_path)]  # fmt: skip
    for extra, warned in [([], False), (["--cuda"], True)]:
        result = subprocess.run(base + extra, capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stderr[-3000:]
        first = result.stdout.splitlines()[0]
        assert first.startswith("sac on SafetyHopperVelocity-v1, seed 1, 200 steps on the CPU (1 torch thread"), first
        assert ("warning: --cuda was given but no GPU is available" in result.stderr) == warned, result.stderr
        assert "warning" not in result.stderr.replace("warning: --cuda was given", "")


@pytest.mark.slow  # starts the real interpreter, three times
def test_a_script_forked_from_the_test_server_runs_as_python_runs_it(tmp_path):
    """Most tests run the scripts forked from a server that imported torch once (tests/script_process.py); the real
    interpreter gives the same: a refused argument's exit code and line, --help's text, and a short run's numbers."""
    for argv in (["--env-id", "Nowhere"], ["--help"]):
        forked, real = run_script("sac", *argv), run_script("sac", *argv, interpreter=True)
        assert (forked.returncode, forked.stdout, forked.stderr) == (real.returncode, real.stdout, real.stderr)
    assert forked.returncode == 0 and "--env-id" in forked.stdout
    folders = []
    for side in ("forked", "real"):
        runs = tmp_path / side
        argv = ["--env-id", "Hpr", "--total-timesteps", "120", "--learning-starts", "40", "--batch-size", "16"]
        argv += ["--eval-freq", "60", "--eval-episodes", "1", "--eval-mode", "inline", "--threads", "1"]
        result = run_script("sac", *argv, "--runs-dir", str(runs), interpreter=side == "real")
        assert result.returncode == 0, result.stderr
        folders.append(single_run_dir(runs))
    assert len(non_timing_columns(folders[0])) == 2
    assert non_timing_columns(folders[0]) == non_timing_columns(folders[1])


def field_docstrings(source: str) -> dict:
    """{field: docstring} of the command-line dataclasses a source defines, read from it as tyro reads them."""
    import ast

    docs = {}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ClassDef) and node.name in ("Args", "CommonArgs"):
            for field, doc in zip(node.body, node.body[1:]):
                if isinstance(field, ast.AnnAssign) and isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant):
                    docs[field.target.id] = doc.value.value
    return docs


def test_help_reads_a_multi_line_docstring_as_one_paragraph():
    """--help gives a field's docstring as one paragraph, as the source reads, not broken at its source lines
    (tyro keeps a line break before a line that starts with its indentation: benchmark/cli.py's
    join_docstring_lines). A terminal wide enough shows each paragraph on one line."""
    docs = field_docstrings(source_of("benchmark/args"))
    docs.update(field_docstrings(source_of("sac_lag")))  # sac_lag.py's own docstring of a field wins, as in --help
    # tyro keeps a break before a line that starts with something other than a letter ("0: their mean", a list)
    prose = {f: d for f, d in docs.items() if "\n" in d and all(line.strip()[:1].isalpha() for line in d.split("\n")[1:])}
    assert {"cost_critics", "fast_env"} <= set(prose), sorted(prose)
    cmd = [sys.executable, os.path.join(SCRIPTS_DIR, "sac_lag.py"), "--help"]
    result = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "COLUMNS": "2000"}, timeout=120)
    assert result.returncode == 0, result.stderr
    lines = [" ".join(line.strip("│ ").split()) for line in result.stdout.splitlines()]
    for field, doc in prose.items():
        paragraph = " ".join(doc.split())
        assert any(paragraph in line for line in lines), (field, paragraph)
