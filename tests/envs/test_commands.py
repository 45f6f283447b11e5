"""The omnidirectional command generator, the omni observation, the v_y / yaw-rate tracking terms
and the yaw-free tilt, on the Warp CPU device (one shared wbc_omni env of 4 worlds)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import warp_humanoid  # noqa: F401  (registers the tasks)
from warp_humanoid.deploy.sim2sim import cardan_xyz_from_quat_wxyz, heading_tilt, rotation_from_quat_wxyz
from warp_humanoid.envs.commands import CommandConfig
from warp_humanoid.envs.registry import make_task_config

N = 4


def omni_env(**overrides):
    from warp_humanoid.envs.vec_env import HumanoidVecEnv

    return HumanoidVecEnv(make_task_config("wbc_omni", num_envs=N, **overrides), "cpu")


@pytest.fixture(scope="module")
def env():
    e = omni_env(commands=CommandConfig(resample_s=(0.1, 0.3), standing_fraction=0.25))
    yield e
    e.close()


def test_commands_lie_in_their_ranges_differ_per_world_and_resample_at_the_drawn_times(env):
    cfg = env.cfg.commands
    env.reset()
    lo = np.array([cfg.vx_range[0], cfg.vy_range[0], cfg.yaw_rate_range[0]])
    hi = np.array([cfg.vx_range[1], cfg.vy_range[1], cfg.yaw_rate_range[1]])
    zeros = 2 * N
    a = torch.zeros(N, env.num_actions)
    seen, changes = [], 0
    for k in range(24):
        before, due = env.command.clone(), env.command_resample_time.clone()
        obs, _, done, _ = env.step(a)
        t = (k + 1) * env.control_dt
        c = env.command.numpy()
        assert np.all(c >= lo - 1e-6) and np.all(c <= hi + 1e-6)
        # a new command exactly where the drawn time was reached (worlds that did not end)
        keep = ~done.bool()
        redraw = (t >= due.numpy() - 1e-6) & keep.numpy()
        changed = np.any(env.command.numpy() != before.numpy(), axis=1)
        assert np.all(changed[keep.numpy() & ~redraw] == False)  # noqa: E712
        changes += int(changed.sum())
        seen.append(c.copy())
        # the observation carries the current command
        np.testing.assert_array_equal(obs["policy"][:, env.policy_layout["command"]].numpy(), c)
    seen = np.concatenate(seen)
    assert changes > N
    assert len(np.unique(seen[:, 0])) > N                       # per world, not one shared draw
    zeros = np.all(seen == 0.0, axis=1).sum()
    assert 0 < zeros < len(seen)                                # a fraction stands


def test_commands_are_reproducible_by_seed():
    e1 = omni_env(seed=5)
    c1 = e1.command.clone()
    e1.reset()
    c1b = e1.command.clone()
    e2 = omni_env(seed=6)
    c2 = e2.command.clone()
    np.testing.assert_array_equal(c1.numpy(), c1b.numpy())
    assert not np.array_equal(c1.numpy(), c2.numpy())
    e1.close(); e2.close()


def test_fast_fraction_moves_only_v_x_into_the_top_band_and_leaves_the_other_draws_alone():
    """The same seed with and without the top band: the redraw times, v_y, the yaw rate and the
    standing draws are identical; each moving draw's v_x is either the uniform one or in
    [fast_vx, vx_range[1]], and both kinds occur."""
    base = CommandConfig(resample_s=(0.05, 0.15), standing_fraction=0.25)
    fast = CommandConfig(resample_s=(0.05, 0.15), standing_fraction=0.25, fast_fraction=0.5, fast_vx=2.2)
    envs = [omni_env(seed=3, commands=c) for c in (base, fast)]
    a = torch.zeros(N, envs[0].num_actions)
    seen = [[], []]
    for e, out in zip(envs, seen):
        e.reset()
        for _ in range(20):
            e.step(a)
            out.append(e.command.numpy().copy())
    u, f = (np.concatenate(x) for x in seen)
    for e in envs:
        e.close()
    np.testing.assert_array_equal(f[:, 1:], u[:, 1:])
    standing = np.all(u == 0.0, axis=1)
    np.testing.assert_array_equal(np.all(f == 0.0, axis=1), standing)
    moved = f[:, 0] != u[:, 0]
    assert np.all((f[moved, 0] >= 2.2 - 1e-6) & (f[moved, 0] <= fast.vx_range[1] + 1e-6))
    draws = np.unique(f[~standing], axis=0)  # each held command once
    top = (draws[:, 0] >= 2.2)
    assert 0 < top.sum() < len(draws) and np.any(moved)
    with pytest.raises(ValueError, match="fast_vx"):
        CommandConfig(vx_range=(-1.0, 2.0), fast_fraction=0.3, fast_vx=2.2)


def test_set_command_holds_and_tracking_terms_match_numpy(env):
    env.reset()
    cmd = torch.tensor([[0.5, 0.2, -0.3], [0.0, -0.4, 0.8], [1.0, 0.0, 0.0], [-0.5, 0.1, 0.1]])
    env.set_command(cmd)
    a = torch.zeros(N, env.num_actions)
    for _ in range(3):
        env.step(a)
    np.testing.assert_array_equal(env.command.numpy(), cmd.numpy())
    vel = env._t_vel.numpy().astype(np.float64)
    w = env.cfg.reward
    for name, axis in (("vy_tracking", 1), ("yaw_rate_tracking", 2)):
        e = vel[:, axis] - cmd.numpy()[:, axis]
        ref = w.weight(name) * np.exp(-2.0 * e * e)
        np.testing.assert_allclose(env.reward_terms[name].numpy(), ref, rtol=1e-5, atol=1e-7)
    with pytest.raises(ValueError, match="v_x, v_y, yaw rate"):
        env.set_command(torch.zeros(2))


def test_heading_tilt_is_the_cardan_roll_pitch_at_zero_heading_and_yaw_free():
    rng = np.random.default_rng(0)
    for _ in range(20):
        roll, pitch = rng.uniform(-0.6, 0.6, 2)
        # R = Rx(roll) Ry(pitch): Cardan X1Y2Z3 with zero yaw
        qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0, 0])
        qy = np.array([math.cos(pitch / 2), 0, math.sin(pitch / 2), 0])
        import mujoco
        q = np.zeros(4); mujoco.mju_mulQuat(q, qx, qy)
        np.testing.assert_allclose(heading_tilt(rotation_from_quat_wxyz(q))[:2], cardan_xyz_from_quat_wxyz(q)[:2],
                                   atol=1e-12)
        psi = rng.uniform(-math.pi, math.pi)
        qz = np.array([math.cos(psi / 2), 0, 0, math.sin(psi / 2)])
        q2 = np.zeros(4); mujoco.mju_mulQuat(q2, qz, q)
        h = heading_tilt(rotation_from_quat_wxyz(q2))
        np.testing.assert_allclose(h[:2], [roll, pitch], atol=1e-12)
        assert abs((h[2] - psi + math.pi) % (2 * math.pi) - math.pi) < 1e-9


def test_warp_tilt_and_gravity_do_not_change_under_a_yaw_rotation(env):
    import warp as wp

    env.reset()
    qpos = env.sim.d.qpos.numpy()
    a = env._p.pelvis_qadr + 3
    base = np.array([0.98, 0.12, -0.15, 0.0]); base /= np.linalg.norm(base)
    import mujoco
    for w, psi in enumerate((0.0, 0.7, 2.0, -2.9)):
        q = np.zeros(4); mujoco.mju_mulQuat(q, np.array([math.cos(psi / 2), 0, 0, math.sin(psi / 2)]), base)
        qpos[w, a:a + 4] = q
    env.sim.d.qpos.assign(wp.array(qpos, dtype=float))
    obs = env.observe_state()["policy"].numpy()
    g = obs[:, env.policy_layout["gravity"]]
    tilt = env._euler.numpy()
    np.testing.assert_allclose(g, np.repeat(g[:1], N, 0), atol=1e-5)
    np.testing.assert_allclose(tilt, np.repeat(tilt[:1], N, 0), atol=1e-5)
    np.testing.assert_allclose(tilt[0, :2], heading_tilt(rotation_from_quat_wxyz(base))[:2], atol=1e-5)  # NumPy twin
    assert not env.termination_causes["orientation"].any() and not env.termination_causes["lateral"].any()


def test_the_mirror_map_flips_v_y_and_the_yaw_rate():
    from warp_humanoid.rl.symmetry import mirror_maps

    maps = mirror_maps("wbc", True, "omni")
    from warp_humanoid.envs.observation_layout import observation_layout
    from warp_humanoid.robot.names import motor_names

    sl = observation_layout(motor_names("wbc"), True, "omni").block("command").slice
    x = torch.zeros(1, len(maps.policy.perm))
    x[0, sl] = torch.tensor([1.0, 0.3, 0.5])
    np.testing.assert_allclose(maps.policy.apply(x)[0, sl].numpy(), [1.0, -0.3, -0.5])


def test_a_rollout_records_the_heading_frame_velocity_tilt_and_command_though_the_policy_sees_none(env):
    """The omni policy observes no world velocity, Euler angles or v_x command; the rollout's
    records come from the env's noise-free signals, checked against NumPy on the final state."""
    from warp_humanoid.analysis.rollout import record_rollout
    from warp_humanoid.deploy.sim2sim import heading_velocity

    assert "lin_vel" not in env.policy_layout and "euler" not in env.policy_layout
    r = record_rollout(env, lambda obs: torch.zeros(obs.shape[0], env.num_actions), 0.1)
    qpos, qvel = env.sim.d.qpos.numpy(), env.sim.d.qvel.numpy()
    for w in range(N):
        R = rotation_from_quat_wxyz(qpos[w, 3:7])
        np.testing.assert_allclose(r.vx[-1, w], heading_velocity(R, qvel[w, :3], qvel[w, 3:6])[0], atol=1e-5)
        np.testing.assert_allclose(r.pelvis_euler[-1, w, :2], heading_tilt(R)[:2], atol=1e-5)
    np.testing.assert_array_equal(r.vx_cmd[-1], env.command[:, 0].numpy())
    motor_qadr = [env.sim.mjm.jnt_qposadr[env.sim.mjm.joint(n).id] for n in env.motor_names]
    np.testing.assert_allclose(r.motor_q[-1], qpos[:, motor_qadr], atol=1e-6)


