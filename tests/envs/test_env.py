"""Environment tests on the Warp CPU device (deterministic): observation layout, Eq. (7),
Eq. (8) torques, contact forces, terminations, non-finite and partial resets, RSL-RL, errors,
overflow detection and the benchmark script."""

from __future__ import annotations

import json
import math
import types
from pathlib import Path

import mujoco
import mujoco_warp as mjw
import numpy as np
import pytest
import torch
import warp as wp

from warp_humanoid import make_env
from warp_humanoid.envs.rewards.terms import logged_terms
from warp_humanoid.envs import sim as sim_module
from warp_humanoid.envs import (EnvConfig, Simulation, SimulationOverflowError, critic_layout,
                                make_task_config, policy_layout, register_task, task_names)
from warp_humanoid.robot.kinematics import kinematics_table
from warp_humanoid.robot.mjcf import motor_ranges
from warp_humanoid.robot.names import SIDES, motor_names
from warp_humanoid.robot.spec import default_spec

ROOT = Path(__file__).resolve().parents[2]


def key_actions(env) -> torch.Tensor:
    """Normalised actions whose Eq. (7) targets are the init keyframe's motor angles."""
    key = env.sim.mjm.key("init").ctrl
    a = (2.0 * key - env.ctrl_upper - env.ctrl_lower) / (env.ctrl_upper - env.ctrl_lower)
    return torch.tensor(a, dtype=torch.float32).repeat(env.num_envs, 1)


def state(env) -> dict[str, np.ndarray]:
    d = env.sim.d
    return {"qpos": d.qpos.numpy().copy(), "qvel": d.qvel.numpy().copy(), "ctrl": d.ctrl.numpy().copy(),
            "policy": env._t_obs_policy.numpy().copy(), "critic": env._t_obs_critic.numpy().copy(),
            "ep": env.episode_length_buf.numpy().copy()}


# ------------------------------------------------------------------------------ layout
@pytest.mark.parametrize("variant,clock,n", [("legs", True, 50), ("wbc", True, 56), ("legs", False, 48),
                                             ("wbc", False, 54)])
def test_policy_layout_dims(variant, clock, n):
    M = len(motor_names(variant))
    lay = policy_layout(M, clock)
    assert max(s.stop for s in lay.values()) == n
    assert ("clock" in lay) == clock
    assert critic_layout(M, clock)["passive_q"].stop == n + 16


def test_env_observation_dims(legs_env, wbc_env):
    assert legs_env.get_observations()["policy"].shape == (4, 50)
    assert legs_env.get_observations()["critic"].shape == (4, 66)
    assert wbc_env.get_observations()["policy"].shape == (2, 56)
    assert wbc_env.num_actions == 14 and legs_env.num_actions == 12
    for task, n in (("sym6_noclock", 48), ("wbc6", 54)):
        env = make_env(task, 1, "cpu", clock=False)
        assert env.get_observations()["policy"].shape == (1, n)
        assert env.get_observations()["critic"].shape == (1, n + 16)


def test_step_modules_tuple_matches_what_a_step_launches(legs_env, wbc_env):
    """``sim.STEP_MODULES`` (what ``preload_step_modules`` compiles in parallel) names exactly the
    named Warp modules of ours and mujoco_warp's whose kernels a control step launches on the
    device: none missing (it would compile serially at its first launch), none extra (a needless
    compile). mujoco_warp's generated ``__locals__`` modules cannot be preloaded and are ignored.
    Being loaded proves nothing (the preload loads every listed module), so "launched" is a
    loaded executable (``Module.execs[(device.context, block_dim)]``) whose ``kernel_hooks``
    (filled lazily by ``wp.launch``, not by loading) is non-empty."""
    for env in (legs_env, wbc_env):
        env.reset()
        env.step(key_actions(env))
    dev = wp.get_device("cpu")
    launched = {name for name, m in wp._src.context.user_modules.items()
                if name.startswith(("mujoco_warp._src.", "warp_humanoid.")) and "__locals__" not in name
                and any(ctx == dev.context and ex.kernel_hooks for (ctx, _), ex in m.execs.items())}
    launched -= set(sim_module.OPTIONAL_STEP_MODULES)   # an evaluation-only recorder another test may turn on
    launched -= set(sim_module.IMPLICIT_STEP_MODULES)   # implicitfast steps, which other tests of this process run
    # the robust and terrain tasks' own kernels, which other tests of this process launch (a fresh
    # process stepping sym6 launches exactly STEP_MODULES)
    launched -= {"warp_humanoid.envs.randomizer", "warp_humanoid.envs.mass_derived", "warp_humanoid.envs.terrain_kernels",
                 "mujoco_warp._src.collision_core"}    # the last: heightfield contacts, terrain tasks only
    launched -= {"warp_humanoid.envs.rewards.helper_kernels"}   # the gait metrics' kernels, which evaluations launch
    listed = set(sim_module.STEP_MODULES)
    # an extra name can also come from another test of this process launching a module on the CPU
    assert launched == listed, f"launched but not listed: {sorted(launched - listed)}; " \
                               f"listed but not launched: {sorted(listed - launched)}"


