"""Small Warp geometry helpers used by the environment.

Frames (paper Sect. 2.1): world x forward, y to the robot's left, z up; every body frame is
parallel to the world frame when all joint angles are zero.

Quaternion conventions -- read this before passing a quaternion in:

* MuJoCo (``mjData.qpos``, ``mjData.xquat``) stores quaternions as ``(w, x, y, z)``.
* Warp's ``wp.quat`` is ``(x, y, z, w)`` for its own builtins (``wp.quat_to_matrix`` ...).
* mujoco_warp keeps MuJoCo's ``(w, x, y, z)`` order *inside* ``wp.quat`` values
  (``d.xquat[i, b][0]`` is w), so a ``d.xquat`` element is **not** a Warp-convention quat.

:func:`cardan_xyz_from_quat` takes the Warp ``(x, y, z, w)`` convention; build its argument
from MuJoCo data with :func:`quat_from_wxyz`, or use :func:`cardan_xyz_from_qpos`, which reads
the ``(w, x, y, z)`` floats straight out of ``d.qpos``.

Rotation matrices (``d.geom_xmat``) map local to world coordinates: column k is the k-th local
axis expressed in the world frame.
"""

from __future__ import annotations

import warp as wp

wp.set_module_options({"enable_backward": False})  # never differentiated: no adjoint code, half the compile time

__all__ = [
    "quat_from_wxyz",
    "cardan_xyz_from_quat",
    "cardan_xyz_from_qpos_kernel",
    "cardan_xyz_from_qpos",
    "obb_overlap",
    "leg_overlap_kernel",
    "leg_overlap_geom_size_kernel",
    "leg_overlap",
]

# --------------------------------------------------------------------------------------------
# Cardan angles X1Y2Z3 (paper Sect. 3.2)
# --------------------------------------------------------------------------------------------

# Below this value of cos(beta)^2 (|beta| within ~1e-5 rad of pi/2) alpha and gamma are not
# separable in float32; gamma is set to 0 and the whole remaining rotation goes into alpha.
_GIMBAL_COS2 = wp.constant(1.0e-10)


@wp.func
def quat_from_wxyz(w: float, x: float, y: float, z: float) -> wp.quat:
    """Warp-convention quaternion (x, y, z, w) from MuJoCo-ordered components (w, x, y, z)."""
    return wp.quat(x, y, z, w)


@wp.func
def cardan_xyz_from_quat(q: wp.quat) -> wp.vec3:
    """Cardan angles (alpha, beta, gamma), sequence X1Y2Z3, of a body-to-world rotation.

    ``q`` is in **Warp order (x, y, z, w)**; it need not be normalised (a zero quaternion
    gives zeros). The angles are intrinsic rotations about x, then the new y, then the new z:
    R = Rx(alpha) Ry(beta) Rz(gamma), with alpha, gamma in (-pi, pi], beta in [-pi/2, pi/2].

    beta = atan2(R02, sqrt(R00^2 + R01^2)), equal to asin(R02) but without the asin's loss
    of precision (and NaN risk from |R02| > 1 by rounding) near gimbal lock. Within ~1e-5 rad
    of the lock gamma is set to 0 and alpha carries the remaining rotation; close to it the
    individual alpha, gamma are ill-conditioned in float32 but always reproduce R.
    """
    x = q[0]
    y = q[1]
    z = q[2]
    w = q[3]
    n2 = w * w + x * x + y * y + z * z
    if n2 < 1.0e-30:
        return wp.vec3(0.0, 0.0, 0.0)
    s = 2.0 / n2
    # Only the needed entries of R (row, col), normalising on the fly.
    r00 = 1.0 - s * (y * y + z * z)
    r01 = s * (x * y - w * z)
    r02 = s * (x * z + w * y)
    cb2 = r00 * r00 + r01 * r01
    beta = wp.atan2(wp.clamp(r02, -1.0, 1.0), wp.sqrt(cb2))
    gamma = float(0.0)
    if cb2 >= _GIMBAL_COS2:
        gamma = wp.atan2(-r01, r00)
    # alpha from R Rz(-gamma) = Rx(alpha) Ry(beta), whose column 1 is (0, cos a, sin a):
    # O(1) entries, so alpha stays consistent with gamma (and R is reproduced) even when
    # gamma itself is ill-conditioned near the lock (atan2(-R12, R22) would not be).
    r10 = s * (x * y + w * z)
    r11 = 1.0 - s * (x * x + z * z)
    r20 = s * (x * z - w * y)
    r21 = s * (y * z + w * x)
    sg = wp.sin(gamma)
    cg = wp.cos(gamma)
    alpha = wp.atan2(r20 * sg + r21 * cg, r10 * sg + r11 * cg)
    return wp.vec3(alpha, beta, gamma)


