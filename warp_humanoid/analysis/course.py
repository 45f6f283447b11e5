"""The scripted steering course (``envs/commands.COURSE``, 30 s) in both engines and its metrics.

Per segment and axis: the mean absolute tracking error of v_x, v_y [m/s] (heading frame) and the
yaw rate [rad/s] (about world z), over the segment after its first ``settle_s`` seconds (the
response to the step of the command); survival; the pelvis tilt (heading-frame roll and pitch,
yaw-free) RMS [deg]; and, from the sole contacts, the touchdown frequency and the agreement with
the Fig. 8 clock (``metrics.touchdowns`` / ``clock_agreement``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from warp_humanoid.envs.commands import COMMAND_AXES, COURSE, COURSE_DURATION, CourseSegment, course_schedule


@dataclass
class CourseRecord:
    """K control steps of W worlds: time (K,), command and velocity (K, W, 3), tilt (K, W, 2) [rad],
    contact (K, W, 2) bool, alive (K, W) bool; ``physics_dt``: the physics step of the run [s]."""

    t: np.ndarray
    command: np.ndarray
    velocity: np.ndarray
    tilt: np.ndarray
    contact: np.ndarray
    alive: np.ndarray
    physics_dt: Optional[float] = None


def run_course_mujoco(policy, num_worlds: int = 16, seed: int = 0,
                      course: tuple[CourseSegment, ...] = COURSE, physics_dt: Optional[float] = None) -> CourseRecord:
    """The course in C MuJoCo, ``num_worlds`` instances one after the other (NumPy seed seed + i),
    at the physics step ``physics_dt`` [s] (None: the policy metadata's)."""
    from warp_humanoid.deploy.sim2sim import MujocoEpisode, command3_at

    sched = course_schedule(course)
    ep = MujocoEpisode(policy, seed, physics_dt=physics_dt)
    K = int(round(sum(s.duration for s in course) / ep.control_dt))
    rec = CourseRecord(np.arange(1, K + 1) * ep.control_dt, np.zeros((K, num_worlds, 3)), np.zeros((K, num_worlds, 3)),
                       np.zeros((K, num_worlds, 2)), np.zeros((K, num_worlds, 2), bool), np.zeros((K, num_worlds), bool),
                       float(ep.m.opt.timestep))
    for w in range(num_worlds):
        ep.reset(seed + w)
        for k in range(K):
            c = command3_at(sched, ep.time)
            ep.step(c)
            rec.command[k, w], rec.velocity[k, w] = command3_at(sched, ep.time), ep.velocity()
            rec.tilt[k, w], rec.contact[k, w] = ep.tilt()[:2], ep.contact()
            rec.alive[k, w] = ep.termination() is None
            if not rec.alive[k, w]:
                break
    return rec


def run_course_warp(env, act, course: tuple[CourseSegment, ...] = COURSE) -> CourseRecord:
    """The course in a Warp env built with ``command_schedule=course_schedule(course)`` and no
    generator; ``act``: observations (N, num_obs) torch -> actions. Worlds that end stay dead."""
    import torch

    K = int(round(sum(s.duration for s in course) / env.control_dt))
    N = env.num_envs
    rec = CourseRecord(np.arange(1, K + 1) * env.control_dt, np.zeros((K, N, 3)), np.zeros((K, N, 3)),
                       np.zeros((K, N, 2)), np.zeros((K, N, 2), bool), np.zeros((K, N), bool), float(env.sim.timestep))
    obs = env.reset()["policy"]
    alive = np.ones(N, bool)
    with torch.no_grad():
        for k in range(K):
            obs, _, done, _ = env.step(act(obs))
            obs = obs["policy"]
            alive &= ~done.cpu().numpy().astype(bool)
            rec.command[k], rec.velocity[k] = env._t_cmd.cpu().numpy(), env._t_vel.cpu().numpy()
            rec.tilt[k] = env._euler.numpy()[:, :2]   # heading-frame roll, pitch in the "heading" geometry
            rec.contact[k], rec.alive[k] = env.foot_contact.cpu().numpy() > 0, alive
    return rec


def course_metrics(rec: CourseRecord, period: float = 0.5, settle_s: float = 1.0,
                   course: tuple[CourseSegment, ...] = COURSE) -> dict:
    """Per-segment, per-axis mean absolute tracking error, survival, tilt RMS [deg], gait frequency
    [Hz] and clock agreement of a course record (live samples only)."""
    from warp_humanoid.analysis.metrics import clock_agreement, touchdowns

    dt = float(rec.t[1] - rec.t[0])
    live = rec.alive
    segments, start = [], 0.0
    for s in course:
        sel = (rec.t > start + settle_s) & (rec.t <= start + s.duration + 1e-9)
        m = live[sel]
        err = np.abs(rec.velocity[sel] - rec.command[sel])
        row = {"name": s.name, "command": [s.vx, s.vy, s.yaw_rate], "start": start, "duration": s.duration}
        for i, axis in enumerate(COMMAND_AXES):
            row[f"mean_error_{axis}"] = float(err[..., i][m].mean()) if m.any() else None
        segments.append(row)
        start += s.duration
    tilt = np.degrees(rec.tilt)[live]
    ev = touchdowns(rec.contact, live)
    n_td = ev.sum(axis=(0, 1)) if ev.size else np.zeros(2)
    live_time = live.sum() * dt
    phase = (rec.t / period) % 1.0
    w_stance = np.stack([(phase >= 0.5), (phase < 0.5)], -1).astype(float)   # left stance [0.5, 1), right opposite
    agree = clock_agreement(rec.contact, w_stance, live)
    return {
        "duration_s": float(sum(s.duration for s in course)), "num_worlds": int(live.shape[1]),
        "survival": float(live[-1].mean()), "segments": segments,
        "max_mean_error": {axis: max((r[f"mean_error_{axis}"] or 0.0) for r in segments) for axis in COMMAND_AXES},
        "tilt_rms_deg": float(np.sqrt(np.mean(tilt ** 2))) if tilt.size else None,
        "gait_frequency_hz": (n_td / live_time).tolist() if live_time > 0 else None,
        "clock_agreement": agree,
    }


def course_targets(metrics: dict, targets=None) -> dict[str, bool]:
    """Met / missed of the course targets (``analysis/targets.CourseTargets``, default: survival
    100 %, segment errors <= 0.15 m/s (v_x, v_y) and <= 0.2 rad/s (yaw rate), tilt < 2.5 deg RMS,
    clock agreement >= 85 %); ``all`` = every one."""
    from warp_humanoid.analysis.targets import CourseTargets, course_checks

    out = {k: c.met for k, c in course_checks(metrics, targets or CourseTargets()).items()}
    out["all"] = all(out.values())
    return out


def course_report(rec: CourseRecord, task: str, engine: str) -> dict:
    """What a course run reports (``evaluate.py``, ``play.py``, ``--drive course``): the metrics
    of ``rec`` with their ``targets``, the ``task``, the ``engine`` ("warp" or "mujoco") and the
    ``physics_dt`` [s] it ran at."""
    metrics = course_metrics(rec)
    from warp_humanoid.analysis.targets import task_targets

    metrics["targets"] = course_targets(metrics, task_targets(task).course)
    metrics["task"], metrics["engine"] = task, engine
    metrics["physics_dt"] = rec.physics_dt
    return metrics


__all__ = ["COURSE", "COURSE_DURATION", "CourseRecord", "run_course_mujoco", "run_course_warp", "course_metrics",
           "course_targets", "course_report"]
