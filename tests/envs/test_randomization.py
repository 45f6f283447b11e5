"""Domain randomization (envs/randomization.py, envs/randomizer.py) on the Warp CPU device, with
C MuJoCo (mj_setConst, analysis/robustness.MujocoPerturbation) as the independent reference."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
import torch
import warp as wp

from warp_humanoid.analysis.robustness import MujocoPerturbation, get_perturbation
from warp_humanoid.envs.config import EnvConfig
from warp_humanoid.envs.randomization import NO_RANDOMIZATION, RandomizationConfig
from warp_humanoid.robot.mjcf import load_model

N = 6
CFG = RandomizationConfig()


@pytest.fixture(scope="module")
def rz_env():
    from warp_humanoid.envs.make import make_env

    env = make_env("sym6", num_envs=N, device="cpu", randomization=CFG, seed=3)
    yield env
    env.close()


def _draws(env) -> dict[str, np.ndarray]:
    m, rz = env.sim.m, env.randomizer
    return {"friction": m.geom_friction.numpy()[:, 0, 0].copy(), "mass": m.body_mass.numpy().copy(),
            "gain": m.actuator_gainprm.numpy().copy(), "bias": m.actuator_biasprm.numpy().copy(),
            "force": m.actuator_forcerange.numpy().copy(), "latency": rz.latency.numpy().copy(),
            "encoder": rz.encoder.numpy().copy(), "ipos": m.body_ipos.numpy().copy()}


def test_draws_lie_in_their_ranges_and_differ_across_worlds(rz_env):
    env = rz_env
    env.reset()
    mjm, d = env.sim.mjm, _draws(env)
    lo, hi = CFG.friction
    assert np.all((d["friction"] >= lo) & (d["friction"] <= hi)) and np.unique(d["friction"]).size == N
    ratio = d["mass"][:, 1:] / mjm.body_mass[1:]
    assert np.all((ratio >= CFG.mass_scale[0] - 1e-6) & (ratio <= CFG.mass_scale[1] + 1e-6))
    assert np.unique(ratio[:, 0]).size == N
    kp = d["gain"][:, :, 0] / mjm.actuator_gainprm[:, 0]
    assert np.all((kp >= CFG.kp_scale[0] - 1e-6) & (kp <= CFG.kp_scale[1] + 1e-6))
    np.testing.assert_allclose(d["gain"][:, :, 0], -d["bias"][:, :, 1], rtol=1e-6)   # mujoco_warp's assumption
    kd = d["bias"][:, :, 2] / mjm.actuator_biasprm[:, 2]
    assert np.all((kd >= CFG.kd_scale[0] - 1e-6) & (kd <= CFG.kd_scale[1] + 1e-6))
    tq = d["force"][:, :, 1] / mjm.actuator_forcerange[:, 1]
    assert np.all((tq >= CFG.torque_scale[0] - 1e-6) & (tq <= CFG.torque_scale[1] + 1e-6))
    assert np.all((d["latency"] >= 0) & (d["latency"] <= 20)) and np.unique(d["latency"]).size > 1
    assert np.all(np.abs(d["encoder"]) <= CFG.encoder_offset) and np.unique(d["encoder"][:, 0]).size == N
    off = d["ipos"][:, mjm.body("pelvis").id] - mjm.body_ipos[mjm.body("pelvis").id]
    assert np.all(np.abs(off) <= CFG.com_offset + 1e-7) and np.unique(off[:, 0]).size == N


def test_same_seed_same_draws_and_a_reset_redraws_only_the_reset_worlds(rz_env):
    env = rz_env
    env.reset()
    first = _draws(env)
    env.step(torch.zeros(N, env.num_actions))
    env.reset()
    again = _draws(env)
    for k in first:
        np.testing.assert_array_equal(first[k], again[k], err_msg=k)
    mask = torch.zeros(N, dtype=torch.bool)
    mask[[1, 4]] = True
    env.reset_worlds(mask)
    after = _draws(env)
    for k in ("friction", "mass", "gain", "latency", "encoder"):
        changed = np.array([not np.array_equal(first[k][w], after[k][w]) for w in range(N)])
        if k == "latency":   # an integer draw may repeat; it must not change elsewhere
            assert not changed[~mask.numpy()].any(), k
        else:
            np.testing.assert_array_equal(changed, mask.numpy(), err_msg=k)


def test_latency_delays_the_applied_target_by_exactly_k_physics_steps(rz_env):
    env = rz_env
    env.reset()
    rz, d = env.randomizer, env.sim.d
    ks = np.array([0, 1, 7, 12, 20, 25][:N], dtype=np.int32)
    rz.latency.assign(ks)
    rz.encoder.zero_()
    act = [env.sim.mjm.actuator(n).id for n in env.motor_names]
    old = d.ctrl.numpy()[:, act].copy()
    rz.after_reset(env._all_mask)   # history = the current targets
    new = old + 0.1
    c = d.ctrl.numpy()
    c[:, act] = new
    d.ctrl.assign(c)
    seen = []
    rz.actuate()
    for i in range(env.cfg.decimation):
        seen.append(d.ctrl.numpy()[:, act].copy())
        rz.after_substep(i)
    seen = np.stack(seen)   # (substep, world, motor)
    for w, k in enumerate(ks):
        for i in range(env.cfg.decimation):
            np.testing.assert_allclose(seen[i, w], old[w] if i < k else new[w], atol=1e-6, err_msg=f"k={k} i={i}")


def test_the_c_mujoco_twin_delays_beyond_a_control_period():
    meta = {"control_dt": 0.025, "physics_dt": 0.001, "motor_names": []}
    cfg = RandomizationConfig(**{**NO_RANDOMIZATION, "latency_s": (0.03, 0.03), "allow_long_latency": True})
    p = MujocoPerturbation(cfg, meta)
    p.hist = [np.zeros(1)] * 3
    applied = []
    for n in range(1, 5):
        for s in range(25):
            applied.append(p.ctrl(np.array([float(n)]), s)[0])
    first = [j for j, v in enumerate(applied) if v == 1.0][0]
    assert first == 30 and applied[55] == 2.0 and applied[54] == 1.0


def test_a_push_changes_the_pelvis_velocity_by_the_drawn_impulse(rz_env):
    env = rz_env
    env.reset()
    rz, d = env.randomizer, env.sim.d
    dadr = env._p.pelvis_dadr
    steps = wp.array(np.full(N, rz._push_first, dtype=np.int32), dtype=wp.int32)
    before = d.qvel.numpy()[:, dadr:dadr + 3].copy()
    rz.push(steps, dadr)
    after = d.qvel.numpy()[:, dadr:dadr + 3]
    dv = rz.last_push.numpy()
    np.testing.assert_allclose(after[:, :2] - before[:, :2], dv, atol=1e-6)
    np.testing.assert_array_equal(after[:, 2], before[:, 2])
    speed = np.linalg.norm(dv, axis=1)
    assert np.all(speed <= CFG.push_speed[1] + 1e-6) and np.all(speed > 0)
    steps.assign(np.full(N, rz._push_first + 1, dtype=np.int32))   # not a push time: nothing changes
    rz.push(steps, dadr)
    np.testing.assert_array_equal(d.qvel.numpy()[:, dadr:dadr + 3], after)


def test_noise_is_in_the_policy_row_only(rz_env):
    env = rz_env
    obs = env.reset()
    obs, *_ = env.step(torch.zeros(N, env.num_actions))
    pol, crit = obs["policy"].numpy(), obs["critic"].numpy()
    diff = pol - crit[:, :env.num_obs]
    sl = env.policy_layout
    noisy = np.zeros(env.num_obs, dtype=bool)
    for name, half in CFG.obs_noise.items():
        if name in sl:
            noisy[sl[name]] = True
            extra = CFG.encoder_offset if name == "motor_q" else 0.0
            assert np.all(np.abs(diff[:, sl[name]]) <= half + extra + 1e-5), name
            assert np.all(np.abs(diff[:, sl[name]]) > 0), name
    np.testing.assert_array_equal(diff[:, ~noisy], 0.0)


def _c_model_of_world(env, w: int) -> mujoco.MjModel:
    """A C MjModel with world ``w``'s drawn fields, then mj_setConst (the reference)."""
    mjm, m = load_model(env.cfg.variant), env.sim.m
    mjm.geom_friction[:] = m.geom_friction.numpy()[w]
    mjm.body_mass[:] = m.body_mass.numpy()[w]
    mjm.body_inertia[:] = m.body_inertia.numpy()[w]
    mjm.body_ipos[:] = m.body_ipos.numpy()[w]
    mjm.dof_armature[:] = m.dof_armature.numpy()[w]
    mjm.dof_damping[:] = m.dof_damping.numpy()[w]
    mujoco.mj_setConst(mjm, mujoco.MjData(mjm))
    return mjm