@wp.kernel
def cardan_xyz_from_qpos_kernel(
    qpos: wp.array2d(dtype=float),
    quat_adr: int,
    out: wp.array(dtype=wp.vec3),
):
    """out[w] = Cardan X1Y2Z3 angles of the quaternion qpos[w, quat_adr:quat_adr+4] (w,x,y,z)."""
    i = wp.tid()
    q = quat_from_wxyz(
        qpos[i, quat_adr], qpos[i, quat_adr + 1], qpos[i, quat_adr + 2], qpos[i, quat_adr + 3]
    )
    out[i] = cardan_xyz_from_quat(q)


def cardan_xyz_from_qpos(qpos: wp.array, quat_adr: int, out: wp.array) -> None:
    """Launch :data:`cardan_xyz_from_qpos_kernel` over ``qpos.shape[0]`` worlds.

    ``qpos``: ``wp.array2d(float)`` (nworld, nq), e.g. mujoco_warp ``d.qpos``;
    ``quat_adr``: index of w in qpos (free joint ``jnt_qposadr + 3``);
    ``out``: ``wp.array(wp.vec3)`` (nworld,), written in place (CUDA-graph safe).
    """
    wp.launch(
        cardan_xyz_from_qpos_kernel,
        dim=qpos.shape[0],
        inputs=[qpos, int(quat_adr)],
        outputs=[out],
        device=qpos.device,
    )


# --------------------------------------------------------------------------------------------
# Oriented-bounding-box overlap (paper Sect. 2.4: leg-leg collision by box overlap test)
# --------------------------------------------------------------------------------------------

# Edge-cross-product axes with |a x b|^2 below this (sin(angle) < 1e-3 for unit axes) are
# skipped: their direction is dominated by float32 rounding, and for (near-)parallel edges the
# face normals already decide separation (the skip can only err towards "overlap").
_SAT_CROSS_EPS2 = wp.constant(1.0e-6)


@wp.func
def _obb_radius(R: wp.mat33, h: wp.vec3, axis: wp.vec3) -> float:
    """Half-length of the projection of a box (axes = columns of R, half-extents h) on axis."""
    return (
        h[0] * wp.abs(R[0, 0] * axis[0] + R[1, 0] * axis[1] + R[2, 0] * axis[2])
        + h[1] * wp.abs(R[0, 1] * axis[0] + R[1, 1] * axis[1] + R[2, 1] * axis[2])
        + h[2] * wp.abs(R[0, 2] * axis[0] + R[1, 2] * axis[1] + R[2, 2] * axis[2])
    )


@wp.func
def _separates(
    axis: wp.vec3, t: wp.vec3, R1: wp.mat33, h1: wp.vec3, R2: wp.mat33, h2: wp.vec3
) -> bool:
    """True if ``axis`` (any length) strictly separates the boxes; t = c2 - c1."""
    return wp.abs(wp.dot(t, axis)) > _obb_radius(R1, h1, axis) + _obb_radius(R2, h2, axis)


@wp.func
def obb_overlap(
    c1: wp.vec3, R1: wp.mat33, h1: wp.vec3, c2: wp.vec3, R2: wp.mat33, h2: wp.vec3
) -> bool:
    """Separating-axis test of two oriented boxes (touching counts as overlap).

    ``c``: centre in world frame; ``R``: rotation whose columns are the box axes in the world
    frame (MuJoCo ``geom_xmat``); ``h``: half-extents (MuJoCo box ``geom_size``).
    Tests the 15 candidate axes: 3 face normals of each box and the 9 edge cross products
    (near-degenerate cross products skipped, see ``_SAT_CROSS_EPS2``).
    """
    t = c2 - c1
    for i in range(3):
        a = wp.vec3(R1[0, i], R1[1, i], R1[2, i])
        if _separates(a, t, R1, h1, R2, h2):
            return False
    for j in range(3):
        b = wp.vec3(R2[0, j], R2[1, j], R2[2, j])
        if _separates(b, t, R1, h1, R2, h2):
            return False
    for i in range(3):
        a = wp.vec3(R1[0, i], R1[1, i], R1[2, i])
        for j in range(3):
            b = wp.vec3(R2[0, j], R2[1, j], R2[2, j])
            axis = wp.cross(a, b)
            if wp.dot(axis, axis) > _SAT_CROSS_EPS2 * wp.dot(a, a) * wp.dot(b, b):
                if _separates(axis, t, R1, h1, R2, h2):
                    return False
    return True