def test_a_paper_schedule_switches_the_generator_off():
    """evaluate/play --schedule on a steering task: the schedule's commands, not random draws."""
    from warp_humanoid.envs.registry import schedule_overrides

    cfg = make_task_config("wbc_omni", **schedule_overrides("wbc_varying_a"))
    assert make_task_config("wbc_omni").commands is not None
    assert cfg.commands is None and cfg.command_schedule == make_task_config("wbc_varying_a").command_schedule


def test_schedule_scale_multiplies_each_worlds_schedule_by_its_drawn_factor():
    """``EnvConfig.schedule_scale``: every world's schedule command times a factor drawn at reset in
    the range (at 1 the commands are the schedule's exactly); the command ranges span the scaled
    schedules; a generator task refuses it."""
    from warp_humanoid.envs.make import make_env

    base = make_task_config("wbc_varying_a")
    vx0 = base.command_schedule[0][1]
    env = make_env("wbc_varying_a", 8, "cpu", schedule_scale=(0.8, 1.25))
    env.reset()
    env.step(torch.zeros(8, env.num_actions))
    k = env.command.numpy()[:, 0] / vx0
    assert np.all((k >= 0.8 - 1e-6) & (k <= 1.25 + 1e-6)) and len(np.unique(k.round(6))) == 8
    np.testing.assert_allclose(k, env._ix.cmd_scale.numpy(), rtol=1e-6)
    env.close()
    assert env.cfg.command_ranges["vx"] == pytest.approx((0.8 * vx0, 1.25 * 10 / 3.6), rel=1e-3)
    assert "schedule_scale" not in base.to_dict() and base.schedule_scale == (1.0, 1.0)
    with pytest.raises(ValueError, match="draws its commands from a generator"):
        make_task_config("wbc_omni", schedule_scale=(1.0, 1.2))
    with pytest.raises(ValueError, match="0 < low <= high"):
        make_task_config("wbc_varying_a", schedule_scale=(0.0, 1.2))