def test_derived_mass_fields_are_recomputed_as_mj_setconst_does(rz_env):
    env = rz_env
    env.reset()
    m = env.sim.m
    for w in (0, N - 1):
        ref = _c_model_of_world(env, w)
        np.testing.assert_allclose(m.body_subtreemass.numpy()[w], ref.body_subtreemass, rtol=1e-5)
        np.testing.assert_allclose(m.dof_invweight0.numpy()[w], ref.dof_invweight0, rtol=2e-3)
        np.testing.assert_allclose(m.body_invweight0.numpy()[w], ref.body_invweight0, rtol=2e-3, atol=1e-6)
    nominal = load_model(env.cfg.variant)
    assert not np.allclose(m.body_subtreemass.numpy()[0], nominal.body_subtreemass)


def test_the_derived_mass_recompute_writes_the_masked_worlds_only(rz_env):
    """A one-world mask writes that world's rows, equal to those of an all-world recompute, and
    leaves every other world's rows as they were."""
    env = rz_env
    env.reset()
    m, rz = env.sim.m, env.randomizer
    fields = ("body_subtreemass", "dof_invweight0", "body_invweight0")
    saved = {f: getattr(m, f).numpy().copy() for f in fields}
    rz.recompute_derived(wp.array(np.ones(N, bool), dtype=wp.bool, device="cpu"))
    full = {f: getattr(m, f).numpy().copy() for f in fields}
    for f in fields:
        getattr(m, f).assign(np.full_like(saved[f], -7.0))
    one = np.zeros(N, bool)
    one[1] = True
    rz.recompute_derived(wp.array(one, dtype=wp.bool, device="cpu"))
    for f in fields:
        got = getattr(m, f).numpy()
        np.testing.assert_array_equal(got[1], full[f][1], err_msg=f)
        np.testing.assert_array_equal(got[~one], -7.0, err_msg=f)
        getattr(m, f).assign(saved[f])


