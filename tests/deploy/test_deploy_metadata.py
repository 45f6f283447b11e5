"""A ``wbc_deploy`` ONNX says what a robot-side controller needs (each observation entry's unit and
frame, raw inputs, command ranges and heading law, the sensor noise and latency it was trained
with, its 2.5 ms training step and integrator, its training ground), and the deployment example
drives it from sensor readings and a (v_x, v_y, yaw rate) command or a target heading."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from deploy_policy import TRAINED_STEP, TRAINED_VX_RANGE, export_wbc_deploy
from script_module import refusal, script_module
from warp_humanoid.deploy.export import META_KEY, deployment_metadata
from warp_humanoid.deploy.sim2sim import read_policy_metadata
from warp_humanoid.envs.commands import heading_yaw_rate
from warp_humanoid.envs.observation_layout import ENTRY, observation_layout
from warp_humanoid.envs.registry import make_task_config
from warp_humanoid.envs.terrain import TerrainConfig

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
    assert meta["training_physics_dt"] == TRAINED_STEP and meta["training_integrator"] == "implicitfast"
    assert meta["control_dt"] == 0.025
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
    """scripts/deploy_example.py as a module."""
    return script_module("deploy_example")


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


def test_the_metadata_gives_each_observation_entry_its_unit_and_frame_and_says_the_inputs_are_raw(onnx_path):
    meta = read_policy_metadata(onnx_path)
    policy = observation_layout(meta["motor_names"], meta["clock"], meta["observation"]).policy
    assert [row[0] for row in meta["obs_units"]] == [row[0] for row in meta["obs_layout"]] == [b.name for b in policy]
    assert meta["obs_units"] == [[b.name, ENTRY[b.name].unit, ENTRY[b.name].frame] for b in policy]
    assert dict((n, u) for n, u, _ in meta["obs_units"])["ang_vel"] == "rad/s"
    assert meta["obs_normalizer"] == "embedded"


def test_the_metadata_carries_the_heading_law_of_the_command_generator(onnx_path):
    meta, cfg = read_policy_metadata(onnx_path), make_task_config("wbc_deploy")
    assert meta["heading_gain"] == cfg.commands.heading_gain
    assert meta["heading_max_yaw_rate"] == cfg.commands.max_yaw_rate
    assert meta["heading_max_yaw_rate"] == max(map(abs, meta["command_ranges"]["yaw_rate"]))
    sched = make_task_config("wbc_varying")   # command schedules, no generator: no heading law
    assert sched.commands is None
    plain = deployment_metadata("wbc_varying", sched.variant, 0.025, sched.reward.period, sched.clock,
                                sched.observation, commands=sched.commands)
    assert plain["heading_gain"] is None and plain["heading_max_yaw_rate"] is None


def test_the_metadata_names_the_training_ground_the_flat_plane_as_null_and_a_terrain_by_its_config(onnx_path):
    assert read_policy_metadata(onnx_path)["training_terrain"] is None        # wbc_deploy: the flat plane
    cfg = make_task_config("wbc_terrain")
    meta = deployment_metadata("wbc_terrain", cfg.variant, 0.025, cfg.reward.period, cfg.clock, cfg.observation,
                               terrain=cfg.terrain)
    recorded = json.loads(json.dumps(meta))["training_terrain"]                 # as the ONNX file stores it
    assert recorded["geometry"] == cfg.terrain.geometry and recorded["num_rows"] == cfg.terrain.num_rows
    assert TerrainConfig.of(recorded) == cfg.terrain


def _psi_of_quat(q) -> float:
    """The heading psi of R = Rz(psi) Rx(roll) Ry(pitch) for the quaternion (w, x, y, z):
    atan2(-R01, R11), written out here independently of the deployment code."""
    w, x, y, z = (float(c) / float(np.linalg.norm(q)) for c in q)
    return math.atan2(2.0 * (w * z - x * y), 1.0 - 2.0 * (x * x + z * z))


def test_deploy_example_in_heading_mode_follows_the_heading_law_of_the_measured_yaw(onnx_path, monkeypatch, capsys):
    """Each step's yaw-rate command is heading_yaw_rate of the IMU quaternion that step's
    observation reads, with the metadata's gain and clamp; (v_x, v_y) stay as given."""
    meta, mod = read_policy_metadata(onnx_path), _deploy_module()
    real, seen = mod.build_observation, []

    def recording(meta_, **kw):
        obs = real(meta_, **kw)
        seen.append((np.array(kw["quat_wxyz"]), tuple(kw["command"]), obs))
        return obs

    monkeypatch.setattr(mod, "build_observation", recording)
    target = 1.2
    assert mod.main(["--policy", str(onnx_path), "--steps", "5", "--print-every", "2", "--vx", "0.5", "--vy", "0.1",
                     "--heading", str(target)]) == 0
    out = capsys.readouterr().out
    assert "target heading +1.200 rad: yaw rate = clip(0.5 * wrap(target - psi), +-1) rad/s" in out
    assert len(seen) == 5 and len({q.tobytes() for q, _, _ in seen}) == 5   # a new IMU reading every step
    sl = mod.layout_of(meta).policy_slices()["command"]
    for quat, cmd, obs in seen:
        want = heading_yaw_rate(target, _psi_of_quat(quat), meta["heading_gain"], meta["heading_max_yaw_rate"])
        assert cmd[:2] == (0.5, 0.1) and cmd[2] == pytest.approx(want, abs=1e-12) and 0.3 < cmd[2] < 1.0
        assert np.array_equal(obs[sl], np.float32(cmd))


def _refusal(mod, capsys, *argv) -> str:
    return refusal(mod.main, capsys, *argv)


def test_deploy_example_refuses_heading_with_a_yaw_rate_or_without_the_metadatas_heading_law(onnx_path, tmp_path,
                                                                                             monkeypatch, capsys):
    import onnx

    mod = _deploy_module()
    monkeypatch.setattr(mod, "SimulatedRobot", lambda *a, **k: pytest.fail("refused too late: the robot was built"))
    # an argument conflict: refused before the policy file is read
    err = _refusal(mod, capsys, "--policy", tmp_path / "absent.onnx", "--heading", "1", "--yaw-rate", "0.2")
    assert "--heading and --yaw-rate both command the yaw rate" in err
    assert "must be a finite angle" in _refusal(mod, capsys, "--policy", onnx_path, "--heading", "nan")
    proto = onnx.load(str(onnx_path))
    prop = next(p for p in proto.metadata_props if p.key == META_KEY)
    prop.value = json.dumps({k: v for k, v in json.loads(prop.value).items()
                             if k not in ("heading_gain", "heading_max_yaw_rate")})
    old = tmp_path / "old_policy.onnx"
    onnx.save(proto, str(old))
    err = _refusal(mod, capsys, "--policy", old, "--heading", "1")
    assert "has no heading_gain / heading_max_yaw_rate" in err
