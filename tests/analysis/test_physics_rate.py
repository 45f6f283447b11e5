"""Physics-rate metrics (warp_humanoid.analysis.physics_rate) on hand-made per-substep signals,
the Warp substep recorder against NumPy's Eq. (8) and C MuJoCo's loop gaps, and the C MuJoCo
record of a short rollout of the committed sym6 policy."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from warp_humanoid.analysis.physics_rate import (
    PDParameters, PhysicsRateRecord, contact_metrics, merge_short_gaps, physics_rate_metrics,
    substep_torque_extremes, torque_limit_metrics,
)

DT = 0.001   # physics step [s]
S = 25       # substeps per control step
ROOT = Path(__file__).resolve().parents[2]
SYM6_ONNX = ROOT / "policies" / "sym6" / "policy.onnx"


def servo(limit: float = 100.0, kp: float = 100.0, kd: float = 10.0, m: int = 3) -> PDParameters:
    """m identical Eq. (8) servos: force = kp ctrl - kp q - kd qd, clamped to +-limit."""
    return PDParameters(gain=np.full(m, kp), bias=np.tile([0.0, -kp, -kd], (m, 1)), ctrl_lo=np.full(m, -1.0),
                        ctrl_hi=np.full(m, 1.0), force_lo=np.full(m, -limit), force_hi=np.full(m, limit))


def gait(cycles: int, stance_ms: int, swing_ms: int, offset_ms: int = 0) -> np.ndarray:
    """1-ms contact signal of one foot: stance then swing, ``cycles`` times, shifted by offset."""
    one = np.concatenate([np.ones(stance_ms, bool), np.zeros(swing_ms, bool)])
    return np.roll(np.tile(one, cycles), offset_ms)


# ----------------------------------------------------------------------------- hand-made signals

def test_torque_spike_between_two_control_samples_is_caught():
    """A 3-ms spike to 1.3 x limit in the middle of control step 2 of motor 1: the control-rate
    sample (the last substep of each step) stays at 0.5 x limit, the substep extremes do not."""
    pd = servo()
    K, W = 4, 1
    torque = np.full((K, W, S, 3), 50.0)
    torque[2, 0, 11:14, 1] = -130.0
    assert np.abs(torque[:, :, -1]).max() / 100.0 == pytest.approx(0.5)   # what a 25-ms sample sees
    peak, clamped = substep_torque_extremes(pd, torque)
    assert peak[2, 0, 1] == pytest.approx(1.3) and clamped[2, 0, 1]
    assert clamped.sum() == 1 and np.allclose(np.delete(peak.ravel(), 2 * 3 + 1), 0.5)
    rec = PhysicsRateRecord(DT, peak, clamped, np.ones((K, W, S, 2), bool), np.zeros((K, W)))
    t = torque_limit_metrics(rec, np.ones((K, W), bool), ["a", "b", "c"])
    assert t["limit_step_fraction"] == pytest.approx(0.25)
    assert t["motors"]["b"] == {"peak_ratio": pytest.approx(1.3), "clamped_fraction": pytest.approx(0.25)}
    assert t["motors"]["a"]["clamped_fraction"] == 0.0


def test_limit_ratio_uses_the_bound_of_the_torque_sign():
    pd = PDParameters(gain=np.ones(1), bias=np.zeros((1, 3)), ctrl_lo=-np.ones(1), ctrl_hi=np.ones(1),
                      force_lo=np.array([-50.0]), force_hi=np.array([100.0]))
    peak, clamped = substep_torque_extremes(pd, np.array([[80.0], [-60.0]]))
    assert peak[0] == pytest.approx(1.2) and clamped[0]


def test_a_30ms_lift_off_inside_stance_is_a_touchdown_a_10ms_one_is_merged():
    """Four 2 Hz cycles (300 ms stance, 200 ms swing); a 30-ms lift-off in the second stance and a
    10-ms one in the third: the debounced count gains one touchdown (inside stance), the raw
    count two."""
    left = gait(4, 300, 200)
    assert merge_short_gaps(left, 20).tolist() == left.tolist()      # swings are never merged
    left[600:630] = False                      # 30 ms inside the stance [500, 800)
    left[1100:1110] = False                    # 10 ms inside the stance [1000, 1300)
    right = gait(4, 300, 200, offset_ms=250)
    c = np.stack([left, right], -1)[:, None, :]
    m = contact_metrics(c, np.ones(c.shape[:2], bool), DT)
    assert m["num_touchdowns"]["left"] == 3 + 1           # 3 swings end inside the window, + the 30-ms one
    assert m["stance_touchdowns"] == {"left": 1, "right": 0}
    assert m["num_touchdowns"]["right"] == 4
    assert m["touchdown_frequency_hz"]["right"] == pytest.approx(2.0)
    # touchdowns at 500, 630, 1000, 1500 ms (3 intervals over 1 s); unmerged also at 1110 ms (4 intervals)
    assert m["touchdown_frequency_hz"]["left"] == pytest.approx(3.0)
    assert m["touchdown_frequency_unmerged_hz"]["left"] == pytest.approx(4.0)


def test_aerial_phase_is_measured():
    """Running: each foot 200 ms stance / 300 ms swing, the right half a period later, so both
    feet are off for 50 ms twice per 500-ms cycle (20 % of the time)."""
    left = gait(6, 200, 300)
    right = gait(6, 200, 300, offset_ms=250)
    c = np.stack([left, right], -1)[:, None, :]
    m = contact_metrics(c, np.ones(c.shape[:2], bool), DT)
    assert m["aerial_fraction"] == pytest.approx(0.2)
    assert m["mean_flight_s"] == pytest.approx(0.050)
    assert m["num_flights"] == 11                 # 12 flights, the last one cut by the window end
    walking = contact_metrics(np.stack([gait(6, 300, 200), gait(6, 300, 200, 250)], -1)[:, None, :],
                              np.ones((3000, 1), bool), DT)
    assert walking["aerial_fraction"] == 0.0 and walking["mean_flight_s"] is None


def test_invalid_steps_are_excluded_and_shapes_checked():
    K, W = 8, 2
    rec = PhysicsRateRecord(DT, np.full((K, W, 3), 0.5), np.zeros((K, W, 3), bool), np.ones((K, W, S, 2), bool),
                            np.full((K, W), 1e-4))
    rec.peak_ratio[0, 1, 2], rec.clamped[0, 1, 2], rec.loop_residual[0, 1] = 2.0, True, 0.01   # a transient
    steady = np.arange(K) >= 2
    p = physics_rate_metrics(rec, np.ones((K, W), bool), steady, ["a", "b", "c"])
    assert p["torque"]["limit_step_fraction"] == 0.0 and p["loop_residual_m"] == pytest.approx(1e-4)
    assert p["whole_rollout"]["limit_step_fraction"] == pytest.approx(1 / 16)
    assert p["whole_rollout"]["loop_residual_m"] == pytest.approx(0.01)
    with pytest.raises(ValueError, match="contact must have shape"):
        PhysicsRateRecord(DT, rec.peak_ratio, rec.clamped, np.ones((K, W, S)), rec.loop_residual)
    with pytest.raises(ValueError, match="motor names"):
        physics_rate_metrics(rec, np.ones((K, W), bool), steady, ["a"])


# ----------------------------------------------------------------------------- Warp recorder

def _expected_ratio(env, d) -> tuple[np.ndarray, np.ndarray]:
    """NumPy Eq. (8) from the state: kp (target - q) - kd qd / limit, gains and limits of the
    robot spec (by motor type), and whether it lies outside the limit."""
    from warp_humanoid.robot.spec import default_spec

    motors = default_spec().motors
    spec = [motors[n.split("_", 1)[1]] for n in env.motor_names]
    kp, kd = np.array([s.kp for s in spec]), np.array([s.kd for s in spec])
    lim = np.array([s.torque_limit for s in spec])
    qadr, dadr = env._ix.motor_qadr.numpy(), env._ix.motor_dadr.numpy()
    q, qd, target = d.qpos.numpy()[:, qadr], d.qvel.numpy()[:, dadr], d.ctrl.numpy()
    tau = kp * (target - q) - kd * qd
    return np.abs(tau) / lim, np.abs(tau) > lim


def assert_envelope_ratio_matches_numpy(env, rec, d) -> None:
    """The Warp envelope ratio of one recorded substep equals ``robot.motors.envelope_ratio`` of
    the NumPy unclamped torque and actuator velocity of the same state (as the C MuJoCo recorder)."""
    from warp_humanoid.analysis.physics_rate import unclamped_pd_torque
    from warp_humanoid.robot.motors import envelope_ratio, envelopes_for

    mjm = env.sim.mjm
    ids = np.array([mjm.actuator(n).id for n in env.motor_names])
    vel = d.actuator_velocity.numpy()[:, ids].astype(np.float64)
    tau = unclamped_pd_torque(PDParameters.from_model(mjm, ids), d.ctrl.numpy()[:, ids],
                              d.actuator_length.numpy()[:, ids], vel)
    want, got = envelope_ratio(envelopes_for(env.motor_names), tau, vel), rec.envelope_ratio.numpy()
    assert np.array_equal(np.isinf(got), np.isinf(want)) and np.isinf(want).any()
    fin = np.isfinite(want)
    np.testing.assert_allclose(got[fin], want[fin], rtol=1e-4, atol=1e-5)
    assert (want[fin] > 1.0).any() and (want[fin] < 1.0).any()


def test_warp_recorder_matches_numpy_pd_law_and_leaves_the_step_unchanged(legs_env):
    import mujoco_warp as mjw

    from warp_humanoid.robot.mjcf import connect_gaps

    env = legs_env
    assert env.substep_recorder is None                   # off by default: training launches none of it
    actions = torch.linspace(-0.8, 0.8, env.num_envs * env.num_actions).reshape(env.num_envs, -1)

    def run():
        env.reset()
        return torch.stack([env.step(actions)[0]["policy"].clone() for _ in range(3)])

    off = run()
    env.set_substep_recording(True)
    try:
        on = run()
        assert torch.equal(on, off)                        # recording reads the state only
        rec, sim = env.substep_recorder, env.sim
        peak, clamped = rec.peak_ratio.numpy(), rec.clamped.numpy()
        force = sim.d.actuator_force.numpy()
        # the last substep is one of those recorded; the control-rate contact is the last substep's
        assert np.all(peak >= np.abs(force) / sim.mjm.actuator_forcerange[:, 1] - 1e-5)
        assert np.array_equal(rec.contact.numpy()[:, -1, :], env.foot_contact.numpy())
        assert rec.contact.numpy().shape == (env.num_envs, env.cfg.decimation, 2)

        # one substep recorded from a known state, a motor driven past its limit by its velocity
        d = sim.d
        qvel = d.qvel.numpy()
        ankle = env.motor_names.index("l_ankle_upper_motor")
        qvel[:, env._ix.motor_dadr.numpy()[ankle]] = 15.0           # kd qd = 150 N m > 100 N m
        # past the knee speed of their envelopes: r ankle at its no-load speed (tau_max = 0), hip at 12 rad/s
        free, hip = env.motor_names.index("r_ankle_upper_motor"), env.motor_names.index("l_hip_pitch")
        qvel[:, env._ix.motor_dadr.numpy()[free]] = -25.0
        qvel[:, env._ix.motor_dadr.numpy()[hip]] = 12.0
        d.qvel.assign(qvel)
        mjw.forward(sim.m, d)
        rec.begin()
        rec.record(0)
        ratio, over = _expected_ratio(env, d)
        np.testing.assert_allclose(rec.peak_ratio.numpy(), ratio, rtol=1e-4, atol=1e-5)
        assert np.array_equal(rec.clamped.numpy().astype(bool), over) and over[:, ankle].all()
        assert_envelope_ratio_matches_numpy(env, rec, d)
        got = rec.envelope_ratio.numpy()
        assert np.all(np.isinf(got[:, free]))
        # 12 rad/s is halfway from the hip's knee speed (8) to its no-load speed (16): tau_max = limit / 2
        np.testing.assert_allclose(got[:, hip], 2.0 * rec.peak_ratio.numpy()[:, hip], rtol=1e-4)
        assert np.allclose(np.abs(d.actuator_force.numpy()[:, ankle]), 100.0)   # MuJoCo's clamp hides it
        m, cd = sim.mjm, mujoco.MjData(sim.mjm)
        for w in range(env.num_envs):
            cd.qpos[:] = d.qpos.numpy()[w]
            mujoco.mj_kinematics(m, cd)
            gap = np.linalg.norm(connect_gaps(m, cd), axis=1).max()
            assert rec.loop_residual.numpy()[w] == pytest.approx(gap, rel=1e-3, abs=1e-6)
    finally:
        env.set_substep_recording(False)
    assert env.substep_recorder is None
    assert torch.equal(run(), off)


# ----------------------------------------------------------------------------- C MuJoCo

def test_mujoco_rollout_reports_finite_physics_rate_metrics():
    from warp_humanoid.analysis.metrics import gait_metrics
    from warp_humanoid.deploy.sim2sim import rollout_mujoco
    from warp_humanoid.envs.registry import make_task_config

    cfg = make_task_config("sym6")
    r = rollout_mujoco(str(SYM6_ONNX), 1.5, 1, task="sym6", physics_rate=True)
    assert r.physics.contact.shape == (60, 1, 25, 2)
    assert np.array_equal(r.physics.contact[:, :, -1], r.contact)     # the control sample is the last substep
    assert np.all(r.physics.peak_ratio >= np.abs(r.motor_tau) / r.torque_limit - 1e-9)
    p = gait_metrics(r, cfg.reward, steady_after=0.5)["physics_rate"]

    def numbers(x):
        if isinstance(x, dict):
            return [v for item in x.values() for v in numbers(item)]
        return [x] if isinstance(x, (int, float)) and not isinstance(x, bool) else []

    values = numbers({k: v for k, v in p.items() if k != "contact"}) + numbers(
        {k: v for k, v in p["contact"].items() if k != "mean_flight_s"})
    assert values and all(math.isfinite(v) for v in values)
    assert 0.0 < p["loop_residual_m"] < 2e-3
    assert p["contact"]["num_touchdowns"]["left"] + p["contact"]["num_touchdowns"]["right"] >= 2
    assert "physics_rate" not in gait_metrics(rollout_mujoco(str(SYM6_ONNX), 1.5, 1, task="sym6"), cfg.reward,
                                              steady_after=0.5)


def test_mujoco_recorder_matches_the_pd_law_and_loop_gaps_of_each_substep():
    """The C MuJoCo recorder copies each substep and evaluates them together in ``finish``: its
    peaks, clamps and residual equal Eq. (8) and ``mjcf.connect_gaps`` taken substep by substep."""
    from warp_humanoid.analysis.physics_rate import MujocoSubstepRecorder
    from warp_humanoid.deploy.sim2sim import (ModelIndex, check_metadata, policy_model, read_policy_metadata,
                                              reset_to_init)
    from warp_humanoid.robot.mjcf import connect_gaps
    from warp_humanoid.robot.servos import unclamped_pd_torque

    meta = check_metadata(read_policy_metadata(SYM6_ONNX))
    m = policy_model(meta)
    ix = ModelIndex.from_model(m, meta)
    d = mujoco.MjData(m)
    reset_to_init(m, d, np.random.default_rng(3), 0.02, 0.02)
    a = ix.actuator_ids
    rec = MujocoSubstepRecorder(m, a, S)
    rng = np.random.default_rng(4)
    dof = m.jnt_dofadr[m.actuator_trnid[a[0], 0]]
    for k in range(3):                                        # three control steps of random targets
        d.ctrl[a] = rng.uniform(-1.0, 1.0, a.size)
        if k == 0:
            d.qvel[dof] = 40.0                                # kd qd past the first motor's limit
        torques, gaps = [], []
        for s in range(S):
            mujoco.mj_step(m, d)
            rec.record(d, s, np.array([s % 2 == 0, s % 3 == 0]))
            torques.append(unclamped_pd_torque(rec.pd, d.ctrl[a], d.actuator_length[a], d.actuator_velocity[a]))
            gaps.append(np.linalg.norm(connect_gaps(m, d), axis=1).max())
        peak, clamped, contact, residual = rec.finish()
        want_peak, want_clamped = substep_torque_extremes(rec.pd, np.array(torques))
        np.testing.assert_allclose(peak, want_peak, rtol=1e-12)
        assert np.array_equal(clamped, want_clamped) and (k > 0 or clamped[0])
        assert residual == pytest.approx(max(gaps), rel=1e-9) and residual > 0.0
        assert np.array_equal(contact[:, 0], np.arange(S) % 2 == 0)
        assert np.array_equal(contact[:, 1], np.arange(S) % 3 == 0)


def _keys(x, prefix=""):
    """Dotted paths of a nested dict's entries."""
    if not isinstance(x, dict):
        return {prefix}
    return {k for key, v in x.items() for k in _keys(v, f"{prefix}.{key}" if prefix else key)}


