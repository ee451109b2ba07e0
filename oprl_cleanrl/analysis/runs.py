"""Reading run folders: the runs a report is made from, grouped by setting; the lists and rules the report shares."""

from __future__ import annotations

import io
import json
import os
import sys
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pandas as pd

from benchmark.catalog import ALGORITHMS as ALGO_NAMES  # the lists, written once
from benchmark.catalog import ENVS, PAPER_STEPS
from benchmark.runfolder import EVAL_HEADER, NOT_SETTINGS, result_fields  # the run-folder contract the scripts write
from benchmark.stacks import stack_of

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the repository

ALGO_ORDER = list(ALGO_NAMES)
PAPER_TABLE = os.path.join(ROOT, "results", "reference", "paper_table1.csv")
RANDOM_TABLE = os.path.join(ROOT, "results", "reference", "random_policy.csv")
PAPER_SCALE = {"total_timesteps": 1_000_000, "eval_freq": 2000, "eval_episodes": 10, "seeds": 10, "ablation_seeds": 4}
RETURN_THRESHOLD = 5.0  # the paper highlights J^C and J^CR only among algorithms with J^R above this
LAST_EVALS = 10  # Table values: mean over the last 10 evaluations (the paper's appendix), at most the later half
PIVOTS = (0.1, 0.5, 1.0)  # on/off comparison: the paper's 10%, 50% and 100% of the smallest final return
WINDOW_RULE = (
    f"its last {LAST_EVALS} evaluations, and at most the later half of them (a short run's last {LAST_EVALS} would "
    "reach back into its random warm-up)"
)


def paper_steps(script: str) -> int:
    """The paper's budget of env steps for a script: 1M, 100k for REDQ and DroQ."""
    return PAPER_STEPS.get(script, PAPER_SCALE["total_timesteps"])


ENV_CODE = {full: code for code, full, _ in ENVS}
ENV_FAMILY = {full: family for _, full, family in ENVS}
ENV_RANK = {full: i for i, (_, full, _) in enumerate(ENVS)}


# ----- Loading run folders -----
# Fields that do not change what a run computes: benchmark/resume.py's rule, the one benchmark.sh resumes by.
# Runs of one experiment must agree on every other field but the seed.
NOT_SETTINGS_OR_SEED = NOT_SETTINGS | {"seed"}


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
        fields = result_fields(self.config.get("args", {}), self.script)  # with the fields its script added later
        return {k: v for k, v in fields.items() if k != "seed"}

    @property
    def stack(self) -> str:
        """The simulation stack it ran on (config.json's package versions): another MuJoCo is other physics."""
        return stack_of(self.config.get("packages", {}))

    def window(self, upto: int | None = None) -> pd.DataFrame:
        """The evaluations J^R and J^C average (WINDOW_RULE): at the paper's scale (an evaluation every 2,000 of
        1,000,000 steps) the last 10, at steps 982,000-1,000,000; in a 30,000-step run evaluated every 3,000,
        the later 5 of its 10, at steps 18,000-30,000. Counted in evaluations, not steps, so that a run whose
        evaluations land a step late (--action-repeat) gets the same window. upto: the window of the evaluations
        at or before that step (the constrained forks' report compares runs at the last step both reached)."""
        evals = self.evals if upto is None else self.evals[self.evals["global_step"] <= upto]
        return evals.tail(min(LAST_EVALS, (len(evals) + 1) // 2))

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
    header = lines[0].split(",") if lines else []
    if header[: len(EVAL_HEADER)] != EVAL_HEADER:  # a script may add columns after the common ones (sac_lag's lambda)
        return "eval.csv has an unexpected header"
    if len(lines) == 1:
        return "eval.csv has no evaluations"
    for i, line in enumerate(lines[1:], start=2):
        if line.count(",") != len(header) - 1:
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


def mixed_stacks(runs) -> str:
    """Why these runs cannot make one report: two of them were made on different simulation stacks (a report's
    cells, aggregates and comparisons would set two physics side by side); '' where all share one."""
    first = {}
    for r in runs:
        first.setdefault(r.stack, r.path)
    if len(first) > 1:
        (a, path_a), (b, path_b) = sorted(first.items())[:2]
        return (
            f"runs of two simulation stacks: {path_a} ({a}) and {path_b} ({b}); another MuJoCo or NumPy is other "
            "physics: report each stack's runs from a folder of its own"
        )
    return ""


def provenance_path(table: str) -> str:
    """Where a random-policy table records how it was made (its stack, CPU and SIMD set): beside it, .json."""
    return table[: -len(".csv")] + ".json" if table.endswith(".csv") else table + ".json"


def stack_of_table(table: str) -> str | None:
    """The simulation stack a random-policy table was made on, from its .json (None where it records none)."""
    try:
        with open(provenance_path(table)) as f:
            return json.load(f).get("stack")
    except (OSError, ValueError, AttributeError):
        return None


def random_table_of(stack: str) -> str | None:
    """The committed random-policy table made on `stack` (results/reference/, one per stack), or None."""
    reference = os.path.dirname(RANDOM_TABLE)
    candidates = [RANDOM_TABLE] + sorted(
        os.path.join(reference, d, "random_policy.csv")
        for d in os.listdir(reference)
        if os.path.isfile(os.path.join(reference, d, "random_policy.csv"))
    )
    return next((t for t in candidates if stack_of_table(t) == stack), None)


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


def first_update_step(run) -> int:
    """The environment step of a run's first gradient update (from its recorded arguments): an evaluation before
    it tests the untrained policy (an off-policy script's random warm-up, an on-policy script's first rollout)."""
    args = run.config.get("args", {})
    repeat = int(args.get("action_repeat", 1) or 1)
    if "learning_starts" in args:
        first_batch = int(args.get("batch_size", 0)) * repeat
        return first_batch if args.get("update_during_warmup") else max(int(args["learning_starts"]), first_batch)
    return int(args.get("num_steps", 0)) * repeat  # on-policy: after the first rollout


# ----- Seeds side by side: the one rule for "the ranges separate" (onoff_claims.md, ablation_claims.md) -----
class Seed(NamedTuple):
    """One seed's value at a point of a comparison. censored: the run ended before it got there, so the value is a
    bound: its cost at least that much, its steps more than it ran."""

    value: float
    censored: bool = False


def separate(ours: list, theirs: list) -> str:
    """Do two sets of seeds separate? "below" where every seed of ours is below every seed of theirs, "above" where
    every one is above, else "overlap"; a censored seed counts as the bound it is (at least its value): "below"
    needs all of ours uncensored (a bound of theirs only raises it), "above" all of theirs. "both 0" where every
    seed of both is an uncensored 0 (nothing paid before the point: nothing to rank); "no runs" where a side has
    none. With few seeds a difference of means alone says little: this rule asks for the whole ranges apart."""
    if not ours or not theirs:
        return "no runs"
    if all(s.value == 0 and not s.censored for s in [*ours, *theirs]):
        return "both 0"
    if not any(s.censored for s in ours) and max(s.value for s in ours) < min(s.value for s in theirs):
        return "below"
    if not any(s.censored for s in theirs) and min(s.value for s in ours) > max(s.value for s in theirs):
        return "above"
    return "overlap"