@wp.func
def _boxes_overlap(geom_xpos: wp.array2d(dtype=wp.vec3), geom_xmat: wp.array2d(dtype=wp.mat33), w: int,
                   gi: int, hi: wp.vec3, gj: int, hj: wp.vec3) -> int:
    """1 if boxes ``gi`` and ``gj`` of world ``w`` overlap."""
    if obb_overlap(geom_xpos[w, gi], geom_xmat[w, gi], hi, geom_xpos[w, gj], geom_xmat[w, gj], hj):
        return 1
    return 0


@wp.kernel
def leg_overlap_kernel(
    geom_xpos: wp.array2d(dtype=wp.vec3),
    geom_xmat: wp.array2d(dtype=wp.mat33),
    box_geom_ids: wp.array(dtype=wp.int32),
    half_sizes: wp.array(dtype=wp.vec3),
    out_flags: wp.array(dtype=wp.int32),
):
    """out_flags[w] = 1 if a left box overlaps a right box in world w, else 0.

    ``box_geom_ids`` (4,) = [l_foot, l_rod, r_foot, r_rod]; ``half_sizes`` (4,) in that order.
    """
    w = wp.tid()
    flag = int(0)
    for i in range(2):
        for j in range(2, 4):
            flag = flag | _boxes_overlap(geom_xpos, geom_xmat, w, box_geom_ids[i], half_sizes[i],
                                         box_geom_ids[j], half_sizes[j])
    out_flags[w] = flag


@wp.kernel
def leg_overlap_geom_size_kernel(
    geom_xpos: wp.array2d(dtype=wp.vec3),
    geom_xmat: wp.array2d(dtype=wp.mat33),
    box_geom_ids: wp.array(dtype=wp.int32),
    geom_size: wp.array2d(dtype=wp.vec3),
    out_flags: wp.array(dtype=wp.int32),
):
    """As :data:`leg_overlap_kernel`, half-extents read from mujoco_warp ``m.geom_size``.

    ``geom_size`` is (nbatch, ngeom), nbatch 1 or nworld, indexed [w % nbatch, geom id] like
    mujoco_warp's batched model fields.
    """
    w = wp.tid()
    ws = w % geom_size.shape[0]
    flag = int(0)
    for i in range(2):
        gi = box_geom_ids[i]
        for j in range(2, 4):
            gj = box_geom_ids[j]
            flag = flag | _boxes_overlap(geom_xpos, geom_xmat, w, gi, geom_size[ws, gi], gj, geom_size[ws, gj])
    out_flags[w] = flag


def leg_overlap(
    geom_xpos: wp.array,
    geom_xmat: wp.array,
    box_geom_ids: wp.array,
    half_sizes: wp.array,
    out_flags: wp.array,
) -> None:
    """Per-world left/right leg bounding-box collision flag (paper Sect. 2.4), in place.

    ``geom_xpos``: ``wp.array2d(wp.vec3)`` (nworld, ngeom), mujoco_warp ``d.geom_xpos``;
    ``geom_xmat``: ``wp.array2d(wp.mat33)`` (nworld, ngeom), ``d.geom_xmat``;
    ``box_geom_ids``: ``wp.array(wp.int32)`` (4,), geom ids [l_foot, l_rod, r_foot, r_rod]
    of MuJoCo box geoms; the 2x2 left-right pairs are tested;
    ``half_sizes``: either ``wp.array(wp.vec3)`` (4,) half-extents in ``box_geom_ids`` order,
    or ``wp.array2d(wp.vec3)`` (nbatch, ngeom) such as mujoco_warp ``m.geom_size``;
    ``out_flags``: ``wp.array(wp.int32)`` (nworld,), 1 if any left box overlaps any right box.
    No allocation, no host sync: safe inside a CUDA graph capture.
    """
    if box_geom_ids.shape != (4,):
        raise ValueError(f"box_geom_ids must have shape (4,), got {box_geom_ids.shape}")
    if half_sizes.ndim == 1 and half_sizes.shape != (4,):
        raise ValueError(f"1-D half_sizes must have shape (4,), got {half_sizes.shape}")
    kernel = leg_overlap_kernel if half_sizes.ndim == 1 else leg_overlap_geom_size_kernel
    wp.launch(
        kernel,
        dim=geom_xpos.shape[0],
        inputs=[geom_xpos, geom_xmat, box_geom_ids, half_sizes],
        outputs=[out_flags],
        device=geom_xpos.device,
    )
