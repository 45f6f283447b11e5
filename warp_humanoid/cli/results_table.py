"""How evaluate, play and the course drive print a course or robustness result: a table, per
segment (or perturbation) the command and the measurement with units and the target met or missed,
in one number format (velocities m/s and yaw rates rad/s with 2 decimals, signed where they are
commands or measurements; fractions as whole percentages; angles in deg, frequencies in Hz with
2 decimals). The JSON goes to ``--out`` only.
"""

from __future__ import annotations

from typing import Iterable, Optional, Sequence

from warp_humanoid.analysis.targets import (Check, CourseTargets, RobustnessTargets, course_checks,
                                            robustness_checks, task_targets)

AXES = ("vx", "vy", "yaw_rate")
AXIS_LABELS = {"vx": "v_x", "vy": "v_y", "yaw_rate": "yaw"}


def signed(x: Optional[float]) -> str:
    return "-" if x is None else f"{x:+.2f}"


def number(x: Optional[float]) -> str:
    return "-" if x is None else f"{x:.2f}"


def percent(x: Optional[float]) -> str:
    return "-" if x is None else f"{100.0 * x:.0f} %"


def verdict(met: bool) -> str:
    return "met" if met else "MISSED"


def bound_text(check: Check, fmt=number, unit: str = "") -> str:
    """``<= 0.15 m/s: met``."""
    return f"{check.sense} {fmt(check.bound)}{' ' + unit if unit else ''}: {verdict(check.met)}"


def triple(cells: Iterable[str]) -> str:
    """Three values (v_x, v_y, yaw rate) in one cell, each 5 wide."""
    return " ".join(f"{c:>5}" for c in cells)


def aligned(rows: Sequence[Sequence[str]], left: int = 1) -> list[str]:
    """Rows of cells as lines, columns padded to their widest cell; the first ``left`` columns
    left-aligned, the others right-aligned."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return ["  ".join(c.ljust(w) if i < left else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))).rstrip()
            for r in rows]


def _engine(metrics: dict) -> str:
    name = {"warp": "Warp", "mujoco": "C MuJoCo"}.get(metrics.get("engine"), str(metrics.get("engine")))
    dt = metrics.get("physics_dt")
    return name + (f" at {1000 * dt:g} ms physics" if dt else "")


def course_lines(metrics: dict, targets: Optional[CourseTargets] = None) -> list[str]:
    """The table of a course result (``analysis/course.course_report``)."""
    t = targets or (task_targets(metrics["task"]).course if metrics.get("task") else None) or CourseTargets()
    tol = {"vx": t.velocity_tol, "vy": t.velocity_tol, "yaw_rate": t.yaw_rate_tol}
    course = f"{metrics['course']} course" if metrics.get("course") else "course"
    head = (f"[course] {metrics.get('task', '')}, {course}, {_engine(metrics)}, {metrics['num_worlds']} worlds, "
            f"{metrics['duration_s']:g} s; v_x, v_y [m/s] (heading frame), yaw rate [rad/s]; target per segment: "
            f"|error| of v_x, v_y <= {number(t.velocity_tol)} m/s, of yaw <= {number(t.yaw_rate_tol)} rad/s")
    axes = triple(AXIS_LABELS[a] for a in AXES)
    rows = [["segment", "command", "measured (mean)", "mean |error|", "target"],
            ["", axes, axes, axes, ""]]
    for s in metrics["segments"]:
        errs = [s.get(f"mean_error_{a}") for a in AXES]
        met = all(e is not None and e <= tol[a] + 1e-12 for e, a in zip(errs, AXES))
        name = s["name"] if s.get("world") is None else f"world {s['world']}: {s['name']}"
        rows.append([name, triple(map(signed, s["command"])), triple(signed(s.get(f"mean_{a}")) for a in AXES),
                     triple(map(number, errs)), verdict(met)])
    checks = course_checks(metrics, t)
    hz = metrics.get("gait_frequency_hz") or [None, None]
    agree = metrics.get("clock_agreement") or [None, None]
    foot = f"[course] survival {percent(metrics.get('survival'))} ({bound_text(checks['survival'], percent)}) | " \
           f"tilt {number(metrics.get('tilt_rms_deg'))} deg RMS ({bound_text(checks['tilt'], number, 'deg')}) | " \
           f"gait {number(hz[0])} / {number(hz[1])} Hz (left / right) | clock agreement {percent(agree[0])} / " \
           f"{percent(agree[1])} ({bound_text(checks['clock_agreement'], percent)})"
    missed = [k for k, c in checks.items() if not c.met]
    end = "[course] all targets met" if not missed else f"[course] targets missed: {', '.join(missed)}"
    return [head, *("[course] " + line for line in aligned(rows)), foot, end]


def robustness_lines(table: dict, targets: Optional[RobustnessTargets] = None) -> list[str]:
    """The table of a robustness result (``analysis/robustness.robustness_table``)."""
    t = targets or task_targets(table["task"]).robustness or RobustnessTargets()
    sched = f" on schedule {table['schedule']}" if table.get("schedule") else ""
    head = (f"[robustness] {table['task']}{sched}, {_engine(table)}, {table['num_worlds']} worlds x "
            f"{table['duration_s']:g} s: per perturbation survival, falls, pelvis RMS and |mean v_x - command| per "
            f"segment (target: survival >= {percent(t.survival)}, every segment <= {number(t.segment_tol)} m/s)")
    rows = [["perturbation", "survival", "falls", "roll / pitch RMS", "|v_x error| per segment (command)", "target"],
            ["", "", "", "deg", "m/s (m/s)", ""]]
    for name, r in table["rows"].items():
        segs = "  ".join(f"{number(e):>4} ({signed(c)})" for e, c in zip(r.get("segment_abs_error") or [],
                                                                        r.get("segment_cmd") or []))
        checks = robustness_checks(r, t)
        falls = r.get("falls")
        rows.append([name, percent(r.get("survival")), "-" if falls is None else f"{falls}/{r.get('num_worlds')}",
                     f"{number(r.get('roll_rms_deg'))} / {number(r.get('pitch_rms_deg'))}", segs or "-",
                     verdict(all(c.met for c in checks.values()))])
    missed = [n for n, r in table["rows"].items() if not all(c.met for c in robustness_checks(r, t).values())]
    end = ("[robustness] all targets met" if not missed else
           f"[robustness] targets missed under: {', '.join(missed)}")
    return [head, *("[robustness] " + line for line in aligned(rows, left=1)), end]


def print_lines(lines: Iterable[str]) -> None:
    for line in lines:
        print(line)


def print_course(metrics: dict) -> None:
    print_lines(course_lines(metrics))


def print_robustness(table: dict) -> None:
    print_lines(robustness_lines(table))


__all__ = ["signed", "number", "percent", "verdict", "aligned", "course_lines", "robustness_lines", "print_course",
           "print_robustness"]
