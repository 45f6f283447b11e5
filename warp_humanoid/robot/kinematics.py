"""Closed-form kinematics of the knee and ankle linkages (paper Sect. 2.3).

* Inverse kinematics (joint -> motor): the knee crank angle from the knee pitch angle (Eq. 1) and
  the ankle upper/lower crank angles from ankle pitch θ and roll φ (Eqs. 2-6). Angles are nominal,
  relative to the all-zero configuration (Δα = α - α0), which is also the MJCF's zero pose, so a
  motor joint's ``qpos`` *is* its Δα.
* Forward kinematics (motor -> joint): Newton-Raphson on the same equations (as Ref. [6] does).
* The transmission Jacobian J = d(motor)/d(joint), from implicit differentiation of the rod-length
  constraints |P - Q| = l_PQ and |C - D| = l_CD. By virtual work, joint torques are J^T τ_motor.

Joint vector per leg: (knee_pitch, ankle_pitch, ankle_roll); motor vector: (knee_motor,
ankle_upper_motor, ankle_lower_motor). NumPy functions broadcast over leading dimensions; the
``wp.func`` twins (used on device and, being differentiable, by ``scripts/fit_linkages.py``) compute
the same formulas (:mod:`warp_humanoid.robot.kinematics_warp`). This module needs only NumPy, so a
robot controller can import it without Warp or torch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from warp_humanoid.robot.spec import AnkleRod, KneeLinkage, RobotSpec, default_spec, mirror_y

_Y = np.array([0.0, 1.0, 0.0])
_X = np.array([1.0, 0.0, 0.0])


def _planar_angle(v) -> np.ndarray:
    """Angle of a vector in the x-z plane, measured from +z towards +x: a rotation by q about +y
    adds q to it."""
    v = np.asarray(v, dtype=float)
    return np.arctan2(v[..., 0], v[..., 2])


def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def rot_y(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    c, s = np.cos(t), np.sin(t)
    z, o = np.zeros_like(t), np.ones_like(t)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_x(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    c, s = np.cos(t), np.sin(t)
    z, o = np.zeros_like(t), np.ones_like(t)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


# --------------------------------------------------------------------------------------------
# Knee: planar four-bar (Fig. 3, Eq. 1)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class KneeConstants:
    """Constant lengths and angles of Eq. (1), derived from the linkage points.

    ``l = |AB|``, ``b = |BD|``, ``a = |AC|``, ``d = |CD|``; β0 and α0 are the interior angles ABD
    and BAC at zero knee angle. ``s_beta`` = dβ/dq_knee (±1: whether flexion opens or closes ABD),
    ``s_alpha`` = sign such that the knee-motor hinge axis is ``s_alpha * y`` and its angle is
    Δα = α - α0.
    """

    l: float
    b: float
    a: float
    d: float
    beta0: float
    alpha0: float
    s_beta: float
    s_alpha: float
    a_point: np.ndarray
    c_point: np.ndarray
    d_point: np.ndarray


def knee_constants(knee: KneeLinkage) -> KneeConstants:
    A = np.array([knee.a_point[0], knee.y, knee.a_point[1]])
    C = np.array([knee.c_point[0], knee.y, knee.c_point[1]])
    D = np.array([knee.d_point[0], knee.y, knee.d_point[1]])
    B = np.array([0.0, knee.y, 0.0])
    l, b, a, d = (float(np.linalg.norm(v)) for v in (A - B, D - B, C - A, D - C))
    delta0 = _wrap(_planar_angle(D - B) - _planar_angle(A - B))
    eps0 = _wrap(_planar_angle(C - A) - _planar_angle(B - A))
    bad0 = _wrap(_planar_angle(D - A) - _planar_angle(B - A))
    # Eq. (1) adds the angles BAD and DAC: C must lie beyond D as seen from AB (assembly mode).
    if not (np.sign(bad0) == np.sign(eps0) and abs(eps0) > abs(bad0)):
        raise ValueError("knee linkage is not in the assembly mode of Eq. (1) (C beyond D from AB)")
    return KneeConstants(l, b, a, d, float(abs(delta0)), float(abs(eps0)), float(np.sign(delta0)),
                         float(np.sign(eps0)), A, C, D)


def _knee_alpha(beta, k: KneeConstants):
    r = np.sqrt(k.b**2 + k.l**2 - 2.0 * k.b * k.l * np.cos(beta))
    return (np.arccos(np.clip((r**2 + k.l**2 - k.b**2) / (2.0 * r * k.l), -1.0, 1.0))
            + np.arccos(np.clip((r**2 + k.a**2 - k.d**2) / (2.0 * r * k.a), -1.0, 1.0)))


def knee_motor_angle(q_knee, k: KneeConstants):
    """Eq. (1): nominal knee crank angle Δα [rad] from the knee pitch angle Δβ = q_knee [rad]."""
    return _knee_alpha(k.beta0 + k.s_beta * np.asarray(q_knee, dtype=float), k) - k.alpha0


def knee_jacobian(q_knee, k: KneeConstants):
    """dΔα/dΔβ by implicit differentiation of |C(Δα) - D(Δβ)| = d."""
    q = np.asarray(q_knee, dtype=float)
    m = knee_motor_angle(q, k)
    D = np.einsum("...ij,j->...i", rot_y(q), k.d_point)
    C = k.a_point + np.einsum("...ij,j->...i", rot_y(k.s_alpha * m), k.c_point - k.a_point)
    dD = np.cross(_Y, D)
    dC = k.s_alpha * np.cross(_Y, C - k.a_point)
    return np.sum((C - D) * dD, -1) / np.sum((C - D) * dC, -1)


# --------------------------------------------------------------------------------------------
# Ankle: two spatial four-bars (Figs. 4-5, Eqs. 2-6)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RodConstants:
    """Constants of Eqs. (3)-(6) for one rod: S r_UN, F r_UQ, l_NP, l_PQ and α0."""

    n_point: np.ndarray
    p_point: np.ndarray
    q_point: np.ndarray
    l_np: float
    l_pq: float
    alpha0: float


def _ankle_alpha(theta, phi, n, q, l_np, l_pq):
    """Eqs. (2)-(6): absolute crank angle α, measured from -z_S towards -x_S (so a rotation by
    +α about +y takes the crank from pointing down to its position). atan2(-x̄, -z̄) equals the
    paper's atan(x̄/z̄) for z̄ < 0 and stays defined elsewhere."""
    A_sf = rot_y(theta) @ rot_x(phi)                              # Eq. (2)
    r = np.einsum("...ij,j->...i", A_sf, q) - n                   # Eq. (3), S r_NQ
    x, y, z = r[..., 0], r[..., 1], r[..., 2]                     # Eq. (4)
    b = np.sqrt(x * x + z * z)                                    # Eq. (5)
    c = np.sqrt(np.maximum(l_pq**2 - y * y, 0.0))
    cos_arg = (l_np**2 + b * b - c * c) / (2.0 * l_np * b)
    return np.arctan2(-x, -z) + np.arccos(np.clip(cos_arg, -1.0, 1.0))  # Eq. (6)


