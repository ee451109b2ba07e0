"""Evaluation under the paper's protocol, kept off the training loop: fixed test seeds, the actor rebuilt from
a picklable recipe, and an evaluator that plays the script's own test episode (its `play_episode(env, actor,
seed) -> (return, cost, length)`) on snapshots of the actor, inline or in worker processes."""

from __future__ import annotations

import contextlib
import io
import multiprocessing as mp
import os
import queue
import signal
import threading
import time
import traceback

import torch
import torch.nn as nn

from benchmark.envs import EnvSpec, make_env
from benchmark.faults import RunState, Stop
from benchmark.machine import evaluation_workers
from benchmark.video import record_video


def eval_seeds(seed: int, episodes: int) -> list:
    """Episode i of every evaluation resets with the same seed; disjoint from training seeds < 10**6."""
    return [10**6 + 1000 * seed + i for i in range(episodes)]


class ActorRecipe:
    """Picklable recipe of the actor under test: the script's actor class with its constructor's arguments
    (rebuilt inside evaluation workers and from model.pt) and the script's test episode, `play_episode(env,
    actor, seed) -> (return, cost, length)`, which the evaluator, the videos and --load-model all play."""

    def __init__(self, actor_class: type, play_episode, *actor_args):
        self.actor_class, self.play_episode, self.actor_args = actor_class, play_episode, actor_args

    def __call__(self) -> nn.Module:
        with torch.random.fork_rng(devices=[]):  # weights come from snapshots: leave the trainer's RNG be
            return self.actor_class(*self.actor_args).eval()

    def play(self, env, actor: nn.Module, seeds: list, alive=None) -> list:
        """(return, cost, length) of one test episode per seed; `alive(n)`, when given, is called after the n-th
        (a worker's sign of life). reset(seed) rebuilds the world from the seed alone, in a new MjData, and
        make_env gives an env's first reset the same path as every later one (envs.forward_after_first_build), so
        every evaluation starts episode i from the same state, whatever the env played before."""
        results = []
        with torch.inference_mode():
            for seed in seeds:
                results.append(self.play_episode(env, actor, seed))
                if alive:
                    alive(len(results))
        return results


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def born_ignoring_stop_signals():
    """Processes started inside are born ignoring Ctrl-C and SIGTERM (an ignored signal stays ignored across exec),
    so that one sent to the process group while a worker still imports torch does not kill it. The trainer's own
    handlers are back on leaving; a signal that reached it meanwhile was held (blocked), not lost, and is handled
    then. Off the main thread, where handlers cannot be set, processes start as they are."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    handlers = {sig: signal.signal(sig, signal.SIG_IGN) for sig in STOP_SIGNALS}  # a blocked signal stays pending
    try:
        yield
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def eval_worker(index, env_spec: EnvSpec, recipe: ActorRecipe, seeds, tasks, results, parent_pid):
    """Evaluation process `index`: takes (step, actor weights as torch.save bytes, video path) from the queue all
    workers share, plays the test episodes and sends back their results. Every message carries the time it was
    sent, and the worker sends one when it takes a snapshot, after every test episode and every 100 video frames:
    the trainer tells a stuck worker from a slow evaluation by the gaps between them (Evaluator.check_workers)."""
    # Ctrl-C and SIGTERM reach the whole process group (a terminal, `timeout`, `kill -TERM -PGID`, a scheduler): only
    # the trainer acts on them, writing its checkpoint before it shuts the workers down; a worker whose trainer is
    # gone leaves by itself (the parent check below). Born ignoring both (born_ignoring_stop_signals); said again
    # here for a worker started otherwise (off the main thread).
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    torch.set_num_threads(1)
    try:
        env, actor = make_env(env_spec), recipe()
        while True:
            try:
                task = tasks.get(timeout=5.0)
            except queue.Empty:
                if os.getppid() != parent_pid:  # the trainer died without telling us
                    return
                continue
            if task is None:
                return
            step, weights_bytes, video_path = task

            def alive(episodes_done=None, step=step):
                results.put(("alive", index, step, time.time(), episodes_done))

            alive(0)
            actor.load_state_dict(torch.load(io.BytesIO(weights_bytes), weights_only=True))
            episodes = recipe.play(env, actor, seeds, alive)
            if video_path:
                record_video(env_spec, recipe, actor, seeds[0], video_path, alive)
            results.put(("ok", index, step, time.time(), episodes))
    except Exception:
        results.put(("error", index, None, time.time(), traceback.format_exc()))


class Evaluator:
    """Evaluates actor snapshots on the test seeds, inline or in worker processes that take whole snapshots
    from one queue, and hands the finished evaluations to the recorder (`recorder.write_eval(step, train_stats,
    results)`) in step order. At most MAX_PENDING snapshots wait at a time (submit() waits beyond that, so
    memory stays bounded when evaluation falls behind). train() submits; poll() writes what has finished.

    A stuck worker is one that makes no progress, however long an evaluation takes: a worker sends a sign of
    life when it takes a snapshot, after each test episode and while recording a video. A worker holding a
    snapshot, and the workers as a whole while any snapshot is pending, must send something at least every
    `timeout_s`: ten times the longest gap between one worker's signs of life so far (one episode), and at
    least MIN_TIMEOUT_S. Otherwise a worker has stopped or is stuck, and the run stops with a message."""

    MAX_PENDING, MIN_TIMEOUT_S = 4, 120.0

    def __init__(self, args, recipe: ActorRecipe, recorder):
        self.args, self.recipe, self.recorder = args, recipe, recorder
        self.env_spec = EnvSpec.of(args)
        self.seeds = seeds = eval_seeds(args.seed, args.eval_episodes)
        self.pending, self.workers = {}, []  # step -> [train stats, results (None until played)]
        self.snapshots = {}  # step -> (actor weights, video path) of each pending evaluation
        self.episodes_done = {}  # step -> test episodes played so far, for the progress display
        self.submitted, self.n_episodes, self.waited_once = 0, len(seeds), False
        if args.eval_freq == 0:  # no evaluation: nothing to start
            return
        if args.eval_mode == "inline":
            self.env, self.actor = make_env(self.env_spec), recipe()
            return
        ctx = mp.get_context("spawn")  # a clean interpreter: no forked torch or MuJoCo state
        self.tasks, self.results = ctx.Queue(), ctx.Queue()
        self.heard = time.time()  # when any worker last sent something
        self.busy = {}  # worker index -> when the worker holding a snapshot last sent something
        self.longest_s = 0.0  # the longest gap between two signs of life of one worker holding a snapshot
        work = (self.env_spec, recipe, seeds, self.tasks, self.results, os.getpid())
        n = evaluation_workers(args)  # choose_threads() left each of them a core
        self.workers = [ctx.Process(target=eval_worker, daemon=True, args=(i, *work)) for i in range(n)]
        with born_ignoring_stop_signals():
            for p in self.workers:
                p.start()

    @property
    def timeout_s(self) -> float:
        return max(self.MIN_TIMEOUT_S, 10 * self.longest_s)

    def status(self) -> str:
        """Which step's evaluation is being played, for the progress bar ("" when none is pending)."""
        if not self.pending:
            return ""
        step = next(iter(self.pending))
        more = f" (+{len(self.pending) - 1} queued)" if len(self.pending) > 1 else ""
        return f"evaluating step {step}: {self.episodes_done.get(step, 0)}/{self.n_episodes} episodes{more}"

    def submit(self, step: int, actor: nn.Module, train_stats: dict):
        """Evaluate a snapshot of `actor` as it is at `step`, recording its first test episode to videos/ at every
        --video-every-th evaluation and the final one (--capture-video)."""
        args = self.args
        self.submitted += 1
        every, at_end = args.video_every, step >= args.total_timesteps
        video = args.capture_video and (at_end or (every > 0 and self.submitted % every == 0))
        video_path = os.path.join(self.recorder.dir, "videos", f"step_{step}.mp4") if video else None
        if self.submitted == 1:  # a first evaluation can take minutes on a slow machine: say that it runs
            where = "inline" if not self.workers else "in worker processes, while training goes on"
            self.recorder.say(
                f"step {step}: evaluating on {args.eval_episodes} test episodes ({where}); a line follows each evaluation"
            )
        if not self.workers:
            self.recorder.show_progress(f"evaluating step {step}")  # inline: training stops while it runs
        weights = {k: v.detach().to("cpu", copy=True) for k, v in actor.state_dict().items()}
        self.submit_weights(step, weights, train_stats, video_path)
        self.recorder.show_progress(self.status())

    def state_dict(self) -> dict:
        """What a checkpoint keeps: the evaluations submitted so far, and (step, train stats, actor weights, video
        path) of each one not yet written, in step order, which the resumed run submits again."""
        pending = [(step, stats, *self.snapshots[step]) for step, (stats, _) in self.pending.items()]
        return {"submitted": self.submitted, "pending": pending}

    def load_state_dict(self, state: dict):
        self.submitted = state["submitted"]
        for step, stats, weights, video_path in state["pending"]:
            self.submit_weights(step, weights, stats, video_path)

    def submit_weights(self, step: int, weights: dict, train_stats: dict, video_path: str | None = None):
        if not self.workers:  # inline
            self.actor.load_state_dict(weights)
            episodes = self.recipe.play(self.env, self.actor, self.seeds)
            if video_path:
                record_video(self.env_spec, self.recipe, self.actor, self.seeds[0], video_path)
            self.recorder.write_eval(step, train_stats, episodes)
            return
        if len(self.pending) >= self.MAX_PENDING:  # backpressure: training waits for evaluation to catch up
            if not self.waited_once:
                self.waited_once = True
                self.recorder.say(
                    f"step {step}: training waits for evaluation to catch up ({len(self.pending)} snapshots pending; "
                    "--eval-workers or a larger --eval-freq lets it keep up); said once"
                )
            self.collect(block=True, until=self.MAX_PENDING - 1)
        if not self.pending:
            self.heard = time.time()  # the clock runs only while the workers owe something
        self.pending[step] = [train_stats, None]
        self.snapshots[step] = (weights, video_path)
        # The queue gets the weights as bytes, serialized here: a tensor put on it is moved into shared memory later,
        # by the queue's feeder thread, and a checkpoint saving the same tensor meanwhile read freed memory.
        message = io.BytesIO()
        torch.save(weights, message)
        self.tasks.put((step, message.getvalue(), video_path))

    def finish(self):
        """Wait for every evaluation still pending: the run ends only after the last one is written."""
        RunState.stage = "the final evaluation"
        if self.pending:
            self.recorder.say(f"training done; waiting for {len(self.pending)} evaluation(s): {self.status()}")
        self.collect(block=True, until=0)

    def poll(self, block: bool = False, until: int = 0):
        """Write the evaluations that finished meanwhile (train() asks at every episode end); with block=True,
        wait until at most `until` are pending."""
        self.collect(block, until)
        self.recorder.show_progress(self.status())

    def collect(self, block: bool, until: int):
        while self.workers and len(self.pending) > (until if block else 0):
            try:
                status, worker, step, sent_at, payload = self.results.get(timeout=1.0) if block else self.results.get_nowait()
            except queue.Empty:
                self.check_workers()
                if block and Stop.requested is None:  # a stop asked for: a checkpoint keeps what is pending
                    continue
                return
            if worker in self.busy:  # measured on the worker's side, so that the trainer's own pace does not count
                self.longest_s = max(self.longest_s, sent_at - self.busy[worker])
            self.heard = max(self.heard, sent_at)
            if status == "error":
                error = RuntimeError(f"evaluation worker failed: {payload.strip().splitlines()[-1]}")
                error.details = payload  # the worker's traceback, for error.log
                raise error
            if status == "alive":
                self.busy[worker] = sent_at
                if payload is not None:  # (None: a sign of life from recording a video)
                    self.episodes_done[step] = payload
                continue
            self.busy.pop(worker, None)
            self.episodes_done.pop(step, None)
            self.pending[step][1] = payload
            while self.pending and next(iter(self.pending.values()))[1] is not None:  # write in step order
                first = next(iter(self.pending))
                stats, results = self.pending.pop(first)
                self.snapshots.pop(first)
                self.recorder.write_eval(first, stats, results)

    def check_workers(self):
        dead = [p for p in self.workers if not p.is_alive()]
        if dead:
            raise RuntimeError(f"evaluation worker exited unexpectedly (exit code {dead[0].exitcode})")
        now = time.time()
        silences = [(now - t, f"evaluation worker {i} sent nothing") for i, t in self.busy.items()]
        if self.pending:
            silences.append((now - self.heard, "the evaluation workers sent nothing"))
        waited, who = max(silences, default=(0.0, ""), key=lambda silence: silence[0])  # a worker, on a tie
        if waited > self.timeout_s:
            raise RuntimeError(
                f"{who} for {waited:.0f} s while {len(self.pending)} evaluation(s) were pending: a worker stopped "
                f"or is stuck (the limit, {self.timeout_s:.0f} s, is 10x the longest gap between one worker's signs "
                f"of life, one per test episode, and at least {self.MIN_TIMEOUT_S:.0f} s)"
            )

    def close(self):
        if self.workers:
            self.tasks.cancel_join_thread()  # do not wait to flush snapshots to workers that are going away
        for p in self.workers:
            if p.is_alive():
                p.kill()  # a worker ignores SIGTERM (above) and holds nothing to save: what it had pending is replayed
            p.join(timeout=2)
