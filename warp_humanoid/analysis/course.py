"""Steering courses (``envs/commands.py``: the scripted ``COURSE``, ``COMBINED_COURSE``, random
per-world courses) in both engines and their metrics.

Both runners set each world's command every control step from its course
(``commands.course_command`` at the time of the observation: a heading segment's yaw rate from
the heading psi of that state, the C MuJoCo runner on the host, the Warp one by the generator's
heading mode in ``observations.command_kernel``, the same law).

Per segment (per world and segment for per-world courses) and axis: the mean absolute tracking
error of v_x, v_y [m/s] (heading frame) and the yaw rate [rad/s] (about world z) against the
command given, over the segment after its first ``settle_s`` seconds (the response to the step
of the command); the falls in it; survival; the pelvis tilt (heading-frame roll and pitch,
yaw-free) RMS [deg]; and, from the sole contacts, the touchdown frequency and the agreement with
the Fig. 8 clock (``metrics.touchdowns`` / ``clock_agreement``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from warp_humanoid.envs.commands import (COMBINED_COURSE, COMMAND_AXES, COURSE, COURSE_DURATION, CommandConfig,
                                         Course, CourseSegment, course_command, course_duration, course_segment_at,
                                         world_courses, wrap_angle)

VX_BAND_EDGES = (0.0, 1.0, 1.8, CommandConfig.fast_vx)
"""Inner edges [m/s] of the commanded-v_x bands that random draws are grouped by
(:func:`errors_by_commanded_vx`): backward, 0-1, 1-1.8, 1.8-2.2 and the generator's top band from
``CommandConfig.fast_vx`` up, where the steering policies track worst."""


@dataclass
class CourseRecord:
    """K control steps of W worlds: time (K,), command and velocity (K, W, 3), tilt (K, W, 2) [rad],
    contact (K, W, 2) bool, alive (K, W) bool, heading psi (K, W) [rad] (None: not recorded);
    ``physics_dt``: the physics step of the run [s]."""

    t: np.ndarray
    command: np.ndarray
    velocity: np.ndarray
    tilt: np.ndarray
    contact: np.ndarray
    alive: np.ndarray
    heading: Optional[np.ndarray] = None
    physics_dt: Optional[float] = None


def task_random_courses(task: str, num_worlds: int, draws: int, seed: int = 0) -> tuple[Course, ...]:
    """The random courses ``task`` is judged on: ``draws`` commands per world from the registered
    task's ranges (``commands.random_courses``), not from a run's overrides, so a policy trained on
    a wider range meets the same draws."""
    from warp_humanoid.envs.commands import random_courses
    from warp_humanoid.envs.registry import make_task_config

    return random_courses(make_task_config(task).commands, num_worlds, draws, seed)


def _empty_record(K: int, W: int, dt: float, physics_dt: float) -> CourseRecord:
    return CourseRecord(np.arange(1, K + 1) * dt, np.zeros((K, W, 3)), np.zeros((K, W, 3)), np.zeros((K, W, 2)),
                        np.zeros((K, W, 2), bool), np.zeros((K, W), bool), np.zeros((K, W)), physics_dt)


def run_course_mujoco(policy, num_worlds: int = 16, seed: int = 0,
                      course: Course | tuple[Course, ...] = COURSE, physics_dt: Optional[float] = None,
                      integrator: Optional[str] = None) -> CourseRecord:
    """``course`` (one for all worlds, or one per world) in C MuJoCo, ``num_worlds`` instances one
    after the other (NumPy seed seed + i), at the physics step ``physics_dt`` [s] (None: the policy
    metadata's) with ``integrator`` (None: the model's Euler); a heading segment uses the policy
    task's CommandConfig."""
    from warp_humanoid.deploy.sim2sim import MujocoEpisode, task_config

    courses = world_courses(course, num_worlds)
    ep = MujocoEpisode(policy, seed, physics_dt=physics_dt, integrator=integrator)
    commands = task_config(ep.meta["task"]).commands
    K = int(round(course_duration(course) / ep.control_dt))
    rec = _empty_record(K, num_worlds, ep.control_dt, float(ep.m.opt.timestep))
    for w, cw in enumerate(courses):
        ep.reset(seed + w)
        c = course_command(cw, ep.time, ep.tilt()[2], commands)
        for k in range(K):
            ep.step(c)
            psi = ep.tilt()[2]
            c = course_command(cw, ep.time, psi, commands)
            rec.command[k, w], rec.velocity[k, w] = c, ep.velocity()
            rec.tilt[k, w], rec.contact[k, w], rec.heading[k, w] = ep.tilt()[:2], ep.contact(), psi
            rec.alive[k, w] = ep.termination() is None
            if not rec.alive[k, w]:
                break
    return rec


