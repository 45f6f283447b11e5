"""The sign-off report of a policy (``evaluate --report DIR``): one Markdown page with its figures and JSONs.

For every engine (the batched Warp env, C MuJoCo) and every physics step (1 ms, the evaluation
step, and the step the policy was trained at, where known and different) it runs:

* the paper's velocity schedules a-d (``wbc_varying_a``..``d``): per-segment v_x tracking, pelvis
  tilt and, at the physics rate, the fraction of each segment's control steps with a motor at
  its force limit (``analysis/physics_rate.py``);
* the scripted steering course (``envs/commands.COURSE``, ``analysis/course.py``): per-axis
  tracking of (v_x, v_y, yaw rate), survival, tilt;
* the robustness set (``analysis/robustness.py``) on one schedule: survival and per-segment error
  under each fixed perturbation.

and checks the targets of the deployment issue: schedule segments within 0.15 m/s, course
survival 100 % with per-axis errors <= 0.15 m/s / 0.2 rad/s, each perturbation survival 100 % with
segments within 0.2 m/s, a motor at its limit in <= 1 % of control steps, pelvis < 2.5 deg RMS.
Files in DIR: ``report.md``, ``<engine>_<step>ms_{schedules,course,robustness}.json`` and
``<engine>_<step>ms_{velocity,torque_limits,contacts}.png``. Velocities: v_x, v_y [m/s] in the
heading frame, yaw rate [rad/s] about world z; torque ratios: |unclamped PD torque| / limit.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from warp_humanoid.analysis.course import CourseRecord
from warp_humanoid.analysis.metrics import Rollout
from warp_humanoid.analysis.robustness import PERTURBATION, PERTURBATIONS
from warp_humanoid.envs.commands import COURSE, CourseSegment

EVALUATION_STEP = 0.001
"""The physics step [s] every policy is signed off at (the model's, Sect. 3.1)."""
SCHEDULES = ("wbc_varying_a", "wbc_varying_b", "wbc_varying_c", "wbc_varying_d")
"""The paper's time-varying schedules (Fig. 21), by the task that holds each."""
ENGINES = ("warp", "mujoco")
SCHEDULE_TOL = 0.15     # [m/s] per segment
COURSE_TOL = (0.15, 0.15, 0.2)   # v_x, v_y [m/s], yaw rate [rad/s]
ROBUST_TOL = 0.2        # [m/s] per segment under a perturbation
LIMIT_FRACTION = 0.01   # control steps with a motor at its force limit
TILT_RMS_DEG = 2.5      # pelvis roll / pitch RMS


@dataclass(frozen=True)
class ReportConfig:
    """What one report runs (see the module docstring)."""

    task: str
    policy: str
    """A ``model_*.pt`` checkpoint (Warp only) or an exported ``.onnx`` (both engines)."""
    engines: tuple[str, ...] = ENGINES
    physics_dts: tuple[float, ...] = (EVALUATION_STEP,)
    """Physics steps [s] (``report_steps``), each dividing the 25 ms control period."""
    num_envs: int = 16
    duration_s: Optional[float] = None
    """Simulated seconds of every item; None: each item's own (20 s a schedule, the 30 s course)."""
    steady_after: float = 3.0
    """Start of the steady-state window of the schedule metrics [s]."""
    schedules: tuple[str, ...] = SCHEDULES
    perturbations: tuple[str, ...] = tuple(p.name for p in PERTURBATIONS)
    robustness_schedule: str = "wbc_varying_b"
    """The schedule the perturbations run on (0 / 2 / 4 / 6 km/h: standing, then walking)."""
    device: Optional[str] = None
    seed: int = 0

    def __post_init__(self) -> None:
        unknown = [e for e in self.engines if e not in ENGINES]
        if unknown or not self.engines:
            raise ValueError(f"engines {list(self.engines)}: allowed {', '.join(ENGINES)}")
        if "mujoco" in self.engines and not str(self.policy).endswith(".onnx"):
            raise ValueError(f"C MuJoCo runs exported .onnx policies, not {str(self.policy)!r}")
        bad = [p for p in self.perturbations if p not in PERTURBATION]
        if bad:
            raise ValueError(f"unknown perturbation(s) {', '.join(bad)}; known: {', '.join(PERTURBATION)}")
        if self.num_envs < 1 or (self.duration_s is not None and not self.duration_s > 0):
            raise ValueError(f"num_envs must be >= 1 and duration_s > 0, got {self.num_envs}, {self.duration_s}")
        if not self.physics_dts or any(not (0 < dt <= 0.01) for dt in self.physics_dts):
            raise ValueError(f"physics_dts must be steps in (0, 0.01] s, got {self.physics_dts}")


def report_steps(training_dt: Optional[float]) -> tuple[float, ...]:
    """The physics steps [s] of a report: 1 ms, then the training step where known and different."""
    if training_dt is None or math.isclose(training_dt, EVALUATION_STEP, rel_tol=1e-9):
        return (EVALUATION_STEP,)
    return (EVALUATION_STEP, float(training_dt))


def training_step(policy: str) -> Optional[float]:
    """The step [s] ``policy`` was trained at: an ONNX's ``training_physics_dt``, a checkpoint's
    run ``config.json``; None where unknown."""
    if str(policy).endswith(".onnx"):
        from warp_humanoid.deploy.sim2sim import read_policy_metadata

        return read_policy_metadata(policy).get("training_physics_dt")
    from warp_humanoid.rl.checkpoint import run_physics_dt

    return run_physics_dt(policy)


def course_prefix(duration_s: Optional[float], course: tuple[CourseSegment, ...] = COURSE) -> tuple[CourseSegment, ...]:
    """The first ``duration_s`` seconds of ``course`` (the last segment cut short); None: all of it."""
    if duration_s is None:
        return course
    out, t = [], 0.0
    for s in course:
        if t >= duration_s - 1e-9:
            break
        out.append(CourseSegment(s.name, s.vx, s.vy, s.yaw_rate, min(s.duration, duration_s - t)))
        t += s.duration
    return tuple(out)


# ----------------------------------------------------------------------------- runs


def run_schedule(cfg: ReportConfig, engine: str, schedule: str, physics_dt: float) -> tuple[Rollout, dict]:
    """(rollout, gait metrics) of ``cfg.policy`` on the command schedule of task ``schedule``."""
    from warp_humanoid.analysis.metrics import gait_metrics, segment_targets
    from warp_humanoid.envs.registry import make_task_config, schedule_overrides

    duration = cfg.duration_s or make_task_config(schedule).episode_length_s
    if engine == "mujoco":
        from warp_humanoid.deploy.sim2sim import rollout_mujoco

        task_cfg = make_task_config(cfg.task, **schedule_overrides(schedule))
        rollout = rollout_mujoco(cfg.policy, duration, cfg.num_envs, task_cfg.command_schedule, seed=cfg.seed,
                                 task=cfg.task, physics_rate=True, physics_dt=physics_dt)
        reward_cfg = task_cfg.reward
    else:
        from warp_humanoid.analysis.rollout import record_rollout
        from warp_humanoid.deploy.policy_io import policy_env
        from warp_humanoid.envs.config import timestep_overrides

        env, act, _ = policy_env(cfg.task, cfg.policy, cfg.num_envs, duration, cfg.device, schedule,
                                 overrides=timestep_overrides(physics_dt))
        rollout = record_rollout(env, act, duration, physics_rate=True)
        reward_cfg = env.cfg.reward
        env.close()
    metrics = gait_metrics(rollout, reward_cfg, steady_after=cfg.steady_after)
    metrics["targets"] = {f"segments_{SCHEDULE_TOL}": segment_targets(metrics, SCHEDULE_TOL)}
    metrics["limit_step_fraction_per_segment"] = limit_fraction_per_segment(rollout, metrics)
    return rollout, metrics


def limit_fraction_per_segment(rollout: Rollout, metrics: dict) -> list[Optional[float]]:
    """Per command segment of ``metrics`` (times [start, end)): the fraction of its live control
    steps, transients included, in which any motor was at its force limit at any physics substep
    (None: no live step)."""
    hit = rollout.physics.clamped.any(axis=-1)                       # (K, W)
    out = []
    for seg in (metrics.get("velocity") or {}).get("segments") or []:
        rows = (rollout.t >= seg["start"] - 1e-9) & (rollout.t < seg["end"] - 1e-9)
        sel = rollout.alive[rows]
        out.append(float(hit[rows][sel].mean()) if sel.any() else None)
    return out


def run_course(cfg: ReportConfig, engine: str, physics_dt: float) -> tuple[CourseRecord, dict]:
    """(record, ``course_report``) of the scripted course (cut to ``cfg.duration_s``)."""
    from warp_humanoid.analysis.course import course_report, run_course_mujoco, run_course_warp

    course = course_prefix(cfg.duration_s)
    if engine == "mujoco":
        rec = run_course_mujoco(cfg.policy, cfg.num_envs, cfg.seed, course, physics_dt=physics_dt)
    else:
        from warp_humanoid.deploy.policy_io import policy_env
        from warp_humanoid.envs.commands import course_overrides
        from warp_humanoid.envs.config import timestep_overrides

        env, act, _ = policy_env(cfg.task, cfg.policy, cfg.num_envs, sum(s.duration for s in course), cfg.device,
                                 overrides={**course_overrides(course), **timestep_overrides(physics_dt)})
        rec = run_course_warp(env, act, course)
        env.close()
    return rec, course_report(rec, cfg.task, engine, course)


def run_robustness(cfg: ReportConfig, engine: str, physics_dt: float, log: Callable[[str], None]) -> dict:
    """The robustness table of ``cfg.perturbations`` on ``cfg.robustness_schedule``."""
    from warp_humanoid.analysis.robustness import robustness_table
    from warp_humanoid.envs.registry import make_task_config

    duration = cfg.duration_s or make_task_config(cfg.robustness_schedule).episode_length_s
    return robustness_table(cfg.task, cfg.policy, cfg.perturbations, engine, cfg.num_envs, duration,
                            cfg.robustness_schedule, cfg.device, cfg.seed, log=log, physics_dt=physics_dt)


# ----------------------------------------------------------------------------- targets


def worst_limit_fraction(metrics: dict) -> Optional[float]:
    """The largest per-segment fraction of control steps with a motor at its limit (None: none known)."""
    fracs = [f for f in metrics.get("limit_step_fraction_per_segment") or [] if f is not None]
    return max(fracs) if fracs else None


def schedule_checks(metrics: dict) -> dict[str, Optional[bool]]:
    """The issue's targets of one schedule run (None: no steady samples to judge)."""
    frac = worst_limit_fraction(metrics)
    pel = metrics.get("pelvis") or {}
    tilt = [pel.get("roll_rms_deg"), pel.get("pitch_rms_deg")]
    return {"segments": metrics["targets"][f"segments_{SCHEDULE_TOL}"]["all"],
            "survival": metrics.get("survival") == 1.0,
            "motor_limits": None if frac is None else frac <= LIMIT_FRACTION,
            "pelvis": None if None in tilt else max(tilt) < TILT_RMS_DEG}


def course_checks(metrics: dict) -> dict[str, Optional[bool]]:
    """The issue's targets of one course run (tracking None: no segment has settled samples)."""
    errs = [[s[f"mean_error_{a}"] for s in metrics["segments"] if s[f"mean_error_{a}"] is not None]
            for a in ("vx", "vy", "yaw_rate")]
    return {"survival": metrics["survival"] >= 1.0,
            "tracking": None if not any(errs) else all(max(e) <= tol for e, tol in zip(errs, COURSE_TOL) if e),
            "pelvis": None if metrics["tilt_rms_deg"] is None else metrics["tilt_rms_deg"] < TILT_RMS_DEG}


def robustness_checks(row: dict) -> dict[str, Optional[bool]]:
    """The issue's targets of one perturbation row (segments None: no steady samples)."""
    errs = [e for e in row["segment_abs_error"] if e is not None]
    return {"survival": row["survival"] == 1.0, "segments": (max(errs) <= ROBUST_TOL) if errs else None}


# ----------------------------------------------------------------------------- figures


def _fig(rows: int, h: float = 2.2):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(rows, 1, figsize=(8, h * rows), squeeze=False)
    return plt, fig, ax[:, 0]


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_velocity(runs: dict[str, Rollout], course: CourseRecord, path: Path) -> Path:
    """World 0's v_x against the command on each schedule, and the course's three axes."""
    plt, fig, ax = _fig(len(runs) + 3)
    for a, (name, r) in zip(ax, runs.items()):
        live = r.alive[:, 0]
        a.plot(r.t[live], r.vx[live, 0], label="$v_x$")
        a.plot(r.t, r.vx_cmd[:, 0], "k--", lw=0.8, label="command")
        a.set(ylabel="[m/s]", title=name)
    for i, (a, label) in enumerate(zip(ax[len(runs):], ("$v_x$ [m/s]", "$v_y$ [m/s]", "yaw rate [rad/s]"))):
        live = course.alive[:, 0]
        a.plot(course.t[live], course.velocity[live, 0, i], label="measured")
        a.plot(course.t, course.command[:, 0, i], "k--", lw=0.8, label="command")
        a.set(ylabel=label, title=f"steering course: {label.split(' ')[0]}")
    ax[0].legend(fontsize=7)
    ax[-1].set(xlabel="t [s]")
    return _save(plt, fig, path)


def plot_torque_limits(runs: dict[str, Rollout], motor_names: list[str], path: Path) -> Path:
    """Per motor, the largest |unclamped PD torque| / limit over every physics substep of each schedule."""
    plt, fig, ax = _fig(1, 3.2)
    x = np.arange(len(motor_names))
    width = 0.8 / max(1, len(runs))
    for k, (name, r) in enumerate(runs.items()):
        live = r.alive
        peak = r.physics.peak_ratio[live].max(axis=0) if live.any() else np.zeros(len(motor_names))
        ax[0].bar(x + k * width, peak, width, label=name)
    ax[0].axhline(1.0, color="r", lw=1, label="force limit")
    ax[0].set_xticks(x + 0.4 - width / 2, motor_names, rotation=60, fontsize=7)
    ax[0].set(ylabel="peak |tau| / limit", title="torques against the limits (physics rate)")
    ax[0].legend(fontsize=7)
    return _save(plt, fig, path)


def plot_contacts(runs: dict[str, Rollout], path: Path, window_s: float = 3.0) -> Path:
    """World 0's foot contacts (left, right) over the last ``window_s`` seconds of each schedule."""
    plt, fig, ax = _fig(len(runs), 1.4)
    for a, (name, r) in zip(ax, runs.items()):
        sel = r.t >= r.t[-1] - window_s
        for k, foot in enumerate(("left", "right")):
            on = r.contact[sel, 0, k] & r.alive[sel, 0]
            a.fill_between(r.t[sel], k + 0.1, k + 0.9, where=on, step="post", label=foot)
        a.set(yticks=[0.5, 1.5], yticklabels=["left", "right"], title=f"{name}: foot contacts")
    ax[-1].set(xlabel="t [s]")
    return _save(plt, fig, path)


# ----------------------------------------------------------------------------- the page


@dataclass
class _Block:
    """What one (engine, physics step) contributed."""

    engine: str
    physics_dt: float
    schedules: dict = field(default_factory=dict)
    course: dict = field(default_factory=dict)
    robustness: dict = field(default_factory=dict)
    figures: list = field(default_factory=list)

    @property
    def tag(self) -> str:
        return f"{self.engine}_{self.physics_dt * 1e3:g}ms"


def _mark(ok: Optional[bool]) -> str:
    return "n/a" if ok is None else ("pass" if ok else "**FAIL**")


def _f(x, nd: int = 3) -> str:
    return "-" if x is None else f"{x:.{nd}f}"


def _block_markdown(b: _Block) -> list[str]:
    lines = [f"## {b.engine}, physics step {b.physics_dt * 1e3:g} ms", "",
             "### Velocity schedules a-d", "",
             "| schedule | segments: command / mean v_x [m/s] | survival | motor at limit [% steps, worst segment] | "
             "peak torque / limit | roll / pitch RMS [deg] | segments | limits | pelvis |", "|---|---|---|---|---|---|---|---|---|"]
    for name, m in b.schedules.items():
        segs = (m.get("velocity") or {}).get("segments") or []
        cells = ", ".join(f"{s['cmd']:.2f} / {_f(s.get('mean_vx'), 2)}" for s in segs)
        tq = (m.get("physics_rate") or {}).get("torque") or {}
        frac = worst_limit_fraction(m)
        pel = m.get("pelvis") or {}
        c = schedule_checks(m)
        lines.append(f"| {name} | {cells} | {_f(m.get('survival'), 2)} | {_f(None if frac is None else 100 * frac, 1)} "
                     f"| {_f(tq.get('max_peak_ratio'), 2)} | {_f(pel.get('roll_rms_deg'), 2)} / "
                     f"{_f(pel.get('pitch_rms_deg'), 2)} | {_mark(c['segments'])} | {_mark(c['motor_limits'])} | "
                     f"{_mark(c['pelvis'])} |")
    m = b.course
    lines += ["", f"### Steering course ({m['duration_s']:g} s)", "",
              "| segment | command (v_x, v_y, yaw rate) | mean error v_x / v_y [m/s] | yaw rate [rad/s] |",
              "|---|---|---|---|"]
    for s in m["segments"]:
        lines.append(f"| {s['name']} | {', '.join(f'{c:g}' for c in s['command'])} | {_f(s['mean_error_vx'])} / "
                     f"{_f(s['mean_error_vy'])} | {_f(s['mean_error_yaw_rate'])} |")
    c = course_checks(m)
    lines += ["", f"Survival {m['survival']:.2f} ({_mark(c['survival'])}), tracking {_mark(c['tracking'])}, "
              f"tilt RMS {_f(m['tilt_rms_deg'], 2)} deg ({_mark(c['pelvis'])}).", "",
              f"### Robustness (on {b.robustness.get('schedule')})", "",
              "| perturbation | survival | falls | max segment error [m/s] | roll / pitch RMS [deg] | survival | "
              "segments |", "|---|---|---|---|---|---|---|"]
    for name, r in b.robustness.get("rows", {}).items():
        errs = [e for e in r["segment_abs_error"] if e is not None]
        c = robustness_checks(r)
        lines.append(f"| {name} | {_f(r['survival'], 2)} | {r['falls']} | {_f(max(errs) if errs else None)} | "
                     f"{_f(r['roll_rms_deg'], 2)} / {_f(r['pitch_rms_deg'], 2)} | {_mark(c['survival'])} | "
                     f"{_mark(c['segments'])} |")
    lines += [""] + [f"![{p.stem}]({p.name})" for p in b.figures] + [""]
    return lines


def _summary(blocks: list[_Block]) -> list[str]:
    lines = ["| engine, step | schedules within 0.15 m/s | motor at limit <= 1 % | pelvis < 2.5 deg | "
             "course | perturbations |", "|---|---|---|---|---|---|"]
    for b in blocks:
        checks = [schedule_checks(m) for m in b.schedules.values()]
        agg = lambda key: _all([c[key] for c in checks])
        rob = _all([v for r in b.robustness.get("rows", {}).values() for v in robustness_checks(r).values()])
        course = _all(list(course_checks(b.course).values()))
        lines.append(f"| {b.engine}, {b.physics_dt * 1e3:g} ms | {_mark(agg('segments'))} | "
                     f"{_mark(agg('motor_limits'))} | {_mark(_all([agg('pelvis'), course_checks(b.course)['pelvis']]))} "
                     f"| {_mark(course)} | {_mark(rob)} |")
    return lines


def _all(values: list[Optional[bool]]) -> Optional[bool]:
    """False if any is False, None if none is known, else True."""
    known = [v for v in values if v is not None]
    return None if not known else all(known)


def build_report(cfg: ReportConfig, out_dir: str | Path, log: Callable[[str], None] = print) -> Path:
    """Run every item of ``cfg`` and write ``out_dir/report.md`` with its figures and JSONs; returns the page."""
    from warp_humanoid.analysis.metrics import json_clean
    from warp_humanoid.robot.names import motor_names
    from warp_humanoid.envs.registry import make_task_config

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    motors = list(motor_names(make_task_config(cfg.task).variant))
    blocks = []
    for engine in cfg.engines:
        for dt in cfg.physics_dts:
            b = _Block(engine, dt)
            runs = {}
            for name in cfg.schedules:
                log(f"[report] {engine} {dt * 1e3:g} ms: schedule {name}")
                runs[name], b.schedules[name] = run_schedule(cfg, engine, name, dt)
            log(f"[report] {engine} {dt * 1e3:g} ms: steering course")
            rec, b.course = run_course(cfg, engine, dt)
            b.robustness = run_robustness(cfg, engine, dt, log)
            for kind, data in (("schedules", b.schedules), ("course", b.course), ("robustness", b.robustness)):
                (out / f"{b.tag}_{kind}.json").write_text(json.dumps(json_clean(data), indent=2, allow_nan=False) + "\n")
            b.figures = [plot_velocity(runs, rec, out / f"{b.tag}_velocity.png"),
                         plot_torque_limits(runs, motors, out / f"{b.tag}_torque_limits.png"),
                         plot_contacts(runs, out / f"{b.tag}_contacts.png")]
            blocks.append(b)
    steps = ", ".join(f"{dt * 1e3:g} ms" for dt in cfg.physics_dts)
    lines = [f"# Sign-off report: `{cfg.task}`", "",
             f"Policy `{Path(cfg.policy).name}`; engines {', '.join(cfg.engines)}; physics steps {steps} (training "
             f"step {_train_step_text(cfg.policy)}); {cfg.num_envs} world(s); "
             f"{'each item its full length' if cfg.duration_s is None else f'{cfg.duration_s:g} s per item'}; "
             f"seed {cfg.seed}. Targets: schedule segments within {SCHEDULE_TOL} m/s; course survival 100 %, "
             f"errors <= {COURSE_TOL[0]} m/s, {COURSE_TOL[2]} rad/s; each perturbation survival 100 %, segments "
             f"within {ROBUST_TOL} m/s; a motor at its limit in <= {100 * LIMIT_FRACTION:g} % of control steps; "
             f"pelvis < {TILT_RMS_DEG} deg RMS. n/a: no steady samples to judge (a rollout shorter than the "
             "settling windows).", "", "## Summary", "", *_summary(blocks), ""]
    for b in blocks:
        lines += _block_markdown(b)
    page = out / "report.md"
    page.write_text("\n".join(lines))
    log(f"[report] wrote {page}")
    return page


def _train_step_text(policy: str) -> str:
    dt = training_step(policy)
    return "unknown" if dt is None else f"{dt * 1e3:g} ms"


__all__ = ["ReportConfig", "EVALUATION_STEP", "SCHEDULES", "ENGINES", "report_steps", "training_step",
           "course_prefix", "run_schedule", "limit_fraction_per_segment", "run_course", "run_robustness",
           "worst_limit_fraction", "schedule_checks", "course_checks", "robustness_checks", "plot_velocity",
           "plot_torque_limits", "plot_contacts", "build_report"]
