"""Sim-to-sim of the steering ("omni") observation: sim2sim's NumPy builder, fed a C MuJoCo
MjData (``mj_forward``) of the same qpos/qvel and the same command, equals the Warp env's policy
observation entry by entry on a yawed, tilted, moving state; the heading-frame velocity and the
projected gravity are also checked against values known by construction."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import torch
import warp as wp

from warp_humanoid.deploy import sim2sim as s2
from warp_humanoid.deploy.export import deployment_metadata

N = 2
PSI = (1.2, -2.6)                       # heading of each world [rad]: beyond the paper tasks' 45 deg
ROLL, PITCH = (0.15, -0.1), (-0.2, 0.12)
V_HEADING = ((0.7, -0.25, 0.05), (-0.4, 0.3, -0.1))   # pelvis velocity in the heading frame [m/s]
GYRO = ((0.3, -0.2, 0.6), (-0.5, 0.1, -0.8))          # pelvis angular velocity, body frame [rad/s]
COMMAND = np.array([[0.8, -0.3, 0.5], [-0.6, 0.2, -0.9]], np.float32)


@pytest.fixture(scope="module")
def env():
    from warp_humanoid.envs.registry import make_task_config
    from warp_humanoid.envs.vec_env import HumanoidVecEnv

    e = HumanoidVecEnv(make_task_config("wbc_omni", num_envs=N), "cpu")
    yield e
    e.close()


def quat(axis: int, angle: float) -> np.ndarray:
    q = np.zeros(4)
    q[0], q[1 + axis] = math.cos(angle / 2), math.sin(angle / 2)
    return q


def heading_quat(psi: float, roll: float, pitch: float) -> np.ndarray:
    """q of R = Rz(psi) Rx(roll) Ry(pitch) (the heading-frame decomposition), MuJoCo order."""
    a, b = np.zeros(4), np.zeros(4)
    mujoco.mju_mulQuat(a, quat(0, roll), quat(1, pitch))
    mujoco.mju_mulQuat(b, quat(2, psi), a)
    return b


def test_omni_observation_matches_warp_on_a_yawed_tilted_state(env):
    cfg = env.cfg
    assert cfg.observation == "omni"
    meta = deployment_metadata("wbc_omni", cfg.variant, env.control_dt, cfg.reward.period, cfg.clock,
                               observation="omni")
    lay = env.policy_layout
    m = env.sim.mjm
    ix = s2.ModelIndex.from_model(m, meta)
    a0, v0 = ix.pelvis_qadr, ix.pelvis_dadr

    env.reset()
    g = torch.Generator().manual_seed(4)
    steps = 3
    for _ in range(steps):                                    # moving joints, a clock phase, prev actions
        act = torch.rand(N, env.num_actions, generator=g) * 2.4 - 1.2
        _, _, done, _ = env.step(act)
        assert not done.any()
    prev = act.clamp(-1.0, 1.0).numpy()
    qpos, qvel = env.sim.d.qpos.numpy(), env.sim.d.qvel.numpy()
    for w in range(N):
        qpos[w, a0 + 3:a0 + 7] = heading_quat(PSI[w], ROLL[w], PITCH[w])
        c, s = math.cos(PSI[w]), math.sin(PSI[w])
        vx, vy, vz = V_HEADING[w]
        qvel[w, v0:v0 + 3] = (c * vx - s * vy, s * vx + c * vy, vz)     # world = Rz(psi) heading
        qvel[w, v0 + 3:v0 + 6] = GYRO[w]
    env.sim.d.qpos.assign(wp.array(qpos, dtype=float))
    env.sim.d.qvel.assign(wp.array(qvel, dtype=float))
    env.set_command(torch.as_tensor(COMMAND))
    obs = env.observe_state()["policy"].numpy()
    qpos, qvel = env.sim.d.qpos.numpy(), env.sim.d.qvel.numpy()     # what the Warp env observed

    d = mujoco.MjData(m)
    t = steps * env.control_dt
    for w in range(N):
        d.qpos[:], d.qvel[:] = qpos[w], qvel[w]
        mujoco.mj_forward(m, d)
        got = s2.observation_from_mujoco(m, d, prev[w], t, float(COMMAND[w, 0]), meta, ix, command=COMMAND[w])
        ref = obs[w]
        assert got.dtype == np.float32 and got.shape == ref.shape == (meta["num_obs"],)
        assert [e[0] for e in meta["obs_layout"]] == [b.name for b in env.obs_layout.policy]
        for name, start, stop in meta["obs_layout"]:
            np.testing.assert_allclose(got[start:stop], ref[start:stop], rtol=1e-5, atol=2e-6,
                                       err_msg=f"world {w}, entry {name!r}")
        # values known by construction (independent of both builders)
        np.testing.assert_array_equal(ref[lay["command"]], COMMAND[w])
        np.testing.assert_allclose(ref[lay["lin_vel_heading"]], V_HEADING[w], atol=2e-6)
        np.testing.assert_allclose(ref[lay["ang_vel"]], GYRO[w], atol=2e-6)
        R = s2.rotation_from_quat_wxyz(heading_quat(PSI[w], ROLL[w], PITCH[w]))
        np.testing.assert_allclose(ref[lay["gravity"]], R.T @ [0.0, 0.0, -1.0], atol=2e-6)
        phase = 2 * math.pi * t / cfg.reward.period
        np.testing.assert_allclose(ref[lay["clock"]], [math.cos(phase), math.sin(phase)], atol=1e-6)
        np.testing.assert_allclose(ref[lay["prev_actions"]], prev[w], atol=1e-7)
    # the yawed states differ in heading only through the command, velocity and gyro: the gravity
    # entry does not carry psi
    g0 = s2.rotation_from_quat_wxyz(heading_quat(0.0, ROLL[0], PITCH[0])).T @ [0.0, 0.0, -1.0]
    np.testing.assert_allclose(obs[0, lay["gravity"]], g0, atol=2e-6)


def test_a_c_mujoco_rollout_of_a_heading_geometry_task_records_heading_frame_angles():
    """As the Warp env does (``pelvis_euler``): roll and pitch of the heading frame and yaw 0, so a
    turned robot is neither cut off at the paper's 45 deg yaw limit nor reported as tilted."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    frames: list = []
    r = s2.rollout_mujoco(str(root / "policies/wbc_omni/policy.onnx"), 0.5, schedule=((0.0, 0.5),), noise_yaw=1.2,
                          qpos_frames=frames)
    assert r.alive.all()
    expect = np.array([s2.heading_tilt(s2.rotation_from_quat_wxyz(q[3:7]))[:2] for q in frames])
    np.testing.assert_allclose(r.pelvis_euler[:, 0, :2], expect, atol=1e-12)
    assert not r.pelvis_euler[:, 0, 2].any()
    assert np.abs(s2.cardan_xyz_from_quat_wxyz(frames[0][3:7])[2]) > 0.1   # the reset yaw is real
    R = s2.rotation_from_quat_wxyz(frames[0][3:7])
    e, vx = s2.pelvis_angles_and_vx(frames[0][3:7], np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]), True)
    assert vx == pytest.approx(s2.heading_velocity(R, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])[0])
