"""The project's two lists, written once: the 30 benchmark environments and the algorithms (scripts). Everything else
reads them from here: the scripts' env ids (benchmark/envs.py), the results tool, benchmark.sh (which runs this file:
`python oprl_cleanrl/benchmark/catalog.py` prints both lists, a line each), the speed and mutation tools and the tests.
Standard library only."""

from __future__ import annotations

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


if __name__ == "__main__":  # for benchmark.sh
    for code, full, _family in ENVS:
        print("env", code, full)
    print("algos", *ALGORITHMS)
