"""Drive a steerable policy by keyboard: key -> command change, and the terminal key reader.

Keys (arrow keys or WASD): up / w +v_x, down / s -v_x, left / a +yaw rate (turn left),
right / d -yaw rate, q / e side-step left / right (+-v_y), space: stand (all zero). Each press
changes its axis by one step (0.1 m/s, 0.1 m/s, 0.1 rad/s), clamped to the task's command
ranges (``envs/commands.CommandConfig``), so the command stays one the policy was trained on.
h switches heading mode on (target heading = the current one) and off: in it left / a and
right / d turn the target heading by +-15 deg instead, and the yaw-rate command follows it every
control step as the generator's heading mode does (``commands.heading_yaw_rate``: the task's
heading gain, clamped to the yaw-rate range); space also leaves it.

Without a display the keys come from the terminal (:class:`TerminalKeys`: stdlib ``termios``,
non-canonical, non-blocking; none when stdin is no terminal); with one, from ``mujoco.viewer``'s
key callback (GLFW key codes, :data:`GLFW_KEYS`). What the drive prints (status line, falls, key
hints, summary) is ``cli/drive_status.py``'s.
"""

from __future__ import annotations

import math
import os
import select
import sys
from dataclasses import dataclass, field

import numpy as np

STEP = (0.1, 0.1, 0.1)
"""Change of (v_x [m/s], v_y [m/s], yaw rate [rad/s]) per key press."""

KEYS: dict[str, tuple[int, float]] = {
    "up": (0, 1.0), "w": (0, 1.0), "down": (0, -1.0), "s": (0, -1.0),
    "left": (2, 1.0), "a": (2, 1.0), "right": (2, -1.0), "d": (2, -1.0),
    "q": (1, 1.0), "e": (1, -1.0),
}
"""Key name -> (command axis, direction)."""
STOP = " "
HEADING_KEY = "h"
"""Switches heading mode on and off."""
HEADING_STEP = math.radians(15.0)
"""Change of the target heading per left / right press in heading mode [rad] (left: counter-clockwise)."""

ESCAPES = {"\x1b[A": "up", "\x1b[B": "down", "\x1b[C": "right", "\x1b[D": "left"}
"""ANSI escape sequences of the arrow keys."""
GLFW_KEYS = {265: "up", 264: "down", 263: "left", 262: "right", 87: "w", 83: "s", 65: "a", 68: "d", 81: "q",
             69: "e", 32: STOP, 72: HEADING_KEY}
"""GLFW key codes (what ``mujoco.viewer``'s key callback receives) -> key names."""