def test_preload_skips_cuda_devices(monkeypatch):
    """The parallel preload breaks the environment's CUDA-graph capture (measured on an H200,
    ``preload_step_modules``' docstring), so on a CUDA device it must load nothing; on a CPU device
    not yet preloaded it force-loads exactly ``STEP_MODULES``. ``wp.force_load`` is replaced by a
    recorder, so no GPU is needed and nothing is compiled."""
    calls = []
    monkeypatch.setattr(sim_module.wp, "force_load", lambda device, modules, max_workers: calls.append(
        (device, [m.name for m in modules], max_workers)))
    monkeypatch.setattr(sim_module.wp, "get_device", lambda d: d)
    monkeypatch.setattr(sim_module, "_preloaded_devices", set())
    cuda = types.SimpleNamespace(is_cuda=True, alias="cuda:0")
    cpu = types.SimpleNamespace(is_cuda=False, alias="cpu")
    sim_module.preload_step_modules(cuda)
    assert calls == []
    sim_module.preload_step_modules(cpu, max_workers=2)
    sim_module.preload_step_modules(cpu, max_workers=2)  # once per device
    assert calls == [(cpu, list(sim_module.STEP_MODULES), 2)]


def test_observation_values_at_reset(legs_env):
    env = legs_env
    obs = env.reset()["policy"].numpy()
    lay, d, mjm = env.policy_layout, env.sim.d, env.sim.mjm
    qpos = d.qpos.numpy()
    adr = [mjm.jnt_qposadr[mjm.joint(n).id] for n in env.motor_names]
    np.testing.assert_array_equal(obs[:, lay["y"]][:, 0], qpos[:, 1])
    np.testing.assert_allclose(obs[:, lay["dz"]][:, 0], qpos[:, 2] - mjm.key("init").qpos[2], atol=1e-7)
    np.testing.assert_array_equal(obs[:, lay["motor_q"]], qpos[:, adr])
    np.testing.assert_array_equal(obs[:, lay["motor_qd"]], 0.0)
    np.testing.assert_array_equal(obs[:, lay["prev_actions"]], 0.0)
    np.testing.assert_array_equal(obs[:, lay["clock"]], [[1.0, 0.0]] * env.num_envs)
    np.testing.assert_allclose(obs[:, lay["vx_cmd"]], 6.0 / 3.6, rtol=1e-6)
    # heading noise only: alpha = beta = 0, |gamma| <= init_noise_yaw
    e = obs[:, lay["euler"]]
    np.testing.assert_allclose(e[:, :2], 0.0, atol=1e-6)
    assert np.all(np.abs(e[:, 2]) <= env.cfg.init_noise_yaw + 1e-6) and np.any(e[:, 2] != 0.0)
    # after a step: previous actions are the clipped actions, the clock advanced by T_s
    a = torch.full((env.num_envs, env.num_actions), 0.3)
    a[0, 0] = 7.0
    o = env.step(a)[0]["policy"].numpy()
    assert o[0, lay["prev_actions"]][0] == 1.0 and np.allclose(o[1, lay["prev_actions"]], 0.3)
    ph = 2 * math.pi * env.control_dt / env.cfg.reward.period
    np.testing.assert_allclose(o[:, lay["clock"]], [[math.cos(ph), math.sin(ph)]] * env.num_envs, rtol=1e-5)


