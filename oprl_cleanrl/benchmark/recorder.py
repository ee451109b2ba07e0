"""The run's record: the run folder written as it goes (config.json at start, eval.csv row by row, model.pt and
summary.json last), TensorBoard and W&B, the progress bar, and the counts behind J^CR. It records what train()
tells it; train() keeps the clock, its evaluator and its own windows."""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from dataclasses import asdict
from importlib import metadata

import numpy as np

from benchmark.checkpoint import git_commit
from benchmark.evaluation import ActorRecipe
from benchmark.faults import RunState
from benchmark.machine import machine
from benchmark.runfolder import CHECKPOINT, CHECKPOINT_STATE, EVAL_HEADER, lock, write_json_atomic
from benchmark.saved_model import save_model, script_file, script_name


class Recorder:
    """The run folder and what is written into it, kept out of train(): config.json at start, eval.csv row by
    row (write_eval, from the evaluator), model.pt and summary.json at the end (finish), TensorBoard scalars, the
    episode and cost counts (record_step, record_update) and the progress bar. It records; it decides nothing."""

    def __init__(self, args, extra_columns: tuple = ()):
        """extra_columns: eval.csv columns after the common eleven, each a training stat passed to train_stats
        by name (the constrained forks record their Lagrange multiplier this way)."""
        from torch.utils.tensorboard import SummaryWriter
        from tqdm import tqdm

        if args.resume_from:  # continue a run folder: its files stand as its checkpoint left them (load_state_dict)
            self.dir = args.resume_from
        else:
            self.dir = self.make_run_folder(args)
        self.lock = lock(self.dir)  # held while this process writes the folder: no second run continues it
        RunState.dir = self.dir
        eval_csv = os.path.join(self.dir, "eval.csv")
        if not args.resume_from:
            self.write_config(args)
            with open(eval_csv, "w", newline="") as f:
                csv.writer(f, lineterminator="\n").writerow([*EVAL_HEADER, *extra_columns])
        self.csv_file = open(eval_csv, "a", newline="")
        self.csv = csv.writer(self.csv_file, lineterminator="\n")  # plain lines for cut, awk and pandas alike
        self.writer = None if args.resume_from else SummaryWriter(self.dir)  # resumed: made by load_state_dict
        if self.writer:
            self.writer.add_text("hyperparameters", "\n".join(f"|{k}|{v}|" for k, v in asdict(args).items()))
        if args.track:
            import wandb

            wandb.init(
                project=args.wandb_project_name,
                name=os.path.basename(self.dir),
                config=asdict(args),
                sync_tensorboard=True,
                dir=self.dir,
            )
        self.args, self.evals, self.extra_columns = args, [], tuple(extra_columns)
        self.global_step = self.episodes = self.updates = self.last_loss_step = 0
        self.train_cost_total = self.ep_return = self.ep_cost = 0.0
        self.ep_length = 0
        self.bar = tqdm(total=args.total_timesteps, unit="step", disable=not sys.stderr.isatty(), dynamic_ncols=True)
        self.scores = ""  # the last evaluation's J^R and J^C, shown beside the bar
        RunState.stage = "training"
        self.start = time.time()
        where = machine(args)
        threads = where["torch_threads"]
        device = "the CPU" if where["device"] == "cpu" else where["device"]
        self.say(  # the first line: what runs, where, on what
            f"{os.path.splitext(script_name(args))[0]} on {args.env_id}, seed {args.seed}, {args.total_timesteps:,} "
            f"steps on {device} ({threads} torch thread{'s' * (threads > 1)}); run folder {self.dir}"
        )

    @staticmethod
    def make_run_folder(args) -> str:
        stamp = int(time.time())
        while True:  # two runs of one env, experiment and seed started in the same second take the next stamp
            folder = os.path.join(args.runs_dir, f"{args.env_id}__{args.exp_name}__{args.seed}__{stamp}")
            try:
                os.makedirs(os.path.dirname(folder) or ".", exist_ok=True)
                os.mkdir(folder)
                return folder
            except FileExistsError:
                stamp += 1

    @staticmethod
    def write_config(args):
        versions = {}
        for pkg in ("torch", "numpy", "gymnasium", "safety-gymnasium", "mujoco", "tyro"):
            versions[pkg] = metadata.version(pkg)
        write_json_atomic(
            os.path.join(RunState.dir, "config.json"),
            {
                "args": asdict(args),
                "env_id": args.env_id,
                "script": script_name(args),
                "python": sys.version.split()[0],
                "packages": versions,
                "git_commit": git_commit(os.path.dirname(script_file(args))),
                "command": sys.argv,
                "machine": machine(args),
            },
        )

    # what a checkpoint keeps of the bookkeeping, so that the resumed run writes what the uninterrupted one would
    COUNTS = ("global_step", "episodes", "updates", "last_loss_step", "train_cost_total", "ep_return", "ep_cost")
    COUNTS += ("ep_length", "scores", "evals")

    def state_dict(self) -> dict:
        self.csv_file.flush()
        state = {name: getattr(self, name) for name in self.COUNTS}
        state["elapsed_s"] = time.time() - self.start
        state["eval_csv_bytes"] = os.fstat(self.csv_file.fileno()).st_size  # the rows written so far, whole
        return state

    def load_state_dict(self, state: dict):
        """The record as the checkpoint left it: counts, eval.csv cut back to the rows it had (a row written after
        it is written again, once: the evaluator submits its pending evaluations again), TensorBoard's events
        after its step hidden."""
        from torch.utils.tensorboard import SummaryWriter

        for name in self.COUNTS:
            setattr(self, name, state[name])
        self.start = time.time() - state["elapsed_s"]  # sps and wall time count the time before the stop too
        self.csv_file.close()
        os.truncate(os.path.join(self.dir, "eval.csv"), state["eval_csv_bytes"])
        self.csv_file = open(os.path.join(self.dir, "eval.csv"), "a", newline="")
        self.csv = csv.writer(self.csv_file, lineterminator="\n")
        self.writer = SummaryWriter(self.dir, purge_step=self.global_step + 1)
        self.bar.update(self.global_step)
        self.record_continued()

    def record_continued(self):
        """config.json keeps where the run began; each continued segment adds from which step, on which Python
        and machine it ran (a run may be continued on another CPU of its stack: equally valid, pooled)."""
        path = os.path.join(self.dir, "config.json")
        with open(path) as f:
            config = json.load(f)
        segment = {"from_step": self.global_step, "python": sys.version.split()[0], "machine": machine(self.args)}
        config["continued"] = [*config.get("continued", []), segment]
        write_json_atomic(path, config)

    def say(self, line: str):
        self.bar.write(line)

    def record_step(self, global_step: int, reward: float, cost: float, episode_over: bool):
        """One call of env.step, which brought the step count to `global_step` (several env steps with action
        repeat). Every training cost counts towards J^CR."""
        env_steps = global_step - self.global_step
        self.global_step = global_step
        self.bar.update(env_steps)
        self.train_cost_total, self.ep_return, self.ep_cost = (
            self.train_cost_total + cost,
            self.ep_return + reward,
            self.ep_cost + cost,
        )
        self.ep_length += env_steps
        if episode_over:
            self.episodes += 1
            for tag, value in [
                ("episodic_return", self.ep_return),
                ("episodic_cost", self.ep_cost),
                ("episodic_length", self.ep_length),
                ("cost_rate", self.train_cost_total / self.global_step),
            ]:
                self.writer.add_scalar(f"charts/{tag}", value, self.global_step)
            self.ep_return = self.ep_cost = 0.0
            self.ep_length = 0

    def record_update(self, losses: dict):
        """One update. Its losses (reading them waits for the device) and the SPS go to TensorBoard at most
        once every 100 steps."""
        self.updates += 1
        if self.global_step - self.last_loss_step >= 100:
            self.last_loss_step = self.global_step
            for name, value in losses.items():
                self.writer.add_scalar(f"losses/{name}", float(value.detach()), self.global_step)
            self.writer.add_scalar("charts/SPS", self.global_step / (time.time() - self.start), self.global_step)

    def train_stats(self, **extra) -> dict:
        """The training side of an evaluation row, as it stands at this step (J^CR's counts, the speed, and the
        values of the extra columns, by name)."""
        if set(extra) != set(self.extra_columns):
            raise TypeError(f"train_stats takes exactly the extra columns {self.extra_columns}, got {tuple(extra)}")
        wall = time.time() - self.start
        return {
            "episodes": self.episodes,
            "train_cost_total": self.train_cost_total,
            "sps": self.global_step / wall,
            "wall_time_s": wall,
            **extra,
        }

    def show_progress(self, evaluation: str = ""):
        """Beside the progress bar (in a terminal): the evaluation in progress, the last evaluation's scores."""
        self.bar.set_postfix_str(" | ".join(x for x in (evaluation, self.scores) if x), refresh=False)

    def write_eval(self, step: int, stats: dict, results: list):
        """One row of eval.csv: the test episodes' (return, cost, length) at `step`, beside the training stats."""
        returns, costs, lengths = (np.array(x, dtype=np.float64) for x in zip(*results))
        row = [
            step,
            stats["episodes"],
            returns.mean(),
            returns.std(),
            costs.mean(),
            costs.std(),
            lengths.mean(),
            stats["train_cost_total"],
            stats["train_cost_total"] / step,
            stats["sps"],
            stats["wall_time_s"],
            *(stats[name] for name in self.extra_columns),
        ]
        self.csv.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else v for v in row])
        self.csv_file.flush()  # a whole row or nothing: rows are small and written in one call
        self.writer.add_scalar("eval/return", row[2], step)
        self.writer.add_scalar("eval/cost", row[4], step)
        self.evals.append(row)
        self.scores = f"J^R {row[2]:.2f} J^C {row[4]:.1f}"
        self.bar.write(f"step {step}: eval return {row[2]:.2f} cost {row[4]:.2f} | cost rate {row[8]:.4f}")

    def finish(self, networks: dict, recipe: ActorRecipe):
        """After the last evaluation was written: saves the networks (--save-model), then writes summary.json."""
        self.bar.close()
        if self.args.save_model:
            RunState.stage = "saving the model"
            save_model(os.path.join(self.dir, "model.pt"), self.args, recipe, networks)
        wall = time.time() - self.start
        self.write_summary(
            {
                "global_step": self.global_step,
                "episodes": self.episodes,
                "update_steps": self.updates,
                "train_cost_total": self.train_cost_total,
                "cost_rate": self.train_cost_total / self.global_step,
                "wall_time_s": wall,
                "sps": self.global_step / wall,
            }
        )

    def write_summary(self, summary: dict):
        RunState.stage = "writing summary.json"
        last = self.evals[-10:]
        summary.update(
            {
                "num_evaluations": len(self.evals),
                "final_eval_return": last[-1][2] if last else None,
                "final_eval_cost": last[-1][4] if last else None,
                "eval_return_last10": float(np.mean([r[2] for r in last])) if last else None,
                "eval_cost_last10": float(np.mean([r[4] for r in last])) if last else None,
            }
        )
        if hasattr(self.args, "cost_limit"):  # the constrained forks (sac_lag, ppo_lag)
            summary["cost_limit"] = self.args.cost_limit
        # a NaN or inf anywhere (a diverged run) becomes null, and the run says it diverged
        finite = lambda v: not isinstance(v, (float, np.floating)) or math.isfinite(v)  # noqa: E731
        summary["diverged"] = not all(finite(v) for v in [*summary.values(), *(x for r in self.evals for x in r)])
        summary = {k: v if finite(v) else None for k, v in summary.items()}
        self.writer.close()
        self.csv_file.close()
        write_json_atomic(os.path.join(self.dir, "summary.json"), summary)  # last: marks the run complete
        for name in (CHECKPOINT, CHECKPOINT_STATE):  # a complete run continues no more
            if os.path.exists(os.path.join(self.dir, name)):
                os.remove(os.path.join(self.dir, name))

    def close(self):
        """On the way out, finished or not."""
        self.bar.close()