@dataclass
class KeyboardCommand:
    """The command a person steers: ``press(key, psi)`` changes it; ``command`` is (v_x, v_y, yaw
    rate) and ``heading`` the target heading [rad] in heading mode (None: off); :meth:`target`
    is what to send for a robot of heading psi."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    command: np.ndarray = field(default_factory=lambda: np.zeros(3))
    heading_gain: float = 0.5
    heading: float | None = None

    @classmethod
    def for_config(cls, commands) -> "KeyboardCommand":
        """Limits and heading gain from a ``CommandConfig``."""
        return cls((commands.vx_range[0], commands.vy_range[0], commands.yaw_rate_range[0]),
                   (commands.vx_range[1], commands.vy_range[1], commands.yaw_rate_range[1]),
                   heading_gain=commands.heading_gain)

    def press(self, key: str, psi: float = 0.0) -> bool:
        """Apply one key (a name of :data:`KEYS`, a space or :data:`HEADING_KEY`) for a robot of
        heading ``psi`` [rad]; False if it is not a driving key."""
        from warp_humanoid.envs.commands import wrap_angle

        key = key.lower() if len(key) == 1 else key
        if key == STOP:
            self.command, self.heading = np.zeros(3), None
            return True
        if key == HEADING_KEY:
            self.heading = None if self.heading is not None else wrap_angle(float(psi))
            return True
        if key not in KEYS:
            return False
        axis, sign = KEYS[key]
        if axis == 2 and self.heading is not None:
            self.heading = wrap_angle(self.heading + sign * HEADING_STEP)
            return True
        c = self.command.copy()
        c[axis] = float(np.clip(round(c[axis] + sign * STEP[axis], 6), self.lo[axis], self.hi[axis]))
        self.command = c
        return True

    def target(self, psi: float) -> np.ndarray:
        """(v_x, v_y, yaw rate) to send to a robot of heading ``psi`` [rad]: ``command``, its yaw
        rate in heading mode from the heading law (gain, clamp to the yaw-rate range)."""
        from warp_humanoid.envs.commands import heading_yaw_rate

        if self.heading is None:
            return self.command.copy()
        limit = max(abs(self.lo[2]), abs(self.hi[2]))
        return np.array([self.command[0], self.command[1],
                         heading_yaw_rate(self.heading, psi, self.heading_gain, limit)])


def parse_keys(data: str) -> list[str]:
    """Key names in a chunk of terminal input (arrow escapes and single characters)."""
    out, i = [], 0
    while i < len(data):
        seq = data[i:i + 3]
        if seq in ESCAPES:
            out.append(ESCAPES[seq])
            i += 3
        else:
            out.append(data[i])
            i += 1
    return out


class TerminalKeys:
    """Non-blocking key reader of a terminal file descriptor (stdlib ``termios``): non-canonical,
    no echo while open; ``read()`` returns the keys typed since the last call."""

    def __init__(self, fd: int | None = None):
        self.fd = sys.stdin.fileno() if fd is None else fd
        self._saved = None

    def __enter__(self) -> "TerminalKeys":
        import termios
        import tty

        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        return self

    def __exit__(self, *exc) -> None:
        import termios

        if self._saved is not None:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)

    def read(self) -> list[str]:
        data = b""
        while select.select([self.fd], [], [], 0.0)[0]:
            chunk = os.read(self.fd, 64)
            if not chunk:
                break
            data += chunk
        return parse_keys(data.decode(errors="ignore"))


def has_display() -> bool:
    """Whether a window can open (an X or Wayland display)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def drive_keyboard(policy: str, duration_s: float = 600.0, video: str | None = None, keys=None) -> list:
    """The paced real-time loop: the ONNX ``policy`` in C MuJoCo, one control step per control
    period of wall time, the command from the keyboard (``keys``: a callable returning the key
    names pressed since the last call; default: the viewer with a display, the terminal without,
    none when stdin is no terminal). Prints what ``cli/drive_status.py`` shows (status, falls,
    hints, summary). Returns the qpos of every step (``video`` writes them as an MP4)."""
    import time

    from warp_humanoid.cli.drive_status import DriveStatus
    from warp_humanoid.deploy.sim2sim import MujocoEpisode
    from warp_humanoid.envs.registry import make_task_config

    ep = MujocoEpisode(policy)
    cfg = make_task_config(ep.meta["task"])
    if cfg.commands is None:
        raise ValueError(f"task {ep.meta['task']!r} has no command generator: --drive keyboard needs a steering "
                         "task (wbc_omni, legs_omni)")
    drive, frames, viewer, term = KeyboardCommand.for_config(cfg.commands), [], None, None
    if keys is None and has_display():
        import mujoco.viewer

        pending: list[str] = []
        viewer = mujoco.viewer.launch_passive(ep.m, ep.d, key_callback=lambda k: pending.append(GLFW_KEYS.get(k, "")))
        keys = lambda: [pending.pop(0) for _ in range(len(pending))]
    status = DriveStatus(ep.control_dt)
    keys_from = "keys from the viewer window" if viewer is not None else "keys from the terminal"
    if keys is None and not sys.stdin.isatty():
        keys, keys_from = (lambda: []), "no keys (stdin is no terminal): the command stays at standing"
    elif keys is None:
        term = TerminalKeys().__enter__()
        keys = term.read
    status.start(viewer is not None, keys_from)
    interrupted = False
    try:
        t_next = time.perf_counter()
        while status.elapsed_s < duration_s and (viewer is None or viewer.is_running()):  # falls reset ep.time
            for k in keys():
                if drive.press(k, ep.tilt()[2]):
                    status.command_changed(drive.command)
                else:
                    status.unknown_key(k)
            command = drive.target(ep.tilt()[2])
            ep.step(command)
            frames.append(ep.d.qpos.copy())
            status.record(ep.time, command, ep.velocity(), ep.contact())
            if (cause := ep.termination()) is not None:
                status.fell(cause, ep.time)
                ep.reset()
            if viewer is not None:
                viewer.sync()
            t_next += ep.control_dt
            time.sleep(max(0.0, t_next - time.perf_counter()))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if term is not None:
            term.__exit__()
        if viewer is not None:
            viewer.close()
    status.finish(interrupted)
    if video:
        from warp_humanoid.analysis.video import write_video

        write_video(ep.m, frames, ep.control_dt, video)
        print(f"[drive] wrote {video}")
    return frames


def drive_course(policy: str, num_worlds: int = 1) -> dict:
    """The scripted course (``envs/commands.COURSE``) in C MuJoCo; prints and returns its metrics."""
    from warp_humanoid.analysis.course import course_report, run_course_mujoco
    from warp_humanoid.cli.results_table import print_course
    from warp_humanoid.deploy.sim2sim import read_policy_metadata

    metrics = course_report(run_course_mujoco(policy, num_worlds), read_policy_metadata(policy)["task"], "mujoco")
    print_course(metrics)
    return metrics


__all__ = ["STEP", "KEYS", "HEADING_KEY", "HEADING_STEP", "GLFW_KEYS", "KeyboardCommand", "parse_keys", "TerminalKeys",
           "has_display", "drive_keyboard", "drive_course"]
