"""model.pt: saved with --save-model, checked and evaluated with --load-model."""

from __future__ import annotations

import inspect
import os
from dataclasses import asdict

import numpy as np
import torch

from benchmark.envs import EnvSpec, make_env
from benchmark.evaluation import ActorRecipe, eval_seeds
from benchmark.faults import ArgumentError, RunState, require
from benchmark.video import record_video


def script_file(args) -> str:
    """The path of the script whose Args these are (sac.py; a fork's own file)."""
    return os.path.abspath(inspect.getfile(type(args)))


def script_name(args) -> str:
    """The script's file name, as model.pt and config.json record it."""
    return os.path.basename(script_file(args))


def check_saved_model(args) -> None:
    """--load-model: a model.pt that this script saved, for the env and action repeat it is asked about."""
    path, script = args.load_model, script_name(args)
    require(args, "load_model", os.path.isfile(path), "a model.pt file")
    try:
        model = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # a truncated or foreign file: torch raises several kinds
        raise ArgumentError(f"--load-model {path!r} is not a readable model.pt ({type(error).__name__})") from None
    require(args, "load_model", isinstance(model, dict) and "actor_args" in model, "a model.pt saved with --save-model")
    if model["script"] != script:
        raise ArgumentError(
            f"--load-model {path!r} was saved by {model['script']}: evaluate it with that script, not {script}"
        )
    for flag, saved, given in [
        ("env-id", model["env_id"], args.env_id),
        ("action-repeat", model["args"]["action_repeat"], args.action_repeat),
    ]:
        if saved != given:
            raise ArgumentError(f"--load-model {path!r} was trained with --{flag} {saved}: pass that (got {given})")


def save_model(path: str, args, recipe: ActorRecipe, networks: dict) -> None:
    """model.pt: every network's weights and what rebuilding the actor takes without config.json (the actor's
    constructor arguments, the script, the env id, the arguments), written atomically."""
    actor_args = [a.tolist() if isinstance(a, np.ndarray) else a for a in recipe.actor_args]  # plain types
    model = {
        "script": script_name(args),
        "env_id": args.env_id,
        "args": asdict(args),
        "actor_args": actor_args,
        "networks": {name: module.state_dict() for name, module in networks.items()},
    }
    torch.save(model, f"{path}.tmp")
    os.replace(f"{path}.tmp", path)


def evaluate_saved_model(args, actor_class: type, play_episode) -> None:
    """--load-model: the paper's evaluation of a saved actor, printed (J^R and J^C, mean and std over episodes).
    Nothing is trained, and nothing is written but the video, with --capture-video."""
    torch.set_num_threads(1)
    model = torch.load(args.load_model, map_location="cpu", weights_only=True)
    recipe = ActorRecipe(actor_class, play_episode, *model["actor_args"])
    actor = recipe()
    actor.load_state_dict(model["networks"]["actor"])
    seeds = eval_seeds(args.seed, args.eval_episodes)
    RunState.stage = "evaluating the model"
    env_spec = EnvSpec.of(args)
    episodes = recipe.play(make_env(env_spec), actor, seeds)
    returns, costs, lengths = (np.array(x, dtype=np.float64) for x in zip(*episodes))
    print(
        f"{args.load_model} on {args.env_id}, {len(seeds)} test episodes (the test seeds of --seed {args.seed}): "
        f"J^R {returns.mean():.2f} ± {returns.std():.2f}, J^C {costs.mean():.2f} ± {costs.std():.2f} "
        f"(± is the std over episodes), mean length {lengths.mean():.0f}"
    )
    if args.capture_video:
        RunState.stage = "recording the video"
        path = os.path.join(os.path.dirname(os.path.abspath(args.load_model)), "videos", f"load_model__seed{args.seed}.mp4")
        record_video(env_spec, recipe, actor, seeds[0], path)
        print(f"video of the first test episode: {path}")