def test_privileged_observations_match_mujoco_c(legs_env):
    """Foot forces, sole-centre velocities, sole heights and passive joints against MuJoCo C
    (mj_forward, mj_contactForce, mj_objectVelocity) on world 0's state."""
    env = legs_env
    env.reset()
    for _ in range(3):
        env.step(key_actions(env))
    crit = env.observe_state()["critic"].numpy()[0]
    lay = env.critic_layout
    mjm = env.sim.mjm
    mjd = mujoco.MjData(mjm)
    mjw.get_data_into(mjd, mjm, env.sim.d, 0)
    mujoco.mj_forward(mjm, mjd)
    G = default_spec().weight()
    fn = np.zeros(2)
    f6 = np.zeros(6)
    for i in range(mjd.ncon):
        c = mjd.contact[i]
        for s, side in enumerate(SIDES):
            if mjm.geom(c.geom[0]).name.startswith(f"{side}_sole") or mjm.geom(c.geom[1]).name.startswith(f"{side}_sole"):
                mujoco.mj_contactForce(mjm, mjd, i, f6)
                fn[s] += f6[0]
    assert fn.sum() > 0.3 * G
    np.testing.assert_allclose(crit[lay["foot_force"]], fn / G, rtol=2e-3, atol=2e-4)
    vel, height = [], []
    for side in SIDES:
        geoms = [mjm.geom(f"{side}_sole_{a}_{b}").id for a in ("toe", "heel") for b in ("outer", "inner")]
        c = mjd.geom_xpos[geoms].mean(0)
        body = mjm.body(f"{side}_foot").id
        v6 = np.zeros(6)
        mujoco.mj_objectVelocity(mjm, mjd, mujoco.mjtObj.mjOBJ_BODY, body, v6, 0)  # [ang, lin] at xipos
        vel.append(v6[3:] + np.cross(v6[:3], c - mjd.xipos[body]))
        height.append(min(mjd.geom_xpos[g][2] - mjm.geom_size[g][0] for g in geoms))
    np.testing.assert_allclose(crit[lay["foot_vel"]], np.concatenate(vel), atol=2e-4)
    np.testing.assert_allclose(crit[lay["foot_height"]], height, atol=1e-5)
    pq = [mjd.qpos[mjm.jnt_qposadr[mjm.joint(f"{s}_{j}").id]] for s in SIDES
          for j in ("knee_pitch", "ankle_pitch", "ankle_roll")]
    np.testing.assert_allclose(crit[lay["passive_q"]], pq, atol=1e-6)
    np.testing.assert_array_equal(env.foot_contact.numpy()[0], (fn > 0).astype(np.int32))