def rod_constants(rod: AnkleRod, side: str = "r") -> RodConstants:
    n, p, q = (np.array(v, dtype=float) for v in (rod.n_point, rod.p_point, rod.q_point))
    if side == "l":
        n, p, q = mirror_y(n), mirror_y(p), mirror_y(q)
    if abs(p[1] - n[1]) > 1e-12:
        raise ValueError("ankle crank must rotate in an x-z plane: P and N need the same y")
    l_np, l_pq = float(np.linalg.norm(p - n)), float(np.linalg.norm(q - p))
    alpha0 = float(_ankle_alpha(0.0, 0.0, n, q, l_np, l_pq))
    p_check = n + rot_y(alpha0) @ np.array([0.0, 0.0, -l_np])
    if np.linalg.norm(p_check - p) > 1e-9:
        raise ValueError("ankle rod is not in the assembly mode of Eq. (6) (P on the '+acos' side)")
    return RodConstants(n, p, q, l_np, l_pq, alpha0)


def ankle_motor_angle(theta, phi, rc: RodConstants):
    """Nominal crank angle Δα = α - α0 [rad] of one ankle rod from ankle pitch θ and roll φ [rad]."""
    return _ankle_alpha(theta, phi, rc.n_point, rc.q_point, rc.l_np, rc.l_pq) - rc.alpha0


def ankle_rod_jacobian(theta, phi, rc: RodConstants):
    """(dΔα/dθ, dΔα/dφ) of one rod, from implicit differentiation of |P(Δα) - Q(θ, φ)| = l_PQ."""
    theta, phi = np.broadcast_arrays(np.asarray(theta, float), np.asarray(phi, float))
    m = ankle_motor_angle(theta, phi, rc)
    P = rc.n_point + np.einsum("...ij,j->...i", rot_y(m), rc.p_point - rc.n_point)
    Qf = np.einsum("...ij,j->...i", rot_x(phi), rc.q_point)
    Q = np.einsum("...ij,...j->...i", rot_y(theta), Qf)
    dQ_dth = np.cross(_Y, Q)
    dQ_dph = np.einsum("...ij,...j->...i", rot_y(theta), np.cross(_X, Qf))
    denom = np.sum((P - Q) * np.cross(_Y, P - rc.n_point), -1)
    return np.sum((P - Q) * dQ_dth, -1) / denom, np.sum((P - Q) * dQ_dph, -1) / denom


# --------------------------------------------------------------------------------------------
# One leg
# --------------------------------------------------------------------------------------------


