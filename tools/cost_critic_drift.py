"""Does SAC-Lag's cost critic fall because its actor follows it? From a copy of a sac_lag.py checkpoint, go on
updating the agent on the checkpoint's own replay buffer (no new data) with lambda held at a value of your choice,
and report the cost critic's mean estimate at the buffer's states every so many updates: Q_C at the actions taken
there, and at fresh actions of the policy, beside min Q_R.

Run it twice from the same checkpoint, with --lambda 0 and with the lambda you suspect: the minibatches, the
policy's samples and the start are the same, so what differs is only how hard the actor follows Q_C. If Q_C holds
at lambda 0 and falls at the other, the fall comes from the actor descending Q_C and the critic's target
bootstrapping at the actor's own next action, not from new data.

--cost-critics N [--cost-critic-ucb k] asks the same of sac_lag.py's pessimistic switch without a run of its own:
the agent gets N cost critics, the checkpoint's as the first and N - 1 fresh ones, all with a fresh Adam, the actor
judged by their mean + k std; --fit U first trains them U updates with lambda at 0 (the fresh ones catch up), then
lambda is held. Compare it with --cost-critics 1 under the same --fit (the one critic, its Adam fresh too). The
fresh critics have had U updates where the first had the run's: a first look at the switch, not a run of it.

Usage: python tools/cost_critic_drift.py COPY/checkpoint.pt --lambda 0.06 [--updates 5000] [--every 2500]
       [--cost-critics 4 --cost-critic-ucb 0.5 --fit 5000]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [os.path.join(ROOT, "oprl_cleanrl"), os.path.join(ROOT, "tools")]
from check_cost_critic import load_agent, make_agent  # noqa: E402

from benchmark.checkpoint import load_state, state_of  # noqa: E402


def with_cost_critics(script, args, agent, n: int, ucb: float, seed: int):
    """A copy of `agent` with n cost critics judged by mean + ucb * std: the first (and its target) the agent's,
    the others fresh (seeded), their Adam fresh; everything else as the agent holds it."""
    torch.manual_seed(seed)  # the fresh critics' weights
    wide, _ = make_agent(script, "sac_lag", dataclasses.replace(args, cost_critics=n, cost_critic_ucb=ucb))
    cost_parts = ("cost_critic", "cost_critic_target", "cost_critic_opt")
    load_state(wide, {k: v for k, v in state_of(agent).items() if k not in cost_parts})
    with torch.no_grad():
        for net in ("cost_critic", "cost_critic_target"):
            for mine, saved in zip(getattr(wide, net).parameters(), getattr(agent, net).parameters()):
                mine[:1] = saved  # stacked members: the first is the checkpoint's critic
    return wide


def drift(
    checkpoint_path: str,
    multiplier: float,
    updates: int,
    every: int,
    seed: int = 0,
    probes: int = 5000,
    cost_critics: int | None = None,
    ucb: float = 0.0,
    fit: int = 0,
):
    """Rows (updates so far, the lambda they were made with, mean Q_C at the buffer's actions, the first critic's
    alone there, Q_C at the policy's actions, the actor's Q_C there, the cost critics' spread at the buffer's
    actions, mean min Q_R at the policy's) at 0 and every `every` updates, over `probes` buffer transitions drawn
    once. cost_critics: see the module's doc; `fit` updates at lambda 0 come first."""
    model = torch.load(checkpoint_path, weights_only=False)
    if "objects" not in model or "rb" not in model["objects"]:
        raise SystemExit(f"error: {checkpoint_path} is not a checkpoint (no replay buffer); this check needs one")
    name, args, agent, env = load_agent(checkpoint_path, model)
    if name != "sac_lag":
        raise SystemExit(f"error: {checkpoint_path} was written by {name}.py; this check is for sac_lag.py's")
    script = sys.modules[type(agent).__module__]  # sac_lag.py as load_agent imported it, not imported again
    saved = model["objects"]["rb"]
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    buffer = script.ReplayBuffer(saved["size"], obs_dim, act_dim, torch.device("cpu"), seed)
    buffer.load_state_dict({**saved, "rng": np.random.default_rng(seed).bit_generator.state})  # our own minibatches
    if cost_critics is not None:
        agent = with_cost_critics(script, args, agent, cost_critics, ucb, seed)
    rows = saved["rows"][torch.randint(saved["size"], (probes,), generator=torch.Generator().manual_seed(seed))]
    obs, actions = rows[:, :obs_dim], rows[:, obs_dim : obs_dim + act_dim]
    torch.manual_seed(seed)  # the policy's samples, in the probes and in the updates

    @torch.no_grad()
    def probe(done: int) -> dict:
        at_policy = agent.actor.sample(obs)[0]
        at_data = agent.cost_critic(obs, actions)  # (cost critics, probes)
        return {
            "updates": done,
            "lambda": float(agent.lagrange_multiplier.detach()),
            "q_c_data": at_data.mean().item(),
            "q_c_first": at_data[0].mean().item(),  # the checkpoint's own critic, in an ensemble too
            "q_c_policy": agent.cost_critic(obs, at_policy).mean().item(),
            "q_c_actor": agent.cost_estimate(obs, at_policy).mean().item(),
            "spread": at_data.std(0).mean().item() if len(at_data) > 1 else 0.0,
            "q_r_policy": agent.critic(obs, at_policy).min(0).values.mean().item(),
        }

    with torch.no_grad():
        agent.lagrange_multiplier.fill_(0.0 if fit else multiplier)
    out = [probe(0)]
    for done in range(1, fit + updates + 1):
        agent.update(buffer, None)  # None: lambda stays where it was put
        if done % every == 0 or done in (fit, fit + updates):
            out.append(probe(done))  # its lambda: the one its updates used
        if done == fit:
            with torch.no_grad():
                agent.lagrange_multiplier.fill_(multiplier)  # the fit is over: lambda from here on
    return out


COLUMNS = {  # the table's headings, for the keys of drift()'s rows
    "updates": "updates",
    "lambda": "lambda",
    "q_c_data": "Q_C at the buffer's actions",
    "q_c_first": "the first critic's",
    "q_c_policy": "Q_C at the policy's",
    "q_c_actor": "the actor's Q_C there",
    "spread": "spread",
    "q_r_policy": "min Q_R there",
}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", help="a copy of a checkpoint.pt written by sac_lag.py")
    parser.add_argument("--lambda", dest="multiplier", type=float, required=True, help="lambda to hold, >= 0")
    parser.add_argument("--updates", type=int, default=5000)
    parser.add_argument("--every", type=int, default=2500, help="report every this many updates")
    parser.add_argument("--seed", type=int, default=0, help="the minibatches', the probes' and the samples' seed")
    parser.add_argument("--cost-critics", type=int, default=None, help="N cost critics: the checkpoint's and N - 1 fresh")
    parser.add_argument("--cost-critic-ucb", type=float, default=0.0, help="k: the actor's Q_C is mean + k std")
    parser.add_argument("--fit", type=int, default=0, help="updates at lambda 0 before lambda is held")
    opts = parser.parse_args()
    torch.set_num_threads(1)  # small networks: more threads only contend
    if not os.path.isfile(opts.checkpoint):
        parser.error(f"no such file: {opts.checkpoint}")
    if opts.multiplier < 0 or opts.updates < 1 or opts.every < 1 or opts.fit < 0:
        parser.error("--lambda and --fit must be at least 0, --updates and --every at least 1")
    critics = opts.cost_critics
    if critics is not None and (critics < 1 or opts.cost_critic_ucb < 0 or (critics == 1 and opts.cost_critic_ucb)):
        parser.error("--cost-critics must be at least 1, --cost-critic-ucb at least 0 (and 0 with one critic)")
    fit = f" after {opts.fit} updates at lambda 0" if opts.fit else ""
    print(f"lambda held at {opts.multiplier}{fit}, on the checkpoint's own buffer (means over its states)")
    rows = drift(
        opts.checkpoint, opts.multiplier, opts.updates, opts.every, opts.seed, 5000, critics, opts.cost_critic_ucb, opts.fit
    )
    for i, r in enumerate(rows):
        if i == 0:
            print("| " + " | ".join(COLUMNS[k] for k in r) + " |")
            print("|" + "---:|" * len(r))
        print("| " + " | ".join(f"{v:g}" if k in ("updates", "lambda") else f"{v:.3f}" for k, v in r.items()) + " |")


if __name__ == "__main__":
    main()
