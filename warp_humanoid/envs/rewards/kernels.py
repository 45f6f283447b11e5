"""Warp kernels: the fused per-world reward kernel and the masked ring-buffer reset (the
evaluation helper kernels are in ``helper_kernels``). One thread per world; the ring buffer row of a world is only ever
touched by that world's thread, so no atomics are needed."""

from __future__ import annotations

from typing import Any

import warp as wp
from mujoco_warp._src.types import vec10

from warp_humanoid.robot.names import LEG_MOTORS, MIRROR_SIGN
from warp_humanoid.envs.rewards.config import RewardConfig
from warp_humanoid.envs.rewards.funcs import (TRACK_EXP2, shoulder_reference, shoulder_sign_left, swing_weight,
                                              velocity_tracking)
from warp_humanoid.envs.rewards.terms import TERM_NAMES

wp.set_module_options({"enable_backward": False})  # never differentiated: no adjoint code, half the compile time

NUM_LEG_MOTORS = wp.constant(12)
NUM_LEG_PAIRS = wp.constant(6)
L_SHOULDER = wp.constant(12)
R_SHOULDER = wp.constant(13)
vec6 = wp.types.vector(length=6, dtype=wp.float32)

NUM_TERMS = wp.constant(len(TERM_NAMES))
"""Number of reward kernel terms (columns of ``RewardComputer.terms``)."""
term_vec = wp.types.vector(length=len(TERM_NAMES), dtype=wp.float32)
"""One float32 per reward kernel term, in TERM_NAMES order (weights w_k, unweighted r_k)."""


def _slot_constant_name(term: str) -> str:
    return f"SLOT_{term.upper()}"


for _k, _name in enumerate(TERM_NAMES):  # SLOT_VELOCITY_TRACKING = 0, SLOT_POWER = 1, ...: the term's column
    globals()[_slot_constant_name(_name)] = wp.constant(_k)
TERM_SLOTS: dict[str, int] = {name: k for k, name in enumerate(TERM_NAMES)}
"""Column of each reward kernel term, the value of its ``SLOT_<NAME>`` constant."""


@wp.struct
class RewardParams:
    """Device copy of RewardConfig (weights in TERM_NAMES order) plus the variant flag."""

    weights: term_vec  # w_k, TERM_NAMES order
    tracking: wp.int32
    ratio_min_cmd: float
    period: float
    control_dt: float
    ramp_width: float
    apex_height: float
    apex_gain: float
    apex_speed: float
    sym_start: wp.int32  # activation count 3n
    window: wp.int32  # n
    sym_gain: float
    sym_max_vy: float
    sym_max_wz: float
    wbc_ramp_periods: float
    clip: float
    torque_frac: float  # RewardConfig.torque_limit_fraction
    liftoff_stance: float  # RewardConfig.liftoff_min_stance_weight
    wbc: wp.int32
    mirror_sign: vec6  # names.MIRROR_SIGN of the six leg motors, Table 1 order


def make_params(cfg: RewardConfig, wbc: bool) -> RewardParams:
    p = RewardParams()
    p.weights = term_vec(*cfg.weights(TERM_NAMES))
    p.tracking = cfg.tracking_code
    p.ratio_min_cmd = cfg.ratio_min_command
    p.period = cfg.period
    p.control_dt = cfg.control_dt
    p.ramp_width = cfg.ramp_width
    p.apex_height = cfg.apex_height
    p.apex_gain = cfg.apex_gain
    p.apex_speed = cfg.apex_speed_threshold
    p.window = cfg.window_size
    p.sym_start = cfg.symmetry_activation_periods * cfg.window_size
    p.sym_gain = cfg.symmetry_gain
    p.sym_max_vy = cfg.symmetry_max_vy
    p.sym_max_wz = cfg.symmetry_max_yaw_rate
    p.wbc_ramp_periods = cfg.wbc_ramp_periods
    p.clip = cfg.input_clip
    p.torque_frac = cfg.torque_limit_fraction
    p.liftoff_stance = cfg.liftoff_min_stance_weight
    p.wbc = 1 if wbc else 0
    p.mirror_sign = vec6(*(MIRROR_SIGN[m] for m in LEG_MOTORS))
    return p


@wp.func
def clip(x: float, lim: float) -> float:
    return wp.clamp(x, -lim, lim)


@wp.func
def window_stats(ring: wp.array3d(dtype=float), w: int, col: int, n: int) -> wp.vec2:
    """(mu, sigma) of one motor column over the n-sample window (Algorithm 1, lines 13-14).

    Two passes (mean, then mean squared deviation) instead of sqrt(|Theta|^2/n - mu^2): the
    one-pass form cancels catastrophically in float32 and can go negative."""
    s = float(0.0)
    for k in range(n):
        s += ring[w, k, col]
    mu = s / float(n)
    v = float(0.0)
    for k in range(n):
        d = ring[w, k, col] - mu
        v += d * d
    return wp.vec2(mu, wp.sqrt(v / float(n)))