def _set_course_commands(env, courses: tuple[Course, ...], t: float) -> None:
    """Every world's command of time ``t`` [s]: held commands, and heading segments in heading mode."""
    import torch

    segs = [course_segment_at(c, t) for c in courses]
    on = np.array([s.heading is not None for s in segs])
    cmd = np.array([(s.vx, s.vy, s.yaw_rate) for s in segs], dtype=np.float32)
    if (~on).any():
        env.set_command(cmd, torch.as_tensor(~on, device=env.device))
    if on.any():
        env.set_command(cmd[:, :2], torch.as_tensor(on, device=env.device),
                        np.array([s.heading if s.heading is not None else 0.0 for s in segs], dtype=np.float32))


def run_course_warp(env, act, course: Course | tuple[Course, ...] = COURSE) -> CourseRecord:
    """``course`` (one for all worlds, or one per world) in a Warp env of a task with a command
    generator, built with ``commands.course_overrides(course)``: each world's command is set every
    control step (``set_command``, heading segments in heading mode); ``act``: observations
    (N, num_obs) torch -> actions. Worlds that end stay dead."""
    import torch

    from warp_humanoid.deploy.sim2sim import heading_tilt, rotation_from_quat_wxyz

    N = env.num_envs
    courses = world_courses(course, N)
    K = int(round(course_duration(course) / env.control_dt))
    if env.cfg.episode_length_s < course_duration(course):
        raise ValueError(f"episodes of {env.cfg.episode_length_s} s are shorter than the {course_duration(course)} s "
                         "course: build the env with commands.course_overrides(course)")
    rec = _empty_record(K, N, env.control_dt, float(env.sim.timestep))
    a = env._p.pelvis_qadr
    env.reset()
    _set_course_commands(env, courses, 0.0)
    obs = env.observe_state()["policy"]
    alive = np.ones(N, bool)
    with torch.no_grad():
        for k in range(K):
            _set_course_commands(env, courses, (k + 1) * env.control_dt)
            obs, _, done, _ = env.step(act(obs))
            obs = obs["policy"]
            alive &= ~done.cpu().numpy().astype(bool)
            rec.command[k], rec.velocity[k] = env._t_cmd.cpu().numpy(), env._t_vel.cpu().numpy()
            rec.tilt[k] = env._euler.numpy()[:, :2]   # heading-frame roll, pitch in the "heading" geometry
            rec.contact[k], rec.alive[k] = env.foot_contact.cpu().numpy() > 0, alive
            q = env.sim.d.qpos.numpy()[:, a + 3:a + 7].astype(np.float64)
            rec.heading[k] = [heading_tilt(rotation_from_quat_wxyz(qw))[2] for qw in q]
    return rec


def course_metrics(rec: CourseRecord, period: float = 0.5, settle_s: float = 1.0,
                   course: Course | tuple[Course, ...] = COURSE) -> dict:
    """Per-segment, per-axis mean absolute tracking error and mean measured velocity, falls, survival, tilt RMS [deg], gait
    frequency [Hz] and clock agreement of a course record (live samples only). One row per
    segment over all worlds for a shared course; for per-world courses (random), one row per
    world and segment ("world" names it). A heading segment's row also has ``heading`` (its
    target) and ``heading_error_end_rad``: the mean |wrap(target - psi)| at its last sample."""
    from warp_humanoid.analysis.metrics import clock_agreement, touchdowns

    dt = float(rec.t[1] - rec.t[0])
    live = rec.alive
    W = live.shape[1]
    shared = bool(course) and isinstance(course[0], CourseSegment)
    courses = world_courses(course, W)
    groups = [(None, np.arange(W))] if shared else [(w, np.array([w])) for w in range(W)]
    segments = []
    for w, worlds in groups:
        start = 0.0
        for s in courses[worlds[0]]:
            sel = (rec.t > start + settle_s) & (rec.t <= start + s.duration + 1e-9)
            first, last = np.flatnonzero((rec.t > start) & (rec.t <= start + s.duration + 1e-9))[[0, -1]]
            m = live[sel][:, worlds]
            err = np.abs(rec.velocity[sel][:, worlds] - rec.command[sel][:, worlds])
            row = {"name": s.name, "command": [s.vx, s.vy, s.yaw_rate], "start": start, "duration": s.duration}
            if w is not None:
                row["world"] = int(w)
            for i, axis in enumerate(COMMAND_AXES):
                row[f"mean_error_{axis}"] = float(err[..., i][m].mean()) if m.any() else None
                row[f"mean_{axis}"] = float(rec.velocity[sel][:, worlds][..., i][m].mean()) if m.any() else None
            alive_before = live[first - 1, worlds] if first > 0 else np.ones(len(worlds), bool)
            row["falls"] = int((alive_before & ~live[last, worlds]).sum())   # worlds that ended in this segment
            if s.heading is not None:
                ok = live[last, worlds]
                e = wrap_angle(s.heading - rec.heading[last, worlds][ok]) if rec.heading is not None else np.zeros(0)
                row["heading"] = s.heading
                row["heading_error_end_rad"] = float(np.abs(e).mean()) if e.size else None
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
        "duration_s": course_duration(course), "num_worlds": int(W),
        "survival": float(live[-1].mean()), "falls": int((~live[-1]).sum()), "segments": segments,
        "max_mean_error": {axis: max((r[f"mean_error_{axis}"] for r in segments if r[f"mean_error_{axis}"] is not None),
                                     default=None) for axis in COMMAND_AXES},   # None: no settled sample
        "tilt_rms_deg": float(np.sqrt(np.mean(tilt ** 2))) if tilt.size else None,
        "gait_frequency_hz": (n_td / live_time).tolist() if live_time > 0 else None,
        "clock_agreement": agree,
    }


