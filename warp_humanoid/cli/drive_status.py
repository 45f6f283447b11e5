"""What the keyboard drive prints: a status line a few times a second (the command next to the
measured heading-frame velocity and yaw rate, the gait frequency, alive or fallen), a line per fall
and its automatic reset, a one-line hint for a key that does nothing, and a summary at the end.

On a terminal the status line is rewritten in place; in a log file each status is a line of its own.
"""

from __future__ import annotations

import sys
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Optional, TextIO

import numpy as np

STATUS_PERIOD_S = 0.25
"""Simulated seconds between two status lines (the drive runs in real time: 4 lines a second)."""
GAIT_WINDOW_S = 3.0
"""Simulated seconds of foot contacts the gait frequency is estimated over."""
KEY_HELP = "arrows / WASD: v_x and yaw rate, q / e: side-step, h: heading mode, space: stand, Ctrl-C: quit"


def format_velocity(v) -> str:
    """``v_x +0.50 v_y +0.00 m/s, yaw rate +0.10 rad/s``."""
    return f"v_x {v[0]:+.2f} v_y {v[1]:+.2f} m/s, yaw rate {v[2]:+.2f} rad/s"


def gait_frequency(contact: np.ndarray, dt: float) -> Optional[float]:
    """Touchdowns per second of one foot [Hz], averaged over the feet, of a (K, 2) bool contact
    history sampled every ``dt`` s (debounced touchdowns, ``analysis.metrics.touchdowns``); None
    with fewer than two touchdowns of a foot."""
    from warp_humanoid.analysis.metrics import touchdowns

    if len(contact) < 2:
        return None
    events = touchdowns(np.asarray(contact, dtype=bool)[:, None, :], np.ones((len(contact), 1), dtype=bool))[:, 0]
    rates = []
    for foot in range(events.shape[1]):
        ks = np.flatnonzero(events[:, foot])
        if ks.size >= 2:
            rates.append((ks.size - 1) / ((ks[-1] - ks[0]) * dt))
    return float(np.mean(rates)) if rates else None


@dataclass
class DriveStatus:
    """The drive's console output; ``record`` every control step, ``fell`` on a fall."""

    control_dt: float
    stream: TextIO = field(default_factory=lambda: sys.stdout)
    period_s: float = STATUS_PERIOD_S

    def __post_init__(self) -> None:
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.steps = 0
        self.falls: Counter = Counter()
        self.command_changes = 0
        self.hinted: set[str] = set()
        self._window: list[np.ndarray] = []
        self._contact: deque = deque(maxlen=max(2, int(round(GAIT_WINDOW_S / self.control_dt))))
        self._abs_error = np.zeros(3)
        self._command = np.zeros(3)
        self._open_line = False

    def _emit(self, text: str, status: bool = False) -> None:
        if self.tty:
            end = "" if status else "\n"
            self.stream.write("\r\x1b[K" + text + end)
            self._open_line = status
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def start(self, viewer: bool, keys: str) -> None:
        """The first lines: the keys, where they come from (``keys``), whether a viewer shows the robot."""
        self._emit(f"[drive] {KEY_HELP}")
        if not viewer:
            self._emit(f"[drive] no viewer (no display): the status line below shows what the robot does "
                       f"(--video FILE records it); {keys}")

    @property
    def elapsed_s(self) -> float:
        """Simulated seconds of the drive, across falls and resets."""
        return self.steps * self.control_dt

    def command_changed(self, command) -> None:
        self.command_changes += 1
        self._command = np.asarray(command, dtype=float).copy()

    def unknown_key(self, key: str) -> None:
        """A one-line hint, once per key that does nothing."""
        if key in self.hinted:
            return
        self.hinted.add(key)
        shown = repr(key) if key else "that key"
        self._emit(f"[drive] {shown} does nothing; {KEY_HELP}")

    def record(self, t: float, command, velocity, contact) -> None:
        """One control step at episode time ``t``: the command, the measured (v_x, v_y in the heading
        frame, yaw rate) and the (2,) sole contact; prints the status line when one is due."""
        command = np.asarray(command, dtype=float)
        v = np.asarray(velocity, dtype=float)
        self._command = command.copy()
        self.steps += 1
        self._abs_error += np.abs(v - command)
        self._window.append(v)
        self._contact.append(np.asarray(contact, dtype=bool))
        if len(self._window) * self.control_dt >= self.period_s - 1e-9:
            self._emit(self.line(t), status=True)
            self._window.clear()

    def line(self, t: float) -> str:
        measured = np.mean(self._window, axis=0) if self._window else np.zeros(3)
        f = gait_frequency(np.array(self._contact), self.control_dt)
        gait = f"gait {f:.1f} Hz" if f is not None else "gait - Hz"
        return (f"[drive] t {t:6.2f} s | command {format_velocity(self._command)} | measured "
                f"{format_velocity(measured)} | {gait} | alive")

    def fell(self, cause: str, t: float) -> None:
        """A fall ends the episode: one line, and the gait estimate starts afresh after the reset."""
        self.falls[cause] += 1
        self._contact.clear()
        self._window.clear()
        self._emit(f"[drive] FALLEN ({cause}) at t = {t:.2f} s: reset to standing, the command is kept")

    def summary(self, interrupted: bool) -> str:
        sim_s = self.elapsed_s
        how = "stopped by Ctrl-C" if interrupted else "ended"
        falls = sum(self.falls.values())
        causes = ", ".join(f"{c} x{n}" for c, n in self.falls.items())
        fall_text = f"{falls} fall{'s' if falls != 1 else ''}" + (f" ({causes})" if causes else "")
        err = self._abs_error / max(self.steps, 1)
        return (f"[drive] {how} after {sim_s:.1f} s: {fall_text}, {self.command_changes} command "
                f"change{'s' if self.command_changes != 1 else ''}; mean |error| v_x {err[0]:.2f} m/s, "
                f"v_y {err[1]:.2f} m/s, yaw rate {err[2]:.2f} rad/s")

    def finish(self, interrupted: bool) -> None:
        if self._open_line:
            self.stream.write("\n")
        self._emit(self.summary(interrupted))


__all__ = ["STATUS_PERIOD_S", "GAIT_WINDOW_S", "KEY_HELP", "format_velocity", "gait_frequency", "DriveStatus"]
