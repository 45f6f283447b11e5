"""Sim-to-sim in C MuJoCo: the NumPy observation builder equals the Warp env's policy
observation on identical states, one control step of C MuJoCo stays close to mujoco_warp, an
exported (random-init) ONNX policy runs in C MuJoCo into a Rollout the gait metrics accept
(also through ``scripts/evaluate.py --engine mujoco``), and the deployment example imports
neither Warp nor torch."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
import warp as wp

from warp_humanoid.deploy import sim2sim as s2
from warp_humanoid.envs import EnvConfig
from warp_humanoid.deploy.export import deployment_metadata, export_onnx
from warp_humanoid.robot.geometry import cardan_xyz_from_qpos

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def own_env():
    """A legs env of this module: the suite-wide ``legs_env`` fixture may carry gains edited by other tests,
    and the dynamics comparison needs the device model to equal the C model."""
    from warp_humanoid import make_env

    env = make_env("sym6", 3, "cpu")
    yield env
    env.close()


def metadata_of(env, task: str) -> dict:
    return deployment_metadata(task, env.cfg.variant, env.control_dt, env.cfg.reward.period, env.cfg.clock)


@pytest.fixture(scope="module")
def onnx_path(legs_env, tmp_path_factory):
    """A random-init RSL-RL MLPModel actor on the env's observations, exported with metadata."""
    from rsl_rl.models import MLPModel

    torch.manual_seed(0)
    model = MLPModel(legs_env.get_observations(), {"actor": ["policy"]}, "actor", legs_env.num_actions,
                     hidden_dims=(32, 32), activation="elu", obs_normalization=True,
                     distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0})
    return export_onnx(model, tmp_path_factory.mktemp("onnx") / "policy.onnx", metadata_of(legs_env, "sym6"))


def test_cardan_matches_warp():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(256, 4))
    q[:8] = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1],
             [math.cos(0.3), 0, math.sin(0.3), 0], [0.9, 0.1, -0.2, 0.3], [0, 0, 0, 0], [-1, 0, 0, 0]]
    out = wp.zeros(len(q), dtype=wp.vec3, device="cpu")
    cardan_xyz_from_qpos(wp.array(q.astype(np.float32), dtype=float, device="cpu"), 0, out)
    ref = out.numpy()
    got = s2.cardan_xyz_from_quat_wxyz(q.astype(np.float32))
    far = np.abs(np.abs(got[:, 1]) - np.pi / 2) > 1e-2  # alpha, gamma are ill-conditioned near gimbal lock
    d = np.abs(got - ref)
    d = np.minimum(d, 2 * np.pi - d)  # +-pi wrap
    assert d[far].max() < 1e-5


def test_termination_limits_are_the_task_config():
    """Sect. 3.5 numbers, held by EnvConfig's defaults; the C MuJoCo check applies the limits it is given."""
    lim = EnvConfig().termination
    assert (lim.max_lateral, lim.min_height_change, lim.max_tilt) == (1.0, -0.5, math.pi / 4)
    assert s2.termination_cause(0.0, 0.0, np.zeros(3), True, lim) is None
    assert s2.termination_cause(1.01, 0.0, np.zeros(3), True, lim) == "lateral"
    assert s2.termination_cause(0.0, -0.5, np.zeros(3), True, lim) == "fall"
    assert s2.termination_cause(0.0, 0.0, [0.0, -0.8, 0.0], True, lim) == "orientation"
    assert s2.termination_cause(2.0, 0.0, np.zeros(3), False, lim) == "nonfinite"
    wide = EnvConfig(max_lateral=3.0).termination
    assert s2.termination_cause(1.01, 0.0, np.zeros(3), True, wide) is None


@pytest.mark.parametrize("env_name,task", [("legs_env", "sym6"), ("wbc_env", "wbc6")])
def test_observation_matches_warp(env_name, task, request):
    """Copy world i's qpos/qvel/ctrl/time into a C MjData, mj_forward, build the observation
    in NumPy (float64) and compare with the env's float32 policy observation."""
    env = request.getfixturevalue(env_name)
    meta = metadata_of(env, task)
    m = env.sim.mjm
    d = mujoco.MjData(m)
    ix = s2.ModelIndex.from_model(m, meta)
    g = torch.Generator().manual_seed(1)
    env.reset()
    worst = 0.0
    for k in range(1, 5):
        a = torch.rand(env.num_envs, env.num_actions, generator=g) * 2.4 - 1.2  # some beyond [-1, 1]: clipped
        obs, _, dones, _ = env.step(a)
        assert not dones.any(), "a world ended: t and prev_actions would restart"
        prev = a.clamp(-1.0, 1.0).numpy()
        sd = env.sim.d
        qpos, qvel, ctrl, time = sd.qpos.numpy(), sd.qvel.numpy(), sd.ctrl.numpy(), sd.time.numpy()
        t = k * env.control_dt
        for w in range(env.num_envs):
            d.qpos[:], d.qvel[:], d.ctrl[:], d.time = qpos[w], qvel[w], ctrl[w], time[w]
            mujoco.mj_forward(m, d)
            got = s2.observation_from_mujoco(m, d, prev[w], t, s2.command_at(env.cfg.command_schedule, t), meta, ix)
            ref = obs["policy"][w].numpy()
            assert got.dtype == np.float32 and got.shape == ref.shape
            err = np.abs(got - ref) / np.maximum(1.0, np.abs(ref))
            worst = max(worst, float(err.max()))
            np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-5, err_msg=f"step {k}, world {w}")
    assert worst < 1e-6  # observed: about 6e-8 (float32 rounding)


