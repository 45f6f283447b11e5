"""A policy on a fixed test terrain (``envs.terrain.TEST_TERRAINS``), in either engine.

``evaluate --terrain NAME`` runs this: the task's rollout (Warp: ``policy_env`` with the terrain
override; C MuJoCo: ``rollout_mujoco`` on the same terrain model) recorded at the physics
rate, then :func:`terrain_report`: survival, forward speed against the command per segment,
pelvis tilt (roll, pitch) and the loop-closure residual (of all worlds, and of the worlds that
survived: ``analysis/targets.TerrainTest.max_loop_residual_mm`` judges the latter), next to the full
gait metrics.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from warp_humanoid.envs.terrain import terrain_preset


def survivors_loop_residual(rollout) -> Optional[float]:
    """Largest loop-closure gap [m] over the whole rollout of the worlds alive at its end
    (``metrics.live_mask``), its start included; None without a survivor or a physics-rate record."""
    from warp_humanoid.analysis.metrics import live_mask

    if rollout.physics is None:
        return None
    survived = live_mask(rollout)[-1]
    return float(rollout.physics.loop_residual[:, survived].max()) if survived.any() else None


def survival_at(rollout, times_s) -> list[float]:
    """Fraction of worlds alive (``metrics.live_mask``) at the last sample before each time [s] of
    ``times_s`` (a segment's end: the survival of everything up to it)."""
    from warp_humanoid.analysis.metrics import live_mask

    live = live_mask(rollout)
    idx = [max(int(np.searchsorted(rollout.t, t - 1e-9)) - 1, 0) for t in times_s]
    return [float(live[k].mean()) for k in idx]


def terrain_report(metrics: dict, task: str, engine: str, terrain: str, geometry: str,
                   survivors_residual_m: Optional[float], segment_survival: list[float]) -> dict:
    """What a terrain evaluation reports, from ``gait_metrics``' dict: ``geometry`` (the ground's
    ``TerrainConfig.geometry``; a report without the key predates it: ``"heightfield"``),
    ``survival`` (fraction of
    worlds alive at the end), ``mean_time_alive_s``, ``velocity`` (per command segment: cmd,
    mean_vx, mean_error [m/s], and ``survival``, the fraction alive at its end: ``segment_survival``,
    :func:`survival_at` the segment ends), ``pelvis_tilt_deg`` (roll / pitch RMS and max |.|),
    ``loop_residual_m`` (largest loop-closure gap over the steady window and over the whole
    rollout, ``analysis/physics_rate.py``, and over the whole rollout of the worlds that survived
    it, ``survivors_residual_m`` of :func:`survivors_loop_residual`; a report without that key
    predates it), and the gait metrics under ``gait_metrics``."""
    pel, phys = metrics["pelvis"], metrics.get("physics_rate") or {}
    segments = metrics["velocity"]["segments"]
    if len(segment_survival) != len(segments):
        raise ValueError(f"terrain_report: {len(segment_survival)} segment survivals for {len(segments)} segments")
    velocity = [{**{k: s[k] for k in ("start", "end", "cmd", "mean_vx", "mean_error")}, "survival": alive}
                for s, alive in zip(segments, segment_survival)]
    return {
        "task": task, "engine": engine, "terrain": terrain, "geometry": geometry,
        "survival": metrics["survival"], "mean_time_alive_s": metrics["mean_time_alive_s"],
        "velocity": velocity,
        "pelvis_tilt_deg": {k: pel[k] for k in ("roll_rms_deg", "roll_max_abs_deg", "pitch_rms_deg",
                                                "pitch_max_abs_deg")},
        "loop_residual_m": {"steady": phys.get("loop_residual_m"),
                            "whole_rollout": (phys.get("whole_rollout") or {}).get("loop_residual_m"),
                            "survivors": survivors_residual_m},
        "gait_metrics": metrics,
    }


def evaluate_terrain(task: str, policy: str, terrain: str, engine: str = "warp", num_envs: int = 16,
                     duration_s: float = 20.0, schedule: Optional[str] = None, device: Optional[str] = None,
                     steady_after: float = 3.0, physics_dt: Optional[float] = None,
                     geometry: Optional[str] = None) -> dict:
    """Roll ``policy`` out on the test terrain ``terrain`` (a name of ``envs.terrain.TERRAINS``) in
    ``engine`` ("warp" or "mujoco": an .onnx policy) at the physics step ``physics_dt`` [s] (None:
    the engine's default, as in the gait evaluation; T_s kept), its ground built as ``geometry``
    (None: the preset's, ``TerrainConfig.geometry``), and return :func:`terrain_report` (its
    ``physics_dt``: the step the rollout ran at)."""
    from warp_humanoid.analysis.metrics import gait_metrics
    from warp_humanoid.envs.registry import make_task_config, schedule_overrides

    ground = terrain_preset(terrain)  # refuses an unknown name before any work
    if geometry is not None:  # TerrainConfig refuses an unknown geometry
        ground = dataclasses.replace(ground, geometry=geometry)
    if engine == "mujoco":
        from warp_humanoid.deploy.sim2sim import rollout_mujoco

        cfg = make_task_config(task, **schedule_overrides(schedule))
        rollout = rollout_mujoco(policy, duration_s, num_envs, cfg.command_schedule, task=task, physics_rate=True,
                                 terrain=ground, physics_dt=physics_dt)
        reward_cfg = cfg.reward
    elif engine == "warp":
        from warp_humanoid.analysis.rollout import record_rollout
        from warp_humanoid.deploy.policy_io import policy_env
        from warp_humanoid.envs.config import timestep_overrides

        steps = {} if physics_dt is None else timestep_overrides(physics_dt)
        env, act, _ = policy_env(task, policy, num_envs, duration_s, device, schedule,
                                 overrides={"terrain": ground, **steps})
        rollout = record_rollout(env, act, duration_s, physics_rate=True)
        reward_cfg = env.cfg.reward
        env.close()
    else:
        raise ValueError(f"unknown engine {engine!r}; allowed: warp, mujoco")
    metrics = gait_metrics(rollout, reward_cfg, steady_after=steady_after)
    ends = [s["end"] for s in metrics["velocity"]["segments"]]
    report = terrain_report(metrics, task, engine, terrain, ground.geometry, survivors_loop_residual(rollout),
                            survival_at(rollout, ends))
    report["physics_dt"] = rollout.physics.physics_dt
    return report


__all__ = ["survivors_loop_residual", "survival_at", "terrain_report", "evaluate_terrain"]
