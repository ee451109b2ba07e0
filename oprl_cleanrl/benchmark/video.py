"""--capture-video: offscreen rendering (EGL or OSMesa) and the replay of a test episode to mp4."""

from __future__ import annotations

import functools
import os
import subprocess
import sys

import torch.nn as nn

from benchmark.envs import EnvSpec, MujocoWithoutSkybox, make_env
from benchmark.faults import ArgumentError
from benchmark.stacks import on_mujoco_3


@functools.cache  # one probe per process (benchmark/resume.py checks many commands)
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


class FrameWriter:
    """The env seen through a camera: every reset and step also writes the rendered frame to `video`."""

    def __init__(self, env, video, alive=None):
        self.env, self.video, self.alive, self.frames = env, video, alive, 0

    def write_frame(self):
        self.video.append_data(self.env.render())
        self.frames += 1
        if self.alive and self.frames % 100 == 0:
            self.alive()

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        self.write_frame()
        return out

    def step(self, action):
        out = self.env.step(action)
        self.write_frame()
        return out


RENDER_ENVS = {}  # one rendering env per EnvSpec and process, made at its first video and kept for the later ones


def record_video(env_spec: EnvSpec, recipe, actor: nn.Module, seed: int, path: str, alive=None) -> None:
    """Plays the script's test episode of `seed` (recipe.play, as the evaluation does) on a rendering env of its
    own, with the skybox (rendering is the point here), and writes it to `path` (mp4, one frame per action). The
    evaluation's own envs never render, so the numbers do not depend on videos. `alive()`, when given, is called
    every 100 frames. The rendering env is made once per process and reused (each episode starts at its seed's
    reset): MuJoCo 3 frees a closed env's render context under whichever OpenGL context is current then, and the
    next env's first render segfaults."""
    import imageio

    os.makedirs(os.path.dirname(path), exist_ok=True)
    partial = f"{path[: -len('.mp4')]}.partial.mp4"  # renamed when complete: a video is whole or absent
    # a navigation env compiles its world when made and at every reset; MuJoCo 3's offscreen renderer segfaults on
    # the skybox's six star-field textures, so there its videos have the plain background
    MujocoWithoutSkybox.keep_skybox = not on_mujoco_3()
    try:
        if env_spec not in RENDER_ENVS:
            RENDER_ENVS[env_spec] = make_env(env_spec, render_mode="rgb_array")
        env = RENDER_ENVS[env_spec]
        fps = env.env.metadata.get("render_fps", 30) / env_spec.action_repeat
        with imageio.get_writer(partial, fps=fps) as video:
            recipe.play(FrameWriter(env, video, alive), actor, [seed])
    finally:
        MujocoWithoutSkybox.keep_skybox = False
    os.replace(partial, path)
