"""The omnidirectional velocity command generator's configuration and the scripted course.

A command is (v_x, v_y, yaw rate): v_x forward and v_y left in the heading frame [m/s] (the world
turned about z by the pelvis heading psi), the yaw rate about world z [rad/s], counter-clockwise
positive (Sect. 2.1 axes). With ``EnvConfig.commands`` set, every world draws its own command on
the device (``observations.command_kernel``, inside the captured control step):

* at reset and then at random times: each draw also draws the time to the next one, uniform in
  ``resample_s``;
* each component uniform in its range; with probability ``standing_fraction`` the draw is a
  standing command (all zero);
* with probability ``heading_fraction`` the draw is a target heading, uniform in [-pi, pi), and
  the yaw-rate command follows it every control step: clamp(heading_gain * wrap(target - psi),
  +-max|yaw_rate_range|).

The draws come from Warp's counter-based RNG with their own seed, derived from ``EnvConfig.seed``
(:func:`command_seed`), so the reset noise stream is untouched. Light: neither Warp nor torch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

COMMAND_AXES = ("vx", "vy", "yaw_rate")
"""Components of a command, in order; units m/s, m/s, rad/s."""


@dataclass(frozen=True)
class CommandConfig:
    """Ranges and timing of the on-device command generator (see the module docstring)."""

    vx_range: tuple[float, float] = (-1.1, 2.8)
    """Forward velocity command range [m/s] in the heading frame (2.8 m/s ~ the paper's 10 km/h)."""
    vy_range: tuple[float, float] = (-0.5, 0.5)
    """Lateral velocity command range [m/s], left positive."""
    yaw_rate_range: tuple[float, float] = (-1.0, 1.0)
    """Yaw-rate command range [rad/s], counter-clockwise positive."""
    resample_s: tuple[float, float] = (3.0, 8.0)
    """Time to the next draw [s], uniform in this range (drawn with each command)."""
    standing_fraction: float = 0.1
    """Probability that a draw is the standing command (0, 0, 0)."""
    heading_fraction: float = 0.0
    """Probability that a draw is a target heading instead of a yaw rate (heading mode)."""
    heading_gain: float = 0.5
    """Heading mode: yaw-rate command per radian of heading error [1/s]."""

    def __post_init__(self) -> None:
        for name in ("vx_range", "vy_range", "yaw_rate_range", "resample_s"):
            v = getattr(self, name)
            try:
                lo, hi = (float(x) for x in v)
            except (TypeError, ValueError):
                raise ValueError(f"CommandConfig.{name} must be a (low, high) pair, got {v!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"CommandConfig.{name} must be finite with low <= high, got {v!r}")
            object.__setattr__(self, name, (lo, hi))
        if not self.resample_s[0] > 0.0:
            raise ValueError(f"CommandConfig.resample_s must be > 0 s, got {self.resample_s!r}")
        for name in ("standing_fraction", "heading_fraction"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ValueError(f"CommandConfig.{name} is a probability in [0, 1], got {v!r}")
        if not (isinstance(self.heading_gain, (int, float)) and math.isfinite(self.heading_gain)
                and self.heading_gain > 0.0):
            raise ValueError(f"CommandConfig.heading_gain must be a finite number > 0 [1/s], got {self.heading_gain!r}")

    @property
    def max_yaw_rate(self) -> float:
        """Clamp of the heading mode's yaw-rate command [rad/s]."""
        return max(abs(self.yaw_rate_range[0]), abs(self.yaw_rate_range[1]))


def command_seed(env_seed: int) -> int:
    """Seed of the command stream (int32) for an environment seed: a fixed odd-multiplier hash, so
    it differs from the reset noise's seed ``env_seed`` and is reproducible."""
    return int((int(env_seed) * 2654435761 + 0x5BD1E995) % (2 ** 31 - 1))


@dataclass(frozen=True)
class CourseSegment:
    """One segment of the scripted course: a constant command for ``duration`` seconds."""

    name: str
    vx: float
    vy: float
    yaw_rate: float
    duration: float


COURSE: tuple[CourseSegment, ...] = (
    CourseSegment("stand", 0.0, 0.0, 0.0, 3.0),
    CourseSegment("forward", 1.0, 0.0, 0.0, 4.0),
    CourseSegment("turn in place", 0.0, 0.0, 0.8, 3.0),
    CourseSegment("side-step left", 0.0, 0.3, 0.0, 3.0),
    CourseSegment("curve", 1.5, 0.0, 0.5, 4.0),
    CourseSegment("backward", -0.5, 0.0, 0.0, 3.0),
    CourseSegment("side-step right", 0.0, -0.3, 0.0, 3.0),
    CourseSegment("forward fast", 2.5, 0.0, 0.0, 4.0),
    CourseSegment("stand", 0.0, 0.0, 0.0, 3.0),
)
"""The fixed 30 s course that play (``--drive course``) and evaluate run in both engines."""

COURSE_DURATION = sum(s.duration for s in COURSE)


def course_overrides(course: tuple[CourseSegment, ...] = COURSE) -> dict:
    """EnvConfig overrides that drive every world through ``course``: its schedule, no generator,
    episodes long enough for the whole course."""
    return {"commands": None, "command_schedule": course_schedule(course), "alt_command_schedules": (),
            "episode_length_s": sum(s.duration for s in course) + 1.0}


def course_schedule(course: tuple[CourseSegment, ...] = COURSE) -> tuple[tuple[float, float, float, float], ...]:
    """The course as an ``EnvConfig.command_schedule``: (start [s], v_x, v_y, yaw rate) segments."""
    out, t = [], 0.0
    for s in course:
        out.append((t, s.vx, s.vy, s.yaw_rate))
        t += s.duration
    return tuple(out)


__all__ = ["COMMAND_AXES", "COURSE", "COURSE_DURATION", "CommandConfig", "CourseSegment", "command_seed",
           "course_overrides", "course_schedule"]
