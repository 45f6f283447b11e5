"""Assumed torque-speed envelopes (warp_humanoid.robot.motors) and the envelope hits of the
physics-rate metrics, on hand-made signals."""

from __future__ import annotations

import numpy as np
import pytest

from warp_humanoid.analysis.physics_rate import MujocoSubstepRecorder, PhysicsRateRecord, torque_limit_metrics
from warp_humanoid.robot.motors import ASSUMED_ENVELOPES, TorqueSpeedEnvelope, envelope_ratio, envelopes_for
from warp_humanoid.robot.names import motor_names
from warp_humanoid.robot.spec import default_spec


def test_envelope_is_flat_to_the_knee_then_linear_to_zero():
    e = TorqueSpeedEnvelope(100.0, 10.0, 20.0)
    speed = np.array([0.0, 5.0, -10.0, 12.5, -15.0, 20.0, 30.0])
    np.testing.assert_allclose(e.available_torque(speed), [100, 100, 100, 75, 50, 0, 0])
    np.testing.assert_allclose(e.ratio([50.0, -80.0, 60.0, 0.0], [0.0, 15.0, 18.0, 25.0]), [0.5, 1.6, 3.0, 0.0])
    assert e.ratio(1.0, 25.0) == np.inf


def test_assumed_envelopes_peak_at_the_spec_limits_and_cover_every_motor():
    spec = default_spec()
    assert set(ASSUMED_ENVELOPES) == set(spec.motors)
    for joint, env in ASSUMED_ENVELOPES.items():
        assert env.peak_torque == spec.motors[joint].torque_limit
    assert len(envelopes_for(motor_names("wbc"))) == 14
    with pytest.raises(ValueError, match="no torque-speed envelope for motor 'l_wrist'"):
        envelopes_for(["l_wrist"])


@pytest.mark.parametrize("bad", [(0.0, 1.0, 2.0), (10.0, 3.0, 3.0), (10.0, -1.0, 2.0), (10.0, 1.0, float("inf"))])
def test_bad_envelopes_are_refused(bad):
    with pytest.raises(ValueError, match="TorqueSpeedEnvelope needs"):
        TorqueSpeedEnvelope(*bad)


def test_envelope_hits_count_fast_torques_under_the_flat_limit():
    """Motor 0 at 0.8 x its flat limit but at 15 rad/s (envelope 50 %): an envelope hit, no clamp."""
    envs = (TorqueSpeedEnvelope(100.0, 10.0, 20.0),) * 2
    K, W, S = 4, 1, 25
    torque = np.full((K, W, S, 2), 30.0)
    speed = np.zeros((K, W, S, 2))
    torque[1, 0, 7, 0], speed[1, 0, 7, 0] = 80.0, 15.0     # one substep of control step 1
    ratio = envelope_ratio(envs, torque, speed).max(axis=2)
    assert ratio[1, 0, 0] == pytest.approx(1.6) and ratio[0, 0, 0] == pytest.approx(0.3)
    peak = np.abs(torque).max(axis=2) / 100.0
    rec = PhysicsRateRecord(0.001, peak, peak > 1.0, np.ones((K, W, S, 2), bool), np.zeros((K, W)),
                            envelope_ratio=ratio)
    t = torque_limit_metrics(rec, np.ones((K, W), bool), ["a", "b"])
    assert t["limit_step_fraction"] == 0.0
    assert t["envelope_hits"] == {"step_fraction": pytest.approx(0.25), "max_ratio": pytest.approx(1.6),
                                  "motors": {"a": pytest.approx(0.25), "b": 0.0}}
    no_env = PhysicsRateRecord(0.001, peak, peak > 1.0, np.ones((K, W, S, 2), bool), np.zeros((K, W)))
    assert torque_limit_metrics(no_env, np.ones((K, W), bool), ["a", "b"])["envelope_hits"] is None
    with pytest.raises(ValueError, match="envelope_ratio has shape"):
        PhysicsRateRecord(0.001, peak, peak > 1.0, np.ones((K, W, S, 2), bool), np.zeros((K, W)),
                          envelope_ratio=ratio[:, :, :1])
    with pytest.raises(ValueError, match="must both be"):
        envelope_ratio(envs, torque, speed[..., :1])


def test_mujoco_recorder_reports_the_envelope_ratio_of_its_substeps():
    """C MuJoCo: the recorder's envelope ratio is |Eq. (8) torque| / tau_max(actuator velocity)."""
    import mujoco

    from warp_humanoid.robot.mjcf import load_model

    mjm = load_model("legs")
    d = mujoco.MjData(mjm)
    ids = np.arange(mjm.nu)
    rec = MujocoSubstepRecorder(mjm, ids, 2)
    envs = envelopes_for([mjm.actuator(int(i)).name for i in ids])
    worst = np.zeros(mjm.nu)
    for s in range(2):
        d.ctrl[:] = 0.3 * (mjm.actuator_ctrlrange[:, 0] + mjm.actuator_ctrlrange[:, 1])
        d.qvel[:] = 4.0 * (s + 1)
        mujoco.mj_step(mjm, d)
        rec.record(d, s, np.ones(2, bool))
        tau = (mjm.actuator_gainprm[:, 0] * d.ctrl + mjm.actuator_biasprm[:, 1] * d.actuator_length
               + mjm.actuator_biasprm[:, 2] * d.actuator_velocity)
        worst = np.maximum(worst, envelope_ratio(envs, tau, d.actuator_velocity))
    rec.finish()
    np.testing.assert_allclose(rec.last_envelope_ratio, worst, rtol=1e-9)
