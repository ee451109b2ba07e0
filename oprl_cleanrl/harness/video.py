"""--capture-video: offscreen rendering (EGL or OSMesa) and the replay of a test episode to mp4."""

from __future__ import annotations

import functools
import os
import subprocess
import sys

import torch
import torch.nn as nn

from harness.envs import MujocoWithoutSkybox, make_env
from harness.faults import ArgumentError


@functools.cache  # one probe per process (benchmark_resume checks many commands)
def find_gl_backend() -> str:
    """--capture-video renders offscreen: MUJOCO_GL as set, else the first of EGL and OSMesa that works on this
    machine. Each is tried in a subprocess, because mujoco reads MUJOCO_GL once, when it is imported."""
    tried = [os.environ["MUJOCO_GL"]] if os.environ.get("MUJOCO_GL") else ["egl", "osmesa"]
    probe = "import mujoco; context = mujoco.GLContext(16, 16); context.make_current(); context.free()"
    for backend in tried:
        try:
            probe_run = subprocess.run(
                [sys.executable, "-c", probe], env=dict(os.environ, MUJOCO_GL=backend), capture_output=True, timeout=120
            )
        except subprocess.TimeoutExpired:
            continue
        if probe_run.returncode == 0:
            return backend
    raise ArgumentError(
        f"--capture-video needs offscreen OpenGL and none worked here (MUJOCO_GL={' or '.join(tried)}): install EGL "
        "(Debian/Ubuntu: apt install libegl1 libgl1-mesa-dri) or OSMesa (apt install libosmesa6)"
    )


def record_video(
    env_id: str, action_repeat: int, seed: int, actor: nn.Module, path: str, alive=None, fast: bool = True
) -> None:
    """Replays the test episode of `seed` on a rendering env of its own, with the skybox (rendering is the point
    here), and writes it to `path` (mp4, one frame per action). The evaluation's own envs never render, so the
    numbers do not depend on videos. `alive()`, when given, is called every 100 frames."""
    import imageio

    MujocoWithoutSkybox.keep_skybox = True  # a navigation env compiles its world when made and at every reset
    try:
        env = make_env(env_id, action_repeat, render_mode="rgb_array", fast=fast)
        obs, _ = env.reset(seed=seed)
    finally:
        MujocoWithoutSkybox.keep_skybox = False
    os.makedirs(os.path.dirname(path), exist_ok=True)
    partial = f"{path[: -len('.mp4')]}.partial.mp4"  # renamed when complete: a video is whole or absent
    fps = env.env.metadata.get("render_fps", 30) / action_repeat
    try:
        with torch.inference_mode(), imageio.get_writer(partial, fps=fps) as video:
            video.append_data(env.render())
            frames, done = 1, False
            while not done:
                action = actor.act(torch.as_tensor(obs, dtype=torch.float32)[None])[0].numpy()
                obs, _, _, terminated, truncated, _ = env.step(action)
                video.append_data(env.render())
                frames, done = frames + 1, terminated or truncated
                if alive and frames % 100 == 0:
                    alive()
    finally:
        env.close()
    os.replace(partial, path)
