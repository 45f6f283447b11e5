"""The deployment path of a committed sensor-only policy as it was trained: ``deploy_example
--imperfect training`` runs ``wbc_varying_robust`` from IMU and encoder readings in C MuJoCo with
the sensor noise, the per-motor encoder offsets and a latency drawn from its metadata's
``randomization``, and refuses them for a policy trained without; ``MujocoPerturbation``'s encoder
offsets leave its other draws as they were."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from script_module import refusal, script_module
from warp_humanoid.analysis.robustness import PERTURBATIONS, MujocoPerturbation
from warp_humanoid.deploy.sim2sim import layout_of, read_policy_metadata
from warp_humanoid.envs.randomization import NO_RANDOMIZATION, RandomizationConfig

ROOT = Path(__file__).resolve().parents[2]
ROBUST = ROOT / "policies" / "wbc_varying_robust" / "policy.onnx"
NOMINAL = ROOT / "policies" / "wbc_varying" / "policy.onnx"
SEED = 4
"""Its drawn latency is 19 ms, near the top of the training's 0-20 ms."""


def _deploy_module():
    """scripts/deploy_example.py as a module."""
    return script_module("deploy_example")


def _motor_qpos_and_actuators(m: mujoco.MjModel, motor_names) -> tuple[np.ndarray, np.ndarray]:
    """qpos addresses of the motors' joints and their actuator ids, from the model's names."""
    act = np.array([m.actuator(n).id for n in motor_names])
    return np.array([m.jnt_qposadr[m.actuator_trnid[a, 0]] for a in act]), act


def test_the_robust_sensor_only_policy_walks_with_the_training_imperfections(monkeypatch, capsys):
    """48 control steps (1.2 s) at 1.1 m/s: upright and 0.4 m or more forward; every observed motor
    angle is the true joint angle + the run's drawn offset b + noise within the training's
    half-width; the drivers drive q + b to the target; the latency is a whole number of 1 ms steps
    inside the metadata's range."""
    mod, meta = _deploy_module(), read_policy_metadata(ROBUST)
    r = meta["randomization"]
    assert meta["observation"] == "sensor" and r["encoder_offset"] > 0 and r["latency_s"][1] > 0
    seen, robots = [], []

    class Recording(mod.SimulatedRobot):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            robots.append(self)
            self.qadr, self.act = _motor_qpos_and_actuators(self.m, meta["motor_names"])

        def sense(self, obs):
            out = super().sense(obs)
            seen.append((self.d.qpos[self.qadr].copy(), np.array(out)))
            return out

        def send_targets(self, targets):
            self.sent = np.array(targets, dtype=np.float64)
            super().send_targets(targets)

    monkeypatch.setattr(mod, "SimulatedRobot", Recording)
    assert mod.main(["--policy", str(ROBUST), "--steps", "48", "--print-every", "100", "--vx", "1.1",
                     "--seed", str(SEED), "--imperfect", "training"]) == 0
    out = capsys.readouterr().out
    (robot,) = robots
    imp = robot.imperfect
    # upright and walking forward (simulation truth)
    q = robot.d.qpos[robot.ix.pelvis_qadr:robot.ix.pelvis_qadr + 7]
    w, x, y, z = q[3:7] / np.linalg.norm(q[3:7])
    assert 1.0 - 2.0 * (x * x + y * y) > 0.9                  # pelvis z axis within 25 deg of vertical
    assert q[2] - robot.ix.init_z > -0.1 and q[0] > 0.4, q[:3]
    # the encoder offsets: drawn once, within +-encoder_offset, as printed, on every observed motor angle
    b = imp.encoder_offsets
    assert np.all(np.abs(b) <= r["encoder_offset"]) and np.abs(b).max() > 0.5 * r["encoder_offset"]
    printed = re.search(r"drawn encoder offsets .*\[mrad\]: (.*)", out).group(1)
    assert [n for n, _ in (p.split() for p in printed.split(", "))] == meta["motor_names"]
    np.testing.assert_allclose([float(v) for _, v in (p.split() for p in printed.split(", "))], 1e3 * b, atol=0.006)
    sl = layout_of(meta).policy_slices()["motor_q"]
    dev = np.array([obs[sl] - true for true, obs in seen])     # (steps, motors): b + noise
    assert len(seen) == 48
    assert np.all(np.abs(dev - b) <= r["obs_noise"]["motor_q"] + 1e-5)
    assert np.all(np.abs(dev.mean(axis=0) - b) < 0.005)        # the noise averages out, b stays
    assert np.all(dev.max(axis=0) - dev.min(axis=0) > 0.5 * r["obs_noise"]["motor_q"])   # noise redrawn each step
    # the PD drives the measured angle q + b to the target: ctrl = target - b once the latency has passed
    np.testing.assert_array_equal(robot.d.ctrl[robot.act], robot.sent - b)
    # the latency: drawn in physics steps of the metadata's range, as printed, the perturbation's
    got = re.search(r"actuation latency (\S+) ms \((\d+) physics steps of 1 ms, drawn uniformly from the "
                    r"training's (\d+)-(\d+) steps\)", out)
    assert got is not None, out
    ms, steps, lo, hi = float(got.group(1)), *map(int, got.groups()[1:])
    dt = meta["physics_dt"]
    assert (lo, hi) == (round(r["latency_s"][0] / dt), round(r["latency_s"][1] / dt)) == (0, 20)
    assert imp.k == steps == 19 and ms == pytest.approx(19.0)
    assert r["latency_s"][0] * 1e3 <= ms <= r["latency_s"][1] * 1e3
    assert "sensor noise as trained" in out