def test_one_control_step_matches_warp(own_env):
    """From the same state and ctrl, 25 C MuJoCo substeps (float64) end close to the Warp step
    (float32): observed qpos within 2e-5, qvel within 2e-3."""
    env = own_env
    for name in ("actuator_gainprm", "actuator_biasprm", "geom_friction", "dof_damping"):
        np.testing.assert_array_equal(getattr(env.sim.m, name).numpy().reshape(-1),
                                      getattr(env.sim.mjm, name).astype(np.float32).reshape(-1), err_msg=name)
    m = env.sim.mjm
    d = mujoco.MjData(m)
    g = torch.Generator().manual_seed(2)
    env.reset()
    for _ in range(3):
        env.step(torch.rand(env.num_envs, env.num_actions, generator=g) * 2 - 1)
    sd = env.sim.d
    q0, v0, w0 = sd.qpos.numpy().copy(), sd.qvel.numpy().copy(), sd.qacc_warmstart.numpy().copy()
    a = torch.rand(env.num_envs, env.num_actions, generator=g) * 2 - 1
    env.step(a)
    q1, v1 = sd.qpos.numpy(), sd.qvel.numpy()
    meta = metadata_of(env, "sym6")
    dec = s2.check_model_matches(m, meta)
    assert dec == env.cfg.decimation
    for w in range(env.num_envs):
        mujoco.mj_resetData(m, d)
        d.qpos[:], d.qvel[:], d.qacc_warmstart[:] = q0[w], v0[w], w0[w]
        d.ctrl[:] = s2.actions_to_targets(a[w].numpy(), meta)[1]
        for _ in range(dec):
            mujoco.mj_step(m, d)
        assert np.abs(d.qpos - q1[w]).max() < 1e-3
        assert np.abs(d.qvel - v1[w]).max() < 5e-2


def test_rollout_mujoco(onnx_path, legs_env):
    from warp_humanoid.analysis.metrics import Rollout, gait_metrics

    frames = []
    r = s2.rollout_mujoco(str(onnx_path), 1.0, num_instances=2, qpos_frames=frames)
    assert isinstance(r, Rollout) and r.num_steps == 40 and r.num_worlds == 2 and r.num_motors == 12
    np.testing.assert_allclose(r.t, (np.arange(40) + 1) * 0.025)
    np.testing.assert_allclose(r.vx_cmd, 6.0 / 3.6)
    assert r.alive[0].all() and len(frames) == 40
    assert np.isfinite(r.motor_tau).all() and (np.abs(r.motor_tau) <= r.torque_limit + 1e-6).all()
    assert r.foot_fn[0].sum() > 0.5 * r.robot_weight  # standing on its feet at the start
    assert not np.array_equal(r.motor_q[:, 0], r.motor_q[:, 1])  # independent reset noise
    metrics = gait_metrics(r, legs_env.cfg.reward, steady_after=0.0)
    assert metrics["num_worlds"] == 2 and "velocity" in metrics and "survival" in metrics
    json.dumps(metrics, default=float)


def test_rollout_terminates(onnx_path):
    """Instances that fall stop: alive is False from the terminal step on, values repeat."""
    r = s2.rollout_mujoco(str(onnx_path), 4.0, num_instances=1)
    if r.alive.all():
        pytest.skip("the random policy happened to survive 4 s")
    k = int(np.argmin(r.alive[:, 0]))
    assert not r.alive[k:, 0].any()
    assert k > 0 and r.alive[:k, 0].all()
    np.testing.assert_array_equal(r.motor_q[k:, 0], np.broadcast_to(r.motor_q[k, 0], r.motor_q[k:, 0].shape))


def test_metadata_errors(legs_env):
    meta = metadata_of(legs_env, "sym6")
    bad = dict(meta, obs_layout=[["y", 0, 1], ["foo", 1, 50]])
    with pytest.raises(ValueError, match="foo"):
        s2.check_metadata(bad)
    swapped = [list(e) for e in meta["obs_layout"]]
    swapped[0][0], swapped[1][0] = swapped[1][0], swapped[0][0]  # dz first: sizes fit, order does not
    with pytest.raises(ValueError, match="order"):
        s2.check_metadata(dict(meta, obs_layout=swapped))
    with pytest.raises(ValueError, match="lacks"):
        s2.check_metadata({k: v for k, v in meta.items() if k != "obs_layout"})
    with pytest.raises(ValueError, match="another task"):
        s2.check_policy_task(meta, "wbc6")
    with pytest.raises(ValueError, match="shorter"):
        s2.rollout_mujoco(_Const(meta), 0.01)


class _Const:
    """A stand-in policy (callable + metadata): zero actions."""

    def __init__(self, meta):
        self.metadata = meta

    def __call__(self, obs):
        return np.zeros((obs.shape[0], self.metadata["num_actions"]), np.float32)


def test_evaluate_engine_mujoco(onnx_path, tmp_path):
    out = tmp_path / "m.json"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "evaluate.py"), "--task", "sym6", "--policy",
                        str(onnx_path), "--engine", "mujoco", "--num-envs", "1", "--duration", "1.0",
                        "--steady-after", "0", "--out", str(out)], capture_output=True, text=True, timeout=300,
                       cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    metrics = json.loads(out.read_text())
    assert metrics["num_worlds"] == 1 and metrics["task"] == "sym6"


def test_deploy_example_without_warp_or_torch(onnx_path):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "deploy_example.py"), "--policy", str(onnx_path),
                        "--steps", "20", "--print-every", "10", "--check-imports"],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert "heavy modules imported: none" in r.stdout
    assert "knee" in r.stdout
