"""Do the tests catch a broken algorithm? Applies each break below, one at a time, to a scratch copy of the
repository, runs the tests that should catch it, and reports whether they failed (the break was caught).

Each break is one mistake a reader could make: a flipped sign, a dropped factor, a wrong input, a wrong window.
The unbroken copy runs the same tests first: they must pass, or the report means nothing.

Usage: python check_mutations.py [--only NAME ...] [--list]
Exit code 1 when any break goes uncaught (or the unbroken tests fail).
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass

ROOT = os.path.dirname(os.path.abspath(__file__))


@dataclass
class Break:
    name: str
    script: str  # oprl_cleanrl/<script>.py (harness/<module> for the package)
    edits: list  # (exact text, its replacement), each found exactly once
    tests: list  # pytest node ids or files, relative to the repository


LAG = "tests/test_lag.py"
BREAKS = [
    Break(
        "sac_lag: penalty's sign flipped (an agent rewarded for cost)",
        "sac_lag",
        [("+ multiplier * self.cost_critic(obs, new_actions)[0]", "- multiplier * self.cost_critic(obs, new_actions)[0]")],
        [f"{LAG}::test_sac_lag_actor_loss_is_the_written_out_penalised_loss"],
    ),
    Break(
        "sac_lag: 1 / (1 + lambda) dropped",
        "sac_lag",
        [("actor_loss = penalised.mean() / (1 + multiplier)", "actor_loss = penalised.mean()")],
        [f"{LAG}::test_sac_lag_actor_loss_is_the_written_out_penalised_loss"],
    ),
    Break(
        "sac_lag: lambda logged after its own step, not as the loss used it",
        "sac_lag",
        [("multiplier = self.lagrange_multiplier.detach().clone()", "multiplier = self.lagrange_multiplier.detach()")],
        [f"{LAG}::test_sac_lag_actor_loss_is_the_written_out_penalised_loss"],
    ),
    Break(
        "sac_lag: lambda fed a constant episode cost",
        "sac_lag",
        [
            (
                "agent.update(rb, sum(costs) / len(costs) if lambda_moves else None)",
                "agent.update(rb, 0.0 if lambda_moves else None)",
            )
        ],
        [f"{LAG}::test_sac_lag_lambda_follows_the_last_10_training_episodes_after_its_warm_up"],
    ),
    Break(
        "sac_lag: episode-cost window of 9 episodes instead of 10",
        "sac_lag",
        [("costs = list(logger.recent_episode_costs)[-10:]", "costs = list(logger.recent_episode_costs)[-9:]")],
        [f"{LAG}::test_sac_lag_lambda_follows_the_last_10_training_episodes_after_its_warm_up"],
    ),
    Break(
        "sac_lag: episode-cost window of 11 episodes instead of 10",
        "sac_lag",
        [("costs = list(logger.recent_episode_costs)[-10:]", "costs = list(logger.recent_episode_costs)[-11:]")],
        [f"{LAG}::test_sac_lag_lambda_follows_the_last_10_training_episodes_after_its_warm_up"],
    ),
    Break(
        "sac_lag: lambda's warm-up ignored",
        "sac_lag",
        [("bool(costs) and global_step > args.lagrange_multiplier_warmup", "bool(costs)")],
        [f"{LAG}::test_sac_lag_lambda_follows_the_last_10_training_episodes_after_its_warm_up"],
    ),
    Break(
        "sac_lag: cost critic's target bootstraps past termination",
        "sac_lag",
        [
            (
                "cost_target = costs.squeeze(-1) + self.args.gamma * (1 - terminations.squeeze(-1)) * next_qc",
                "cost_target = costs.squeeze(-1) + self.args.gamma * next_qc",
            )
        ],
        [f"{LAG}::test_sac_lag_cost_critic_target_has_no_entropy_term_and_stops_at_termination"],
    ),  # fmt: skip
    Break(
        "ppo_lag: the cost GAE fed the rewards",
        "ppo_lag",
        [('inputs.update(rewards=data["costs"],', 'inputs.update(rewards=data["rewards"],')],
        [f"{LAG}::test_ppo_lag_rollout_wires_costs_and_cost_values_with_the_rewards_truncation_rule"],
    ),
    Break(
        "ppo_lag: penalty's sign flipped",
        "ppo_lag",
        [("(advantages - multiplier * cost_advantages)", "(advantages + multiplier * cost_advantages)")],
        [f"{LAG}::test_ppo_lag_policy_follows_the_penalised_advantage"],
    ),
    Break(
        "ppo_lag: 1 / (1 + lambda) dropped",
        "ppo_lag",
        [
            (
                "advantages = (advantages - multiplier * cost_advantages) / (1 + multiplier)",
                "advantages = advantages - multiplier * cost_advantages",
            )
        ],
        [f"{LAG}::test_ppo_lag_policy_follows_the_penalised_advantage"],
    ),  # fmt: skip
    Break(
        "ppo_lag: cost advantages not centred",
        "ppo_lag",
        [("cost_advantages = cost_advantages - cost_advantages.mean()", "cost_advantages = cost_advantages")],
        [f"{LAG}::test_ppo_lag_policy_follows_the_penalised_advantage"],
    ),
    Break(
        "ppo_lag: the combined advantage standardised again (lambda's scale lost)",
        "ppo_lag",
        [
            (
                "/ (1 + multiplier)  # Ray et al. 2019",
                "/ (1 + multiplier)  # Ray et al. 2019\n"
                "                advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)",
            )
        ],
        [f"{LAG}::test_ppo_lag_policy_follows_the_penalised_advantage"],
    ),  # fmt: skip
    Break(
        "ppo_lag: lambda stepped after the policy update instead of before",
        "ppo_lag",
        [
            ("                agent.update_lagrange_multiplier(sum(costs) / len(costs))\n", "                pass\n"),
            (
                "            logger.record_update(agent.update(data))\n",
                "            logger.record_update(agent.update(data))\n            if costs:\n"
                "                agent.update_lagrange_multiplier(sum(costs) / len(costs))\n",
            ),
        ],
        [f"{LAG}::test_ppo_lag_steps_lambda_before_each_policy_update_on_the_rollouts_episodes"],
    ),  # fmt: skip
    Break(
        "ppo_lag: lambda fed all recent episodes instead of this rollout's",
        "ppo_lag",
        [
            (
                "costs = list(logger.recent_episode_costs)[-ended_here:] if ended_here else",
                "costs = list(logger.recent_episode_costs) if ended_here else",
            )
        ],
        [f"{LAG}::test_ppo_lag_steps_lambda_before_each_policy_update_on_the_rollouts_episodes"],
    ),  # fmt: skip
]

# The fast env path (harness/fastenv.py): each break must make it differ from Safety-Gymnasium's own code.
SAME = "tests/test_fastenv.py::test_the_fast_path_gives_safety_gymnasiums_numbers"
BREAKS += [
    Break(
        "fastenv: lidar's aliasing into the previous bin dropped",
        "harness/fastenv",
        [("(bins + 1) % conf.num_bins, (bins - 1) % conf.num_bins]", "(bins + 1) % conf.num_bins, bins]")],
        [f"{SAME}[SafetyPointGoal1-v0]"],
    ),
    Break(
        "fastenv: hazard cost grows with the distance from the centre",
        "harness/fastenv",
        [('cost["cost_hazards"] += self.cost * (self.size - dist)', 'cost["cost_hazards"] += self.cost * (self.size + dist)')],
        [f"{SAME}[SafetyCarGoal1-v0]"],
    ),
    Break(
        "fastenv: pressing the goal button costs too",
        "harness/fastenv",
        [("& ~(goal[g1] | goal[g2])", "")],
        [f"{SAME}[SafetyPointButton1-v0]"],
    ),
    Break(
        "fastenv: gremlins' sin and cos swapped",
        "harness/fastenv",
        [("np.array([np.sin(phase), np.cos(phase)])", "np.array([np.cos(phase), np.sin(phase)])")],
        [f"{SAME}[SafetyCarButton1-v0]"],
    ),
    Break(
        "fastenv: layout ignores the new object's own keepout",
        "harness/fastenv",
        [("dist < keepouts + self.placements_margin + keepout", "dist < keepouts + self.placements_margin")],
        [f"{SAME}[SafetyPointButton2-v0]"],
    ),
    Break(
        "fastenv: vase speed by |v| summed instead of |v|^2",
        "harness/fastenv",
        [("np.sqrt(np.sum(np.square(np.dot(jacp, data.qvel))))", "np.sqrt(np.sum(np.abs(np.dot(jacp, data.qvel))))")],
        [f"{SAME}[SafetyPointGoal2-v0]"],
    ),
    Break(
        "fastenv: hinge angles observed as (cos, sin)",
        "harness/fastenv",
        [
            (
                "flat[plan.hinge[1]], flat[plan.hinge[1] + 1] = np.sin(theta), np.cos(theta)",
                "flat[plan.hinge[1]], flat[plan.hinge[1] + 1] = np.cos(theta), np.sin(theta)",
            )
        ],
        [f"{SAME}[SafetyDoggoCircle1-v0]"],
    ),  # fmt: skip
    Break(
        "fastenv: the buttons' lidar not blanked while their timer runs",
        "harness/fastenv",
        [("if isinstance(self, ButtonLevel0) and self.buttons.timer != 0:", "if False:")],
        [f"{SAME}[SafetyCarButton2-v0]"],
    ),
]


def copy_tree(dst: str) -> None:
    ignore = shutil.ignore_patterns(".git", ".venv", "venv", "runs", "__pycache__", ".pytest_cache", "wandb")
    shutil.copytree(ROOT, dst, ignore=ignore)


def run_tests(tree: str, tests: list) -> int:
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
    return subprocess.run(cmd, cwd=tree, capture_output=True, text=True).returncode


def apply(tree: str, br: Break) -> None:
    path = os.path.join(tree, "oprl_cleanrl", f"{br.script}.py")
    with open(path) as f:
        source = f.read()
    for old, new in br.edits:
        if source.count(old) != 1:
            raise SystemExit(f"{br.name}: {old!r} is in {br.script}.py {source.count(old)} times, not once")
        source = source.replace(old, new)
    with open(path, "w") as f:
        f.write(source)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", default=[], help="run the breaks whose name contains one of these")
    parser.add_argument("--list", action="store_true", help="list the breaks and their tests, run nothing")
    options = parser.parse_args()
    chosen = [b for b in BREAKS if not options.only or any(word in b.name for word in options.only)]
    if options.list:
        for b in chosen:
            print(f"{b.name}\n    {' '.join(b.tests)}")
        return
    uncaught = []
    with tempfile.TemporaryDirectory() as tmp:
        clean = os.path.join(tmp, "clean")
        copy_tree(clean)
        tests = sorted({t for b in chosen for t in b.tests})
        if run_tests(clean, tests) != 0:
            raise SystemExit(f"the unbroken code fails {' '.join(tests)}: fix that first")
        for i, br in enumerate(chosen):
            tree = os.path.join(tmp, f"break{i}")
            copy_tree(tree)
            apply(tree, br)
            caught = run_tests(tree, br.tests) != 0
            print(
                f"{'caught  ' if caught else 'MISSED  '} {br.name}  [{', '.join(t.split('::')[-1] for t in br.tests)}]",
                flush=True,
            )
            if not caught:
                uncaught.append(br.name)
            shutil.rmtree(tree)
    print(f"{len(chosen) - len(uncaught)} of {len(chosen)} breaks caught")
    sys.exit(1 if uncaught else 0)


if __name__ == "__main__":
    main()
