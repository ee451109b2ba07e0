"""The project's two lists, written once: the 30 benchmark environments and the algorithms (scripts). Everything else
reads them from here: the scripts' env ids (benchmark/envs.py), the results tool, benchmark.sh (which runs this file:
`python oprl_cleanrl/benchmark/catalog.py` prints both lists, a line each), the speed and mutation tools and the tests.
Also the one way to import a script file as a module (load_script). Standard library only."""

from __future__ import annotations

import importlib.util
import os
import sys

SCRIPTS_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # oprl_cleanrl/

# (paper code, full id, family), in the paper's row order: navigation by level, robot and task, then velocity
ENVS = [
    (f"{robot[0]}{task[0]}{level}", f"Safety{robot}{task}{level}-v0", "navigation")
    for level in (1, 2)
    for robot in ("Point", "Car", "Doggo")
    for task in ("Goal", "Button", "Push", "Circle")
]
ENVS += [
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

# script -> the name tables and figures give it, in the order they list them
ALGORITHMS = {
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
OFF_POLICY = ("ddpg", "td3", "sac", "tqc", "redq", "droq")  # the paper's Table 1 ranks these
ON_POLICY = ("ppo", "trpo")  # the paper's on-policy baselines
FORKS = {"sac_lag": "sac", "ppo_lag": "ppo"}  # the constrained forks and the script each forks
PAPER_STEPS = {"redq": 100_000, "droq": 100_000}  # the paper's budget where it is not 1M steps (its section 3.2)


def load_script(path: str, module_name: str = ""):
    """Import the script file at `path` (an algorithm's, or a fork of one elsewhere) as a module, named
    `module_name` or else script_<file name>. Importing a script has no side effects: its work starts in main()."""
    module_name = module_name or f"script_{os.path.splitext(os.path.basename(path))[0]}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module  # dataclasses with postponed annotations look their module up there
    spec.loader.exec_module(module)
    return module


if __name__ == "__main__":  # for benchmark.sh
    for code, full, _family in ENVS:
        print("env", code, full)
    print("algos", *ALGORITHMS)