def test_the_training_imperfections_import_no_warp_or_torch():
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "deploy_example.py"), "--policy", str(ROBUST),
                        "--steps", "4", "--imperfect", "training", "--check-imports"],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "encoder offsets drawn" in r.stdout and "heavy modules imported: none" in r.stdout


def test_the_training_latency_is_a_uniform_whole_number_of_physics_steps_of_the_seed():
    mod, meta = _deploy_module(), read_policy_metadata(ROBUST)
    draws = [mod.draw_training_latency(meta, s) for s in range(300)]
    assert {d.steps for d in draws} == set(range(21)) and {d.range_steps for d in draws} == {(0, 20)}
    assert all(d.ms == pytest.approx(d.steps) for d in draws)
    assert mod.draw_training_latency(meta, 7) == draws[7]


def _refusal(mod, capsys, *argv) -> str:
    return refusal(mod.main, capsys, *argv)


@pytest.mark.parametrize("args, said", [
    (["--imperfect", "training"], "--imperfect training: the policy of task 'wbc_varying' was trained without "
                                  "imperfections (no randomization block"),
    (["--encoder-offsets"], "--encoder-offsets: the policy of task 'wbc_varying' was trained without encoder offsets"),
    (["--latency-ms", "training"], "--latency-ms training: the policy of task 'wbc_varying' was trained without "
                                   "actuation latency"),
    (["--sensor-noise"], "--sensor-noise: the policy of task 'wbc_varying' was trained without sensor noise"),
])
def test_a_nominal_policy_refuses_the_training_imperfections_before_any_work(args, said, monkeypatch, capsys):
    mod = _deploy_module()
    assert read_policy_metadata(NOMINAL).get("randomization") is None
    monkeypatch.setattr(mod, "SimulatedRobot", lambda *a, **k: pytest.fail("refused too late: the robot was built"))
    assert said in _refusal(mod, capsys, "--policy", NOMINAL, "--steps", "1", *args)


def test_the_training_imperfections_refuse_a_fixed_latency_and_a_policy_without_offsets(monkeypatch, capsys):
    mod = _deploy_module()
    monkeypatch.setattr(mod, "SimulatedRobot", lambda *a, **k: pytest.fail("refused too late: the robot was built"))
    err = _refusal(mod, capsys, "--policy", ROBUST, "--imperfect", "training", "--latency-ms", "5")
    assert "give no --latency-ms 5 with it" in err
    meta = read_policy_metadata(ROBUST)
    no_offsets = {**meta, "randomization": {**meta["randomization"], "encoder_offset": 0.0}}
    with pytest.raises(mod.UserError, match="--imperfect training: .* trained without encoder offsets"):
        mod.imperfections(no_offsets, True, 0.0, 0, True, "--imperfect training")
    no_latency = {**meta, "randomization": {**meta["randomization"], "latency_s": [0.0, 0.0]}}
    with pytest.raises(mod.UserError, match="trained without actuation latency"):
        mod.draw_training_latency(no_latency, 0)


def test_encoder_offsets_leave_the_noise_draws_and_the_delayed_targets_of_the_seed_as_they_were():
    """The offsets come from a stream of their own: the same seed gives the same noise with them as
    without; they add b on motor_q only and subtract it from every delayed target; per instance,
    constant until the next begin."""
    meta = read_policy_metadata(ROBUST)
    base = {**NO_RANDOMIZATION, "latency_s": (0.01, 0.01), "obs_noise": RandomizationConfig().obs_noise}
    plain = MujocoPerturbation(RandomizationConfig(**base), meta, 5)
    offset = MujocoPerturbation(RandomizationConfig(**{**base, "encoder_offset": 0.01}), meta, 5)
    m = mujoco.MjModel.from_xml_string("<mujoco/>")
    d, ids = mujoco.MjData(m), np.zeros(0, dtype=int)
    for p in (plain, offset):
        p.begin(d, ids, 3)
        p.hist = [np.zeros(14), np.zeros(14)]
    b = offset.encoder_offsets
    assert np.all(plain.encoder_offsets == 0) and np.all(np.abs(b) <= 0.01) and np.unique(b).size == 14
    sl = layout_of(meta).policy_slices()["motor_q"]
    obs = np.linspace(-1.0, 1.0, meta["num_obs"]).astype(np.float32)
    for _ in range(3):
        a, c = plain.observe(obs), offset.observe(obs)
        rest = np.ones(meta["num_obs"], bool)
        rest[sl] = False
        assert np.array_equal(a[rest], c[rest]) and np.allclose(c[sl] - a[sl], b, atol=1e-6)
    for s in range(25):
        target = np.full(14, float(s))
        assert np.array_equal(offset.ctrl(target, s), plain.ctrl(target, s) - b)
    again = b.copy()
    offset.begin(d, ids, 3)
    assert np.array_equal(offset.encoder_offsets, again)       # instance 3 of seed 5 draws the same b
    offset.begin(d, ids, 4)
    assert not np.array_equal(offset.encoder_offsets, again)   # another instance, other offsets


def test_the_robustness_perturbations_draw_no_encoder_offsets_and_a_com_offset_is_still_refused():
    meta = read_policy_metadata(ROBUST)
    for p in PERTURBATIONS:
        mp = MujocoPerturbation(p.randomization(), meta, 0)
        assert mp.cfg.encoder_offset == 0 and not np.any(mp.encoder_offsets)
    with pytest.raises(ValueError, match="no random COM offset") as e:
        MujocoPerturbation(RandomizationConfig(**{**NO_RANDOMIZATION, "com_offset": 0.01}), meta)
    assert "\n" not in str(e.value)
