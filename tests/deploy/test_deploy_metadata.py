"""A ``wbc_deploy`` ONNX says what a robot-side controller needs (command ranges, the sensor noise
and latency it was trained with, its 1 ms training step), and the deployment example drives it
from sensor readings and a (v_x, v_y, yaw rate) command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from deploy_policy import TRAINED_VX_RANGE, export_wbc_deploy
from warp_humanoid.deploy.sim2sim import read_policy_metadata
from warp_humanoid.envs.registry import make_task_config

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def onnx_path(tmp_path_factory):
    return export_wbc_deploy(tmp_path_factory.mktemp("wbc_deploy"))


def test_the_metadata_carries_the_command_ranges_noise_latency_and_training_step(onnx_path):
    meta, cfg = read_policy_metadata(onnx_path), make_task_config("wbc_deploy")
    assert meta["observation"] == "sensor_omni" and meta["obs_layout"][-1][0] == "command"
    assert cfg.commands.vx_range != TRAINED_VX_RANGE                   # the ranges the run trained with
    assert meta["command_ranges"] == {"vx": list(TRAINED_VX_RANGE), "vy": list(cfg.commands.vy_range),
                                      "yaw_rate": list(cfg.commands.yaw_rate_range)}
    assert meta["randomization"]["latency_s"] == list(cfg.randomization.latency_s)
    assert meta["randomization"]["obs_noise"] == dict(cfg.randomization.obs_noise)
    assert meta["training_physics_dt"] == 0.001 and meta["control_dt"] == 0.025
    for key in ("kp", "kd", "torque_limit", "action_scale", "action_offset", "motor_names"):
        assert len(meta[key]) == meta["num_actions"] == 14


def test_a_schedule_task_reports_the_span_of_its_schedules():
    ranges = make_task_config("wbc_varying").command_ranges
    assert ranges["vx"] == pytest.approx((-4 / 3.6, 10 / 3.6)) and ranges["vy"] == ranges["yaw_rate"] == (0.0, 0.0)


def _deploy(onnx_path, *args):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "deploy_example.py"), "--policy", str(onnx_path),
                           "--check-imports", *args], capture_output=True, text=True, timeout=120, cwd=ROOT)


def test_deploy_example_runs_the_policy_from_sensors_with_a_command(onnx_path):
    r = _deploy(onnx_path, "--steps", "4", "--print-every", "2", "--vx", "0.5", "--vy", "0.2", "--yaw-rate", "-0.4")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "command (vx, vy, yaw rate) = (0.500, 0.200, -0.400)" in r.stdout
    assert "the policy reads: quat_wxyz, ang_vel_body, motor_q, motor_qd" in r.stdout
    assert "latency 0-20 ms" in r.stdout and "heavy modules imported: none" in r.stdout


def test_deploy_example_refuses_a_command_outside_the_trained_ranges(onnx_path):
    r = _deploy(onnx_path, "--steps", "1", "--yaw-rate", "1.5")
    assert r.returncode == 2 and "outside the range [-1, 1]" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def _deploy_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("deploy_example", ROOT / "scripts" / "deploy_example.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_deploy_example_runs_with_the_training_noise_and_latency(onnx_path):
    r = _deploy(onnx_path, "--steps", "4", "--sensor-noise", "--latency-ms", "20")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "simulated robot: sensor noise as trained, actuation latency 20 ms" in r.stdout
    r = _deploy(onnx_path, "--steps", "1", "--latency-ms", "-1")
    assert r.returncode == 2 and "must be a finite latency >= 0" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_the_simulated_robot_delays_targets_and_adds_noise_within_the_training_widths(onnx_path):
    """20 ms at the 1 ms step: substeps 0-19 of a control period still track the old targets, 20-24
    the new; the noise stays inside each observed entry's half-width and leaves the rest exact."""
    meta = read_policy_metadata(onnx_path)
    mod = _deploy_module()
    assert mod.imperfections(meta, False, 0.0, 0) is None
    imp = mod.imperfections(meta, True, 20.0, 0)
    imp.hist = [np.zeros(14), np.zeros(14)]
    new = np.ones(14)
    lags = [float(imp.ctrl(new, k)[0]) for k in range(25)]
    assert lags == [0.0] * 20 + [1.0] * 5
    from warp_humanoid.deploy.sim2sim import layout_of

    sl = layout_of(meta).policy_slices()
    noisy = imp.observe(np.zeros(meta["num_obs"], dtype=np.float32))
    half = meta["randomization"]["obs_noise"]
    for name, s in sl.items():
        if half.get(name, 0.0) > 0:
            assert np.all(np.abs(noisy[s]) <= half[name] + 1e-6) and np.any(noisy[s] != 0)
        else:
            assert np.all(noisy[s] == 0), name