@wp.kernel
def reward_kernel(
    p: RewardParams,
    robot_weight: float,
    vx: wp.array(dtype=float),
    vx_cmd: wp.array(dtype=float),
    y: wp.array(dtype=float),
    dz: wp.array(dtype=float),
    euler: wp.array2d(dtype=float),
    motor_q: wp.array2d(dtype=float),
    motor_qd: wp.array2d(dtype=float),
    motor_tau: wp.array2d(dtype=float),
    ctrl: wp.array2d(dtype=float),
    gainprm: wp.array2d(dtype=vec10),
    biasprm: wp.array2d(dtype=vec10),
    forcerange: wp.array2d(dtype=wp.vec2),
    peak_ratio: wp.array2d(dtype=float),
    use_peak: int,
    foot_vel: wp.array2d(dtype=float),
    foot_fn: wp.array2d(dtype=float),
    foot_z: wp.array2d(dtype=float),
    t: wp.array(dtype=float),
    act: wp.array2d(dtype=float),
    act1: wp.array2d(dtype=float),
    act2: wp.array2d(dtype=float),
    vel: wp.array2d(dtype=float),
    cmd3: wp.array2d(dtype=float),
    ring: wp.array3d(dtype=float),
    counter: wp.array(dtype=wp.int32),
    terms: wp.array2d(dtype=float),
    total: wp.array(dtype=float),
):
    """All Table 2 terms of one world; writes w_k r_k to ``terms[w]`` and their sum to ``total[w]``.

    r_k (unweighted): velocity tracking (funcs.velocity_tracking; v_y and yaw rate from ``vel``
    against ``cmd3`` with exp(-2 e^2)); power sum_i |tau_i thetadot_i|
    over all M motors; alive T_s; lateral y^2; vertical dz^2; orientation |alpha|+|beta|+|gamma|
    (the sum of absolute Cardan angles, matching the |angle| < pi/4 termination of Sect. 3.5);
    foot cycle sum over feet of Eq. (11) with Eq. (10) components; gait symmetry of Table 2 from
    Algorithm 1 stats (only while the v_y and yaw-rate commands are near zero); whole-body coordination with Eq. (12) (zero unless p.wbc); action rate
    ||a_t - a_{t-1}||^2 and smoothness ||a_t - 2 a_{t-1} + a_{t-2}||^2 over all M actions.
    Beyond the paper (weight 0 by default): torque near the limit from the unclamped PD torque
    ``gainprm[0] ctrl + biasprm[0] + biasprm[1] q + biasprm[2] qd`` (Eq. (8) of the position
    servo, actuator i = motor column i; the model rows are one, or one per world), or with
    ``use_peak`` its largest ratio to the limit over the control step's physics substeps
    (``peak_ratio``, from ``envs/substep_recorder.py``); lift-off
    inside stance; the orientation deviation scaled by |v_cmd|.
    Every input is first clamped to +-p.clip (see RewardConfig.input_clip).
    """
    w = wp.tid()
    L = p.clip
    nm = motor_q.shape[1]
    cmd = clip(vx_cmd[w], L)
    tw = clip(t[w], L)

    # --- baseline rewards (Sect. 3.4.1) ---
    r = term_vec()  # unweighted r_k by slot
    r[SLOT_VELOCITY_TRACKING] = velocity_tracking(p.tracking, clip(vx[w], L), cmd, p.ratio_min_cmd)
    cmd_vy = clip(cmd3[w, 1], L)
    cmd_wz = clip(cmd3[w, 2], L)
    r[SLOT_VY_TRACKING] = velocity_tracking(TRACK_EXP2, clip(vel[w, 1], L), cmd_vy, p.ratio_min_cmd)
    r[SLOT_YAW_RATE_TRACKING] = velocity_tracking(TRACK_EXP2, clip(vel[w, 2], L), cmd_wz, p.ratio_min_cmd)
    r_power = float(0.0)  # sum_i |tau_i thetadot_i| over all motors [W]
    for i in range(nm):
        r_power += wp.abs(clip(motor_tau[w, i], L) * clip(motor_qd[w, i], L))
    r[SLOT_POWER] = r_power
    r[SLOT_ALIVE] = p.control_dt
    yy = clip(y[w], L)
    zz = clip(dz[w], L)
    r[SLOT_LATERAL] = yy * yy
    r[SLOT_VERTICAL] = zz * zz
    r[SLOT_ORIENTATION] = wp.abs(clip(euler[w, 0], L)) + wp.abs(clip(euler[w, 1], L)) + wp.abs(clip(euler[w, 2], L))
    r[SLOT_ORIENTATION_SPEED] = wp.abs(cmd) * r[SLOT_ORIENTATION]

    # --- torque near the motor limit: the unclamped PD torque of Eq. (8) against forcerange ---
    r_tau = float(0.0)
    for i in range(nm):
        excess = float(0.0)
        if use_peak != 0:   # the control step's largest |tau_pd| / limit over its physics substeps
            excess = wp.max(clip(peak_ratio[w, i], L) - p.torque_frac, 0.0)
        else:               # the end state's
            g = gainprm[w % gainprm.shape[0], i]
            b = biasprm[w % biasprm.shape[0], i]
            fr = forcerange[w % forcerange.shape[0], i]
            tau_pd = g[0] * clip(ctrl[w, i], L) + b[0] + b[1] * clip(motor_q[w, i], L) + b[2] * clip(motor_qd[w, i], L)
            lim = wp.where(tau_pd >= 0.0, fr[1], -fr[0])
            if lim > 0.0:
                excess = wp.max(clip(wp.abs(tau_pd) / lim, L) - p.torque_frac, 0.0)
        r_tau += excess * excess
    r[SLOT_TORQUE_LIMIT] = r_tau

    # --- foot periodic cycle, Eqs. (10)-(11); right foot phase-shifted by T/2 ---
    phase = tw / p.period
    apex_on = wp.abs(cmd) < p.apex_speed
    r_foot = float(0.0)
    r_liftoff = float(0.0)
    for f in range(2):
        ws = swing_weight(phase + 0.5 * float(f), p.ramp_width)
        if 1.0 - ws >= p.liftoff_stance and not (foot_fn[w, f] > 0.0):
            r_liftoff += 1.0  # a foot without contact in stance (contact: f_N > 0, as foot_contact)
        vxf = clip(foot_vel[w, 3 * f + 0], L)
        vyf = clip(foot_vel[w, 3 * f + 1], L)
        vzf = clip(foot_vel[w, 3 * f + 2], L)
        phi_stance = wp.sqrt(vxf * vxf + vyf * vyf + vzf * vzf)  # sqrt(0) = 0: no NaN
        phi_swing = wp.abs(clip(foot_fn[w, f], L) / robot_weight)
        if apex_on:
            dh = p.apex_height - clip(foot_z[w, f], L)
            phi_swing += p.apex_gain * dh * dh
        r_foot += (1.0 - ws) * phi_stance + ws * phi_swing
    r[SLOT_FOOT_CYCLE] = r_foot
    r[SLOT_STANCE_LIFTOFF] = r_liftoff

    # --- gait symmetry, Algorithm 1: write sample, stats if c >= 3n, then c += 1 ---
    n = p.window
    c = counter[w]
    j = c % n
    for i in range(NUM_LEG_MOTORS):
        ring[w, j, i] = clip(motor_q[w, i], L)
    r_sym = float(0.0)
    straight = wp.abs(cmd_vy) <= p.sym_max_vy and wp.abs(cmd_wz) <= p.sym_max_wz
    if c >= p.sym_start and straight:
        for i in range(NUM_LEG_PAIRS):
            sl = window_stats(ring, w, i, n)
            sr = window_stats(ring, w, i + NUM_LEG_PAIRS, n)
            s = p.mirror_sign[i]  # -1 for hip yaw and hip roll (Sect. 3.4.3)
            dmu = sl[0] - s * sr[0]
            dsig = sl[1] - sr[1]  # sigma is invariant to the sign flip
            r_sym += 2.0 - wp.exp(-p.sym_gain * dmu * dmu) - wp.exp(-p.sym_gain * dsig * dsig)
    c = c + 1
    if c >= p.sym_start + n:
        c = c - n  # stay in [3n, 4n) once active: same c mod n and same branch, never overflows
    counter[w] = c
    r[SLOT_SYMMETRY] = r_sym

    # --- whole-body coordination, Eq. (12) ---
    r_wbc = float(0.0)
    if p.wbc != 0:
        ref = shoulder_reference(tw, cmd, p.period, p.wbc_ramp_periods)
        ref_l = shoulder_sign_left(cmd) * ref
        el = clip(motor_q[w, L_SHOULDER], L) - ref_l
        er = clip(motor_q[w, R_SHOULDER], L) + ref_l
        r_wbc = el * el + er * er
    r[SLOT_WBC] = r_wbc

    # --- action rate and smoothness (Sect. 3.4.5) ---
    r_rate = float(0.0)
    r_smooth = float(0.0)
    for i in range(nm):
        a0 = clip(act[w, i], L)
        a1 = clip(act1[w, i], L)
        a2 = clip(act2[w, i], L)
        d1 = a0 - a1
        d2 = a0 - 2.0 * a1 + a2
        r_rate += d1 * d1
        r_smooth += d2 * d2
    r[SLOT_ACTION_RATE] = r_rate
    r[SLOT_ACTION_SMOOTHNESS] = r_smooth

    # --- weighted terms and their sum, in TERM_NAMES order: total = ((v0 + v1) + v2) + ... ---
    v = p.weights[0] * r[0]
    terms[w, 0] = v
    r_total = v
    for k in range(1, NUM_TERMS):
        v = p.weights[k] * r[k]
        terms[w, k] = v
        r_total += v
    total[w] = r_total


@wp.kernel
def reset_kernel(mask: wp.array(dtype=Any), ring: wp.array3d(dtype=float), counter: wp.array(dtype=wp.int32)):
    """Zero the ring buffer and sample counter of the worlds whose mask entry is nonzero."""
    w = wp.tid()
    if mask[w]:
        counter[w] = 0
        for k in range(ring.shape[1]):
            for i in range(ring.shape[2]):
                ring[w, k, i] = 0.0


for _dt in (wp.bool, wp.int32):
    wp.overload(reset_kernel, {"mask": wp.array(dtype=_dt)})