def commanded_vx_bands(edges: tuple[float, ...] = VX_BAND_EDGES) -> list[tuple[Optional[float], Optional[float]]]:
    """(low, high) [m/s] of each band between the increasing ``edges``, open-ended (None) below the
    first and above the last; ValueError for edges that do not increase."""
    if any(b <= a for a, b in zip(edges, edges[1:])):
        raise ValueError(f"band edges must increase, got {edges!r}")
    bounds = [None, *edges, None]
    return list(zip(bounds, bounds[1:]))


def errors_by_commanded_vx(segments: list[dict], edges: tuple[float, ...] = VX_BAND_EDGES) -> list[dict]:
    """The measured rows of ``segments`` (``course_metrics``; a row whose world was not alive after
    its first second has no errors) grouped by commanded v_x into the bands between ``edges``
    (:func:`commanded_vx_bands`; lower edge inclusive): per band, ``band``
    [lo, hi] (None: open), the number of ``draws``, their ``falls``, the mean signed v_x error
    ``mean_vx_minus_command`` [m/s] (negative: slower than commanded), and per axis the mean and
    the worst of the rows' mean absolute errors. Bands without a measured row are left out."""
    out = []
    for lo, hi in commanded_vx_bands(edges):
        rows = [r for r in segments if r["mean_error_vx"] is not None
                and (lo is None or r["command"][0] >= lo) and (hi is None or r["command"][0] < hi)]
        if not rows:
            continue
        band = {"band": [lo, hi], "draws": len(rows), "falls": int(sum(r["falls"] for r in rows)),
                "mean_vx_minus_command": float(np.mean([r["mean_vx"] - r["command"][0] for r in rows]))}
        for axis in COMMAND_AXES:
            e = [r[f"mean_error_{axis}"] for r in rows]
            band[f"mean_error_{axis}"], band[f"worst_error_{axis}"] = float(np.mean(e)), float(np.max(e))
        out.append(band)
    return out


def course_targets(metrics: dict, targets=None) -> dict[str, bool]:
    """Met / missed of the course targets (``analysis/targets.CourseTargets``, default: survival
    100 %, segment errors <= 0.15 m/s (v_x, v_y) and <= 0.2 rad/s (yaw rate), tilt <= 2.5 deg RMS,
    clock agreement >= 85 %); ``all`` = every one."""
    from warp_humanoid.analysis.targets import CourseTargets, course_checks

    out = {k: c.met for k, c in course_checks(metrics, targets or CourseTargets()).items()}
    out["all"] = all(out.values())
    return out


def course_report(rec: CourseRecord, task: str, engine: str, course: Course | tuple[Course, ...] = COURSE,
                  name: str = "scripted") -> dict:
    """What a course run reports (``evaluate.py``, ``play.py``, ``--drive course``): the metrics
    of ``rec`` on ``course`` with their ``targets`` (the task's, ``analysis/targets.py``), the
    ``task``, the ``engine`` ("warp" or "mujoco"), the course's ``name`` ("scripted", "combined",
    "random") and the ``physics_dt`` [s] it ran at; for per-world (random) courses also the errors
    by commanded v_x band (``by_commanded_vx``, :func:`errors_by_commanded_vx`)."""
    from warp_humanoid.analysis.targets import task_targets

    metrics = course_metrics(rec, course=course)
    if not (course and isinstance(course[0], CourseSegment)):   # per-world (random) courses
        metrics["by_commanded_vx"] = errors_by_commanded_vx(metrics["segments"])
    metrics["targets"] = course_targets(metrics, task_targets(task).course)
    metrics["task"], metrics["engine"], metrics["course"] = task, engine, name
    metrics["physics_dt"] = rec.physics_dt
    return metrics


__all__ = ["COURSE", "COURSE_DURATION", "COMBINED_COURSE", "VX_BAND_EDGES", "CourseRecord", "run_course_mujoco",
           "run_course_warp", "task_random_courses", "course_metrics", "commanded_vx_bands", "errors_by_commanded_vx", "course_targets", "course_report"]
