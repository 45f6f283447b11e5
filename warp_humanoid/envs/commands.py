"""The omnidirectional velocity command generator's configuration and the evaluation courses.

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
  +-max|yaw_rate_range|);
* with probability ``fast_fraction`` the draw's v_x is uniform in the top band [``fast_vx``,
  ``vx_range[1]``] instead (v_y and the yaw rate as drawn): more practice at the top speeds, where
  the steering policies track worst.

The draws come from Warp's counter-based RNG with their own seed, derived from ``EnvConfig.seed``
(:func:`command_seed`), so the reset noise stream is untouched.

A course (:data:`Course`) is segments of held commands that the evaluation runs in both engines
(``analysis/course.py``): the scripted one axis at a time (:data:`COURSE`), the combined one
(:data:`COMBINED_COURSE`, with a heading segment), random ones (:func:`random_courses`: per
world, commands drawn on the host from the ranges) and the top-speed diagnostic
(:data:`TOP_SPEED_COURSE`). Light: neither Warp nor torch.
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
    fast_fraction: float = 0.0
    """Probability that a draw's v_x comes from the top band [fast_vx, vx_range[1]] (0: uniform only)."""
    fast_vx: float = 2.2
    """Lower end of the top v_x band [m/s]; inside ``vx_range`` where ``fast_fraction`` > 0. The
    committed steering policies' random-command v_x errors grow past 2.2 m/s (docs/results.md)."""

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
        for name in ("standing_fraction", "heading_fraction", "fast_fraction"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ValueError(f"CommandConfig.{name} is a probability in [0, 1], got {v!r}")
        if not (isinstance(self.heading_gain, (int, float)) and math.isfinite(self.heading_gain)
                and self.heading_gain > 0.0):
            raise ValueError(f"CommandConfig.heading_gain must be a finite number > 0 [1/s], got {self.heading_gain!r}")
        if not (isinstance(self.fast_vx, (int, float)) and math.isfinite(self.fast_vx)):
            raise ValueError(f"CommandConfig.fast_vx must be a finite number [m/s], got {self.fast_vx!r}")
        if self.fast_fraction > 0.0 and not self.vx_range[0] <= self.fast_vx <= self.vx_range[1]:
            raise ValueError(f"CommandConfig.fast_vx {self.fast_vx!r} must lie in vx_range {self.vx_range!r} "
                             f"when fast_fraction > 0 (the top band is [fast_vx, vx_range[1]])")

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
    """One segment of a course: a constant command for ``duration`` seconds, or, with ``heading``
    set, a constant (v_x, v_y) and a target heading [rad] (world z, counter-clockwise, the frame
    of the pelvis heading psi) whose yaw-rate command follows :func:`heading_yaw_rate` every
    control step, as the generator's heading mode does (``yaw_rate`` is then 0)."""

    name: str
    vx: float
    vy: float
    yaw_rate: float
    duration: float
    heading: float | None = None

    def __post_init__(self) -> None:
        values = (self.vx, self.vy, self.yaw_rate, self.duration) + (() if self.heading is None else (self.heading,))
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise ValueError(f"course segment {self.name!r}: command, duration and heading must be finite numbers")
        if not self.duration > 0.0:
            raise ValueError(f"course segment {self.name!r}: duration must be > 0 s, got {self.duration!r}")
        if self.heading is not None and self.yaw_rate != 0.0:
            raise ValueError(f"course segment {self.name!r}: a heading segment's yaw rate comes from its heading, "
                             f"so yaw_rate must be 0, got {self.yaw_rate!r}")


Course = tuple[CourseSegment, ...]
"""A course: segments one after the other from t = 0, the same for every world, or (a random
course) one per world with the same segment durations (:func:`world_courses`)."""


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
"""The fixed 30 s course that play (``--drive course``) and evaluate run in both engines, one axis
at a time (and one curve)."""

COURSE_DURATION = sum(s.duration for s in COURSE)

COMBINED_COURSE: Course = (
    CourseSegment("stand", 0.0, 0.0, 0.0, 2.0),
    CourseSegment("heading left 90 deg", 1.0, 0.0, 0.0, 5.0, heading=0.5 * math.pi),
    CourseSegment("forward turning", 1.2, 0.0, 0.6, 4.0),
    CourseSegment("side-step turning", 0.0, 0.3, -0.6, 4.0),
    CourseSegment("diagonal", 0.8, -0.3, 0.0, 4.0),
    CourseSegment("backward turning", -0.8, 0.0, 0.5, 4.0),
    CourseSegment("curve 2 m/s", 2.0, 0.0, -0.5, 4.0),
    CourseSegment("forward 2.5 m/s", 2.5, 0.0, 0.0, 4.0),
    CourseSegment("stand", 0.0, 0.0, 0.0, 2.0),
)
"""The 33 s course of combined commands, every component inside the default ``CommandConfig``
ranges: a heading segment (1 m/s while turning to psi = +90 deg, world frame: from the start's
psi ~ 0 the yaw-rate command starts at 0.79 rad/s), forward / sideways / backward while turning,
diagonal, a 2 m/s curve and 2.5 m/s forward."""

TOP_SPEED_COURSE: Course = (
    CourseSegment("stand", 0.0, 0.0, 0.0, 2.0),
    CourseSegment("6 km/h", 1.667, 0.0, 0.0, 4.0),
    CourseSegment("8 km/h", 2.222, 0.0, 0.0, 4.0),
    CourseSegment("10 km/h", 2.778, 0.0, 0.0, 5.0),
    CourseSegment("3.0 m/s", 3.0, 0.0, 0.0, 5.0),
    CourseSegment("3.3 m/s", 3.3, 0.0, 0.0, 5.0),
)
"""A 25 s diagnostic, not a bar: straight ahead up to 10 km/h and then past the default v_x range
(3.0 and 3.3 m/s, commands the policy never trained on). A policy that runs faster when commanded
past its range has the speed and undershoots the edge of its range; one that does not lacks it."""

FIXED_COURSES: dict[str, Course] = {"scripted": COURSE, "combined": COMBINED_COURSE, "top_speed": TOP_SPEED_COURSE}
"""The courses that are the same for every world, by the name ``evaluate --course`` takes."""

JUDGED_COURSES = ("scripted", "combined", "random")
"""The courses a steering task is judged on (the sweep's evaluation, the sign-off report): the
scripted and combined ones of :data:`FIXED_COURSES` and the random draws; ``top_speed`` is a
diagnostic, not a bar."""

RANDOM_SEGMENT_S = 4.0
"""How long each command of a random course is held [s]."""


def wrap_angle(a):
    """``a`` [rad] (a number or NumPy array) wrapped to [-pi, pi), as ``observations.wrap_angle``."""
    import numpy as np

    a = np.asarray(a, dtype=np.float64)
    out = a - 2.0 * math.pi * np.floor((a + math.pi) / (2.0 * math.pi))
    return float(out) if out.ndim == 0 else out


def heading_yaw_rate(target, psi, gain: float, max_yaw_rate: float):
    """The heading mode's yaw-rate command [rad/s]: clamp(gain * wrap(target - psi), +-max_yaw_rate);
    ``target``, ``psi`` [rad] (numbers or NumPy arrays), ``gain`` [1/s]. The host twin of
    ``observations.command_kernel``'s heading law."""
    import numpy as np

    out = np.clip(gain * np.asarray(wrap_angle(np.asarray(target, dtype=np.float64) - psi)), -max_yaw_rate,
                  max_yaw_rate)
    return float(out) if out.ndim == 0 else out


def course_segment_at(course: Course, t: float) -> CourseSegment:
    """The segment of ``course`` at time ``t`` [s]: the last one whose start is <= t (the first one
    before 0; the last one after the end)."""
    seg, start = course[0], 0.0
    for s in course:
        if start <= t:
            seg = s
        start += s.duration
    return seg


def course_command(course: Course, t: float, psi: float, commands: CommandConfig | None) -> tuple[float, float, float]:
    """(v_x, v_y, yaw rate) of ``course`` at time ``t`` [s] for a robot of heading ``psi`` [rad]: a
    heading segment's yaw rate from :func:`heading_yaw_rate` with the gain and clamp of
    ``commands`` (required for heading segments)."""
    s = course_segment_at(course, t)
    if s.heading is None:
        return (s.vx, s.vy, s.yaw_rate)
    if commands is None:
        raise ValueError(f"course segment {s.name!r} has a target heading: it needs the task's CommandConfig "
                         "(heading gain and clamp)")
    return (s.vx, s.vy, heading_yaw_rate(s.heading, psi, commands.heading_gain, commands.max_yaw_rate))


def random_course_commands(commands: CommandConfig, num_worlds: int, draws: int, seed: int = 0):
    """(num_worlds, draws, 3) float64 commands, each component uniform in its ``commands`` range
    (no standing or heading draws): world w's from NumPy's ``default_rng([seed, w])``, so a world's
    draws do not depend on how many worlds are drawn, and both engines get the same ones."""
    import numpy as np

    for name, v in (("num_worlds", num_worlds), ("draws", draws)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be an int >= 1, got {v!r}")
    lo = np.array([commands.vx_range[0], commands.vy_range[0], commands.yaw_rate_range[0]])
    hi = np.array([commands.vx_range[1], commands.vy_range[1], commands.yaw_rate_range[1]])
    return np.stack([lo + np.random.default_rng([int(seed), w]).uniform(0.0, 1.0, (draws, 3)) * (hi - lo)
                     for w in range(num_worlds)])


def random_courses(commands: CommandConfig, num_worlds: int, draws: int, seed: int = 0,
                   duration: float = RANDOM_SEGMENT_S) -> tuple[Course, ...]:
    """One course per world of ``draws`` segments ("w<world> draw <i>"), each a
    :func:`random_course_commands` command held ``duration`` seconds."""
    c = random_course_commands(commands, num_worlds, draws, seed)
    return tuple(tuple(CourseSegment(f"w{w} draw {i}", *(float(x) for x in c[w, i]), duration) for i in range(draws))
                 for w in range(num_worlds))


def world_courses(course: Course | tuple[Course, ...], num_worlds: int) -> tuple[Course, ...]:
    """One course per world: ``course`` for all, or the given per-world courses, which must be
    ``num_worlds`` with the same segment durations (ValueError otherwise)."""
    if course and isinstance(course[0], CourseSegment):
        return (tuple(course),) * num_worlds
    courses = tuple(tuple(c) for c in course)
    if len(courses) != num_worlds:
        raise ValueError(f"{len(courses)} per-world courses for {num_worlds} worlds")
    if len({tuple(s.duration for s in c) for c in courses}) != 1:
        raise ValueError("per-world courses must have the same segment durations")
    return courses


def course_duration(course: Course | tuple[Course, ...]) -> float:
    """Length [s] of a course (of the first one of per-world courses, which share their timing)."""
    first = course if course and isinstance(course[0], CourseSegment) else course[0]
    return float(sum(s.duration for s in first))


def course_overrides(course: Course | tuple[Course, ...] = COURSE) -> dict:
    """EnvConfig overrides for running ``course`` (``analysis.course.run_course_warp`` sets each
    world's command every control step through the generator's ``set_command``): episodes long
    enough for the whole course."""
    return {"episode_length_s": course_duration(course) + 1.0}


def course_schedule(course: Course = COURSE) -> tuple[tuple[float, float, float, float], ...]:
    """A course without heading segments as an ``EnvConfig.command_schedule``: (start [s], v_x,
    v_y, yaw rate) segments."""
    out, t = [], 0.0
    for s in course:
        if s.heading is not None:
            raise ValueError(f"course segment {s.name!r} has a target heading, which a command schedule cannot hold")
        out.append((t, s.vx, s.vy, s.yaw_rate))
        t += s.duration
    return tuple(out)


__all__ = ["COMMAND_AXES", "COURSE", "COURSE_DURATION", "COMBINED_COURSE", "FIXED_COURSES", "JUDGED_COURSES",
           "RANDOM_SEGMENT_S",
           "TOP_SPEED_COURSE", "Course",
           "CommandConfig", "CourseSegment", "command_seed", "course_command", "course_duration", "course_overrides",
           "course_schedule", "course_segment_at", "heading_yaw_rate", "random_course_commands", "random_courses",
           "world_courses", "wrap_angle"]
