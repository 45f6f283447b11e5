"""A task's targets: the bar its policy is judged by, declared once per row of the task table
(``tasks/scenarios.py``) and read by ``evaluate``, ``sweep`` and the results page.

Targets are checked on the JSON an evaluation writes, in either engine and at any physics step:

* :class:`GaitTargets` on a schedule evaluation (``analysis/metrics.gait_metrics``): per command
  segment |mean v_x - v_x^cmd| [m/s] (tighter or looser bounds for the standing and the 10 km/h
  segments), survival, pelvis roll / pitch (/ yaw) RMS [deg], touchdown frequency [Hz] and Fig. 8
  clock agreement, the mirror symmetry of Sect. 5.2 [rad], leg overlap, and the share of control
  steps with a motor at its force limit at some physics substep (``physics_rate``);
* :class:`CourseTargets` on a steering course (``analysis/course.py``): per-axis mean error, tilt,
  clock agreement, survival;
* :class:`RobustnessTargets` on a robustness row (``analysis/robustness.py``): survival and the
  per-segment error under one test perturbation.

Each check is a :class:`Check`: the measured value, its bound and whether it is met. A missing
measurement (no steady samples, no touchdowns) is a missed target, never a met one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

TOP_SPEED_MIN = 2.7
"""[m/s] Segments commanded at or above this are the 10 km/h segments (2.78 m/s), which
``GaitTargets.top_speed_tol`` bounds."""
STANDING_MAX = 1e-6
"""[m/s] Segments commanded at or below this |v_x| are standing (0 km/h, stepping in place)."""
AERIAL_MIN = 0.02
"""Share of steady samples with both feet off the ground that makes an aerial phase (as
``analysis/metrics.AERIAL_THRESHOLD``)."""
GAIT_HZ_TOL = 0.15
"""[Hz] A touchdown frequency within this of ``GaitTargets.gait_hz`` is the commanded gait."""


@dataclass(frozen=True)
class Check:
    """One target on one evaluation: ``value`` against ``bound`` (``sense``: "<=" an upper bound,
    ">=" a lower bound on a fraction in [0, 1])."""

    value: Optional[float]
    bound: float
    sense: str = "<="

    @property
    def met(self) -> bool:
        if self.value is None or not math.isfinite(self.value):
            return False
        if self.sense == "<=":
            return self.value <= self.bound + 1e-12
        return self.value >= self.bound - 1e-12

    @property
    def ratio(self) -> float:
        """How far the value uses its bound, 0 = perfect, 1 = at the bound (``sweep``'s score):
        value / bound for an upper bound; the shortfall (1 - value) / (1 - bound) scaled to 1 at the
        bound for a lower bound on a fraction (survival, clock agreement); a missing value counts 10."""
        if self.value is None or not math.isfinite(self.value):
            return 10.0
        if self.sense == "<=":
            return self.value / self.bound if self.bound > 0 else (0.0 if self.value <= 0 else 10.0)
        short = max(0.0, 1.0 - self.value)
        room = 1.0 - self.bound
        return short / room if room > 0 else (0.0 if short <= 0 else 1.0 + 10.0 * short)

    def to_dict(self) -> dict:
        return {"value": self.value, "bound": self.bound, "sense": self.sense, "met": self.met}


@dataclass(frozen=True)
class GaitTargets:
    """Targets of a schedule evaluation (paper Sect. 5 and the issues' bars)."""

    segment_tol: float = 0.15
    """[m/s] Every segment's |mean v_x - v_x^cmd| (steady state)."""
    top_speed_tol: Optional[float] = None
    """[m/s] Bound of the 10 km/h segments (command >= ``TOP_SPEED_MIN``); None: ``segment_tol``."""
    standing_tol: Optional[float] = None
    """[m/s] Bound of the standing segments' drift |mean v_x|; None: ``segment_tol``."""
    survival: float = 1.0
    pelvis_rms_deg: Optional[float] = None
    """[deg] Pelvis roll and pitch RMS (and yaw with ``pelvis_yaw``) strictly below this."""
    pelvis_yaw: bool = False
    gait_hz: Optional[float] = 2.0
    """[Hz] Touchdown frequency of both feet (the 2 Hz clock of Fig. 8), within ``GAIT_HZ_TOL``."""
    clock_agreement: Optional[float] = 0.85
    """Minimum Fig. 8 clock agreement of either foot."""
    symmetry_rad: Optional[float] = None
    """[rad] Every motor's |d mu| and |d sigma| of the left/right comparison (Sect. 5.2)."""
    no_overlap: bool = False
    limit_step_fraction: Optional[float] = None
    """Share of control steps in which a motor's unclamped PD torque reaches its force limit at some
    physics substep (``physics_rate.torque.limit_step_fraction``); None: not a target."""
    aerial_phase: bool = False
    """Running (Sect. 5.3): at least ``AERIAL_MIN`` of the steady samples with no foot down."""
    no_stance_touchdown: bool = False
    """No debounced touchdown inside a foot's stance phase of the clock, at any physics substep
    (``physics_rate.contact.stance_touchdowns``)."""
    schedules: tuple[str, ...] = ()
    """Tasks whose schedule the gait evaluation runs on (empty: the task's own, or each one it draws
    from); how a steering task's policy is judged on fixed schedules."""


@dataclass(frozen=True)
class CourseTargets:
    """Targets of a steering course (scripted, combined or random commands)."""

    velocity_tol: float = 0.15
    """[m/s] Per-segment mean |v_x| and |v_y| error (heading frame)."""
    yaw_rate_tol: float = 0.2
    """[rad/s] Per-segment mean yaw-rate error."""
    tilt_rms_deg: float = 2.5
    clock_agreement: float = 0.85
    survival: float = 1.0


@dataclass(frozen=True)
class RobustnessTargets:
    """Targets under each test perturbation of ``analysis/robustness.py``."""

    survival: float = 1.0
    segment_tol: float = 0.2
    """[m/s] Every segment's |mean v_x - v_x^cmd| under the perturbation."""
    schedules: tuple[str, ...] = ()
    """Tasks whose schedule the robustness set runs on (empty: the task's own)."""


@dataclass(frozen=True)
class TerrainTest:
    """Targets on one fixed test terrain (``envs.terrain.TEST_TERRAINS``)."""

    terrain: str
    speeds_kmh: tuple[float, ...] = ()
    """Commanded speeds [km/h] whose segments must track within ``speed_tol`` (empty: none)."""
    speed_tol: Optional[float] = None
    """[m/s] |mean v_x - v_x^cmd| of each segment commanded at one of ``speeds_kmh``."""
    survival: float = 1.0
    survival_up_to_kmh: Optional[float] = None
    """[km/h] Judge ``survival`` at the end of the last segment before the first one commanded faster
    than this (issue 47 asks the steps "at 2-4 km/h" and the slopes "at 4 km/h": schedule b's 6 km/h
    segment is not theirs); None: at the end of the rollout. A report without per-segment survival
    (older) is judged at its end, which is never more lenient."""
    pelvis_rms_deg: Optional[float] = None
    """[deg] Pelvis roll and pitch RMS strictly below this; None: not a target."""
    max_loop_residual_mm: Optional[float] = 1.0
    """[mm] Largest loop-closure gap of the worlds that survived, over their whole rollout (the
    report's ``loop_residual_m.survivors``; issue 47: < 1 mm on slopes and stairs, in both engines);
    None: not a target. A world that fell counts for ``survival`` only, its whole episode excluded:
    the heel strikes of the stumble before a fall stretch the loops past 1 mm (C MuJoCo, the committed
    ``wbc_varying_robust`` on ``steps_down_6cm`` boxes, schedule b: up to 1.13 mm in the worlds that
    fell, at most 0.94 mm in those that survived ``slope_down_10deg``; 2-core CPU, 2026-12-25), a gap
    of the failure, not of the linkage. No survivor is no measurement: a missed target. A report
    without the key (older) is judged on its whole-rollout gap where every world survived, else missed."""

    def __post_init__(self):
        for name, unit in (("max_loop_residual_mm", "mm"), ("survival_up_to_kmh", "km/h")):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                      and v > 0):
                raise ValueError(f"TerrainTest.{name} must be a finite bound > 0 [{unit}] or None, got {v!r}")


@dataclass(frozen=True)
class TerrainTargets:
    """Targets of the terrain evaluation (``evaluate --terrain``), each test on ``schedule``'s commands."""

    tests: tuple[TerrainTest, ...]
    schedule: str = "wbc_varying_b"
    """The task whose schedule every terrain test follows (b: standing, then 2, 4 and 6 km/h for 5 s each)."""
    geometry: Optional[str] = None
    """The ground the judge builds (``evaluate --terrain-geometry``; ``envs.terrain.GEOMETRIES``); None: each
    test terrain's own (``TerrainConfig.geometry``)."""

    def __post_init__(self):
        from warp_humanoid.envs.terrain import GEOMETRIES

        if self.geometry is not None and self.geometry not in GEOMETRIES:
            raise ValueError(f"TerrainTargets.geometry must be one of {', '.join(GEOMETRIES)} or None, "
                             f"got {self.geometry!r}")


@dataclass(frozen=True)
class TaskTargets:
    """Everything a policy of one task is judged by; None parts are not evaluated."""

    gait: Optional[GaitTargets] = field(default_factory=GaitTargets)
    course: Optional[CourseTargets] = None
    robustness: Optional[RobustnessTargets] = None
    terrain: Optional[TerrainTargets] = None


def _get(d: dict, *path):
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def gait_checks(metrics: dict, t: GaitTargets) -> dict[str, Check]:
    """The checks of ``t`` on a schedule evaluation's metrics (``evaluate``'s JSON)."""
    out: dict[str, Check] = {}
    segs = _get(metrics, "velocity", "segments") or []
    if not segs:
        out["segments"] = Check(None, t.segment_tol)
    for i, s in enumerate(segs):
        cmd, v = s.get("cmd"), s.get("mean_vx")
        err = None if v is None or cmd is None else abs(v - cmd)
        tol = t.segment_tol
        if cmd is not None and cmd >= TOP_SPEED_MIN and t.top_speed_tol is not None:
            tol = t.top_speed_tol
        if cmd is not None and abs(cmd) <= STANDING_MAX and t.standing_tol is not None:
            tol = t.standing_tol
        out[f"segment_{i}"] = Check(err, tol)
    out["survival"] = Check(metrics.get("survival"), t.survival, ">=")
    if t.pelvis_rms_deg is not None:
        axes = ("roll", "pitch", "yaw") if t.pelvis_yaw else ("roll", "pitch")
        vals = [_get(metrics, "pelvis", f"{a}_rms_deg") for a in axes]
        worst = None if any(v is None for v in vals) else max(vals)
        out["pelvis"] = Check(worst, t.pelvis_rms_deg)
    if t.gait_hz is not None:
        hz = _get(metrics, "gait", "frequency_hz") or {}
        devs = [abs(hz[f] - t.gait_hz) for f in ("left", "right") if hz.get(f) is not None]
        out["gait_hz"] = Check(max(devs) if len(devs) == 2 else None, GAIT_HZ_TOL)
    if t.clock_agreement is not None:
        agree = _get(metrics, "gait", "clock_agreement") or {}
        vals = [agree.get(f) for f in ("left", "right")]
        out["clock_agreement"] = Check(None if None in vals else min(vals), t.clock_agreement, ">=")
    if t.symmetry_rad is not None:
        sym = metrics.get("symmetry") or {}
        vals = [v.get(k) for v in sym.values() if isinstance(v, dict) and "mean_abs_dmu" in v
                for k in ("mean_abs_dmu", "mean_abs_dsigma")]
        out["symmetry"] = Check(None if not vals or None in vals else max(vals), t.symmetry_rad)
    if t.no_overlap:
        out["no_overlap"] = Check(metrics.get("overlap_events"), 0.0)
    if t.limit_step_fraction is not None:
        out["limit_hits"] = Check(_get(metrics, "physics_rate", "torque", "limit_step_fraction"),
                                  t.limit_step_fraction)
    if t.aerial_phase:
        out["aerial_phase"] = Check(_get(metrics, "gait", "aerial_fraction"), AERIAL_MIN, ">=")
    if t.no_stance_touchdown:
        td = _get(metrics, "physics_rate", "contact", "stance_touchdowns") or {}
        out["no_stance_touchdown"] = Check(sum(td.values()) if len(td) == 2 else None, 0.0)
    return out


def course_checks(metrics: dict, t: CourseTargets) -> dict[str, Check]:
    """The checks of ``t`` on a course evaluation's metrics (``analysis/course.course_metrics``)."""
    e = metrics.get("max_mean_error") or {}
    agree = [a for a in (metrics.get("clock_agreement") or []) if a is not None]
    return {"survival": Check(metrics.get("survival"), t.survival, ">="),
            "vx": Check(e.get("vx"), t.velocity_tol), "vy": Check(e.get("vy"), t.velocity_tol),
            "yaw_rate": Check(e.get("yaw_rate"), t.yaw_rate_tol),
            "tilt": Check(metrics.get("tilt_rms_deg"), t.tilt_rms_deg),
            "clock_agreement": Check(min(agree) if agree else None, t.clock_agreement, ">=")}


def robustness_checks(row: dict, t: RobustnessTargets) -> dict[str, Check]:
    """The checks of ``t`` on one robustness row (``analysis/robustness.robustness_row``)."""
    errs = row.get("segment_abs_error") or []
    worst = None if not errs or any(e is None for e in errs) else max(errs)
    return {"survival": Check(row.get("survival"), t.survival, ">="), "segments": Check(worst, t.segment_tol)}


def judged_survival(report: dict, up_to_kmh: Optional[float]) -> Optional[float]:
    """A terrain report's survival: the fraction of worlds alive at the end of the rollout, or, with
    ``up_to_kmh``, at the end of the last segment before the first commanded faster than that
    (``velocity[i].survival``; the end of the rollout where no segment is faster or the report has no
    per-segment survival; None where the first segment is already faster: nothing to judge)."""
    segs = report.get("velocity") or []
    if up_to_kmh is None or not segs or any("survival" not in s for s in segs):
        return report.get("survival")
    fast = next((i for i, s in enumerate(segs) if s.get("cmd") is not None and s["cmd"] > up_to_kmh / 3.6 + 1e-6),
                None)
    if fast is None:
        return report.get("survival")
    return segs[fast - 1]["survival"] if fast > 0 else None


def terrain_checks(report: dict, t: TerrainTest) -> dict[str, Check]:
    """The checks of ``t`` on a terrain evaluation's report (``analysis/terrain_eval.terrain_report``);
    ``loop_residual`` in mm (``TerrainTest.max_loop_residual_mm``)."""
    out = {"survival": Check(judged_survival(report, t.survival_up_to_kmh), t.survival, ">=")}
    if t.speeds_kmh and t.speed_tol is not None:
        wanted = [v / 3.6 for v in t.speeds_kmh]
        errs = [None if s.get("mean_vx") is None else abs(s["mean_vx"] - s["cmd"]) for s in report.get("velocity") or []
                if s.get("cmd") is not None and any(abs(s["cmd"] - w) < 1e-6 for w in wanted)]
        out["speed"] = Check(None if not errs or None in errs else max(errs), t.speed_tol)
    if t.pelvis_rms_deg is not None:
        tilt = report.get("pelvis_tilt_deg") or {}
        vals = [tilt.get("roll_rms_deg"), tilt.get("pitch_rms_deg")]
        out["pelvis"] = Check(None if None in vals else max(vals), t.pelvis_rms_deg)
    if t.max_loop_residual_mm is not None:
        gap = report.get("loop_residual_m") or {}
        if "survivors" in gap:
            m = gap["survivors"]
        else:   # an older report: its whole rollout is the survivors' only where no world fell
            m = gap.get("whole_rollout") if report.get("survival") == 1.0 else None
        out["loop_residual"] = Check(None if m is None else 1e3 * m, t.max_loop_residual_mm)
    return out


def all_met(checks: dict[str, Check]) -> bool:
    return bool(checks) and all(c.met for c in checks.values())


__all__ = ["TOP_SPEED_MIN", "STANDING_MAX", "AERIAL_MIN", "GAIT_HZ_TOL", "Check", "GaitTargets", "CourseTargets",
           "RobustnessTargets", "TerrainTest", "TerrainTargets", "TaskTargets", "gait_checks", "course_checks",
           "robustness_checks", "judged_survival", "terrain_checks", "all_met",
           "task_targets"]


def task_targets(task: str) -> TaskTargets:
    """The targets of a registered task (its row of the task table; default ``TaskTargets()``)."""
    from warp_humanoid.envs.registry import task_spec

    t = task_spec(task).targets
    return TaskTargets() if t is None else t
