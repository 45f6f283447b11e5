"""Tests of warp_humanoid.envs.rewards against an independent NumPy reference of Table 2.

The reference below is written from the paper's formulas (Table 2, Eqs. 10-12, Fig. 8,
Algorithm 1), not from the kernel code: Fig. 8 weights by interpolation over a knot table,
Algorithm 1 from the full angle history with np.mean/np.std, and so on. Everything runs on
the Warp CPU device.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from warp_humanoid.envs.rewards import (
    TERM_NAMES, RewardComputer, RewardConfig, RewardInputs, foot_cycle_weights, shoulder_reference,
    velocity_tracking_values,
)

DEV = "cpu"
N = 64
G = 40.0 * 9.81
T = 0.5
COL = {name: k for k, name in enumerate(TERM_NAMES)}
MIRROR = np.array([-1.0, -1.0, 1.0, 1.0, 1.0, 1.0])  # hip yaw, hip roll flip sign


# ----------------------------------------------------------------------------- NumPy reference

def ref_tracking(mode: str, vx, cmd, thr: float = 0.1):
    vx = np.asarray(vx, dtype=np.float64)
    cmd = np.asarray(cmd, dtype=np.float64)
    gauss = np.exp(-2.0 * (vx - cmd) ** 2)
    if mode == "exp2":
        return gauss
    if mode == "exp05":
        return np.exp(-0.5 * (vx - cmd) ** 2)
    small = np.abs(cmd) < thr
    ratio = vx / np.where(small, 1.0, cmd)
    r = np.minimum(ratio, 1.0) if mode == "min" else 1.0 - np.abs(ratio - 1.0)
    return np.where(small, gauss, r)


def ref_swing_left(t, period=T, ramp=0.1):
    """Fig. 8 left-foot swing weight from a knot table over one period (swing first)."""
    h = ramp / 2.0
    knots = [0.0, h, 0.5 - h, 0.5 + h, 1.0 - h, 1.0]
    vals = [0.5, 1.0, 1.0, 0.0, 0.0, 0.5]
    return np.interp(np.mod(np.asarray(t, dtype=np.float64) / period, 1.0), knots, vals)


def ref_swing(t, period=T, ramp=0.1):
    """(K, 2) swing weights; the right foot lags the left one by T/2."""
    t = np.asarray(t, dtype=np.float64)
    return np.stack([ref_swing_left(t, period, ramp), ref_swing_left(t - period / 2.0, period, ramp)], axis=-1)


def ref_theta_ref(t, cmd, period=T):
    """Eq. (12) written out, with the forward/backward sign convention of Sect. 3.4.4."""
    t = np.asarray(t, dtype=np.float64)
    cmd = np.asarray(cmd, dtype=np.float64)
    th = (np.minimum(t / (3.0 * period), 1.0) * np.minimum(math.pi / 60 + 3 * math.pi / 100 * np.abs(cmd), math.pi / 15)
          * np.cos(2 * math.pi * t / period))
    left = np.where(cmd >= 0.0, -th, th)
    return np.stack([left, -left], axis=-1)


def ref_terms(cfg: RewardConfig, s: dict, wbc: bool, sym=None) -> np.ndarray:
    """Weighted terms (N, K), TERM_NAMES columns, for a state dict ``s`` (float64 math); ``sym`` =
    unweighted symmetry. Weights are read by field name (``w_<term>``)."""
    n = s["vx"].shape[0]
    out = np.zeros((n, len(TERM_NAMES)))
    out[:, COL["velocity_tracking"]] = ref_tracking(cfg.tracking, s["vx"], s["vx_cmd"], cfg.ratio_min_command)
    out[:, COL["power"]] = np.abs(s["motor_tau"].astype(np.float64) * s["motor_qd"]).sum(1)
    out[:, COL["alive"]] = cfg.control_dt
    out[:, COL["lateral"]] = s["y"].astype(np.float64) ** 2
    out[:, COL["vertical"]] = s["dz"].astype(np.float64) ** 2
    out[:, COL["orientation"]] = np.abs(s["euler"].astype(np.float64)).sum(1)
    ws = ref_swing(s["t"], cfg.period, cfg.ramp_width)
    speed = np.linalg.norm(s["foot_vel"].astype(np.float64).reshape(n, 2, 3), axis=2)
    swing = np.abs(s["foot_fn"] / G)
    low = (np.abs(s["vx_cmd"]) < cfg.apex_speed_threshold)[:, None]
    swing = swing + np.where(low, 40.0 * (cfg.apex_height - s["foot_z"].astype(np.float64)) ** 2, 0.0)
    out[:, COL["foot_cycle"]] = ((1.0 - ws) * speed + ws * swing).sum(1)
    out[:, COL["symmetry"]] = 0.0 if sym is None else sym
    if wbc:
        ref = ref_theta_ref(s["t"], s["vx_cmd"], cfg.period)
        out[:, COL["wbc"]] = ((s["motor_q"][:, 12:14] - ref) ** 2).sum(1)
    a0, a1, a2 = (s[k].astype(np.float64) for k in ("actions", "prev_actions", "prev_prev_actions"))
    out[:, COL["action_rate"]] = ((a0 - a1) ** 2).sum(1)
    out[:, COL["action_smoothness"]] = ((a0 - 2 * a1 + a2) ** 2).sum(1)
    return out * np.array([getattr(cfg, f"w_{name}") for name in TERM_NAMES])


def ref_symmetry(window_l: np.ndarray, window_r: np.ndarray) -> float:
    """Table 2 symmetry penalty from one window (n, 6) of left and right angles."""
    dmu = window_l.mean(0) - MIRROR * window_r.mean(0)
    dsig = window_l.std(0) - window_r.std(0)
    return float(np.sum(1 - np.exp(-20 * dmu ** 2) + 1 - np.exp(-20 * dsig ** 2)))


# ----------------------------------------------------------------------------- helpers

def random_state(rng: np.random.Generator, n: int, m: int) -> dict:
    cmd = rng.uniform(-3.0, 3.0, n)
    special = [0.0, 0.05, -0.05, 6 / 3.6]  # stepping in place, below ratio threshold, 6 km/h
    cmd[: min(n, 4)] = special[: min(n, 4)]
    s = dict(
        vx=cmd + rng.normal(0, 0.7, n), vx_cmd=cmd, y=rng.normal(0, 0.3, n), dz=rng.normal(0, 0.1, n),
        euler=rng.normal(0, 0.3, (n, 3)), motor_q=rng.normal(0, 0.5, (n, m)), motor_qd=rng.normal(0, 5, (n, m)),
        motor_tau=rng.normal(0, 40, (n, m)), foot_vel=rng.normal(0, 1, (n, 2, 3)),
        foot_fn=np.abs(rng.normal(0, 300, (n, 2))), foot_z=rng.uniform(0, 0.2, (n, 2)),
        t=rng.uniform(0, 5, n), actions=rng.uniform(-1, 1, (n, m)), prev_actions=rng.uniform(-1, 1, (n, m)),
        prev_prev_actions=rng.uniform(-1, 1, (n, m)),
    )
    return {k: v.astype(np.float32) for k, v in s.items()}


def to_inputs(s: dict, robot_weight: float = G) -> RewardInputs:
    return RewardInputs(**{k: wp.array(v, dtype=wp.float32, device=DEV) for k, v in s.items()},
                        robot_weight=robot_weight)


def compute(rc: RewardComputer, s: dict, robot_weight: float = G) -> tuple[np.ndarray, np.ndarray]:
    rc.compute(to_inputs(s, robot_weight))
    return rc.terms.numpy().astype(np.float64), rc.total.numpy().astype(np.float64)


def close(a, b, rtol=1e-5, atol=1e-6):
    np.testing.assert_allclose(a, b, rtol=rtol, atol=atol)


@pytest.fixture(scope="module")
def cfg() -> RewardConfig:
    return RewardConfig()


@pytest.fixture(scope="module")
def legs(cfg) -> RewardComputer:
    return RewardComputer(cfg, N, 12, wbc=False, device=DEV)


@pytest.fixture(scope="module")
def wbc(cfg) -> RewardComputer:
    return RewardComputer(cfg, N, 14, wbc=True, device=DEV)


@pytest.fixture(scope="module")
def trackers() -> dict:
    return {m: RewardComputer(RewardConfig(tracking=m), N, 12, wbc=False, device=DEV)
            for m in ("exp2", "exp05", "min", "absmod")}


# ----------------------------------------------------------------------------- tests

def test_interface(legs, cfg):
    assert legs.term_names == TERM_NAMES == (
        "velocity_tracking", "power", "alive", "lateral", "vertical", "orientation", "foot_cycle",
        "symmetry", "wbc", "action_rate", "action_smoothness",
        "vy_tracking", "yaw_rate_tracking", "torque_limit", "stance_liftoff", "orientation_speed")
    assert cfg.window_size == 20
    assert legs.ring_buffer.shape == (N, 20, 12) and legs.counter.shape == (N,)
    assert legs.terms.shape == (N, len(TERM_NAMES)) and legs.total.shape == (N,)


@pytest.mark.parametrize("variant", ["legs", "wbc"])
def test_random_states_all_terms(variant, legs, wbc, cfg):
    rc = legs if variant == "legs" else wbc
    rc.reset()
    s = random_state(np.random.default_rng(1), N, rc.num_motors)
    terms, total = compute(rc, s)
    ref = ref_terms(cfg, s, rc.wbc)  # first sample after reset: symmetry inactive -> 0
    close(terms, ref)
    close(total, ref.sum(1), rtol=1e-5, atol=1e-5)
    if variant == "legs":
        assert np.all(terms[:, COL["wbc"]] == 0.0)
    else:
        assert np.abs(terms[:, COL["wbc"]]).max() > 1e-3
    assert np.all(terms[:, COL["symmetry"]] == 0.0)


def test_total_is_the_left_to_right_float32_sum_of_the_terms(wbc):
    """total = ((v0 + v1) + v2) + ... in float32, TERM_NAMES order: the summation order is fixed."""
    wbc.reset()
    terms, total = compute(wbc, random_state(np.random.default_rng(4), N, wbc.num_motors))
    acc = terms[:, 0].astype(np.float32)
    for k in range(1, terms.shape[1]):
        acc = acc + terms[:, k].astype(np.float32)
    np.testing.assert_array_equal(total.astype(np.float32), acc)


@pytest.mark.parametrize("mode", ["exp2", "exp05", "min", "absmod"])
def test_tracking_random(mode, trackers):
    rc = trackers[mode]
    s = random_state(np.random.default_rng(2), N, 12)
    terms, _ = compute(rc, s)
    close(terms[:, 0], 0.25 * ref_tracking(mode, s["vx"], s["vx_cmd"]))
    close(terms, ref_terms(rc.cfg, s, False))


# (vx, v_cmd) -> unweighted value, by hand
HAND = {
    "exp2": [((1.0, 1.0), 1.0), ((0.0, 1.0), math.exp(-2)), ((0.0, 0.0), 1.0), ((-1.0, -1.0), 1.0),
             ((0.5, 0.0), math.exp(-0.5))],
    "exp05": [((1.0, 1.0), 1.0), ((0.0, 2.0), math.exp(-2)), ((0.0, 0.0), 1.0), ((-2.0, -1.0), math.exp(-0.5))],
    "min": [((1.0, 2.0), 0.5), ((3.0, 2.0), 1.0), ((-1.0, -1.0), 1.0), ((-0.5, -1.0), 0.5), ((1.0, -1.0), -1.0),
            ((0.0, 0.0), 1.0), ((0.5, 0.0), math.exp(-0.5)), ((0.5, 0.05), math.exp(-0.405))],
    "absmod": [((1.0, 2.0), 0.5), ((3.0, 2.0), 0.5), ((-1.0, -1.0), 1.0), ((-2.0, -1.0), 0.0), ((0.0, -1.0), 0.0),
               ((0.0, 0.0), 1.0), ((0.3, 0.0), math.exp(-0.18)), ((2.78, 2.78), 1.0)],
}


@pytest.mark.parametrize("mode", ["exp2", "exp05", "min", "absmod"])
def test_tracking_hand_values(mode, trackers):
    """Hand-computed values incl. v_cmd = 0 (stepping in place) and backward commands."""
    rc = trackers[mode]
    s = random_state(np.random.default_rng(3), N, 12)
    cases = HAND[mode]
    for k, ((vx, c), _) in enumerate(cases):
        s["vx"][k], s["vx_cmd"][k] = vx, c
    terms, _ = compute(rc, s)
    got = terms[: len(cases), 0] / 0.25
    close(got, [v for _, v in cases], rtol=1e-5, atol=1e-6)
    assert np.all(np.isfinite(terms))


@pytest.mark.parametrize("mode", ["exp2", "exp05", "min", "absmod"])
def test_fig15a_tracking_values_match_reference(mode):
    """The Fig. 15(a) helper evaluates the reward kernel's function: the NumPy reference at a
    forward, a backward and a stepping-in-place command (the ratio functions' exp2 fallback), and
    the hand values above."""
    cfg = RewardConfig(tracking=mode)
    vx = np.linspace(-1.0, 3.5, 91)
    for cmd in (10 / 3.6, -4 / 3.6, 0.05):
        close(velocity_tracking_values(vx, cmd, cfg, device=DEV), ref_tracking(mode, vx, cmd), atol=2e-6)
    for (v, c), want in HAND[mode]:
        close(velocity_tracking_values([v], c, cfg, device=DEV), [want], rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="finite"):
        velocity_tracking_values([np.nan], 1.0, cfg, device=DEV)


def test_fig15a_plot(tmp_path):
    from warp_humanoid.analysis.plots import plot_tracking_functions

    out = plot_tracking_functions(10 / 3.6, tmp_path / "f.png", device=DEV)
    assert out.is_file() and out.stat().st_size > 1000
    with pytest.raises(ValueError, match="positive forward command"):
        plot_tracking_functions(0.0, tmp_path / "g.png", device=DEV)


def test_fig8_weights_at_boundaries(cfg):
    """Fig. 8 (ramp width 0.1 T = 0.025 s half-width): left swings in [0, T/2), right lags by T/2."""
    h = 0.1 * T / 2.0  # 0.0125 s
    table = [  # t, left w_swing, right w_swing (by hand)
        (0.0, 0.5, 0.5), (h / 2, 0.75, 0.25), (h, 1.0, 0.0), (h + 1e-3, 1.0, 0.0), (h - 1e-3, 1 - 1e-3 / 0.05, 1e-3 / 0.05),
        (T / 4, 1.0, 0.0), (T / 2 - h / 2, 0.75, 0.25), (T / 2 - h - 1e-3, 1.0, 0.0), (T / 2, 0.5, 0.5),
        (T / 2 + h / 2, 0.25, 0.75), (T / 2 + h + 1e-3, 0.0, 1.0), (3 * T / 4, 0.0, 1.0), (T - h / 2, 0.25, 0.75),
        (T - h - 1e-3, 0.0, 1.0), (T, 0.5, 0.5), (T + T / 4, 1.0, 0.0), (7 * T + 3 * T / 4, 0.0, 1.0),
        (10 * T + h / 2, 0.75, 0.25),
    ]
    t = np.array([r[0] for r in table])
    expected = np.array([[r[1], r[2]] for r in table])
    close(ref_swing(t), expected, atol=1e-9)  # the reference itself matches the hand table
    w_stance, w_swing = foot_cycle_weights(t, cfg, device=DEV)
    close(w_swing, expected, atol=2e-5)
    close(w_stance, 1.0 - expected, atol=2e-5)
    # dense sweep, and a different ramp width (0.5 = triangle wave)
    ts = np.linspace(0.0, 3 * T, 601)
    close(foot_cycle_weights(ts, cfg, device=DEV)[1], ref_swing(ts), atol=2e-5)
    tri = RewardConfig(ramp_width=0.5)
    close(foot_cycle_weights(ts, tri, device=DEV)[1], ref_swing(ts, ramp=0.5), atol=2e-5)
    assert np.mean(foot_cycle_weights(ts[:-1], cfg, device=DEV)[1][:, 0] > 0.5) == pytest.approx(0.5, abs=0.01)


def test_foot_cycle_in_reward_at_phases(legs, cfg):
    """Foot term at the Fig. 8 instants with hand-picked inputs; apex penalty on/off with |v_cmd|."""
    legs.reset()
    s = random_state(np.random.default_rng(4), N, 12)
    # world 0: t = T/4 -> left pure swing, right pure stance; world 1: t = 0 -> both half; world 2: fast
    for w, (t, cmd) in enumerate([(T / 4, 1.0), (0.0, 1.0), (3 * T / 4, 2.0)]):
        s["t"][w], s["vx_cmd"][w] = t, cmd
        s["foot_vel"][w] = [[3.0, 0.0, 4.0], [0.0, 0.0, 0.0]]  # |v_L| = 5, |v_R| = 0
        s["foot_fn"][w] = [G / 2, G]
        s["foot_z"][w] = [0.0, 0.05]
    terms, _ = compute(legs, s)
    fc = terms[:3, COL["foot_cycle"]] / cfg.w_foot_cycle
    apex = 40.0 * cfg.apex_height ** 2
    apex_r = 40.0 * (cfg.apex_height - 0.05) ** 2
    close(fc[0], 0.5 + apex + 0.0, rtol=1e-5)  # left swing: |fN/G| + apex; right stance: |v_R| = 0
    close(fc[1], 0.5 * 5.0 + 0.5 * (0.5 + apex) + 0.5 * 0.0 + 0.5 * (1.0 + apex_r), rtol=1e-5)
    close(fc[2], 5.0 + 1.0, rtol=1e-5)  # left stance |v_L| = 5; right swing fN/G = 1, no apex at 2 m/s
    close(terms, ref_terms(cfg, s, False))


def test_algorithm1_long_trajectory_with_reset(cfg):
    """200 random steps, masked reset at step 100: matches the history-based reference to 1e-5 after
    activation (c >= 3n) and is exactly zero before, per world."""
    nw, steps, n = 8, 200, cfg.window_size
    rc = RewardComputer(cfg, nw, 12, wbc=False, device=DEV)
    rng = np.random.default_rng(5)
    base = rng.normal(0, 0.3, (nw, 12))
    mask = np.array([1, 0, 1, 0, 0, 1, 0, 0], dtype=np.int32)
    hist = [[] for _ in range(nw)]
    s = random_state(rng, nw, 12)
    nonzero_seen = 0
    for k in range(steps):
        if k == 100:
            rc.reset(wp.array(mask, dtype=wp.int32, device=DEV))
            for w in np.flatnonzero(mask):
                hist[w] = []
        q = base + 0.4 * np.sin(2 * np.pi * k / n + rng.uniform(0, 0.3, (nw, 12))) + rng.normal(0, 0.05, (nw, 12))
        s["motor_q"] = q.astype(np.float32)
        terms, _ = compute(rc, s)
        sym = terms[:, COL["symmetry"]]
        for w in range(nw):
            hist[w].append(s["motor_q"][w].astype(np.float64))
            c = len(hist[w]) - 1  # Algorithm 1 counter before the increment
            if c < 3 * n:
                assert sym[w] == 0.0, (k, w)
            else:
                win = np.array(hist[w][-n:])
                expected = cfg.w_symmetry * ref_symmetry(win[:, :6], win[:, 6:])
                close(sym[w], expected, rtol=1e-5, atol=1e-6)
                nonzero_seen += 1
        assert sym[w] <= 0.0
    assert nonzero_seen > 500


def test_reset_masked_worlds_only(cfg):
    nw = 6
    rc = RewardComputer(cfg, nw, 12, wbc=False, device=DEV)
    s = random_state(np.random.default_rng(6), nw, 12)
    for _ in range(7):
        compute(rc, s)
    before_ring, before_c = rc.ring_buffer.numpy().copy(), rc.counter.numpy().copy()
    assert np.all(before_c == 7) and np.all(np.abs(before_ring[:, :7]).sum((1, 2)) > 0)
    mask = np.array([True, False, False, True, False, True])
    rc.reset(wp.array(mask, dtype=wp.bool, device=DEV))
    ring, c = rc.ring_buffer.numpy(), rc.counter.numpy()
    assert np.all(c[mask] == 0) and np.all(ring[mask] == 0.0)
    np.testing.assert_array_equal(c[~mask], before_c[~mask])
    np.testing.assert_array_equal(ring[~mask], before_ring[~mask])
    rc.reset(wp.array(np.zeros(nw, np.int32), dtype=wp.int32, device=DEV))  # empty mask: no change
    np.testing.assert_array_equal(rc.counter.numpy(), c)


def _gait(t: np.ndarray, mirrored: bool) -> np.ndarray:
    """(K, 12) T-periodic leg angles; right = left delayed by T/2, yaw/roll negated if mirrored."""
    rng = np.random.default_rng(7)
    a = rng.uniform(0.1, 0.3, 6) * rng.choice([-1, 1], 6)
    b, c = rng.uniform(0.1, 0.5, 6), rng.uniform(0.0, 0.2, 6)
    p1, p2 = rng.uniform(0, 2 * np.pi, 6), rng.uniform(0, 2 * np.pi, 6)

    def left(tt):
        w = 2 * np.pi * tt[:, None] / T
        return a + b * np.sin(w + p1) + c * np.sin(2 * w + p2)

    right = left(t - T / 2) * (MIRROR if mirrored else 1.0)
    return np.concatenate([left(t), right], axis=1)


def test_symmetry_mirrored_gait_sign_convention(cfg):
    nw = 2
    rc = RewardComputer(cfg, nw, 12, wbc=False, device=DEV)
    s = random_state(np.random.default_rng(8), nw, 12)
    ts = np.arange(120) * cfg.control_dt
    mirrored, plain = _gait(ts, True), _gait(ts, False)
    sym = []
    for k in range(len(ts)):
        s["motor_q"] = np.stack([mirrored[k], plain[k]]).astype(np.float32)
        sym.append(compute(rc, s)[0][:, COL["symmetry"]])
    sym = np.array(sym)
    assert np.all(sym[:60] == 0.0)
    assert np.abs(sym[60:, 0]).max() < 1e-5  # mirrored gait: ~zero penalty
    assert np.all(sym[60:, 1] < -0.05 * 0.5)  # yaw/roll not negated: clearly penalised
    # the reference agrees on both
    win = plain[-20:]
    close(sym[-1, 1], cfg.w_symmetry * ref_symmetry(win[:, :6], win[:, 6:]), rtol=1e-5)


@pytest.mark.parametrize("cmd", [1.0, -1.0, 0.0, 2.5, -2.5, 6 / 3.6, -0.3])
def test_eq12_wbc(cmd, wbc, cfg):
    s = random_state(np.random.default_rng(9), N, 14)
    s["vx_cmd"][:] = cmd
    s["t"] = np.linspace(0.0, 4 * T, N).astype(np.float32)  # covers the 3-period ramp
    terms, _ = compute(wbc, s)
    ref = ref_theta_ref(s["t"], s["vx_cmd"])
    close(terms[:, COL["wbc"]], cfg.w_wbc * ((s["motor_q"][:, 12:14] - ref) ** 2).sum(1), rtol=1e-5, atol=1e-7)
    close(shoulder_reference(s["t"], cmd, cfg, device=DEV), ref, atol=1e-6)
    close(terms, ref_terms(cfg, s, True), rtol=1e-5, atol=1e-6)


def test_eq12_hand_values(cfg):
    amp0, amp_max = math.pi / 60, math.pi / 15
    # (t, v_cmd) -> (left, right)
    cases = [
        ((0.0, 1.0), (0.0, 0.0)),  # ramp starts at zero
        ((0.75, 0.0), (amp0 / 2, -amp0 / 2)),  # t = 1.5 T: ramp 0.5, cos(3 pi) = -1, forward: left = -ref
        ((1.5, 6 / 3.6), (-amp_max, amp_max)),  # ramp complete, cos(6 pi) = 1, 6 km/h -> pi/15 exactly
        ((2.0, 4.0), (-amp_max, amp_max)),  # saturated amplitude
        ((2.0, -6 / 3.6), (amp_max, -amp_max)),  # backward: opposite signs
        ((0.5, -1.0), ((amp0 + 0.03 * math.pi) / 3, -(amp0 + 0.03 * math.pi) / 3)),
        ((1.625, 1.0), (0.0, 0.0)),  # cos(6.5 pi) = 0
    ]
    t = [c[0][0] for c in cases]
    v = [c[0][1] for c in cases]
    close(shoulder_reference(t, v, cfg, device=DEV), np.array([c[1] for c in cases]), atol=2e-6)
    close(ref_theta_ref(t, v), np.array([c[1] for c in cases]), atol=1e-12)


def test_foot_velocity_layouts_agree(legs, cfg):
    s = random_state(np.random.default_rng(10), N, 12)
    legs.reset()
    ref = compute(legs, s)[0]
    inp = to_inputs(s)
    inp.foot_vel = wp.array(s["foot_vel"].reshape(N, 6), dtype=wp.float32, device=DEV)
    legs.reset()
    legs.compute(inp)
    close(legs.terms.numpy(), ref, rtol=0, atol=0)
    inp.foot_vel = wp.array(s["foot_vel"], dtype=wp.vec3, device=DEV)
    inp.euler = wp.array(s["euler"], dtype=wp.vec3, device=DEV)
    legs.reset()
    legs.compute(inp)
    close(legs.terms.numpy(), ref, rtol=0, atol=0)
    inp.foot_vel = wp.zeros((N, 5), dtype=wp.float32, device=DEV)
    with pytest.raises(ValueError, match="foot_vel"):
        legs.compute(inp)


def test_zero_state_is_finite_and_exact(legs, cfg):
    """All-zero state: norm of a zero foot velocity, v_cmd = 0 in a ratio function, t = 0."""
    s = {k: np.zeros_like(v) for k, v in random_state(np.random.default_rng(11), N, 12).items()}
    legs.reset()
    terms, total = compute(legs, s)
    expected = cfg.w_velocity_tracking * 1.0 + cfg.w_alive * cfg.control_dt \
        + cfg.w_foot_cycle * 2 * 0.5 * 40 * cfg.apex_height ** 2
    close(total, np.full(N, expected), rtol=1e-6)
    rc = RewardComputer(RewardConfig(tracking="absmod"), N, 12, wbc=False, device=DEV)
    assert np.all(np.isfinite(compute(rc, s)[0]))


@pytest.mark.parametrize("scale", [1e30, 3.0e38])
def test_huge_inputs_are_finite(scale, cfg):
    nw, m = 16, 14
    rng = np.random.default_rng(12)
    for mode in ("exp2", "absmod", "min"):
        rc = RewardComputer(RewardConfig(tracking=mode), nw, m, wbc=True, device=DEV)
        for k in range(3 * cfg.window_size + 3):  # past the symmetry activation
            s = {key: (rng.uniform(-1, 1, v.shape) * scale).astype(np.float32)
                 for key, v in random_state(rng, nw, m).items()}
            s["vx_cmd"][:3] = [0.0, 1e-30, -1e-30]
            terms, total = compute(rc, s, robot_weight=1e-3)
            assert np.all(np.isfinite(terms)) and np.all(np.isfinite(total)), (mode, k)
        assert np.any(terms[:, COL["symmetry"]] != 0.0)


def test_invalid_config_and_inputs():
    with pytest.raises(ValueError, match="'exp2', 'exp05', 'min', 'absmod'"):
        RewardConfig(tracking="gauss")
    with pytest.raises(ValueError, match="ramp_width"):
        RewardConfig(ramp_width=0.0)
    with pytest.raises(ValueError, match="needs >= 14"):
        RewardComputer(RewardConfig(), 4, 12, wbc=True, device=DEV)
