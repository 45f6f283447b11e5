"""Replay recorded ``qpos`` frames of one world in C MuJoCo: an MP4 through the offscreen
renderer (headless: ``MUJOCO_GL=egl`` or ``osmesa``; :func:`prefer_headless_gl` chooses egl for a
tool run without a display) and imageio, or the interactive viewer. Imports mujoco only inside
the functions, so that ``prefer_headless_gl`` can run before MuJoCo reads ``MUJOCO_GL``."""

from __future__ import annotations

import time

import numpy as np


def write_video(mjm: mujoco.MjModel, frames: list[np.ndarray], control_dt: float, path: str,
                width: int = 640, height: int = 480) -> None:
    import mujoco

    try:
        import imageio.v2 as imageio
    except ImportError as e:
        raise RuntimeError("video export needs imageio and imageio-ffmpeg: pip install -e '.[video]'") from e
    d = mujoco.MjData(mjm)
    fps = 1.0 / control_dt
    with mujoco.Renderer(mjm, height=height, width=width) as r, imageio.get_writer(path, fps=fps) as w:
        for q in frames:
            d.qpos[:] = q
            mujoco.mj_forward(mjm, d)
            r.update_scene(d, camera="track")
            w.append_data(r.render())


HEADLESS_GL = "egl"
"""MuJoCo's OpenGL backend for offscreen rendering without a display (``MUJOCO_GL``)."""


def prefer_headless_gl() -> None:
    """Without a display, and before ``mujoco`` is first imported (it reads ``MUJOCO_GL`` then),
    choose the headless backend unless the user chose one."""
    import os
    import sys

    if "mujoco" in sys.modules or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return
    os.environ.setdefault("MUJOCO_GL", HEADLESS_GL)


def offscreen_rendering_problem() -> str | None:
    """Why MuJoCo's offscreen renderer cannot run in this process (no OpenGL context), or None."""
    import warnings

    import mujoco

    m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # GLFW's warnings of a missing display
            with mujoco.Renderer(m, height=8, width=8):
                return None
    except Exception as e:  # mujoco.FatalError, or a GL library error of the backend
        first = str(e).split(",")[0].splitlines()[0] if str(e) else ""
        return f"{type(e).__name__}: {first}"


def replay_in_viewer(mjm: mujoco.MjModel, frames: list[np.ndarray], control_dt: float) -> None:
    import mujoco.viewer

    d = mujoco.MjData(mjm)
    with mujoco.viewer.launch_passive(mjm, d) as v:
        for q in frames:
            if not v.is_running():
                break
            d.qpos[:] = q
            mujoco.mj_forward(mjm, d)
            v.sync()
            time.sleep(control_dt)
