"""The sign-off report of a policy (``evaluate --report DIR``): one Markdown page with its figures and JSONs.

For every engine (the batched Warp env, C MuJoCo) and every physics step (1 ms, the evaluation
step, with the model's Euler; and the step the policy was trained at, where known and different,
with its training integrator, as the sweep judges it) it runs:

* the paper's velocity schedules a-d (``wbc_varying_a``..``d``): per-segment v_x tracking, pelvis
  tilt and, at the physics rate, the share of control steps with a motor at its force limit
  (``analysis/physics_rate.py``; also per command segment, transients included);
* for a steering task (a command generator), the scripted, combined and random courses
  (``envs/commands.py``, ``analysis/course.py``): per-axis tracking of (v_x, v_y, yaw rate),
  survival, tilt;
* the robustness set (``analysis/robustness.py``) on one schedule: survival and per-segment error
  under each fixed perturbation.

Each item is judged by the task's targets (``analysis/targets.py``, its row of the task table); a
missing measurement (a rollout too short for the steady-state window) is a missed target.
Files in DIR: ``report.md``, ``<engine>_<step>ms_{schedules,courses,robustness}.json`` and
``<engine>_<step>ms_{velocity,torque_limits,contacts}.png``. Velocities: v_x, v_y [m/s] in the
heading frame, yaw rate [rad/s] about world z; torque ratios: |unclamped PD torque| / limit.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from warp_humanoid.analysis.course import CourseRecord
from warp_humanoid.analysis.metrics import Rollout
from warp_humanoid.analysis.robustness import PERTURBATION, PERTURBATIONS
from warp_humanoid.analysis.targets import (CourseTargets, GaitTargets, RobustnessTargets, course_checks, gait_checks,
                                            robustness_checks, task_targets)
from warp_humanoid.envs.commands import COURSE, FIXED_COURSES, JUDGED_COURSES, Course, CourseSegment

EVALUATION_STEP = 0.001
"""The physics step [s] every policy is signed off at (the model's, Sect. 3.1)."""
SCHEDULES = ("wbc_varying_a", "wbc_varying_b", "wbc_varying_c", "wbc_varying_d")
"""The paper's time-varying schedules (Fig. 21), by the task that holds each."""
ENGINES = ("warp", "mujoco")
COURSES = JUDGED_COURSES
"""The courses of a steering task (``commands.JUDGED_COURSES``; the random one draws
``ReportConfig.draws`` commands per world, ``commands.random_courses``)."""
ROBUSTNESS_SCHEDULE = "wbc_varying_b"
"""The schedule the perturbations run on where the task's targets name none (0 / 2 / 4 / 6 km/h)."""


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
    """Simulated seconds of every item; None: each item's own (20 s a schedule, 30-33 s a course)."""
    steady_after: float = 3.0
    """Start of the steady-state window of the schedule metrics [s]."""
    schedules: tuple[str, ...] = SCHEDULES
    perturbations: tuple[str, ...] = tuple(p.name for p in PERTURBATIONS)
    draws: int = 8
    """Commands per world of the random course (``commands.RANDOM_SEGMENT_S`` each)."""
    device: Optional[str] = None
    seed: int = 0
    training_integrator: Optional[str] = None
    """The integrator of every item at a step other than 1 ms (:func:`training_integrator`: the
    policy's, at its training step, as the sweep judges it); None: the model's Euler there too.
    1 ms items always step the model's Euler, the robot-independent judge."""

    def integrator_at(self, physics_dt: float) -> Optional[str]:
        """The integrator of the items at ``physics_dt`` [s] (None: the model's Euler)."""
        if math.isclose(physics_dt, EVALUATION_STEP, rel_tol=1e-9):
            return None
        return self.training_integrator

    def __post_init__(self) -> None:
        if self.training_integrator is not None:
            from warp_humanoid.envs.integrator import check_integrator

            check_integrator(self.training_integrator, "training_integrator")
        unknown = [e for e in self.engines if e not in ENGINES]
        if unknown or not self.engines:
            raise ValueError(f"engines {list(self.engines)}: allowed {', '.join(ENGINES)}")
        if "mujoco" in self.engines and not str(self.policy).endswith(".onnx"):
            raise ValueError(f"C MuJoCo runs exported .onnx policies, not {str(self.policy)!r}")
        bad = [p for p in self.perturbations if p not in PERTURBATION]
        if bad:
            raise ValueError(f"unknown perturbation(s) {', '.join(bad)}; known: {', '.join(PERTURBATION)}")
        if self.num_envs < 1 or self.draws < 1 or (self.duration_s is not None and not self.duration_s > 0):
            raise ValueError(f"num_envs and draws must be >= 1 and duration_s > 0, got {self.num_envs}, "
                             f"{self.draws}, {self.duration_s}")
        if not self.physics_dts or any(not (0 < dt <= 0.01) for dt in self.physics_dts):
            raise ValueError(f"physics_dts must be steps in (0, 0.01] s, got {self.physics_dts}")


def report_steps(training_dt: Optional[float]) -> tuple[float, ...]:
    """The physics steps [s] of a report: 1 ms, then the training step where known and different."""
    if training_dt is None or math.isclose(training_dt, EVALUATION_STEP, rel_tol=1e-9):
        return (EVALUATION_STEP,)
    return (EVALUATION_STEP, float(training_dt))


def trained_with(policy, metadata_key: str, metadata: Optional[dict] = None):
    """What ``policy`` (a path) was trained with: an ONNX's metadata ``metadata_key`` (``metadata``
    where the caller has read it already), a checkpoint's run ``config.json``
    (``rl/checkpoint.TRAINED_WITH``, ValueError on a broken one); None where unknown."""
    if str(policy).endswith(".onnx"):
        if metadata is None:
            from warp_humanoid.deploy.sim2sim import read_policy_metadata

            metadata = read_policy_metadata(policy)
        return metadata.get(metadata_key)
    from warp_humanoid.rl.checkpoint import TRAINED_WITH

    return TRAINED_WITH[metadata_key](policy)


def training_step(policy: str) -> Optional[float]:
    """The step [s] ``policy`` was trained at (ONNX ``training_physics_dt``); None where unknown."""
    return trained_with(policy, "training_physics_dt")


def training_integrator(policy: str) -> Optional[str]:
    """The integrator ``policy`` was trained with (ONNX ``training_integrator``); None where unknown."""
    return trained_with(policy, "training_integrator")


def course_prefix(duration_s: Optional[float], course: Course | tuple[Course, ...] = COURSE):
    """The first ``duration_s`` seconds of ``course`` (or of each per-world course), the last
    segment cut short; None: all of it."""
    if duration_s is None:
        return course
    if course and not isinstance(course[0], CourseSegment):
        return tuple(course_prefix(duration_s, c) for c in course)
    out, t = [], 0.0
    for seg in course:
        if t >= duration_s - 1e-9:
            break
        out.append(dataclasses.replace(seg, duration=min(seg.duration, duration_s - t)))
        t += seg.duration
    return tuple(out)


# ----------------------------------------------------------------------------- runs


def run_schedule(cfg: ReportConfig, engine: str, schedule: str, physics_dt: float) -> tuple[Rollout, dict]:
    """(rollout, gait metrics with the task's gait checks) of ``cfg.policy`` on the command
    schedule of task ``schedule``."""
    from warp_humanoid.analysis.metrics import gait_metrics
    from warp_humanoid.envs.registry import make_task_config, schedule_overrides

    duration = cfg.duration_s or make_task_config(schedule).episode_length_s
    if engine == "mujoco":
        from warp_humanoid.deploy.sim2sim import rollout_mujoco

        task_cfg = make_task_config(cfg.task, **schedule_overrides(schedule))
        rollout = rollout_mujoco(cfg.policy, duration, cfg.num_envs, task_cfg.command_schedule, seed=cfg.seed,
                                 task=cfg.task, physics_rate=True, physics_dt=physics_dt,
                                 integrator=cfg.integrator_at(physics_dt))
        reward_cfg = task_cfg.reward
    else:
        from warp_humanoid.analysis.rollout import record_rollout
        from warp_humanoid.deploy.policy_io import policy_env
        from warp_humanoid.envs.config import physics_overrides

        env, act, _ = policy_env(cfg.task, cfg.policy, cfg.num_envs, duration, cfg.device, schedule,
                                 overrides=physics_overrides(physics_dt, cfg.integrator_at(physics_dt)))
        rollout = record_rollout(env, act, duration, physics_rate=True)
        reward_cfg = env.cfg.reward
        env.close()
    metrics = gait_metrics(rollout, reward_cfg, steady_after=cfg.steady_after)
    checks = gait_checks(metrics, task_targets(cfg.task).gait or GaitTargets())
    metrics["targets"] = {"task": {k: c.to_dict() for k, c in checks.items()}}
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


def report_course(cfg: ReportConfig, name: str):
    """The course ``name`` (of :data:`COURSES`) of ``cfg``, cut to ``cfg.duration_s``."""
    from warp_humanoid.analysis.course import task_random_courses

    if name == "random":
        course = task_random_courses(cfg.task, cfg.num_envs, cfg.draws, cfg.seed)
    else:
        course = FIXED_COURSES[name]
    return course_prefix(cfg.duration_s, course)


def run_course(cfg: ReportConfig, engine: str, physics_dt: float, name: str) -> tuple[CourseRecord, dict]:
    """(record, ``course_report``: metrics judged by the task's course targets) of course ``name``."""
    from warp_humanoid.analysis.course import course_report, run_course_mujoco, run_course_warp
    from warp_humanoid.envs.commands import course_duration

    course = report_course(cfg, name)
    if engine == "mujoco":
        rec = run_course_mujoco(cfg.policy, cfg.num_envs, cfg.seed, course, physics_dt=physics_dt,
                                integrator=cfg.integrator_at(physics_dt))
    else:
        from warp_humanoid.deploy.policy_io import policy_env
        from warp_humanoid.envs.commands import course_overrides
        from warp_humanoid.envs.config import physics_overrides

        env, act, _ = policy_env(cfg.task, cfg.policy, cfg.num_envs, course_duration(course), cfg.device,
                                 overrides={**course_overrides(course),
                                            **physics_overrides(physics_dt, cfg.integrator_at(physics_dt))})
        rec = run_course_warp(env, act, course)
        env.close()
    metrics = course_report(rec, cfg.task, engine, course, name)
    checks = course_checks(metrics, task_targets(cfg.task).course or CourseTargets())
    metrics["target_checks"] = {k: c.to_dict() for k, c in checks.items()}   # the same checks, with values
    return rec, metrics


def robustness_targets(task: str) -> RobustnessTargets:
    """The task's robustness targets (``RobustnessTargets()`` where its row declares none)."""
    return task_targets(task).robustness or RobustnessTargets()


def run_robustness(cfg: ReportConfig, engine: str, physics_dt: float, log: Callable[[str], None]) -> dict:
    """The robustness table of ``cfg.perturbations`` on the first schedule of the task's robustness
    targets (else :data:`ROBUSTNESS_SCHEDULE`), each row with its ``targets``."""
    from warp_humanoid.analysis.robustness import robustness_table
    from warp_humanoid.envs.registry import make_task_config

    targets = robustness_targets(cfg.task)
    schedule = (targets.schedules or (ROBUSTNESS_SCHEDULE,))[0]
    duration = cfg.duration_s or make_task_config(schedule).episode_length_s
    table = robustness_table(cfg.task, cfg.policy, cfg.perturbations, engine, cfg.num_envs, duration, schedule,
                             cfg.device, cfg.seed, log=log, physics_dt=physics_dt,
                             integrator=cfg.integrator_at(physics_dt))
    for row in table["rows"].values():
        row["targets"] = {k: c.to_dict() for k, c in robustness_checks(row, targets).items()}
    return table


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


def plot_velocity(runs: dict[str, Rollout], course: Optional[CourseRecord], path: Path) -> Path:
    """World 0's v_x against the command on each schedule, and the scripted course's three axes."""
    plt, fig, ax = _fig(len(runs) + (3 if course is not None else 0))
    for a, (name, r) in zip(ax, runs.items()):
        live = r.alive[:, 0]
        a.plot(r.t[live], r.vx[live, 0], label="$v_x$")
        a.plot(r.t, r.vx_cmd[:, 0], "k--", lw=0.8, label="command")
        a.set(ylabel="[m/s]", title=name)
    for i, (a, label) in enumerate(zip(ax[len(runs):] if course is not None else (),
                                       ("$v_x$ [m/s]", "$v_y$ [m/s]", "yaw rate [rad/s]"))):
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
    integrator: Optional[str] = None
    schedules: dict = field(default_factory=dict)
    courses: dict = field(default_factory=dict)
    robustness: dict = field(default_factory=dict)
    figures: list = field(default_factory=list)

    @property
    def tag(self) -> str:
        return f"{self.engine}_{self.physics_dt * 1e3:g}ms"


def _f(x, nd: int = 3) -> str:
    return "-" if x is None else f"{x:.{nd}f}"


def verdict(checks: dict) -> str:
    """"pass", or the missed checks of a ``{name: Check.to_dict()}`` block with value and bound."""
    bad = [f"{k} {_f(c['value'])} ({c['sense']} {c['bound']:g})" for k, c in checks.items() if not c["met"]]
    return "pass" if not bad else "**FAIL**: " + ", ".join(bad)


def _met(blocks: list[dict], key: Optional[str] = None) -> str:
    """pass / FAIL over several check blocks (only the checks named ``key`` or ``key_<i>``); "-": none."""
    got = [c["met"] for b in blocks for k, c in b.items() if key is None or k == key or k.startswith(f"{key}_")]
    return "-" if not got else ("pass" if all(got) else "**FAIL**")


def _block_markdown(b: _Block) -> list[str]:
    lines = [f"## {b.engine}, physics step {b.physics_dt * 1e3:g} ms{_integrator_label(b.integrator)}", "",
             "### Velocity schedules a-d", "",
             "| schedule | segments: command / mean v_x [m/s] | survival | motor at limit [% steps, worst segment] | "
             "peak torque / limit | roll / pitch RMS [deg] | targets |", "|---|---|---|---|---|---|---|"]
    for name, m in b.schedules.items():
        segs = (m.get("velocity") or {}).get("segments") or []
        cells = ", ".join(f"{s['cmd']:.2f} / {_f(s.get('mean_vx'), 2)}" for s in segs)
        fracs = [f for f in m["limit_step_fraction_per_segment"] if f is not None]
        tq = (m.get("physics_rate") or {}).get("torque") or {}
        pel = m.get("pelvis") or {}
        lines.append(f"| {name} | {cells} | {_f(m.get('survival'), 2)} | {_f(100 * max(fracs) if fracs else None, 1)} "
                     f"| {_f(tq.get('max_peak_ratio'), 2)} | {_f(pel.get('roll_rms_deg'), 2)} / "
                     f"{_f(pel.get('pitch_rms_deg'), 2)} | {verdict(m['targets']['task'])} |")
    if b.courses:
        lines += ["", "### Steering courses", "", "| course | duration [s] | survival | falls | max mean error v_x / "
                  "v_y [m/s] | yaw rate [rad/s] | tilt RMS [deg] | targets |", "|---|---|---|---|---|---|---|---|"]
        for name, m in b.courses.items():
            e = m["max_mean_error"]
            lines.append(f"| {name} | {m['duration_s']:g} | {_f(m['survival'], 2)} | {m['falls']} | {_f(e['vx'])} / "
                         f"{_f(e['vy'])} | {_f(e['yaw_rate'])} | {_f(m['tilt_rms_deg'], 2)} | "
                         f"{verdict(m['target_checks'])} |")
    lines += ["", f"### Robustness (on {b.robustness.get('schedule')})", "",
              "| perturbation | survival | falls | max segment error [m/s] | roll / pitch RMS [deg] | targets |",
              "|---|---|---|---|---|---|"]
    for name, r in b.robustness.get("rows", {}).items():
        errs = [e for e in r["segment_abs_error"] if e is not None]
        lines.append(f"| {name} | {_f(r['survival'], 2)} | {r['falls']} | {_f(max(errs) if errs else None)} | "
                     f"{_f(r['roll_rms_deg'], 2)} / {_f(r['pitch_rms_deg'], 2)} | {verdict(r['targets'])} |")
    lines += [""] + [f"![{p.stem}]({p.name})" for p in b.figures] + [""]
    return lines


def _integrator_label(integrator: Optional[str]) -> str:
    return "" if integrator is None else f" ({integrator})"


def _summary(blocks: list[_Block]) -> list[str]:
    lines = ["| engine, step | schedule segments | motor at limit | pelvis | schedules (all targets) | courses | "
             "perturbations |", "|---|---|---|---|---|---|---|"]
    for b in blocks:
        sched = [m["targets"]["task"] for m in b.schedules.values()]
        courses = [m["target_checks"] for m in b.courses.values()]
        robust = [r["targets"] for r in b.robustness.get("rows", {}).values()]
        lines.append(f"| {b.engine}, {b.physics_dt * 1e3:g} ms{_integrator_label(b.integrator)} | "
                     f"{_met(sched, 'segment')} | {_met(sched, 'limit_hits')} | {_met(sched, 'pelvis')} | "
                     f"{_met(sched)} | {_met(courses)} | {_met(robust)} |")
    return lines


def build_report(cfg: ReportConfig, out_dir: str | Path, log: Callable[[str], None] = print) -> Path:
    """Run every item of ``cfg`` and write ``out_dir/report.md`` with its figures and JSONs; returns the page."""
    from warp_humanoid.analysis.metrics import json_clean
    from warp_humanoid.envs.registry import make_task_config
    from warp_humanoid.robot.names import motor_names

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    task_cfg = make_task_config(cfg.task)
    motors = list(motor_names(task_cfg.variant))
    courses = COURSES if task_cfg.commands is not None else ()
    blocks = []
    for engine in cfg.engines:
        for dt in cfg.physics_dts:
            b, runs, scripted = _Block(engine, dt, cfg.integrator_at(dt)), {}, None
            for name in cfg.schedules:
                log(f"[report] {engine} {dt * 1e3:g} ms: schedule {name}")
                runs[name], b.schedules[name] = run_schedule(cfg, engine, name, dt)
            for name in courses:
                log(f"[report] {engine} {dt * 1e3:g} ms: {name} course")
                rec, b.courses[name] = run_course(cfg, engine, dt, name)
                scripted = rec if name == "scripted" else scripted
            b.robustness = run_robustness(cfg, engine, dt, log)
            for kind, data in (("schedules", b.schedules), ("courses", b.courses), ("robustness", b.robustness)):
                (out / f"{b.tag}_{kind}.json").write_text(json.dumps(json_clean(data), indent=2, allow_nan=False) + "\n")
            b.figures = [plot_velocity(runs, scripted, out / f"{b.tag}_velocity.png"),
                         plot_torque_limits(runs, motors, out / f"{b.tag}_torque_limits.png"),
                         plot_contacts(runs, out / f"{b.tag}_contacts.png")]
            blocks.append(b)
    steps = ", ".join(f"{dt * 1e3:g} ms" for dt in cfg.physics_dts)
    train = training_step(cfg.policy)
    ti = cfg.training_integrator
    other_integrator = f"the training integrator, {ti}" if ti else "the model's Euler (training integrator unknown)"
    lines = [f"# Sign-off report: `{cfg.task}`", "",
             f"Policy `{Path(cfg.policy).name}`; engines {', '.join(cfg.engines)}; physics steps {steps} (training "
             f"step {'unknown' if train is None else f'{train * 1e3:g} ms'}; items at 1 ms step the model's Euler, "
             f"at any other step {other_integrator}); {cfg.num_envs} world(s); "
             f"{'each item its full length' if cfg.duration_s is None else f'{cfg.duration_s:g} s per item'}; "
             f"seed {cfg.seed}. Each item is judged by the targets of task `{cfg.task}` (analysis/targets.py); a "
             "missing measurement (a rollout shorter than the steady-state window) is a missed target.", "",
             "## Summary", "", *_summary(blocks), ""]
    for b in blocks:
        lines += _block_markdown(b)
    page = out / "report.md"
    page.write_text("\n".join(lines))
    log(f"[report] wrote {page}")
    return page


__all__ = ["ReportConfig", "trained_with", "EVALUATION_STEP", "SCHEDULES", "ENGINES", "COURSES", "ROBUSTNESS_SCHEDULE",
           "report_steps", "training_step", "training_integrator", "course_prefix", "run_schedule",
           "limit_fraction_per_segment", "report_course", "run_course", "robustness_targets", "run_robustness",
           "verdict", "plot_velocity", "plot_torque_limits", "plot_contacts", "build_report"]