# ------------------------------------------------------------------------------ actions, torques
def test_eq7_action_scaling_and_pd_torques(legs_env):
    env = legs_env
    env.reset()
    spec = default_spec()
    # ctrlrange = the MJCF generator's motor ranges = the IK kinematics table for linkage motors
    for i, name in enumerate(env.motor_names):
        side, joint = name[0], name[2:]
        lo, hi = motor_ranges(spec, side)[joint]
        assert env.ctrl_lower[i] == pytest.approx(lo, abs=1e-5) and env.ctrl_upper[i] == pytest.approx(hi, abs=1e-5)
        if joint in ("knee_motor", "ankle_upper_motor", "ankle_lower_motor"):
            row = kinematics_table(spec, side)[joint]
            assert (lo, hi) == pytest.approx((row["lower"], row["upper"]), abs=1e-6)
    a = torch.zeros(4, 12)
    a[0], a[1], a[2], a[3] = -1.0, 1.0, 0.0, 3.0  # world 3: clipped to +1
    env.step(a)
    ctrl = env.sim.d.ctrl.numpy()
    lo, hi = env.ctrl_lower, env.ctrl_upper
    np.testing.assert_allclose(ctrl[0], lo, atol=1e-6)
    np.testing.assert_allclose(ctrl[1], hi, atol=1e-6)
    np.testing.assert_allclose(ctrl[2], 0.5 * (lo + hi), atol=1e-6)
    np.testing.assert_allclose(ctrl[3], hi, atol=1e-6)
    # Eq. (8) with the torque limits: actuator_force of the current state vs NumPy
    d, mjm = env.sim.d, env.sim.mjm
    qvel = d.qvel.numpy()
    qvel[2, [mjm.jnt_dofadr[mjm.joint(n).id] for n in env.motor_names]] = 30.0  # kd * 30 > every limit
    d.qvel.assign(qvel)
    mjw.forward(env.sim.m, d)
    q = d.qpos.numpy()[:, [mjm.jnt_qposadr[mjm.joint(n).id] for n in env.motor_names]]
    qd = d.qvel.numpy()[:, [mjm.jnt_dofadr[mjm.joint(n).id] for n in env.motor_names]]
    kp = np.array([spec.motors[n[2:]].kp for n in env.motor_names])
    kd = np.array([spec.motors[n[2:]].kd for n in env.motor_names])
    lim = np.array([spec.motors[n[2:]].torque_limit for n in env.motor_names])
    tau = np.clip(kp * (ctrl - q) - kd * qd, -lim, lim)
    force = d.actuator_force.numpy()
    np.testing.assert_allclose(force, tau, rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(force[2], -lim, rtol=1e-6)  # clipped at the torque limits (forcerange)
    assert np.all(np.abs(force[[0, 1, 3]]) < lim)
    env.reset()


def test_contact_forces_sum_to_weight_when_standing(legs_env):
    """Hold the init pose (PD targets = keyframe) with 3x stiffer gains in the device model copy
    so that the robot settles in 0.25 s (with Kp = 100 it keeps sinking); then sum_feet f_N = G
    within 2 %, shared about equally by both feet."""
    env = legs_env
    m = env.sim.m
    # copies: on the CPU device .numpy() shares memory with the model, so a view would not restore
    gain, bias = m.actuator_gainprm.numpy().copy(), m.actuator_biasprm.numpy().copy()
    try:
        g, b = gain.copy(), bias.copy()
        g[..., 0] *= 3.0
        b[..., 1:3] *= 3.0
        m.actuator_gainprm.assign(g)
        m.actuator_biasprm.assign(b)
        env.reset()
        a = key_actions(env)
        for _ in range(10):
            obs, _, dones, _ = env.step(a)
        assert not dones.any()
        f = obs["critic"][:, env.critic_layout["foot_force"]].numpy()
        np.testing.assert_allclose(f.sum(1), 1.0, atol=0.02)
        np.testing.assert_allclose(f[:, 0], f[:, 1], atol=0.1)
        assert env.foot_contact.numpy().all()
    finally:
        m.actuator_gainprm.assign(gain)
        m.actuator_biasprm.assign(bias)
        env.reset()


# ------------------------------------------------------------------------------ terminations, resets
def _set_pelvis(env, w, pos=None, quat=None):
    qpos = env.sim.d.qpos.numpy()
    if pos is not None:
        qpos[w, 0:3] = pos
    if quat is not None:
        qpos[w, 3:7] = quat
    env.sim.d.qpos.assign(qpos)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_orientation_termination(legs_env, axis):
    env = legs_env
    env.reset()
    for w, ang in enumerate((0.7, 0.9, -0.9, 0.0)):  # pi/4 = 0.785
        q = np.zeros(4)
        q[0], q[1 + axis] = math.cos(ang / 2), math.sin(ang / 2)
        _set_pelvis(env, w, quat=q)
    env.observe_state()
    c = {k: v.numpy().copy() for k, v in env.termination_causes.items()}
    np.testing.assert_array_equal(c["orientation"], [0, 1, 1, 0])
    np.testing.assert_array_equal(env._t_done.numpy(), [0, 1, 1, 0])
    assert not c["lateral"].any() and not c["fall"].any()
    env.reset()


def test_lateral_and_fall_termination(legs_env):
    env = legs_env
    env.reset()
    z0 = env.sim.mjm.key("init").qpos[2]
    _set_pelvis(env, 0, pos=(0.0, 1.01, z0))
    _set_pelvis(env, 1, pos=(0.0, -0.99, z0))
    _set_pelvis(env, 2, pos=(0.0, 0.0, z0 - 0.5))
    _set_pelvis(env, 3, pos=(0.0, 0.0, z0 - 0.49))
    env.observe_state()
    c = {k: v.numpy().copy() for k, v in env.termination_causes.items()}
    np.testing.assert_array_equal(c["lateral"], [1, 0, 0, 0])
    np.testing.assert_array_equal(c["fall"], [0, 0, 1, 0])
    env.reset()


def test_termination_and_time_out_inside_step(legs_env):
    """Time limit driven by episode_length_buf (as the runner overwrites it); a lateral exit in
    world 1: both reset in the step, only the time limit is a time-out."""
    env = legs_env
    env.reset()
    buf = torch.zeros(4, dtype=torch.int64)
    buf[0] = env.max_episode_length - 1
    buf[2] = env.max_episode_length - 5
    env.episode_length_buf = buf
    z0 = env.sim.mjm.key("init").qpos[2]
    _set_pelvis(env, 1, pos=(0.0, 1.5, z0))
    obs, rew, dones, extras = env.step(key_actions(env))
    np.testing.assert_array_equal(dones.numpy(), [1, 1, 0, 0])
    np.testing.assert_array_equal(extras["time_outs"].numpy(), [True, False, False, False])
    np.testing.assert_array_equal(env.episode_length_buf.numpy(), [0, 0, env.max_episode_length - 4, 1])
    assert float(extras["log"]["Episode_Termination/time_out"]) == 1.0
    assert float(extras["log"]["Episode_Termination/lateral"]) == 1.0
    y = obs["policy"][:, env.policy_layout["y"]].numpy()[:, 0]
    assert abs(y[1]) < 1e-6, "world 1 must be back at the init pose"
    logged = logged_terms(env.cfg.reward.weight)  # every term but the optional ones at weight 0
    assert set(extras["log"]) >= {f"Episode_Reward/{t}" for t in logged} | {"nonfinite_resets",
                                                                              "Metrics/leg_overlap_rate"}
    assert float(extras["log"]["Episode_Reward/alive"]) == pytest.approx(env.cfg.reward.w_alive * env.control_dt)


def test_nan_world_is_reset_and_others_are_bit_identical(legs_env):
    env = legs_env
    gen = torch.Generator().manual_seed(0)
    acts = [torch.rand(4, 12, generator=gen) * 2 - 1 for _ in range(2)]

    def run(inject):
        env.reset()
        if inject:
            qpos = env.sim.d.qpos.numpy()
            qpos[2, 8] = np.nan
            env.sim.d.qpos.assign(qpos)
        out = []
        for a in acts:
            obs, rew, dones, extras = env.step(a)
            out.append((state(env), rew.numpy().copy(), dones.numpy().copy(), float(extras["log"]["nonfinite_resets"])))
        return out

    ref, nan = run(False), run(True)
    keep = [0, 1, 3]
    for (s0, r0, d0, _), (s1, r1, d1, _) in zip(ref, nan):
        for k in s0:
            np.testing.assert_array_equal(s0[k][keep], s1[k][keep], err_msg=k)
        np.testing.assert_array_equal(r0[keep], r1[keep])
        np.testing.assert_array_equal(d0[keep], d1[keep])
    s1, r1, d1, n1 = nan[0]
    assert n1 == 1.0 and d1[2] == 1 and r1[2] == 0.0
    assert all(np.isfinite(v).all() for v in s1.values())
    assert s1["ep"][2] == 0 and np.all(s1["qvel"][2] == 0.0)
    assert nan[1][3] == 0.0 and nan[1][2][2] == 0, "the reset world continues normally"
    env.reset()


def test_world_with_nan_in_all_its_data_recovers_after_reset(legs_env):
    """A fully diverged world (NaN in every per-world float array of mujoco_warp's Data, not just
    the state) is reset once and then steps normally; the other worlds never notice."""
    env = legs_env
    gen = torch.Generator().manual_seed(1)
    acts = [torch.rand(4, 12, generator=gen) * 2 - 1 for _ in range(3)]

    def run(inject):
        env.reset()
        env.step(acts[0])
        if inject:
            for v in env.sim._scrub_views:
                a = v.numpy()
                a[1, :] = np.nan
                v.assign(a)
        out = []
        for a in acts[1:]:
            obs, rew, dones, extras = env.step(a)  # rew/dones are views of device buffers: copy
            out.append((obs["critic"].clone(), rew.clone(), dones.clone(),
                        float(extras["log"]["nonfinite_resets"]), state(env)))
        return out

    ref, nan = run(False), run(True)
    assert nan[0][3] == 1.0 and nan[0][2][1] == 1
    # entries no pass rewrites (the world body's frame, so the ground plane's) come back as
    # make_data wrote them; zeroed, they gave every later contact of the world a wrong force
    plane = [g for g in range(env.sim.mjm.ngeom) if env.sim.mjm.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE]
    xmat = env.sim.d.geom_xmat.numpy()
    assert plane and np.array_equal(xmat[1, plane], xmat[0, plane])
    obs, rew, dones, n_bad, st = nan[1]
    assert n_bad == 0.0 and dones[1] == 0, "the reset world steps normally"
    assert torch.isfinite(obs).all() and torch.isfinite(rew).all()
    assert all(np.isfinite(v).all() for v in st.values())
    keep = [0, 2, 3]
    for (o0, r0, _, _, s0), (o, r, _, _, s) in zip(ref, nan):
        for k in s0:
            np.testing.assert_array_equal(s0[k][keep], s[k][keep], err_msg=k)
        torch.testing.assert_close(r0[keep], r[keep], rtol=0, atol=0)
        torch.testing.assert_close(o0[keep], o[keep], rtol=0, atol=0)
    env.reset()


def test_scrub_clears_only_flagged_worlds_being_reset(legs_env):
    sim = legs_env.sim
    view = next(v for v in sim._scrub_views if v.shape[1] >= 2)
    saved = view.numpy().copy()
    a = saved.copy()
    a[:, 0] = np.nan
    a[:, 1] = 0.5
    view.assign(a)
    mask = wp.array([True, True, False, False], dtype=wp.bool, device=sim.device)
    flagged = wp.array([1, 0, 1, 0], dtype=wp.int32, device=sim.device)
    sim.scrub_nonfinite(mask, flagged)
    out = view.numpy()
    assert out[0, 0] == 0.0 and out[0, 1] == 0.5, "non-finite zeroed, finite values kept"
    assert np.isnan(out[1:, 0]).all(), "unflagged or not-reset worlds untouched"
    view.assign(saved)
    legs_env.reset()


def test_partial_reset_touches_only_masked_worlds(legs_env):
    env = legs_env
    env.reset()
    env.step(key_actions(env) * 0.9)
    before = state(env)
    mask = torch.tensor([False, True, False, True])
    env.reset_worlds(mask)
    after = state(env)
    for k in before:
        np.testing.assert_array_equal(before[k][[0, 2]], after[k][[0, 2]], err_msg=k)
    key = env.sim.mjm.key("init").qpos
    mjm = env.sim.mjm
    noisy = {mjm.jnt_qposadr[mjm.joint(f"{s}_hip_{j}").id] for s in SIDES for j in ("yaw", "roll", "pitch")}
    exact = [i for i in range(mjm.nq) if i not in noisy and i not in (3, 4, 5, 6)]
    for w in (1, 3):
        np.testing.assert_array_equal(after["qpos"][w, exact], key[exact].astype(np.float32))
        assert np.all(np.abs(after["qpos"][w, sorted(noisy)] - key[sorted(noisy)]) <= env.cfg.init_noise_hip + 1e-6)
        assert np.all(after["qvel"][w] == 0.0) and after["ep"][w] == 0
    with pytest.raises(ValueError, match="bool tensor"):
        env.reset_worlds(torch.ones(4))
    env.reset()


# ------------------------------------------------------------------------------ RSL-RL
def tiny_train_cfg() -> dict:
    """Flat RSL-RL 5.5 train config (NOTES.md): obs_groups actor/critic, MLPModel, GaussianDistribution."""
    model = {"class_name": "MLPModel", "hidden_dims": [32, 32], "activation": "elu", "obs_normalization": True}
    return {
        "num_steps_per_env": 4, "save_interval": 100, "logger": "tensorboard",
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "algorithm": {"class_name": "PPO", "num_learning_epochs": 1, "num_mini_batches": 2, "clip_param": 0.2,
                      "gamma": 0.99, "lam": 0.95, "value_loss_coef": 1.0, "entropy_coef": 0.0,
                      "learning_rate": 1e-3, "max_grad_norm": 1.0, "schedule": "fixed", "desired_kl": 0.01,
                      "use_clipped_value_loss": True},
        "actor": {**model, "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 1.0}},
        "critic": dict(model),
    }


def test_rsl_rl_learn_two_iterations(legs_env, tmp_path):
    from rsl_rl.runners import OnPolicyRunner

    cfg = tiny_train_cfg()
    env = legs_env
    env.reset()
    runner = OnPolicyRunner(env, cfg, log_dir=str(tmp_path), device="cpu")
    runner.learn(2, init_at_random_ep_len=True)
    assert runner.current_learning_iteration == 1
    assert (env.episode_length_buf >= 0).all()
    env.reset()


# ------------------------------------------------------------------------------ errors, registry, config
def test_bad_inputs_raise_clear_errors(legs_env):
    with pytest.raises(ValueError, match="unknown task 'nope'.*sym6"):
        make_env("nope", 2, "cpu")
    with pytest.raises(ValueError, match="num_envs"):
        make_env("sym6", 0, "cpu")
    with pytest.raises(ValueError, match="unknown device 'tpu'"):
        make_env("sym6", 2, "tpu")
    if not wp.is_cuda_available():
        with pytest.raises(ValueError, match="no CUDA GPU"):
            make_env("sym6", 2, "cuda")
    with pytest.raises(ValueError, match=r"^'clok' is not an EnvConfig field; known: .*\bclock\b"):
        make_env("sym6", 2, "cpu", clok=False)
    with pytest.raises(ValueError, match="shape"):
        legs_env.step(torch.zeros(4, 11))
    with pytest.raises(ValueError, match="first command segment"):
        EnvConfig(command_schedule=((1.0, 1.0),))
    with pytest.raises(ValueError, match="variant"):
        EnvConfig(variant="arms")


def test_registry_and_config():
    assert {"sym6", "sym6_noclock", "wbc6"} <= set(task_names())
    register_task("test_slow", lambda: EnvConfig(command_schedule=((0.0, 0.5), (2.0, 1.0))), "test task",
                  overwrite=True)
    cfg = make_task_config("test_slow", num_envs=3)
    assert cfg.num_envs == 3 and cfg.command_schedule[1] == (2.0, 1.0)
    with pytest.raises(ValueError, match="already registered"):
        register_task("test_slow", EnvConfig, "again")
    d = cfg.to_dict()
    assert d["reward"]["w_alive"] == 0.2 and d["decimation"] == 25
    assert cfg.max_episode_length(0.001) == 800


def test_overflow_is_detected():
    sim = Simulation("legs", 2, wp.get_device("cpu"), nconmax=1)  # 8 sole contacts would be needed
    key = sim.mjm.key("init")
    sim.d.qpos.assign(np.tile(key.qpos, (2, 1)).astype(np.float32))
    sim.d.qpos.assign(sim.d.qpos.numpy() - np.r_[0, 0, 0.005, np.zeros(sim.mjm.nq - 3)].astype(np.float32))
    sim.step(1)
    sim.record_overflow()
    with pytest.raises(SimulationOverflowError, match="nconmax=1"):
        sim.check_overflow()
    sim.clear_overflow()
    sim.check_overflow()


def test_default_sizes_have_no_overflow(legs_env):
    env = legs_env
    assert env.sim.nconmax >= 8 and env.sim.njmax >= 80
    env.check_overflow()


# ------------------------------------------------------------------------------ benchmark
def test_benchmark_script_runs_on_cpu(capsys, script):
    bench = script("benchmark")
    assert bench.main(["--device", "cpu", "--num-envs", "16", "--steps", "20", "--json", "--train-split", "1",
                       "--policy", str(ROOT / "policies" / "sym6" / "policy.onnx"),
                       "--env", "size_safety_factor=1.0", "--contact-steps", "20"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1  # one JSON line per world count, nothing else on stdout
    out = json.loads(lines[0])
    # --env reaches the environment: the contact capacity is the worst case itself (legs: 8 sole contacts)
    assert out["env_overrides"] == {"size_safety_factor": "1.0"} and (out["nconmax"], out["njmax"]) == (8, 80)
    for k in ("physics_steps_per_s", "env_steps_per_s", "ratio", "nconmax", "njmax", "same_state_ratio",
              "iter_env_s", "iter_act_s", "iter_update_s", "train_steps_per_s"):
        assert k in out and out[k] > 0
    for prefix in ("", "sync_free_"):  # RSL-RL's PPO, then SyncFreePPO
        parts = sum(out[f"{prefix}iter_{k}_s"] for k in ("env", "act", "store", "update"))
        assert out[f"{prefix}iter_update_s"] > 0
        assert abs(parts - out[f"{prefix}iter_total_s"]) < 1e-9
    from warp_humanoid.rl.presets import FAST

    assert out["train_steps_per_s"] == pytest.approx(16 * FAST.num_steps_per_env / out["iter_total_s"])
    # --policy: the same-state timing on a walking policy's states, against the same init-pose physics
    for k in ("policy_env_steps_per_s", "policy_physics_steps_per_s", "policy_ratio", "policy_same_state_ratio"):
        assert out[k] > 0
    assert out["policy_ratio"] == pytest.approx(
        out["policy_env_steps_per_s"] * out["decimation"] / out["physics_steps_per_s"])
    # the control step's parts, timed one by one, account for the step (loose: timing noise)
    parts_ms = [out[f"step_{k}_ms"] for k in ("physics", "kernels", "reset")]
    assert all(p > 0 for p in parts_ms)
    step_ms = 1e3 * 16 / out["env_steps_per_s"]
    assert step_ms / 3 < sum(parts_ms) < 3 * step_ms
    assert out["step_physics_ms"] > out["step_kernels_ms"] + out["step_reset_ms"]
    from warp_humanoid.robot.mjcf import load_model

    max_iters = int(load_model("legs").opt.iterations)
    # the pools' fill: the walking policy keeps 1-2 soles on the ground, so on average at least one
    # contact and the 18 loop-closure rows plus 4 rows a contact, and never more than allocated
    for prefix in ("", "policy_"):
        c_mean, c_peak = out[f"{prefix}contacts_per_world_mean"], out[f"{prefix}contacts_per_world_peak"]
        assert 0 <= c_mean <= c_peak <= out["nconmax"]
        assert 18 <= out[f"{prefix}nefc_mean"] <= out[f"{prefix}nefc_max"] <= out["njmax"]
        # the loop closures keep the solver busy: at least one iteration, at most the model's limit
        assert 1.0 <= out[f"{prefix}solver_iters_mean"] <= out[f"{prefix}solver_iters_max"] <= max_iters
    assert out["policy_contacts_per_world_mean"] >= 1.0
    # the loops' accuracy in the same windows: a walking policy keeps them within 1 mm
    assert 0.0 < out["policy_loop_residual_max_m"] < 1e-3 and out["loop_residual_max_m"] > 0.0
    assert out["policy_nefc_mean"] >= 18 + 4 * out["policy_contacts_per_world_mean"] - 1e-9


def test_benchmark_kernel_table_sums_each_kernel_per_control_step():
    from types import SimpleNamespace as Activity

    from warp_humanoid.cli.benchmark import kernel_table

    timed = [Activity(name="forward kernel solve", elapsed=2.0), Activity(name="forward kernel narrowphase", elapsed=1.0),
             Activity(name="forward kernel solve", elapsed=4.0), Activity(name="memcpy DtoD", elapsed=0.5),
             Activity(name="forward kernel observe", elapsed=0.1)]
    table = kernel_table(timed, steps=2, top=2)
    assert list(table) == ["solve", "narrowphase", "other"]           # largest first, the rest summed
    assert table == pytest.approx({"solve": 3.0, "narrowphase": 0.5, "other": 0.3})
    assert kernel_table(timed, steps=1) == pytest.approx({"solve": 6.0, "narrowphase": 1.0, "memcpy DtoD": 0.5,
                                                          "observe": 0.1})


# ------------------------------------------------------------------------------ CUDA (skipped without a GPU)
cuda = pytest.mark.skipif(not (wp.is_cuda_available() and torch.cuda.is_available()), reason="needs a CUDA GPU")


@cuda
def test_cuda_graph_env_matches_eager_and_handles_nan():
    """The captured control step gives the eager result (up to float atomics order) and the
    non-finite guard works inside the graph."""
    n = 64
    graph = make_env("sym6", n, "cuda:0")
    eager = make_env("sym6", n, "cuda:0", capture_graph=False)
    assert graph._graph.captured and not eager._graph.captured
    gen = torch.Generator(device="cuda:0").manual_seed(0)
    for _ in range(3):
        a = torch.rand(n, 12, device="cuda:0", generator=gen) * 2 - 1
        o1, r1, d1, _ = graph.step(a)
        o2, r2, d2, _ = eager.step(a)
        torch.testing.assert_close(o1["critic"], o2["critic"], atol=2e-3, rtol=1e-3)
        torch.testing.assert_close(r1, r2, atol=1e-4, rtol=1e-3)
    qpos = graph.sim.d.qpos.numpy()
    qpos[5, 9] = np.inf
    graph.sim.d.qpos.assign(qpos)
    o, r, d, ex = graph.step(torch.zeros(n, 12, device="cuda:0"))
    assert d[5].item() == 1 and r[5].item() == 0.0 and float(ex["log"]["nonfinite_resets"]) == 1.0
    assert torch.isfinite(o["critic"]).all() and torch.isfinite(r).all()
    graph.check_overflow()


@cuda
def test_cuda_kernel_profile_times_the_physics_and_our_kernels():
    """``benchmark --kernel-profile``: Warp's activity timing of eager control steps names mujoco_warp's
    solver and our observation kernel, and the per-step total is positive."""
    from warp_humanoid.cli.benchmark import kernel_profile

    env = make_env("sym6", 64, "cuda:0")
    out = kernel_profile(env, 2, top=10_000)
    names = list(out["kernel_ms_per_step"])
    assert out["kernel_total_ms_per_step"] > 0 and "other" not in names
    assert any("observe_kernel" in n for n in names) and any("linesearch" in n for n in names), names
    env.close()


@cuda
def test_cuda_rsl_rl_learn(tmp_path):
    from rsl_rl.runners import OnPolicyRunner

    env = make_env("wbc6", 256, "cuda:0")
    runner = OnPolicyRunner(env, tiny_train_cfg(), log_dir=str(tmp_path), device="cuda:0")
    runner.learn(2, init_at_random_ep_len=True)
    env.check_overflow()


# ------------------------------------------------------------------------------ physics timestep override
def test_timestep_override_reaches_the_simulator_and_is_checked():
    sim = Simulation("legs", 2, wp.get_device("cpu"), timestep=0.0025)
    assert sim.timestep == 0.0025 and sim.m.opt.timestep.numpy()[0] == pytest.approx(0.0025)
    for bad in (0.0, -0.001, 0.02, float("nan")):
        with pytest.raises(ValueError, match="EnvConfig.timestep"):
            EnvConfig(timestep=bad)
    with pytest.raises(ValueError, match="decimation x timestep"):  # 25 x 2.5 ms is not T_s = 25 ms
        make_env("sym6", 2, "cpu", timestep=0.0025)
    from warp_humanoid.envs import timestep_overrides

    assert timestep_overrides(0.0025) == {"timestep": 0.0025, "decimation": 10}
    assert timestep_overrides(0.001) == {"timestep": 0.001, "decimation": 25}
    for bad in (0.003, 0.0, 0.05):
        with pytest.raises(ValueError, match="must divide the control period"):
            timestep_overrides(bad)
