"""The motor-limit reward terms beyond the paper (torque_limit, stance_liftoff, orientation_speed)
against a NumPy reference written from their definitions; weight 0 leaves Table 2 untouched."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import warp as wp
from mujoco_warp._src.types import vec10

from warp_humanoid.envs.rewards import TERM_NAMES, RewardComputer, RewardConfig, RewardInputs, ServoInputs
from warp_humanoid.envs.rewards.terms import REWARD_TERMS

DEV = "cpu"
N, M = 32, 14
G = 40.0 * 9.81
COL = {name: k for k, name in enumerate(TERM_NAMES)}
NEW = ("torque_limit", "stance_liftoff", "orientation_speed")


def ref_stance_left(t, period=0.5, ramp=0.1):
    """Fig. 8 stance weight of the left foot: swing [0, T/2), stance [T/2, T), linear ramps."""
    h = ramp / 2.0
    knots = [0.0, h, 0.5 - h, 0.5 + h, 1.0 - h, 1.0]
    swing = [0.5, 1.0, 1.0, 0.0, 0.0, 0.5]
    return 1.0 - np.interp(np.mod(np.asarray(t, dtype=np.float64) / period, 1.0), knots, swing)


def random_state(rng: np.random.Generator) -> dict:
    s = dict(vx=rng.normal(0, 1, N), vx_cmd=rng.uniform(-3, 3, N), y=rng.normal(0, 0.3, N), dz=rng.normal(0, 0.1, N),
             euler=rng.normal(0, 0.3, (N, 3)), motor_q=rng.normal(0, 0.5, (N, M)), motor_qd=rng.normal(0, 5, (N, M)),
             motor_tau=rng.normal(0, 40, (N, M)), foot_vel=rng.normal(0, 1, (N, 6)),
             foot_fn=np.where(rng.uniform(size=(N, 2)) < 0.5, 0.0, rng.uniform(1, 500, (N, 2))),
             foot_z=rng.uniform(0, 0.2, (N, 2)), t=rng.uniform(0, 5, N), actions=rng.uniform(-1, 1, (N, M)),
             prev_actions=rng.uniform(-1, 1, (N, M)), prev_prev_actions=rng.uniform(-1, 1, (N, M)))
    return {k: v.astype(np.float32) for k, v in s.items()}


def servo_params(rng: np.random.Generator, rows: int) -> dict:
    """Position servos: kp, kd per motor (and world), asymmetric torque limits [N m]."""
    kp = rng.uniform(20, 150, (rows, M))
    kd = rng.uniform(2, 15, (rows, M))
    return dict(kp=kp, kd=kd, lo=-rng.uniform(30, 250, (rows, M)), hi=rng.uniform(30, 250, (rows, M)))


def servo_inputs(sp: dict, ctrl: np.ndarray) -> ServoInputs:
    rows = sp["kp"].shape[0]
    gain = np.zeros((rows, M, 10), np.float32)
    bias = np.zeros((rows, M, 10), np.float32)
    gain[..., 0] = sp["kp"]
    bias[..., 1], bias[..., 2] = -sp["kp"], -sp["kd"]
    fr = np.stack([sp["lo"], sp["hi"]], axis=-1).astype(np.float32)
    return ServoInputs(wp.array(ctrl.astype(np.float32), dtype=float, device=DEV),
                       wp.array(gain, dtype=vec10, device=DEV), wp.array(bias, dtype=vec10, device=DEV),
                       wp.array(fr, dtype=wp.vec2, device=DEV))


def ref_torque_limit(sp: dict, ctrl, q, qd, frac: float) -> np.ndarray:
    """sum_i max(0, |tau_pd,i| / limit_i - f)^2, tau_pd = kp (target - q) - kd qd (Eq. 8)."""
    q, qd, ctrl = (np.asarray(x, np.float64) for x in (q, qd, ctrl))
    tau = sp["kp"] * (ctrl - q) - sp["kd"] * qd
    lim = np.where(tau >= 0.0, sp["hi"], -sp["lo"])
    return (np.maximum(np.abs(tau) / lim - frac, 0.0) ** 2).sum(1)


def run(cfg: RewardConfig, s: dict, servo: ServoInputs | None) -> tuple[np.ndarray, np.ndarray]:
    rc = RewardComputer(cfg, N, M, wbc=True, device=DEV)
    rc.compute(RewardInputs(**{k: wp.array(v, dtype=float, device=DEV) for k, v in s.items()},
                            robot_weight=G, servo=servo))
    return rc.terms.numpy().astype(np.float64), rc.total.numpy()


WEIGHTED = RewardConfig(w_torque_limit=-1.0, w_stance_liftoff=-0.5, w_orientation_speed=-0.03)


def test_declared_once_off_by_default_beyond_the_paper():
    terms = {t.name: t for t in REWARD_TERMS}
    for name in NEW:
        t = terms[name]
        assert t.weight == 0.0 and t.optional and t.unit and "issue: motor limits" in t.paper
        assert RewardConfig().weight(name) == 0.0
    assert terms["orientation_speed"].unit == "rad m/s"


@pytest.mark.parametrize("rows", [1, N])
@pytest.mark.parametrize("frac", [0.9, 0.5])
def test_torque_limit_matches_numpy(rows, frac):
    rng = np.random.default_rng(rows + int(10 * frac))
    s = random_state(rng)
    sp = servo_params(rng, rows)
    ctrl = s["motor_q"] + rng.normal(0, 1.5, (N, M)).astype(np.float32)
    ctrl[:4], s["motor_qd"][:4] = s["motor_q"][:4], 0.0      # four worlds at zero torque
    terms, _ = run(dataclasses.replace(WEIGHTED, torque_limit_fraction=frac), s, servo_inputs(sp, ctrl))
    ref = ref_torque_limit(sp, ctrl, s["motor_q"], s["motor_qd"], frac)
    assert np.all(ref[:4] == 0.0) and np.all(ref[4:] > 0.0)
    np.testing.assert_allclose(terms[:, COL["torque_limit"]], -1.0 * ref, rtol=2e-5, atol=1e-6)


def test_torque_limit_hand_values():
    """One motor at 0.95 of its limit gives (0.95 - 0.9)^2; the clipped part beyond 1 counts too."""
    s = random_state(np.random.default_rng(0))
    s["motor_q"][:] = 0.0
    s["motor_qd"][:] = 0.0
    sp = dict(kp=np.full((1, M), 100.0), kd=np.full((1, M), 10.0), lo=np.full((1, M), -100.0), hi=np.full((1, M), 50.0))
    ctrl = np.zeros((N, M), np.float32)
    ctrl[0, 3] = 0.475           # +47.5 N m of +50: ratio 0.95
    ctrl[1, 5] = -1.2            # -120 N m of -100: ratio 1.2 (clamped by MuJoCo)
    ctrl[2, 0] = 0.3             # 30 N m: ratio 0.6, no penalty
    s["motor_qd"][3, 2] = 9.5    # -kd qd = -95 N m: ratio 0.95
    terms, _ = run(WEIGHTED, s, servo_inputs(sp, ctrl))
    want = np.zeros(N)
    want[0], want[1], want[3] = 0.05 ** 2, 0.3 ** 2, 0.05 ** 2
    np.testing.assert_allclose(-terms[:, COL["torque_limit"]], want, rtol=1e-4, atol=1e-7)


@pytest.mark.parametrize("min_stance", [1.0, 0.6])
def test_stance_liftoff_matches_numpy(min_stance):
    rng = np.random.default_rng(7)
    s = random_state(rng)
    s["t"] = np.linspace(0.0, 1.0, N, endpoint=False).astype(np.float32)   # two periods, ramps included
    cfg = dataclasses.replace(WEIGHTED, liftoff_min_stance_weight=min_stance)
    terms, _ = run(cfg, s, None)
    stance = np.stack([ref_stance_left(s["t"]), ref_stance_left(s["t"] - 0.25)], axis=1)
    ref = ((stance >= min_stance - 1e-6) & (s["foot_fn"] <= 0.0)).sum(1)
    assert ref.max() >= 1
    np.testing.assert_array_equal(terms[:, COL["stance_liftoff"]], -0.5 * ref)


def test_stance_liftoff_hand_values():
    """Left foot in mid stance (t = 3T/4) without contact: 1; with contact, or in mid swing: 0."""
    s = random_state(np.random.default_rng(1))
    s["t"][:] = 0.375
    s["foot_fn"][:] = 100.0
    s["foot_fn"][0, 0] = 0.0                    # left in stance, no contact: counted
    s["foot_fn"][1, 1] = 0.0                    # right in swing (phase 0.875 + 0.5): not counted
    s["t"][2], s["foot_fn"][2] = 0.25, 0.0      # the switch (both weights 0.5): aerial phase, not counted
    terms, _ = run(WEIGHTED, s, None)
    want = np.zeros(N)
    want[0] = 1.0
    np.testing.assert_array_equal(-2.0 * terms[:, COL["stance_liftoff"]], want)


def test_orientation_speed_is_the_orientation_term_times_speed():
    s = random_state(np.random.default_rng(3))
    terms, _ = run(WEIGHTED, s, None)
    ref = np.abs(s["vx_cmd"].astype(np.float64)) * np.abs(s["euler"].astype(np.float64)).sum(1)
    np.testing.assert_allclose(terms[:, COL["orientation_speed"]], -0.03 * ref, rtol=1e-5, atol=1e-7)


def test_zero_weights_leave_the_total_bit_identical():
    """With the default weights the servo inputs change no bit of the total or of any other term."""
    rng = np.random.default_rng(5)
    s = random_state(rng)
    sp = servo_params(rng, 1)
    ctrl = s["motor_q"] + rng.normal(0, 3, (N, M)).astype(np.float32)
    with_servo = run(RewardConfig(), s, servo_inputs(sp, ctrl))
    without = run(RewardConfig(), s, None)
    np.testing.assert_array_equal(with_servo[1], without[1])
    np.testing.assert_array_equal(with_servo[0], without[0])
    assert np.all(with_servo[0][:, [COL[n] for n in NEW]] == 0.0)
    weighted = run(WEIGHTED, s, servo_inputs(sp, ctrl))[0]
    assert np.all(weighted[:, COL["torque_limit"]] < 0.0)


def test_bad_config_and_servo_inputs():
    for name in ("torque_limit_fraction", "liftoff_min_stance_weight"):
        for bad in (0.0, 1.5, float("nan")):
            with pytest.raises(ValueError, match=f"RewardConfig.{name} must be in"):
                RewardConfig(**{name: bad})
    rng = np.random.default_rng(0)
    s = random_state(rng)
    servo = servo_inputs(servo_params(rng, 2), s["motor_q"])        # 2 rows: neither 1 nor N
    with pytest.raises(ValueError, match=r"servo.gainprm must be a vec10f array of shape \(1 or 32, 14\)"):
        run(RewardConfig(), s, servo)


def test_torque_limit_from_substep_peaks_ignores_the_end_state():
    """With ``servo.peak_ratio`` the term is sum_i max(0, peak_i - f)^2 of the per-substep peaks,
    whatever torque the end state (ctrl, q, qd) gives."""
    rng = np.random.default_rng(7)
    s = random_state(rng)
    sp = servo_params(rng, 1)
    ctrl = s["motor_q"].copy()                     # end state: zero PD torque, no penalty
    s["motor_qd"][:] = 0.0
    peak = rng.uniform(0.0, 1.4, (N, M)).astype(np.float32)
    servo = servo_inputs(sp, ctrl)
    servo.peak_ratio = wp.array(peak, dtype=float, device=DEV)
    terms, _ = run(WEIGHTED, s, servo)
    ref = (np.maximum(peak.astype(np.float64) - WEIGHTED.torque_limit_fraction, 0.0) ** 2).sum(1)
    assert np.all(ref > 0.0)
    np.testing.assert_allclose(terms[:, COL["torque_limit"]], -1.0 * ref, rtol=2e-5, atol=1e-6)
    servo.peak_ratio = None
    terms_end, _ = run(WEIGHTED, s, servo)
    assert np.all(terms_end[:, COL["torque_limit"]] == 0.0)


@pytest.fixture(scope="module")
def limits_env():
    from warp_humanoid import make_env

    env = make_env("sym10_limits", 2, "cpu")
    yield env
    env.close()


def test_a_weighted_torque_limit_term_trains_on_the_substep_peaks(limits_env, legs_env):
    """A task with a torque_limit weight records each control step's per-substep torque peaks
    (torque-only recorder, also while training) and its reward reads them; Table 2 tasks record
    nothing. The peaks of a hard step reach the limit although the step's end state may not."""
    import torch

    env = limits_env
    assert legs_env._torque_recorder is None and legs_env.substep_recorder is None
    rec = env._torque_recorder
    assert rec is not None and rec.torque_only and env.substep_recorder is None
    cfg = env.cfg.reward
    env.reset()
    worst = 0.0
    for k in range(6):
        actions = torch.full((env.num_envs, env.num_actions), 1.0 if k % 2 else -1.0)
        env.step(actions)
        peak = rec.peak_ratio.numpy().astype(np.float64)
        ref = cfg.w_torque_limit * (np.maximum(peak - cfg.torque_limit_fraction, 0.0) ** 2).sum(1)
        got = env.reward_terms["torque_limit"].numpy()
        np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-7)
        worst = max(worst, float(peak.max()))
    assert worst > 1.0            # full-scale bang-bang targets saturate some motor between samples
    env.set_substep_recording(True)      # the full recorder takes over, with the same peaks
    assert env._reward_inputs.servo.peak_ratio is env.substep_recorder.peak_ratio
    env.set_substep_recording(False)
    assert env._reward_inputs.servo.peak_ratio is rec.peak_ratio
