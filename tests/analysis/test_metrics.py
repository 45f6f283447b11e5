"""Tests of warp_humanoid.analysis.metrics on synthetic rollouts whose answers are known by construction.

The perfect gait is built on integer step indices (no float phase rounding): with N_p control
steps per period, the left foot swings on steps p = k mod N_p in [0, N_p/2) and stands on
[N_p/2, N_p) (Fig. 8: the left foot lifts off at t = kT), the right foot half a period later;
the feet land ``stride`` further on at every touchdown; left joint angles are a + b cos(2 pi k/N_p
+ phi) and the right ones the mirrored (yaw/roll negated) left ones delayed by T/2.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from warp_humanoid.analysis.metrics import (
    SPEED_6KMH, Rollout, gait_metrics, moving_window_stats, segment_targets, targets_sym6, touchdowns,
)
from warp_humanoid.robot.names import LEG_MOTORS
from warp_humanoid.envs.rewards import RewardConfig

CFG = RewardConfig()
DT = CFG.control_dt
N_P = 20  # steps per 0.5 s period
G = 40.0 * 9.81
MIRROR = np.array([-1.0, -1.0, 1.0, 1.0, 1.0, 1.0])
# left leg joint offsets a, amplitudes b and phases phi (hip_yaw +0.04 rad = 2.29 deg toe-out)
A = np.array([0.04, 0.03, -0.3, 0.9, 0.2, -0.2])
B = np.array([0.02, 0.05, 0.4, 0.35, 0.15, 0.1])
PHI = np.array([0.3, 1.1, 0.0, 2.0, -0.7, 0.4])
ROLL_AMP, PITCH_AMP, YAW_AMP = math.radians(1.0), math.radians(0.5), math.radians(1.5)
PEAKS = np.array([40.0, 60.0, 150.0, 120.0, 80.0, 50.0] * 2 + [10.0, 10.0])
LIMITS = 1.25 * PEAKS


def left_angles(k, steps_per_period):
    th = 2.0 * np.pi * np.asarray(k)[..., None] / steps_per_period
    return A + B * np.cos(th + PHI)


def theta_ref(t, v):
    """Eq. (12), written out here independently of the reward helpers."""
    amp = min(math.pi / 60 + 3 * math.pi / 100 * abs(v), math.pi / 15)
    return np.minimum(t / (3 * 0.5), 1.0) * amp * np.cos(2 * np.pi * t / 0.5)


def make_rollout(K=960, W=3, steps_per_period=N_P, v=SPEED_6KMH, stance_steps=None, right_offset=0.0,
                 right_amp_scale=1.0, right_lag_steps=None, wbc=False, shoulder_offset=0.0,
                 ipsilateral=False):
    """A perfect periodic gait (see module docstring); knobs break one property at a time."""
    n_p = steps_per_period
    half = n_p // 2
    stance = half if stance_steps is None else stance_steps
    lag = half if right_lag_steps is None else right_lag_steps
    k = np.arange(K)
    t = k * DT
    p = k % n_p
    # left stands on [half, half + stance), the right one half a period later
    c_l = ((p - half) % n_p) < stance
    c_r = (p % n_p) < stance
    contact = np.stack([c_l, c_r], axis=-1)
    rising = contact & ~np.concatenate([contact[:1], contact[:-1]])
    stride = v * n_p * DT
    n_td = np.cumsum(rising, axis=0)
    pos = np.zeros((K, 2, 3))
    pos[..., 0] = stride * n_td
    pos[:, 0, 1], pos[:, 1, 1] = 0.1, -0.1
    pos[..., 2] = np.where(contact, 0.2 * (n_td % 2), 0.12)  # uneven landings: z is not stride

    q_l = left_angles(k, n_p)
    q_r = MIRROR * (right_amp_scale * (left_angles(k - lag, n_p) - A) + A) + right_offset
    m = 14 if wbc else 12
    q = np.zeros((K, m))
    q[:, :6], q[:, 6:12] = q_l, q_r
    if wbc:
        ref = theta_ref(t, v)
        sgn = 1.0 if ipsilateral else -1.0
        q[:, 12], q[:, 13] = sgn * ref + shoulder_offset, -sgn * ref
    th = 2 * np.pi * k / n_p
    tau = 0.8 * PEAKS[:m] * np.sin(th[:, None] + np.arange(m))
    tau[40, :] = PEAKS[:m] * np.where(np.arange(m) % 2, 1.0, -1.0)  # the exact peak, at t = 1 s
    euler = np.stack([ROLL_AMP * np.sin(th), PITCH_AMP * np.cos(th), YAW_AMP * np.sin(th)], axis=-1)

    rep = lambda x: np.repeat(x[:, None], W, axis=1).copy()  # noqa: E731
    return Rollout(
        t=t, vx=np.full((K, W), v), vx_cmd=np.full((K, W), v), pelvis_euler=rep(euler), motor_q=rep(q),
        motor_tau=rep(tau), torque_limit=LIMITS[:m], foot_fn=rep(np.where(contact, G, 0.0)),
        foot_pos=rep(pos), contact=rep(contact), overlap=np.zeros((K, W), bool), alive=np.ones((K, W), bool),
        robot_weight=G, wbc=wbc)


@pytest.fixture(scope="module")
def perfect():
    return gait_metrics(make_rollout(), CFG)


# ----------------------------------------------------------------------------- perfect gait

def test_json_serialisable_without_nan(perfect):
    json.dumps(perfect, allow_nan=False)
    assert perfect["num_worlds"] == 3
    assert perfect["duration_s"] == pytest.approx(24.0)
    assert "wbc" not in perfect


def test_perfect_gait_foot_cycle(perfect):
    g = perfect["gait"]
    for f in ("left", "right"):
        assert g["frequency_hz"][f] == pytest.approx(2.0, abs=1e-9)
        assert g["clock_agreement"][f] == pytest.approx(1.0)
        assert g["stride_length"][f] == pytest.approx(SPEED_6KMH * 0.5, abs=1e-9)  # 0.833 m
        assert g["duty_factor"][f] == pytest.approx(0.5)
        assert g["fn_max_over_weight"][f] == pytest.approx(1.0)
        assert g["num_touchdowns"][f] == 3 * 42  # 21 s of steady time, 3 worlds
    assert g["aerial_fraction"] == 0.0
    assert g["aerial_phase"] is False


def test_perfect_gait_symmetry(perfect):
    s = perfect["symmetry"]
    assert s["window_steps"] == 20
    for name in LEG_MOTORS:
        assert s[name]["mean_abs_dmu"] < 1e-9
        assert s[name]["mean_abs_dsigma"] < 1e-9
    assert s["hip_pitch_phase_lag"]["s"] == pytest.approx(0.25)
    assert s["hip_pitch_phase_lag"]["fraction_of_period"] == pytest.approx(0.5)


def test_perfect_gait_pelvis_and_toe_out(perfect):
    p = perfect["pelvis"]
    for name, amp in (("roll", ROLL_AMP), ("pitch", PITCH_AMP), ("yaw", YAW_AMP)):
        assert p[f"{name}_rms_deg"] == pytest.approx(math.degrees(amp) / math.sqrt(2), rel=1e-9)
        assert p[f"{name}_max_abs_deg"] == pytest.approx(math.degrees(amp), rel=1e-9)
    assert p["pelvis_yaw_amplitude_deg"] == pytest.approx(1.5, rel=1e-9)
    assert p["pelvis_yaw_cycle_amplitude_deg"] == pytest.approx(1.5, rel=1e-9)
    assert p["hip_yaw_toe_out_deg"] == pytest.approx(math.degrees(0.04), rel=1e-9)


def test_perfect_gait_torque_velocity_and_targets(perfect):
    tq = perfect["torque"]
    assert tq["within_limits"] is True
    for i, (name, d) in enumerate(tq["motors"].items()):
        assert d["peak"] == pytest.approx(PEAKS[i])  # planted at t = 1 s: before steady, still counted
        assert d["limit"] == pytest.approx(LIMITS[i])
    assert list(tq["motors"])[:3] == ["l_hip_yaw", "l_hip_roll", "l_hip_pitch"]
    assert perfect["overlap_events"] == 0 and perfect["overlap_fraction"] == 0.0
    (seg,) = perfect["velocity"]["segments"]
    assert seg["cmd"] == pytest.approx(SPEED_6KMH) and seg["start"] == 0.0 and seg["end"] == pytest.approx(24.0)
    assert seg["mean_error"] == pytest.approx(0.0, abs=1e-12) and seg["rmse"] == pytest.approx(0.0, abs=1e-12)
    assert seg["rise_time"] == 0.0  # already at the command on step 0
    assert perfect["survival"] == 1.0
    tg = targets_sym6(perfect)
    assert all(tg.values()), tg


# ----------------------------------------------------------------------------- broken gaits

def test_faster_cadence_is_measured_and_fails_the_clock():
    m = gait_metrics(make_rollout(steps_per_period=16), CFG)  # 0.4 s period
    for f in ("left", "right"):
        assert m["gait"]["frequency_hz"][f] == pytest.approx(2.5, abs=1e-9)
        assert m["gait"]["clock_agreement"][f] < 0.85
    assert targets_sym6(m)["clock_agreement"] is False


def test_swapped_feet_disagree_with_clock():
    r = make_rollout()
    r.contact = r.contact[..., ::-1].copy()
    m = gait_metrics(r, CFG)
    assert m["gait"]["clock_agreement"]["left"] == pytest.approx(0.0)


def test_constant_right_offset_shows_in_dmu():
    c = 0.08
    m = gait_metrics(make_rollout(right_offset=c), CFG)
    for name in LEG_MOTORS:
        assert m["symmetry"][name]["mean_abs_dmu"] == pytest.approx(c, abs=1e-9)
        assert m["symmetry"][name]["mean_abs_dsigma"] < 1e-9
    assert targets_sym6(m)["symmetry"] is False


def test_amplitude_asymmetry_shows_in_dsigma():
    m = gait_metrics(make_rollout(right_amp_scale=1.5), CFG)
    for i, name in enumerate(LEG_MOTORS):
        assert m["symmetry"][name]["mean_abs_dsigma"] == pytest.approx(0.5 * B[i] / math.sqrt(2), rel=1e-6)
        assert m["symmetry"][name]["mean_abs_dmu"] < 1e-9


def test_phase_lag_other_than_half_period():
    m = gait_metrics(make_rollout(right_lag_steps=4), CFG)
    assert m["symmetry"]["hip_pitch_phase_lag"]["s"] == pytest.approx(0.1)
    assert m["symmetry"]["hip_pitch_phase_lag"]["fraction_of_period"] == pytest.approx(0.2)


def test_moving_window_stats_match_brute_force():
    rng = np.random.default_rng(0)
    q = rng.normal(1.0, 0.3, size=(50, 2, 3))
    mu, sigma = moving_window_stats(q, 7)
    for k in range(6, 50):
        win = q[k - 6:k + 1]
        np.testing.assert_allclose(mu[k], win.mean(axis=0), atol=1e-12)
        np.testing.assert_allclose(sigma[k], win.std(axis=0), atol=1e-9)


def test_aerial_phase_and_double_support():
    m = gait_metrics(make_rollout(stance_steps=8), CFG)  # each foot down 40 % of the period
    g = m["gait"]
    assert g["aerial_fraction"] == pytest.approx(0.2)
    assert g["aerial_phase"] is True
    assert g["duty_factor"]["left"] == pytest.approx(0.4)
    assert g["frequency_hz"]["left"] == pytest.approx(2.0)
    m = gait_metrics(make_rollout(stance_steps=12), CFG)  # 60 %: double support, no aerial phase
    assert m["gait"]["aerial_fraction"] == 0.0 and m["gait"]["aerial_phase"] is False


def test_touchdown_debouncing():
    c = np.array([0, 0, 1, 0, 1, 1, 1, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0], bool)
    #             blip^  ^td         ^1-step gap ^td          ^blip
    contact = np.repeat(c[:, None, None], 2, axis=2)
    ev = touchdowns(contact, np.ones((len(c), 1), bool))
    assert np.flatnonzero(ev[:, 0, 0]).tolist() == [4, 12]


def test_no_contacts_gives_none_not_nan():
    r = make_rollout()
    r.contact[:] = False
    m = gait_metrics(r, CFG)
    json.dumps(m, allow_nan=False)
    assert m["gait"]["frequency_hz"]["left"] is None
    assert m["gait"]["stride_length"]["right"] is None
    assert m["gait"]["aerial_fraction"] == 1.0


def test_torque_over_limit_detected():
    r = make_rollout()
    r.motor_tau[500, 1, 2] = -1.3 * PEAKS[2]
    m = gait_metrics(r, CFG)
    assert m["torque"]["motors"]["l_hip_pitch"]["within_limits"] is False
    assert m["torque"]["motors"]["l_hip_pitch"]["peak"] == pytest.approx(1.3 * PEAKS[2])
    assert m["torque"]["motors"]["l_hip_yaw"]["within_limits"] is True
    assert m["torque"]["within_limits"] is False
    assert targets_sym6(m)["torque"] is False


# ----------------------------------------------------------------------------- termination

def test_dead_world_excluded_after_death():
    r = make_rollout(W=4)
    die = 480
    r.alive[die:, 3] = False
    r.alive[700:, 3] = True  # a reset world coming back must stay excluded
    r.vx[die:, 3] = 100.0
    r.motor_tau[die:, 3] = 1e4
    r.motor_q[die:, 3] = np.nan
    r.contact[die:, 3] = True
    r.overlap[die:, 3] = True
    r.vx_cmd[die:, 3] = -1.0
    m = gait_metrics(r, CFG)
    json.dumps(m, allow_nan=False)
    assert m["survival"] == pytest.approx(0.75)
    assert m["terminated_worlds"] == 1
    dt = r.t[1] - r.t[0]
    assert m["mean_time_alive_s"] == pytest.approx((3 * len(r.t) + die) * dt / 4)
    assert m["velocity"]["segments"][0]["mean_vx"] == pytest.approx(SPEED_6KMH)
    assert len(m["velocity"]["segments"]) == 1
    assert m["torque"]["within_limits"] is True
    assert m["overlap_events"] == 0
    assert m["gait"]["clock_agreement"]["left"] == pytest.approx(1.0)
    assert m["symmetry"]["hip_pitch"]["mean_abs_dmu"] < 1e-9
    # 3 full worlds (21 s steady, 42 touchdowns) + the dead one's 9 steady seconds before step 480
    assert m["gait"]["num_touchdowns"]["left"] == 3 * 42 + 18
    assert targets_sym6(m)["survival"] is False


def test_nonfinite_sample_counts_as_termination():
    r = make_rollout()
    r.pelvis_euler[600, 2, 0] = np.nan
    m = gait_metrics(r, CFG)
    assert m["survival"] == pytest.approx(2 / 3)
    assert m["pelvis"]["roll_rms_deg"] == pytest.approx(math.degrees(ROLL_AMP) / math.sqrt(2), rel=1e-3)


# ----------------------------------------------------------------------------- velocity

def first_order_rollout(tau=0.4, starts=(0.0, 7.0, 14.0), kmh=(6.0, 8.0, 10.0), K=840, W=2):
    """v_x follows each command step with time constant tau, starting from rest."""
    t = np.arange(K) * DT
    cmds = np.array(kmh) / 3.6
    seg = np.searchsorted(np.array(starts), t + 1e-9, side="right") - 1
    v = np.zeros(K)
    v_start = 0.0
    for i, t0 in enumerate(starts):
        sel = seg == i
        v[sel] = cmds[i] + (v_start - cmds[i]) * np.exp(-(t[sel] - t0) / tau)
        t_next = starts[i + 1] if i + 1 < len(starts) else None
        if t_next is not None:
            v_start = cmds[i] + (v_start - cmds[i]) * math.exp(-(t_next - t0) / tau)
    r = make_rollout(K=K, W=W)
    r.vx = np.repeat(v[:, None], W, axis=1)
    r.vx_cmd = np.repeat(cmds[seg][:, None], W, axis=1)
    return r, t, v, cmds


def test_piecewise_command_segments_and_rise_time():
    tau = 0.4
    r, t, v, cmds = first_order_rollout(tau)
    m = gait_metrics(r, CFG)
    segs = m["velocity"]["segments"]
    assert [s["cmd"] for s in segs] == pytest.approx(cmds.tolist())
    assert [(s["start"], s["end"]) for s in segs] == pytest.approx([(0, 7), (7, 14), (14, 21)])
    analytic = tau * math.log(10.0)  # 90 % of a first-order step
    for i, s in enumerate(segs):
        assert analytic - 1e-9 <= s["rise_time"] <= analytic + DT
        # steady part: t >= 3 s for the first segment, >= start + 1 s for the later ones
        lo = 3.0 if i == 0 else s["start"] + 1.0
        sel = (t >= lo - 1e-9) & (t < s["end"] - 1e-9)
        assert s["num_samples"] == 2 * sel.sum()
        assert s["mean_error"] == pytest.approx(np.mean(v[sel] - cmds[i]), abs=1e-12)
        assert s["rmse"] == pytest.approx(np.sqrt(np.mean((v[sel] - cmds[i]) ** 2)), abs=1e-12)
        assert s["mean_vx"] == pytest.approx(np.mean(v[sel]), abs=1e-12)
    assert segs[1]["mean_error"] < -1e-3  # the tail of the transient after 1 s is still there
    assert segment_targets(m, 0.01) == {"segment_0": True, "segment_1": True, "segment_2": True, "all": True}
    st = segment_targets(m, 1e-3)
    assert st["segment_0"] is True and st["segment_1"] is False and st["all"] is False
    assert targets_sym6(m)["velocity"] is False  # last segment is 10 km/h


def test_rise_time_none_when_never_reached():
    r, *_ = first_order_rollout(tau=10.0)
    segs = gait_metrics(r, CFG)["velocity"]["segments"]
    assert segs[0]["rise_time"] is None


def test_decreasing_command_rise_time():
    tau = 0.3
    r, *_ = first_order_rollout(tau, starts=(0.0, 10.0), kmh=(6.0, 2.0), K=800)
    segs = gait_metrics(r, CFG)["velocity"]["segments"]
    assert tau * math.log(10) - 1e-9 <= segs[1]["rise_time"] <= tau * math.log(10) + DT


def test_command_differing_across_worlds_raises():
    r = make_rollout()
    r.vx_cmd[100:, 1] = 0.5
    with pytest.raises(ValueError, match="vx_cmd differs"):
        gait_metrics(r, CFG)


# ----------------------------------------------------------------------------- overlap

def test_overlap_rising_edges():
    r = make_rollout(K=200, W=2)
    r.overlap[[5, 6, 7, 20, 30, 31], 0] = True
    r.overlap[[0, 1, 150], 1] = True
    m = gait_metrics(r, CFG, steady_after=0.0)
    assert m["overlap_events"] == 3 + 2
    assert m["overlap_fraction"] == pytest.approx(9 / 400)
    assert targets_sym6(m)["no_overlap"] is False


# ----------------------------------------------------------------------------- whole-body coordination

def test_wbc_shoulder_tracking_and_contralateral_swing():
    m = gait_metrics(make_rollout(wbc=True, shoulder_offset=0.02), CFG)
    w = m["wbc"]
    assert w["shoulder_rmse_rad"]["left"] == pytest.approx(0.02, abs=1e-5)
    assert w["shoulder_rmse_rad"]["right"] < 1e-5
    # left arm forward (negative pitch) together with the right leg forward: +1
    assert w["arm_leg_antiphase"] > 0.95
    assert w["arm_leg_antiphase_right_arm"] > 0.95
    assert w["pelvis_yaw_amplitude_deg"] == pytest.approx(m["pelvis"]["pelvis_yaw_amplitude_deg"])
    assert list(m["torque"]["motors"])[-2:] == ["l_shoulder_pitch", "r_shoulder_pitch"]
    m = gait_metrics(make_rollout(wbc=True, ipsilateral=True), CFG)
    assert m["wbc"]["arm_leg_antiphase"] < -0.95
    assert m["wbc"]["shoulder_rmse_rad"]["left"] > 0.1


# ----------------------------------------------------------------------------- validation

@pytest.mark.parametrize("field,shape", [("motor_tau", (960, 3, 11)), ("foot_pos", (960, 3, 2)),
                                         ("torque_limit", (13,)), ("alive", (959, 3)), ("vx_cmd", (960, 2))])
def test_inconsistent_shapes_raise(field, shape):
    r = make_rollout()
    kw = {f: getattr(r, f) for f in r.__dataclass_fields__}
    kw[field] = np.zeros(shape)
    with pytest.raises(ValueError, match=field):
        Rollout(**kw)


def test_wbc_needs_shoulder_motors_and_matching_dt():
    r = make_rollout()
    kw = {f: getattr(r, f) for f in r.__dataclass_fields__}
    with pytest.raises(ValueError, match="motors"):
        Rollout(**{**kw, "wbc": True})
    with pytest.raises(ValueError, match="control_dt"):
        gait_metrics(Rollout(**{**kw, "t": kw["t"] * 2}), CFG)


def test_physics_rate_record_adds_its_key_and_changes_nothing_else(perfect):
    """A physics-rate record (an upsampled perfect gait, one motor clamped in one steady step)
    adds ``physics_rate``; every control-rate key keeps its value."""
    from warp_humanoid.analysis.physics_rate import PhysicsRateRecord

    r = make_rollout()
    K, W, M = r.motor_tau.shape
    ratio = np.abs(r.motor_tau) / r.torque_limit
    clamped = np.zeros((K, W, M), bool)
    ratio[200, 1, 4], clamped[200, 1, 4] = 1.2, True
    contact = np.repeat(r.contact[:, :, None, :], 25, axis=2)
    r.physics = PhysicsRateRecord(DT / 25, ratio, clamped, contact, np.full((K, W), 2e-4))
    m = gait_metrics(r, CFG)
    p = m.pop("physics_rate")
    assert json.dumps(m, sort_keys=True) == json.dumps(perfect, sort_keys=True)
    steady_steps = W * int(np.sum(r.t >= 3.0 - 1e-9))
    assert p["torque"]["limit_step_fraction"] == pytest.approx(1 / steady_steps)
    assert p["torque"]["motors"]["l_ankle_upper_motor"]["peak_ratio"] == pytest.approx(1.2)
    assert p["contact"]["touchdown_frequency_hz"]["left"] == pytest.approx(2.0)
    assert p["contact"]["stance_touchdowns"] == {"left": 0, "right": 0}
    assert p["loop_residual_m"] == pytest.approx(2e-4)
    r.physics = PhysicsRateRecord(DT / 25, ratio[:, :2], clamped[:, :2], contact[:, :2], np.zeros((K, 2)))
    with pytest.raises(ValueError, match="Rollout.physics"):
        r.validate()


def test_the_command_of_steps_with_no_world_alive_is_the_last_live_one():
    """Both worlds fall during the 4 km/h segment (their records freeze at 1.11 and 0.56 m/s: world 0
    fell first, in the 2 km/h segment): no segment opens after the last fall."""
    from warp_humanoid.analysis.metrics import common_command

    sched = np.repeat([0.0, 0.556, 1.111], 4)
    vx_cmd = np.stack([sched, sched], axis=1)
    live = np.ones((12, 2), bool)
    live[6:, 0] = False              # world 0 falls at step 6 (2 km/h): its record stays 0.556
    vx_cmd[6:, 0] = 0.556
    live[9:, 1] = False              # world 1 at step 9 (4 km/h)
    vx_cmd[9:, 1] = 1.111
    cmd = common_command(vx_cmd, live)
    assert cmd.tolist() == sched.tolist()
    assert np.array_equal(common_command(vx_cmd[:, :1], live[:, :1])[6:], np.full(6, 0.556))
