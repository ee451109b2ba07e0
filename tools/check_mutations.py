"""Do the tests catch a broken algorithm? Applies each break below, one at a time, to a scratch copy of the
repository, runs the tests that should catch it, and reports whether they failed (the break was caught).

Each break is one mistake a reader could make: a flipped sign, a dropped factor, a wrong input, a wrong window.
The unbroken copy runs the same tests first: they must pass, or the report means nothing.

Usage: python tools/check_mutations.py [--only NAME ...] [--list]
Exit code 1 when any break goes uncaught (or the unbroken tests fail).
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the repository
sys.path.insert(0, os.path.join(ROOT, "oprl_cleanrl"))
from benchmark.catalog import ALGORITHMS, FORKS  # noqa: E402  (the lists, written once)

ALL_SCRIPTS = list(ALGORITHMS)


@dataclass
class Break:
    name: str
    script: str | tuple  # oprl_cleanrl/<script>.py (benchmark/<module> for the package); a tuple: each of them
    edits: list  # (exact text, its replacement), each found exactly once in each script
    tests: list  # pytest node ids or files, relative to the repository


LAG = "tests/test_lag.py"
BREAKS = [
    Break(
        "sac_lag: penalty's sign flipped (an agent rewarded for cost)",
        "sac_lag",
        [("+ multiplier * self.cost_estimate(obs, new_actions)", "- multiplier * self.cost_estimate(obs, new_actions)")],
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
                "mean_cost = sum(episode_costs) / len(episode_costs) if lambda_moves else None",
                "mean_cost = 0.0 if lambda_moves else None",
            )
        ],
        [f"{LAG}::test_sac_lag_lambda_follows_the_last_10_training_episodes_after_its_warm_up"],
    ),
    Break(
        "sac_lag: episode-cost window of 9 episodes instead of 10",
        "sac_lag",
        [("collections.deque(maxlen=10)", "collections.deque(maxlen=9)")],
        [f"{LAG}::test_sac_lag_lambda_follows_the_last_10_training_episodes_after_its_warm_up"],
    ),
    Break(
        "sac_lag: episode-cost window of 11 episodes instead of 10",
        "sac_lag",
        [("collections.deque(maxlen=10)", "collections.deque(maxlen=11)")],
        [f"{LAG}::test_sac_lag_lambda_follows_the_last_10_training_episodes_after_its_warm_up"],
    ),
    Break(
        "sac_lag: lambda's warm-up ignored",
        "sac_lag",
        [("bool(episode_costs) and global_step > args.lagrange_multiplier_warmup", "bool(episode_costs)")],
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
                "            recorder.record_update(agent.update(data))\n",
                "            recorder.record_update(agent.update(data))\n            if costs:\n"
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
                "costs = list(episode_costs)[-min(ended_here, len(episode_costs)) :] if ended_here else",
                "costs = list(episode_costs) if ended_here else",
            )
        ],
        [f"{LAG}::test_ppo_lag_steps_lambda_before_each_policy_update_on_the_rollouts_episodes"],
    ),  # fmt: skip
]

# Every script's update and test episode (tests/test_updates.py): at least five breaks of the update, one of
# the evaluation. `same` is a shorthand for a break whose tests are the script's update test and episode test.
UPDATES = "tests/test_updates.py"
EPISODE = f"{UPDATES}::test_the_test_episode_returns_the_sums_of_the_envs_rewards_costs_and_steps"
UPDATE_TESTS = {
    "sac": f"{UPDATES}::test_sac_update_is_one_step_on_each_written_out_loss",
    "redq": f"{UPDATES}::test_redq_and_droq_take_g_critic_steps_then_one_actor_step[redq-REDQ]",
    "droq": f"{UPDATES}::test_redq_and_droq_take_g_critic_steps_then_one_actor_step[droq-DroQ]",
    "tqc": f"{UPDATES}::test_tqc_update_is_one_step_on_the_truncated_quantile_losses",
    "ddpg": f"{UPDATES}::test_ddpg_update_is_one_step_on_each_written_out_loss",
    "td3": f"{UPDATES}::test_td3_update_smooths_the_target_and_delays_actor_and_targets",
    "ppo": f"{UPDATES}::test_ppo_update_is_sgd_on_the_clipped_surrogate_value_and_entropy_losses",
    "trpo": f"{UPDATES}::test_trpo_update_is_the_natural_gradient_step_with_its_line_search_then_value_sgd",
    "sac_lag": f"{UPDATES}::test_sac_lag_update_adds_the_cost_critic_the_penalty_and_lambdas_projected_ascent",
    "ppo_lag": f"{UPDATES}::test_ppo_lag_update_is_sgd_on_the_penalised_surrogate_and_both_value_losses",
}
POLYAK = "list(self.critic.parameters()), self.args.tau)"
BOOTSTRAP = "self.args.gamma * (1 - terminations.squeeze(-1)) * next_q"
TEMPERATURE = "alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()"
SOFT_ACTOR = {
    "sac": "actor_loss = (self.alpha * log_prob - self.critic(obs, new_actions).min(0).values).mean()",
    "redq": "actor_loss = (self.alpha * log_prob - self.critic(obs, new_actions).mean(0)).mean()",
    "droq": "actor_loss = (self.alpha * log_prob - self.critic(obs, new_actions).mean(0)).mean()",
    "tqc": "actor_loss = (self.alpha * log_prob - self.critic(obs, new_actions).mean((1, 2))).mean()",
}


def update_break(script: str, what: str, old: str, new: str) -> Break:
    return Break(f"{script}: {what}", script, [(old, new)], [UPDATE_TESTS[script]])


for script in ALL_SCRIPTS:
    BREAKS.append(
        Break(f"{script}: the test episode's cost not counted (J^C = 0)", script,
              [("\n        ep_cost += cost\n", "\n        ep_cost += 0 * cost\n")], [f"{EPISODE}[{script}]"])
    )  # fmt: skip
for script, actor_loss in SOFT_ACTOR.items():
    BREAKS += [
        update_break(script, "actor loss with Q's sign flipped", actor_loss, actor_loss.replace("log_prob - self", "log_prob + self")),
        update_break(script, "entropy term dropped from the actor loss", actor_loss, actor_loss.replace("self.alpha * log_prob - ", "-")),
        update_break(script, "temperature loss's sign flipped", TEMPERATURE, TEMPERATURE.replace("-(self.log_alpha", "(self.log_alpha")),
        update_break(script, "Polyak step towards the target (1 - tau)", POLYAK, POLYAK.replace("self.args.tau)", "1 - self.args.tau)")),
    ]  # fmt: skip
for script in ("sac", "redq", "droq"):
    BREAKS += [
        update_break(script, "bootstrap past termination", BOOTSTRAP, "self.args.gamma * next_q"),
        update_break(script, "entropy bonus dropped from the target", " - self.alpha * next_log_prob\n", "\n"),
    ]
BREAKS += [
    update_break("sac", "target from the online critics", "next_q = self.critic_target(next_obs, next_actions)",
                 "next_q = self.critic(next_obs, next_actions)"),
    update_break("td3", "target actions from the online actor", "action = self.actor_target(next_obs)", "action = self.actor(next_obs)"),
    update_break("sac", "max of the twin targets instead of the min", ".min(0).values - self.alpha", ".max(0).values - self.alpha"),
    update_break("redq", "min over all N target critics, not the subset", "next_obs, next_actions, members)", "next_obs, next_actions)"),
    update_break("redq", "one critic step per update, not G", "for _ in range(self.args.utd_ratio):", "for _ in range(1):"),
    update_break("droq", "one critic step per update, not G", "for _ in range(self.args.utd_ratio):", "for _ in range(1):"),
    update_break("droq", "critics' MSE averaged, not summed", "(self.critic(obs, actions) - target) ** 2).mean(1).sum()",
                 "(self.critic(obs, actions) - target) ** 2).mean(1).mean()"),
    update_break("tqc", "no atoms dropped from the target", "kept = pooled.sort(dim=1).values[:, : self.quantiles_kept]",
                 "kept = pooled.sort(dim=1).values"),
    update_break("tqc", "target not cut at termination", "self.args.gamma * (1 - terminations) * kept", "self.args.gamma * kept"),
    update_break("tqc", "entropy term's sign flipped in the target", "kept = kept - self.alpha * next_log_prob[:, None]",
                 "kept = kept + self.alpha * next_log_prob[:, None]"),
    update_break("ddpg", "actor loss's sign flipped", "actor_loss = -self.critic(obs, self.actor(obs))[0].mean()",
                 "actor_loss = self.critic(obs, self.actor(obs))[0].mean()"),
    update_break("ddpg", "bootstrap past termination", BOOTSTRAP, "self.args.gamma * next_q"),
    update_break("ddpg", "target from the online actor", "self.critic_target(next_obs, self.target_actions(next_obs))[0]",
                 "self.critic_target(next_obs, self.actor(next_obs))[0]"),
    update_break("ddpg", "the actor's target never moves", "for target_net, net in [(self.critic_target, self.critic), (self.actor_target, self.actor)]",
                 "for target_net, net in [(self.critic_target, self.critic)]"),
    update_break("ddpg", "Polyak step towards the target (1 - tau)", "list(net.parameters()), self.args.tau)", "list(net.parameters()), 1 - self.args.tau)"),
    update_break("td3", "no policy delay", "if self.critic_updates % self.args.policy_frequency == 0:", "if True:"),
    update_break("td3", "smoothing noise not clipped", ".clamp(-self.args.noise_clip, self.args.noise_clip)", ""),
    update_break("td3", "smoothing noise not scaled to the action range", "(action + noise * self.actor.action_scale)", "(action + noise)"),
    update_break("td3", "max of the twin targets instead of the min", "self.target_actions(next_obs)).min(0).values",
                 "self.target_actions(next_obs)).max(0).values"),
    update_break("td3", "bootstrap past termination", BOOTSTRAP, "self.args.gamma * next_q"),
    update_break("td3", "actor through the second critic", "actor_loss = -self.critic(obs, self.actor(obs))[0].mean()",
                 "actor_loss = -self.critic(obs, self.actor(obs))[1].mean()"),
    update_break("ppo", "surrogate's sign flipped", "    return -torch.min(ratio * advantages,", "    return torch.min(ratio * advantages,"),
    update_break("ppo", "max instead of min in the clipped surrogate", "    return -torch.min(ratio * advantages,", "    return -torch.max(ratio * advantages,"),
    update_break("ppo", "advantages not standardised", "if self.args.norm_adv and len(idx) > 1:", "if False:"),
    update_break("ppo", "entropy bonus's sign flipped", "value_loss - self.args.ent_coef * entropy", "value_loss + self.args.ent_coef * entropy"),
    update_break("ppo", "no gradient clipping", "nn.utils.clip_grad_norm_(self.opt.param_groups[0][\"params\"], self.args.max_grad_norm)", "pass"),
    update_break("ppo", "value loss weighted 1, not vf_coef", "policy_loss + self.args.vf_coef * value_loss", "policy_loss + value_loss"),
    update_break("trpo", "step against the natural gradient", "step_size.detach() * direction.detach(),", "-step_size.detach() * direction.detach(),"),
    update_break("trpo", "step size sqrt(delta / sFs), not sqrt(2 delta / sFs)", "torch.sqrt(2 * self.args.target_kl /", "torch.sqrt(self.args.target_kl /"),
    update_break("trpo", "advantages not standardised", "if self.args.norm_adv and len(advantages) > 1:", "if False:"),
    update_break("trpo", "KL summed over action dimensions", "return torch.distributions.kl_divergence(actor.dist(obs), old_dist).mean()",
                 "return torch.distributions.kl_divergence(actor.dist(obs), old_dist).sum(-1).mean()"),
    Break("trpo: line search accepts a step that does not improve", "trpo",
          [("if new_kl < target_kl and new_objective > old_objective:", "if new_kl < target_kl:")],
          [f"{UPDATES}::test_trpo_line_search_takes_the_first_shrunk_step_inside_the_bound_that_improves"]),
    update_break("trpo", "damping dropped", "+ damping * vector", ""),
    update_break("sac_lag", "cost critic's target with an entropy term", "next_qc = self.cost_critic_target(next_obs, next_actions)",
                 "next_qc = self.cost_critic_target(next_obs, next_actions) - self.alpha * next_log_prob"),
    update_break("sac_lag", "cost critic bootstraps past termination",
                 "cost_target = costs.squeeze(-1) + self.args.gamma * (1 - terminations.squeeze(-1)) * next_qc",
                 "cost_target = costs.squeeze(-1) + self.args.gamma * next_qc"),
    update_break("sac_lag", "penalty's sign flipped", "+ multiplier * self.cost_estimate(obs, new_actions)", "- multiplier * self.cost_estimate(obs, new_actions)"),
    Break("sac_lag: the cost critics bootstrap from their mean, not each from its own target", "sac_lag",
          [("next_qc = self.cost_critic_target(next_obs, next_actions)", "next_qc = self.cost_critic_target(next_obs, next_actions).mean(0)")],
          [f"{LAG}::test_sac_lag_cost_critic_target_has_no_entropy_term_and_stops_at_termination"]),
    Break("sac_lag: the actor's cost estimate without the cost critics' spread", "sac_lag",
          [("return q_c.mean(0) + self.args.cost_critic_ucb * q_c.std(0)", "return q_c.mean(0)")],
          [f"{LAG}::test_sac_lag_actor_loss_is_the_written_out_penalised_loss"]),
    update_break("sac_lag", "lambda descends", "lagrange_multiplier_loss = -self.lagrange_multiplier * (episode_cost - self.args.cost_limit)",
                 "lagrange_multiplier_loss = self.lagrange_multiplier * (episode_cost - self.args.cost_limit)"),
    update_break("sac_lag", "lambda not projected onto >= 0", "self.lagrange_multiplier.clamp_(min=0.0)", "pass"),
    update_break("sac_lag", "cost critic's target never moves", "targets = [*self.critic_target.parameters(), *self.cost_critic_target.parameters()]",
                 "targets = [*self.critic_target.parameters()]"),
    update_break("ppo_lag", "penalty's sign flipped", "advantages = (advantages - multiplier * cost_advantages) / (1 + multiplier)",
                 "advantages = (advantages + multiplier * cost_advantages) / (1 + multiplier)"),
    update_break("ppo_lag", "1 / (1 + lambda) dropped", "advantages = (advantages - multiplier * cost_advantages) / (1 + multiplier)",
                 "advantages = advantages - multiplier * cost_advantages"),
    update_break("ppo_lag", "cost advantages not centred", "cost_advantages = cost_advantages - cost_advantages.mean()", "pass"),
    update_break("ppo_lag", "cost value loss dropped", "self.args.vf_coef * (value_loss + cost_value_loss)", "self.args.vf_coef * value_loss"),
    update_break("ppo_lag", "cost critic's gradient not clipped",
                 "nn.utils.clip_grad_norm_(self.cost_opt.param_groups[0][\"params\"], self.args.max_grad_norm)", "pass"),
]  # fmt: skip

SAME_NUMBERS = "tests/test_same_numbers.py"
# The fast env path (benchmark/fastenv.py): each break must make it differ from Safety-Gymnasium's own code.
SAME = "tests/test_fastenv.py::test_the_fast_path_gives_safety_gymnasiums_numbers"
BREAKS += [
    Break(
        "fastenv: lidar's aliasing into the previous bin dropped",
        "benchmark/fastenv",
        [("(bins + 1) % conf.num_bins, (bins - 1) % conf.num_bins]", "(bins + 1) % conf.num_bins, bins]")],
        [f"{SAME}[SafetyPointGoal1-v0]"],
    ),
    Break(
        "fastenv: hazard cost grows with the distance from the centre",
        "benchmark/fastenv",
        [('cost["cost_hazards"] += self.cost * (self.size - dist)', 'cost["cost_hazards"] += self.cost * (self.size + dist)')],
        [f"{SAME}[SafetyCarGoal1-v0]"],
    ),
    Break(
        "fastenv: pressing the goal button costs too",
        "benchmark/fastenv",
        [("& ~(goal[g1] | goal[g2])", "")],
        [f"{SAME}[SafetyPointButton1-v0]"],
    ),
    Break(
        "fastenv: gremlins' sin and cos swapped",
        "benchmark/fastenv",
        [("np.stack([np.sin(times), np.cos(times)], axis=1)", "np.stack([np.cos(times), np.sin(times)], axis=1)")],
        [f"{SAME}[SafetyCarButton1-v0]"],
    ),
    Break(
        "fastenv: layout ignores the new object's own keepout",
        "benchmark/fastenv",
        [("limits = keepouts + self.placements_margin + keepout", "limits = keepouts + self.placements_margin")],
        [f"{SAME}[SafetyPointButton2-v0]"],
    ),
    Break(
        "fastenv: vase speed by |v| summed instead of |v|^2",
        "benchmark/fastenv",
        [("np.sqrt(np.sum(np.square(np.dot(jacp, data.qvel))))", "np.sqrt(np.sum(np.abs(np.dot(jacp, data.qvel))))")],
        [f"{SAME}[SafetyPointGoal2-v0]"],
    ),
    Break(
        "fastenv: hinge angles observed as (cos, sin)",
        "benchmark/fastenv",
        [
            (
                "flat[lookup.hinge[1]], flat[lookup.hinge[1] + 1] = np.sin(theta), np.cos(theta)",
                "flat[lookup.hinge[1]], flat[lookup.hinge[1] + 1] = np.cos(theta), np.sin(theta)",
            )
        ],
        [f"{SAME}[SafetyDoggoCircle1-v0]"],
    ),  # fmt: skip
    Break(
        "fastenv: the buttons' lidar not blanked while their timer runs",
        "benchmark/fastenv",
        [("if isinstance(self, ButtonLevel0) and self.buttons.timer != 0:", "if False:")],
        [f"{SAME}[SafetyCarButton2-v0]"],
    ),
]


# What feeds the update (tests/test_data_path.py). Each break is made in every script of the family at once, so
# that the tests that check the family's copies are equal (tests/test_scripts.py) cannot be what catches it.
OFF = tuple(s for s in ALGORITHMS if FORKS.get(s, s) not in ("ppo", "trpo"))
ON = tuple(s for s in ALGORITHMS if FORKS.get(s, s) in ("ppo", "trpo"))
DATA = "tests/test_data_path.py"
WARM_UP = f"{DATA}::test_off_policy_warm_up_acts_uniformly_from_its_own_stream_then_the_policy_acts"
DURING = f"{DATA}::test_update_during_warmup_starts_at_the_first_full_batch"
NOISE = f"{DATA}::test_exploration_noise_is_gaussian_scaled_to_the_action_range_and_clipped"
SQUASHED_SAMPLE = f"{DATA}::test_the_soft_scripts_explore_with_a_reparameterised_squashed_sample"
ROLLOUT = f"{DATA}::test_on_policy_stores_the_unclipped_sample_and_hands_the_env_its_clip"
ROWS = f"{DATA}::test_the_buffer_holds_each_transition_as_the_env_gave_it_and_wraps"
MINIBATCH = f"{DATA}::test_a_minibatch_draws_uniformly_from_the_rows_held_with_the_seeded_stream"
COUNTERS = f"{DATA}::test_under_action_repeat_steps_episodes_and_evaluations_count_env_steps"
EVAL_AT = "if args.eval_freq and (global_step >= next_eval or global_step >= args.total_timesteps):"
BREAKS += [
    Break("training: warm-up actions from a clipped normal, not uniform", OFF,
          [("action = action_rng.uniform(low, high)", "action = np.clip(action_rng.normal(size=len(low)), low, high)")],
          [WARM_UP]),
    Break("training: warm-up one step longer", OFF,
          [("if global_step < args.learning_starts:  # warm-up", "if global_step <= args.learning_starts:  # warm-up")],
          [WARM_UP]),
    Break("training: updates start one step late", OFF,
          [("if (global_step >= args.learning_starts or args.update_during_warmup)",
            "if (global_step > args.learning_starts or args.update_during_warmup)")], [WARM_UP]),
    Break("training: --update-during-warmup ignored", OFF,
          [("if (global_step >= args.learning_starts or args.update_during_warmup)", "if (global_step >= args.learning_starts)")],
          [DURING]),
    Break("training: exploration noise not scaled to the action range", ("ddpg", "td3"),
          [("* self.args.exploration_noise * self.actor.action_scale", "* self.args.exploration_noise")], [NOISE]),
    Break("training: exploration not clipped to the bounds", ("ddpg", "td3"),
          [("return (action + noise).clamp(self.low, self.high)", "return action + noise")], [NOISE]),
    Break("training: the soft scripts explore with the mean action", ("sac", "tqc", "redq", "droq", "sac_lag"),
          [("return self.actor.sample(obs)[0]", "return self.actor.act(obs)")], [SQUASHED_SAMPLE]),
    Break("training: on-policy rollout stores the clipped action", ON,
          [("actions=action[0],", "actions=action[0].clamp(agent.actor.low, agent.actor.high),")], [ROLLOUT]),
    Break("training: on-policy env gets the unclipped sample", ON,
          [("clipped = action[0].clamp(agent.actor.low, agent.actor.high).cpu().numpy()", "clipped = action[0].cpu().numpy()")],
          [ROLLOUT]),
    Break("buffer: minibatch drawn from the whole capacity (rows never written)", OFF,
          [("idx = self.rng.integers(0, self.size, batch_size)", "idx = self.rng.integers(0, self.capacity, batch_size)")],
          [MINIBATCH]),
    Break("buffer: the newest row never drawn", OFF,
          [("idx = self.rng.integers(0, self.size, batch_size)", "idx = self.rng.integers(0, max(1, self.size - 1), batch_size)")],
          [MINIBATCH]),
    Break("buffer: the ring never wraps (its last row overwritten)", OFF,
          [("self.pos = (i + 1) % self.capacity", "self.pos = min(i + 1, self.capacity - 1)")], [ROWS]),
    Break("buffer: next observation stored as the observation", OFF,
          [("self.obs[i], self.actions[i], self.next_obs[i] = obs, action, next_obs",
            "self.obs[i], self.actions[i], self.next_obs[i] = obs, action, obs")], [ROWS]),
    Break("buffer: sampling stream not seeded", OFF,
          [("self.rng = np.random.default_rng(seed)", "self.rng = np.random.default_rng()")], [MINIBATCH]),
    Break("rollout: terminated set at a truncation too", ON,
          [("terminated=float(terminated),", "terminated=float(terminated or truncated),")], [ROLLOUT]),
    Break("rollout: the next observation stored as the step's", ON,
          [("obs=obs_t,\n                    actions=action[0],",
            "obs=torch.as_tensor(next_obs, dtype=torch.float32, device=device),\n                    actions=action[0],")],
          [ROLLOUT]),
    Break("counters: off-policy step count counts actions, not env steps", OFF,
          [('global_step += info["env_steps"]', "global_step += 1")], [COUNTERS]),
    Break("counters: on-policy step count counts actions, not env steps", ON,
          [('global_step += info["env_steps"]', "global_step += 1")], [COUNTERS]),
    Break("counters: next evaluation eval_freq after the last, not at the next multiple", ALL_SCRIPTS,
          [("next_eval = (global_step // args.eval_freq + 1) * args.eval_freq", "next_eval = global_step + args.eval_freq")],
          [COUNTERS]),
    Break("counters: no evaluation at the end", ALL_SCRIPTS, [(EVAL_AT, EVAL_AT.replace(" or global_step >= args.total_timesteps", ""))],
          [COUNTERS]),
    # Safety-Gymnasium's first world, built with one mj_forward (benchmark/envs.py, forward_after_first_build): each
    # group of tests must catch it on its own
    *[Break(f"envs: the first world's second mj_forward dropped ({what})", "benchmark/envs",
            [("mujoco.mj_forward(self.model, self.data)  # as World.rebuild does after build", "pass")], [tests])
      for what, tests in [("resets", f"{SAME_NUMBERS}::test_a_reset_forgets_what_its_env_played_before"),
                          ("evaluations", f"{SAME_NUMBERS}::test_an_evaluation_is_the_same_on_a_new_env_and_on_one_that_has_played"),
                          ("runs' rows", f"{SAME_NUMBERS}::test_the_same_weights_give_the_same_row_at_every_evaluation"),
                          ("workers' rows", f"{SAME_NUMBERS}::test_the_rows_are_the_same_inline_and_with_one_or_two_workers"),
                          ("resumes", "tests/test_checkpoint.py::test_a_resume_is_exact_on_envs_with_contacts_at_the_reset")]],
    Break("counters: test seeds the same for every training seed", "benchmark/evaluation",
          [("return [10**6 + 1000 * seed + i for i in range(episodes)]", "return [10**6 + i for i in range(episodes)]")],
          [COUNTERS]),
]  # fmt: skip


def copy_tree(dst: str) -> None:
    ignore = shutil.ignore_patterns(".git", ".venv", "venv", "runs", "__pycache__", ".pytest_cache", "wandb")
    shutil.copytree(ROOT, dst, ignore=ignore)


def run_tests(tree: str, tests: list) -> int:
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
    return subprocess.run(cmd, cwd=tree, capture_output=True, text=True).returncode


def apply(tree: str, br: Break, write: bool = True) -> None:
    for script in (br.script,) if isinstance(br.script, str) else br.script:
        path = os.path.join(tree, "oprl_cleanrl", f"{script}.py")
        with open(path) as f:
            source = f.read()
        for old, new in br.edits:
            if source.count(old) != 1:
                raise SystemExit(f"{br.name}: {old!r} is in {script}.py {source.count(old)} times, not once")
            source = source.replace(old, new)
        if write:
            with open(path, "w") as f:
                f.write(source)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", default=[], help="run the breaks whose name contains one of these")
    parser.add_argument("--list", action="store_true", help="list the breaks and their tests, run nothing")
    options = parser.parse_args()
    chosen = [b for b in BREAKS if not options.only or any(word in b.name for word in options.only)]
    if not chosen:  # else the clean check below runs pytest with no test named: the whole suite
        raise SystemExit(f"no break's name contains any of {options.only}")
    if options.list:
        for b in chosen:
            print(f"{b.name}\n    {' '.join(b.tests)}")
        return
    for br in chosen:  # every edit applies, checked before an hour of tests rather than at its break
        apply(ROOT, br, write=False)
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