def test_warp_and_mujoco_engines_report_the_same_physics_rate_entries(legs_env):
    """An evaluation's physics_rate block (record_rollout, gait_metrics) lists the same entries in
    both engines, envelope hits included, with each engine's envelope ratio at least its flat-limit ratio."""
    from warp_humanoid.analysis.metrics import gait_metrics
    from warp_humanoid.analysis.rollout import onnx_policy, record_rollout
    from warp_humanoid.deploy.sim2sim import rollout_mujoco

    act, _ = onnx_policy(str(SYM6_ONNX))
    warp_r = record_rollout(legs_env, act, 0.75, physics_rate=True)
    mj_r = rollout_mujoco(str(SYM6_ONNX), 0.75, 1, task="sym6", physics_rate=True)
    blocks = [gait_metrics(r, legs_env.cfg.reward, steady_after=0.5)["physics_rate"] for r in (warp_r, mj_r)]
    for r, p in zip((warp_r, mj_r), blocks):
        assert r.physics.envelope_ratio.shape == r.physics.peak_ratio.shape
        # the envelope's peak torque is the flat limit, so its ratio is never below the flat one
        assert np.all(r.physics.envelope_ratio >= r.physics.peak_ratio * (1 - 1e-5))
        hits = p["torque"]["envelope_hits"]
        assert hits is not None and set(hits["motors"]) == set(legs_env.motor_names)
    assert _keys(blocks[0]) == _keys(blocks[1])
