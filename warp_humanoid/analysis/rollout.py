"""Deterministic policy rollouts on the batched environment, recorded for the gait metrics.

Everything recorded is decoded from the public observation layouts (``env.policy_layout``,
``env.critic_layout``) plus three simulator arrays the observations do not carry: foot body
positions (stride length), actuator forces (torques) and the per-foot contact / leg-overlap flags.
With ``physics_rate=True`` it also copies the env's substep record (``envs/substep_recorder.py``)
every control step into ``Rollout.physics``.
"""

from __future__ import annotations

from typing import Callable

import mujoco
import numpy as np
import torch

from warp_humanoid.analysis.metrics import Rollout
from warp_humanoid.analysis.physics_rate import PhysicsRateRecord

PolicyFn = Callable[[torch.Tensor], torch.Tensor]


def torch_policy(policy: torch.nn.Module) -> PolicyFn:
    """Deterministic (mean) actions of an RSL-RL actor from the ``policy`` observation group."""
    from tensordict import TensorDict

    def act(obs: torch.Tensor) -> torch.Tensor:
        with torch.inference_mode():
            return policy(TensorDict({"policy": obs}, batch_size=[obs.shape[0]]))
    return act


def onnx_policy(path: str) -> tuple[PolicyFn, dict]:
    """Actions from an exported ONNX policy (onnxruntime, CPU) and its metadata."""
    from warp_humanoid.deploy.export import OnnxPolicy

    pol = OnnxPolicy(path)

    def act(obs: torch.Tensor) -> torch.Tensor:
        return torch.as_tensor(pol(obs.detach().cpu().numpy()), device=obs.device)
    return act, pol.metadata


def record_rollout(env, act: PolicyFn, duration_s: float, qpos_frames: list | None = None,
                   physics_rate: bool = False) -> Rollout:
    """Reset every world, run ``act`` for ``duration_s`` of simulated time and record it.

    A world is marked dead from the step on which it terminated (the env then auto-resets it,
    and what follows belongs to a new episode, which the metrics ignore). If ``qpos_frames`` is a
    list, world 0's ``qpos`` is appended to it every control step (for video / viewer replay).
    ``physics_rate``: record at every substep too (the env's recorder is on during the rollout
    only; the simulation is the same either way)."""
    steps = int(round(duration_s / env.control_dt))
    if steps < 1:
        raise ValueError(f"duration_s must be at least one control period ({env.control_dt} s), got {duration_s}")
    if steps > env.max_episode_length:
        raise ValueError(f"duration_s = {duration_s} s exceeds the episode limit of "
                         f"{env.max_episode_length * env.control_dt:.2f} s; build the env with a longer episode_length_s")
    sim, cl = env.sim, env.critic_layout
    mjm = sim.mjm
    foot_ids = [mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, f"{s}_foot") for s in ("l", "r")]
    act_ids = [mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in env.motor_names]
    import warp as wp

    xpos, force, qpos = wp.to_torch(sim.d.xpos), wp.to_torch(sim.d.actuator_force), wp.to_torch(sim.d.qpos)
    rec = {k: [] for k in ("vx", "vx_cmd", "euler", "motor_q", "tau", "fn", "foot_pos", "contact", "overlap", "done")}
    phys = {k: [] for k in ("peak_ratio", "clamped", "contact", "loop_residual", "envelope_ratio")}
    was_recording = env.substep_recorder is not None
    env.set_substep_recording(physics_rate or was_recording)
    sub = env.substep_recorder if physics_rate else None
    sub_views = {k: wp.to_torch(getattr(sub, k)) for k in phys} if sub is not None else {}
    obs = env.reset()
    for _ in range(steps):
        actions = act(obs["policy"])
        obs, _, dones, _ = env.step(actions)
        c = obs["critic"]
        # the env's own noise-free signals, not the policy observation: a sensor-only or omni policy
        # observes no world velocity, Euler angles or v_x command, and a robust task's carry noise
        rec["vx"].append(env.pelvis_velocity[:, 0].clone())
        rec["vx_cmd"].append(env.command[:, 0].clone())
        rec["euler"].append(env.pelvis_euler.clone())
        rec["motor_q"].append(env.motor_positions.clone())
        rec["tau"].append(force[:, act_ids].clone())
        rec["fn"].append(c[:, cl["foot_force"]] * env.robot_weight)
        rec["foot_pos"].append(xpos[:, foot_ids].clone())
        rec["contact"].append(env.foot_contact.clone().bool())
        rec["overlap"].append(env.leg_overlap.clone().bool())
        rec["done"].append(dones.clone().bool())
        for k, v in sub_views.items():
            phys[k].append(v.clone())
        if qpos_frames is not None:
            qpos_frames.append(qpos[0].cpu().numpy().astype(np.float64))
    env.set_substep_recording(was_recording)
    arr = {k: torch.stack(v).cpu().numpy() for k, v in rec.items()}
    physics = None
    if sub is not None:
        p = {k: torch.stack(v).cpu().numpy() for k, v in phys.items()}
        physics = PhysicsRateRecord(physics_dt=env.sim.timestep, peak_ratio=p["peak_ratio"], clamped=p["clamped"],
                                    contact=p["contact"], loop_residual=p["loop_residual"],
                                    envelope_ratio=p["envelope_ratio"])
    alive = np.logical_not(np.cumsum(arr["done"], axis=0) > 0)
    limits = np.array([mjm.actuator_forcerange[i, 1] for i in act_ids])
    t = (np.arange(steps) + 1) * env.control_dt
    return Rollout(t=t, vx=arr["vx"], vx_cmd=arr["vx_cmd"], pelvis_euler=arr["euler"], motor_q=arr["motor_q"],
                   motor_tau=arr["tau"], torque_limit=limits, foot_fn=arr["fn"], foot_pos=arr["foot_pos"],
                   contact=arr["contact"], overlap=arr["overlap"], alive=alive, robot_weight=env.robot_weight,
                   wbc=env.cfg.variant == "wbc", physics=physics)