@pytest.mark.parametrize("end", [0, 1])
def test_loop_residual_stays_below_1mm_at_the_range_extremes(end):
    """C MuJoCo, init keyframe held by the PD for 1 s at one extreme of every model range."""
    c = CFG
    pick = lambda r: (r[end], r[end])
    cfg = RandomizationConfig(**{**NO_RANDOMIZATION, "friction": pick(c.friction), "mass_scale": pick(c.mass_scale),
                                 "armature_scale": pick(c.armature_scale), "damping_scale": pick(c.damping_scale),
                                 "kp_scale": pick(c.kp_scale), "kd_scale": pick(c.kd_scale),
                                 "torque_scale": pick(c.torque_scale), "payload": (5.0 * end, 5.0 * end)})
    m = load_model("legs")
    meta = {"control_dt": 0.025, "physics_dt": float(m.opt.timestep),
            "motor_names": [m.actuator(i).name for i in range(m.nu)]}
    MujocoPerturbation(cfg, meta).apply_model(m)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("init").id)
    worst = 0.0
    for _ in range(1000):
        mujoco.mj_step(m, d)
        eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        worst = max(worst, float(np.abs(d.efc_pos[eq]).max()))
    assert worst < 1e-3, worst


@pytest.mark.parametrize("change, field", [
    ({"friction": (1.0, 0.5)}, "friction"),
    ({"mass_scale": (-0.1, 1.0)}, "mass_scale"),
    ({"kp_scale": (0.0, 1.0)}, "kp_scale"),
    ({"com_offset": -0.01}, "com_offset"),
    ({"obs_noise": {"lin_vel": 0.1}}, "obs_noise"),
    ({"obs_noise": {"ang_vel": -0.1}}, "obs_noise"),
    ({"push_phase_stagger": -1}, "push_phase_stagger"),
])
def test_bad_ranges_are_refused_naming_the_field(change, field):
    with pytest.raises(ValueError, match=field):
        RandomizationConfig(**change)


