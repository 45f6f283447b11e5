"""Device functions shared by the fused reward kernel and the evaluation helpers."""

from __future__ import annotations

import warp as wp

TRACK_EXP2 = wp.constant(0)
TRACK_EXP05 = wp.constant(1)
TRACK_MIN = wp.constant(2)
TRACK_ABSMOD = wp.constant(3)


@wp.func
def velocity_tracking(mode: wp.int32, vx: float, cmd: float, ratio_min_cmd: float) -> float:
    """Unweighted velocity tracking reward (Table 2 and Sect. 3.4.1), e = v_x - v_cmd.

    The ratio functions use v_x / v_cmd, which stays right for backward commands (walking
    backwards at the command gives ratio 1). For |v_cmd| < ratio_min_cmd (stepping in place)
    the ratio is undefined, so they fall back to exp(-2 e^2): bounded, no division.
    """
    e = vx - cmd
    if mode == TRACK_EXP05:
        return wp.exp(-0.5 * e * e)
    if mode == TRACK_EXP2 or wp.abs(cmd) < ratio_min_cmd:
        return wp.exp(-2.0 * e * e)
    ratio = vx / cmd
    if mode == TRACK_MIN:
        return wp.min(ratio, 1.0)
    return 1.0 - wp.abs(ratio - 1.0)  # TRACK_ABSMOD


@wp.func
def swing_weight(phase: float, ramp_width: float) -> float:
    """Fig. 8 swing weight w_swing of the LEFT foot at gait phase ``phase`` = t / T (any real).

    Swing occupies phase [0, 0.5) of each period (the left foot lifts off at t = kT, Sect. 3.4.2),
    stance [0.5, 1). Both switches are linear ramps of width ``ramp_width`` (fraction of T)
    centred on the switch instants, so w_swing = 0.5 exactly at the switches and the swing
    share is 50 %. w_stance = 1 - w_swing (Eq. 11). The right foot uses phase + 0.5.
    """
    u = phase - wp.floor(phase)  # [0, 1)
    if u >= 0.75:
        u = u - 1.0  # [-0.25, 0.75): swing interval [0, 0.5] centred
    # signed distance (in periods) into the swing interval: > 0 in swing, < 0 in stance
    d = wp.min(u, 0.5 - u)
    return wp.clamp(0.5 + d / ramp_width, 0.0, 1.0)


@wp.func
def shoulder_reference(t: float, cmd: float, period: float, ramp_periods: float) -> float:
    """theta_ref of Eq. (12) [rad], before the left/right sign.

    theta_ref = clamp(t / (3T), 0, 1) * min(pi/60 + (3 pi/100) |v_cmd|, pi/15) * cos(2 pi t / T),
    v_cmd in m/s: the amplitude reaches pi/15 exactly at |v_cmd| = 6 km/h = 1.667 m/s (Fig. 10b).
    The lower clamp at 0 only matters for t < 0, which the episode clock never produces.
    """
    ramp = 1.0
    if ramp_periods > 0.0:
        ramp = wp.clamp(t / (ramp_periods * period), 0.0, 1.0)
    amp = wp.min(wp.pi / 60.0 + (3.0 * wp.pi / 100.0) * wp.abs(cmd), wp.pi / 15.0)
    return ramp * amp * wp.cos(2.0 * wp.pi * t / period)


@wp.func
def shoulder_sign_left(cmd: float) -> float:
    """Sign of the left shoulder reference: -theta_ref walking forward (v_cmd >= 0, including
    stepping in place), +theta_ref backwards (Sect. 3.4.4). The right one is the opposite."""
    if cmd >= 0.0:
        return -1.0
    return 1.0