class LegKinematics:
    """IK, FK and transmission Jacobian of one leg's three linkage loops.

    ``joint`` arrays have last dimension 3: (knee_pitch, ankle_pitch, ankle_roll);
    ``motor`` arrays: (knee_motor, ankle_upper_motor, ankle_lower_motor). Radians.
    """

    def __init__(self, spec: RobotSpec | None = None, side: str = "r"):
        if side not in ("l", "r"):
            raise ValueError(f"side must be 'l' or 'r', got {side!r}")
        self.spec = spec or default_spec()
        self.side = side
        self.knee = knee_constants(self.spec.linkage.knee)
        self.upper = rod_constants(self.spec.linkage.ankle_upper, side)
        self.lower = rod_constants(self.spec.linkage.ankle_lower, side)

    def inverse(self, joint) -> np.ndarray:
        """Motor angles from joint angles (Eqs. 1-6)."""
        j = np.asarray(joint, dtype=float)
        return np.stack([knee_motor_angle(j[..., 0], self.knee),
                         ankle_motor_angle(j[..., 1], j[..., 2], self.upper),
                         ankle_motor_angle(j[..., 1], j[..., 2], self.lower)], -1)

    def jacobian(self, joint) -> np.ndarray:
        """J = d(motor)/d(joint), shape (..., 3, 3); joint torques are J^T τ_motor."""
        j = np.asarray(joint, dtype=float)
        out = np.zeros(j.shape[:-1] + (3, 3))
        out[..., 0, 0] = knee_jacobian(j[..., 0], self.knee)
        out[..., 1, 1], out[..., 1, 2] = ankle_rod_jacobian(j[..., 1], j[..., 2], self.upper)
        out[..., 2, 1], out[..., 2, 2] = ankle_rod_jacobian(j[..., 1], j[..., 2], self.lower)
        return out

    def forward(self, motor, tol: float = 1e-12, max_iter: int = 50) -> np.ndarray:
        """Joint angles from motor angles by Newton-Raphson on the IK equations, started from the
        zero pose. Raises if a motor vector is outside the linkage's reachable set."""
        m = np.asarray(motor, dtype=float)
        J0 = self.jacobian(np.zeros(3))
        j = np.einsum("ij,...j->...i", np.linalg.inv(J0), m)  # linearised guess about the zero pose
        for _ in range(max_iter):
            r = self.inverse(j) - m
            if np.all(np.abs(r) < tol):
                return j
            J = self.jacobian(j)
            step = np.empty_like(j)
            step[..., 0] = r[..., 0] / J[..., 0, 0]
            step[..., 1:] = np.linalg.solve(J[..., 1:, 1:], r[..., 1:, None])[..., 0]
            j -= np.clip(step, -0.2, 0.2)  # damped: the linkages are strongly nonlinear near the limits
        bad = ~np.all(np.abs(self.inverse(j) - m) < 1e-9, axis=-1)
        if np.any(bad):
            raise ValueError(f"forward kinematics did not converge for {int(np.sum(bad))} motor vector(s); "
                             "they are probably outside the reachable range of the linkages")
        return j

    def motor_limits(self, grid: int = 41) -> dict[str, tuple[float, float]]:
        """Motor ranges swept by the joint-limit box (knee: its range; ankle: pitch x roll grid
        including the corners). These are the θ^L, θ^H of the action scaling, Eq. (7)."""
        s = self.spec
        kl = s.joint_limits(self.side, "knee_pitch")
        k = knee_motor_angle(np.linspace(kl.lower, kl.upper, grid), self.knee)
        pl, rl = s.joint_limits(self.side, "ankle_pitch"), s.joint_limits(self.side, "ankle_roll")
        th, ph = np.meshgrid(np.linspace(pl.lower, pl.upper, grid), np.linspace(rl.lower, rl.upper, grid))
        u, lo = ankle_motor_angle(th, ph, self.upper), ankle_motor_angle(th, ph, self.lower)
        return {"knee_motor": (float(k.min()), float(k.max())),
                "ankle_upper_motor": (float(u.min()), float(u.max())),
                "ankle_lower_motor": (float(lo.min()), float(lo.max()))}

    def initial_joint(self) -> np.ndarray:
        s = self.spec
        return np.array([s.init_knee_pitch, s.init_ankle_pitch, 0.0])


def kinematics_table(spec: RobotSpec | None = None, side: str = "r") -> dict[str, dict[str, float]]:
    """Our Table 4: initial values and limits of the knee and ankle joint and motor angles."""
    leg = LegKinematics(spec, side)
    s = leg.spec
    init_m = leg.inverse(leg.initial_joint())
    lim = leg.motor_limits()
    table = {}
    for name, init in (("knee_pitch", s.init_knee_pitch), ("ankle_pitch", s.init_ankle_pitch), ("ankle_roll", 0.0)):
        l = s.joint_limits(side, name)
        table[name] = {"initial": float(init), "lower": l.lower, "upper": l.upper}
    for i, name in enumerate(("knee_motor", "ankle_upper_motor", "ankle_lower_motor")):
        table[name] = {"initial": float(init_m[i]), "lower": lim[name][0], "upper": lim[name][1]}
    order = ("knee_pitch", "knee_motor", "ankle_pitch", "ankle_roll", "ankle_upper_motor", "ankle_lower_motor")
    return {k: table[k] for k in order}
