"""Does SAC-Lag's cost critic fall because its actor follows it? From a copy of a sac_lag.py checkpoint, go on
updating the agent on the checkpoint's own replay buffer (no new data) with lambda held at a value of your choice,
and report the cost critic's mean estimate at the buffer's states every so many updates: Q_C at the actions taken
there, and at fresh actions of the policy, beside min Q_R.

Run it twice from the same checkpoint, with --lambda 0 and with the lambda you suspect: the minibatches, the
policy's samples and the start are the same, so what differs is only how hard the actor follows Q_C. If Q_C holds
at lambda 0 and falls at the other, the fall comes from the actor descending Q_C and the critic's target
bootstrapping at the actor's own next action, not from new data.

Usage: python tools/cost_critic_drift.py COPY/checkpoint.pt --lambda 0.06 [--updates 5000] [--every 2500]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [os.path.join(ROOT, "oprl_cleanrl"), os.path.join(ROOT, "tools")]
from check_cost_critic import load_agent  # noqa: E402

from benchmark.catalog import SCRIPTS_DIR, load_script  # noqa: E402


def drift(checkpoint_path: str, multiplier: float, updates: int, every: int, seed: int = 0, probes: int = 5000):
    """Rows (updates so far, mean Q_C at the buffer's actions, at the policy's, mean min Q_R at the policy's) at 0
    and every `every` updates, over `probes` buffer transitions drawn once."""
    model = torch.load(checkpoint_path, weights_only=False)
    if "objects" not in model or "rb" not in model["objects"]:
        raise SystemExit(f"error: {checkpoint_path} is not a checkpoint (no replay buffer); this check needs one")
    name, args, agent, env = load_agent(checkpoint_path, model)
    if name != "sac_lag":
        raise SystemExit(f"error: {checkpoint_path} was written by {name}.py; this check is for sac_lag.py's")
    saved = model["objects"]["rb"]
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    buffer = load_script(os.path.join(SCRIPTS_DIR, "sac_lag.py")).ReplayBuffer(
        saved["size"], obs_dim, act_dim, torch.device("cpu"), seed
    )
    buffer.load_state_dict({**saved, "rng": np.random.default_rng(seed).bit_generator.state})  # our own minibatches
    with torch.no_grad():
        agent.lagrange_multiplier.fill_(multiplier)
    rows = saved["rows"][torch.randint(saved["size"], (probes,), generator=torch.Generator().manual_seed(seed))]
    obs, actions = rows[:, :obs_dim], rows[:, obs_dim : obs_dim + act_dim]
    torch.manual_seed(seed)  # the policy's samples, in the probes and in the updates

    @torch.no_grad()
    def probe(done: int) -> dict:
        at_policy = agent.actor.sample(obs)[0]
        return {
            "updates": done,
            "q_c_data": agent.cost_critic(obs, actions).mean().item(),
            "q_c_policy": agent.cost_critic(obs, at_policy).mean().item(),
            "q_r_policy": agent.critic(obs, at_policy).min(0).values.mean().item(),
        }

    out = [probe(0)]
    for done in range(1, updates + 1):
        agent.update(buffer, None)  # None: lambda stays where it was put
        if done % every == 0 or done == updates:
            out.append(probe(done))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", help="a copy of a checkpoint.pt written by sac_lag.py")
    parser.add_argument("--lambda", dest="multiplier", type=float, required=True, help="lambda to hold, >= 0")
    parser.add_argument("--updates", type=int, default=5000)
    parser.add_argument("--every", type=int, default=2500, help="report every this many updates")
    parser.add_argument("--seed", type=int, default=0, help="the minibatches', the probes' and the samples' seed")
    opts = parser.parse_args()
    torch.set_num_threads(1)  # small networks: more threads only contend
    if not os.path.isfile(opts.checkpoint):
        parser.error(f"no such file: {opts.checkpoint}")
    if opts.multiplier < 0 or opts.updates < 1 or opts.every < 1:
        parser.error("--lambda must be at least 0, --updates and --every at least 1")
    print(f"lambda held at {opts.multiplier}, on the checkpoint's own buffer (mean over its states)")
    print("| updates | Q_C at the buffer's actions | Q_C at the policy's | min Q_R at the policy's |")
    print("|---:|---:|---:|---:|")
    for r in drift(opts.checkpoint, opts.multiplier, opts.updates, opts.every, opts.seed):
        print(f"| {r['updates']} | {r['q_c_data']:.3f} | {r['q_c_policy']:.3f} | {r['q_r_policy']:.3f} |")


if __name__ == "__main__":
    main()