def test_a_latency_beyond_the_control_period_is_refused():
    with pytest.raises(ValueError, match="latency_s"):
        EnvConfig(randomization=RandomizationConfig(latency_s=(0.0, 0.03)))
    EnvConfig(randomization=get_perturbation("latency_30ms").randomization())   # the evaluation's, allowed


def test_config_round_trips_through_its_dict():
    cfg = EnvConfig(randomization=CFG)
    again = EnvConfig(**{**{f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)},
                         "randomization": cfg.to_dict()["randomization"]})
    assert again.randomization == CFG
    assert "randomization" not in EnvConfig().to_dict()


def test_two_envs_built_with_the_same_seed_draw_the_same_values(rz_env):
    from warp_humanoid.envs.make import make_env

    rz_env.reset()
    twin = make_env("sym6", num_envs=N, device="cpu", randomization=CFG, seed=3)
    other = make_env("sym6", num_envs=N, device="cpu", randomization=CFG, seed=4)
    a, b, c = _draws(rz_env), _draws(twin), _draws(other)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert not np.array_equal(a["friction"], c["friction"])
    twin.close()
    other.close()


def _loop_gap(mjm: mujoco.MjModel, d: mujoco.MjData, qpos: np.ndarray) -> float:
    """Largest |equality constraint violation| [m] of the linkage loops at ``qpos`` (C MuJoCo
    kinematics of the nominal model: the loop gap depends on the geometry only)."""
    d.qpos[:] = qpos
    mujoco.mj_forward(mjm, d)
    eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    return float(np.abs(d.efc_pos[eq]).max())


@pytest.mark.parametrize("end", [0, 1])
def test_warp_loop_residual_stays_below_1mm_at_the_range_extremes(end):
    """MuJoCo-Warp, the init keyframe held by the PD for 1 s with every model and actuator range
    at one extreme (masses, armature, damping, Kp, Kd, torque limits, friction, latency, a 5 kg
    payload at the upper end, the COM offset and encoder bias drawn within their half-widths)."""
    from tests.envs.test_env import key_actions
    from warp_humanoid.envs.make import make_env

    c = CFG
    pick = lambda r: (r[end], r[end])
    cfg = RandomizationConfig(**{**NO_RANDOMIZATION, **{f: pick(getattr(c, f)) for f in (
        "friction", "mass_scale", "armature_scale", "damping_scale", "kp_scale", "kd_scale", "torque_scale",
        "latency_s")}, "payload": (5.0 * end, 5.0 * end), "com_offset": c.com_offset,
        "encoder_offset": c.encoder_offset})
    env = make_env("sym6", num_envs=2, device="cpu", randomization=cfg, seed=end)
    env.reset()
    scale = env.sim.m.body_mass.numpy()[:, 2] / env.sim.mjm.body_mass[2]
    np.testing.assert_allclose(scale, c.mass_scale[end], rtol=1e-6)      # the extreme is what the worlds got
    mjm = load_model("legs")
    d = mujoco.MjData(mjm)
    act, worst = key_actions(env), 0.0
    for _ in range(40):
        env.step(act)
        for q in env.sim.d.qpos.numpy():
            worst = max(worst, _loop_gap(mjm, d, q.astype(np.float64)))
    env.close()
    assert worst < 1e-3, worst


def test_the_paper_tasks_launch_no_more_warp_modules():
    """A paper task (randomization off) launches the modules it launched before randomization
    existed: the named ones of ``sim.STEP_MODULES`` and no module of the randomizer or of
    mujoco_warp's set_const; 52 in all with mujoco_warp's generated ones (``preload_step_modules``).
    In a fresh process, so that no other test's launches count."""
    import json
    import subprocess
    import sys

    code = """
import json, torch, warp as wp
from warp_humanoid.envs.make import make_env
env = make_env("sym6", num_envs=2, device="cpu")
env.reset(); env.step(torch.zeros(2, env.num_actions))
dev = wp.get_device("cpu")
print(json.dumps(sorted(n for n, m in wp._src.context.user_modules.items()
                        if any(c == dev.context and ex.kernel_hooks for (c, _), ex in m.execs.items()))))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    launched = json.loads(out.strip().splitlines()[-1])
    from warp_humanoid.envs.sim import STEP_MODULES

    assert sorted(n for n in launched if "__locals__" not in n) == sorted(STEP_MODULES)
    assert not [n for n in launched if "randomizer" in n or "set_const" in n]
    assert len(launched) <= 52, len(launched)
