"""Warp twins of the closed-form linkage kinematics (:mod:`warp_humanoid.robot.kinematics`).

Device-side and differentiable (``wp.Tape``): ``scripts/fit_linkages.py`` fits the linkage
dimensions through them, and tests check them against the NumPy functions.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_humanoid.robot.kinematics import LegKinematics


@wp.func
def wp_knee_motor_angle(q: float, a_pt: wp.vec3, c_pt: wp.vec3, d_pt: wp.vec3) -> float:
    """Eq. (1) from the linkage points (thigh frame, knee axis at the origin); planar in x-z.
    Returns Δα. The signs s_β, s_α follow from the points as in :func:`knee_constants`."""
    l = wp.sqrt(a_pt[0] * a_pt[0] + a_pt[2] * a_pt[2])
    b = wp.sqrt(d_pt[0] * d_pt[0] + d_pt[2] * d_pt[2])
    ac = c_pt - a_pt
    dc = d_pt - c_pt
    a = wp.sqrt(ac[0] * ac[0] + ac[2] * ac[2])
    d = wp.sqrt(dc[0] * dc[0] + dc[2] * dc[2])
    cross_ad = a_pt[2] * d_pt[0] - a_pt[0] * d_pt[2]  # sin(ang(D) - ang(A)) * l * b
    s_beta = wp.sign(cross_ad)
    beta0 = wp.acos(wp.clamp((a_pt[0] * d_pt[0] + a_pt[2] * d_pt[2]) / (l * b), -1.0, 1.0))
    beta = beta0 + s_beta * q
    r = wp.sqrt(b * b + l * l - 2.0 * b * l * wp.cos(beta))
    alpha = wp.acos(wp.clamp((r * r + l * l - b * b) / (2.0 * r * l), -1.0, 1.0)) + wp.acos(
        wp.clamp((r * r + a * a - d * d) / (2.0 * r * a), -1.0, 1.0))
    ad0 = d_pt - a_pt
    r0 = wp.sqrt(ad0[0] * ad0[0] + ad0[2] * ad0[2])
    alpha0 = wp.acos(wp.clamp((r0 * r0 + l * l - b * b) / (2.0 * r0 * l), -1.0, 1.0)) + wp.acos(
        wp.clamp((r0 * r0 + a * a - d * d) / (2.0 * r0 * a), -1.0, 1.0))
    return alpha - alpha0


@wp.func
def wp_ankle_r_nq(theta: float, phi: float, n_pt: wp.vec3, q_pt: wp.vec3) -> wp.vec3:
    """Eqs. (2)-(4): S r_NQ = A_SF F r_UQ - S r_UN, with A_SF = Ry(θ) Rx(φ)."""
    ct = wp.cos(theta)
    st = wp.sin(theta)
    cp = wp.cos(phi)
    sp = wp.sin(phi)
    qy = cp * q_pt[1] - sp * q_pt[2]
    qz = sp * q_pt[1] + cp * q_pt[2]
    return wp.vec3(ct * q_pt[0] + st * qz - n_pt[0], qy - n_pt[1], -st * q_pt[0] + ct * qz - n_pt[2])


@wp.func
def wp_ankle_cos_npq(theta: float, phi: float, n_pt: wp.vec3, q_pt: wp.vec3, l_np: float, l_pq: float) -> float:
    """The acos argument of Eq. (6) (Eq. 5 lengths): cosine of the angle between NP and NQ in
    the x-z plane. |value| -> 1 is a dead point of the linkage (crank and rod aligned)."""
    r = wp_ankle_r_nq(theta, phi, n_pt, q_pt)
    b = wp.sqrt(r[0] * r[0] + r[2] * r[2])
    c2 = wp.max(l_pq * l_pq - r[1] * r[1], 0.0)
    return (l_np * l_np + b * b - c2) / (2.0 * l_np * b)


@wp.func
def wp_ankle_alpha(theta: float, phi: float, n_pt: wp.vec3, q_pt: wp.vec3, l_np: float, l_pq: float) -> float:
    """Eqs. (2)-(6): absolute crank angle α (see :func:`_ankle_alpha`)."""
    r = wp_ankle_r_nq(theta, phi, n_pt, q_pt)
    cos_arg = wp_ankle_cos_npq(theta, phi, n_pt, q_pt, l_np, l_pq)
    return wp.atan2(-r[0], -r[2]) + wp.acos(wp.clamp(cos_arg, -1.0, 1.0))


@wp.func
def wp_ankle_motor_angle(theta: float, phi: float, n_pt: wp.vec3, p_pt: wp.vec3, q_pt: wp.vec3) -> float:
    """Nominal crank angle Δα of one ankle rod (Eqs. 2-6) from the rod's points."""
    l_np = wp.length(p_pt - n_pt)
    l_pq = wp.length(q_pt - p_pt)
    return wp_ankle_alpha(theta, phi, n_pt, q_pt, l_np, l_pq) - wp_ankle_alpha(0.0, 0.0, n_pt, q_pt, l_np, l_pq)


@wp.kernel
def leg_inverse_kernel(joint: wp.array2d(dtype=float), knee_pts: wp.array(dtype=wp.vec3),
                       upper_pts: wp.array(dtype=wp.vec3), lower_pts: wp.array(dtype=wp.vec3),
                       motor: wp.array2d(dtype=float)):
    """Batched IK: joint (N, 3) -> motor (N, 3); ``*_pts`` are the 3 points of each linkage."""
    i = wp.tid()
    motor[i, 0] = wp_knee_motor_angle(joint[i, 0], knee_pts[0], knee_pts[1], knee_pts[2])
    motor[i, 1] = wp_ankle_motor_angle(joint[i, 1], joint[i, 2], upper_pts[0], upper_pts[1], upper_pts[2])
    motor[i, 2] = wp_ankle_motor_angle(joint[i, 1], joint[i, 2], lower_pts[0], lower_pts[1], lower_pts[2])


def linkage_point_arrays(leg: LegKinematics, device=None):
    """The three linkage point triples of a leg as ``wp.vec3`` arrays (for :data:`leg_inverse_kernel`)."""
    k = leg.knee
    mk = lambda pts: wp.array(np.asarray(pts, dtype=np.float32), dtype=wp.vec3, device=device)
    return (mk([k.a_point, k.c_point, k.d_point]),
            mk([leg.upper.n_point, leg.upper.p_point, leg.upper.q_point]),
            mk([leg.lower.n_point, leg.lower.p_point, leg.lower.q_point]))


def inverse_warp(leg: LegKinematics, joint: np.ndarray, device="cpu") -> np.ndarray:
    """Run :data:`leg_inverse_kernel` on a (N, 3) batch (float32) and return the motor angles."""
    j = wp.array(np.asarray(joint, dtype=np.float32), dtype=float, device=device)
    out = wp.zeros(j.shape, dtype=float, device=device)
    wp.launch(leg_inverse_kernel, dim=j.shape[0], inputs=[j, *linkage_point_arrays(leg, device), out], device=device)
    return out.numpy()
