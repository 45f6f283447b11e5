"""Tests of warp_humanoid.robot.geometry on the Warp CPU device against independent NumPy/MuJoCo references."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import warp as wp

from warp_humanoid.robot import geometry as geo

DEVICE = "cpu"


# --------------------------------------------------------------------------------------------
# References (float64 NumPy / MuJoCo C), written independently of the kernels
# --------------------------------------------------------------------------------------------


def rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def cardan_matrix(a: float, b: float, g: float) -> np.ndarray:
    """X1Y2Z3: intrinsic x, then new y, then new z."""
    return rx(a) @ ry(b) @ rz(g)


def mat2quat_wxyz(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return q


def quat2mat(q_wxyz: np.ndarray) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q_wxyz, dtype=np.float64))
    return m.reshape(3, 3)


def wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def np_sat_margin(c1, R1, h1, c2, R2, h2, faces_only: bool = False) -> np.ndarray:
    """Largest separation |t.L| - r1 - r2 over the 15 SAT axes, batched over pairs (M, ...).

    > 0: separated (by that much along the best axis); <= 0: overlapping / touching.
    """
    c1, R1, h1, c2, R2, h2 = (np.asarray(x, dtype=np.float64) for x in (c1, R1, h1, c2, R2, h2))
    axes = [R1[:, :, i] for i in range(3)] + [R2[:, :, j] for j in range(3)]
    if not faces_only:
        axes += [np.cross(R1[:, :, i], R2[:, :, j]) for i in range(3) for j in range(3)]
    L = np.stack(axes, axis=1)  # (M, K, 3)
    n = np.linalg.norm(L, axis=-1)
    valid = n > 1e-9
    L = L / np.where(valid, n, 1.0)[..., None]
    t = c2 - c1
    d = np.abs(np.einsum("ma,mka->mk", t, L))
    r1 = np.einsum("mkc,mc->mk", np.abs(np.einsum("mac,mka->mkc", R1, L)), h1)
    r2 = np.einsum("mkc,mc->mk", np.abs(np.einsum("mac,mka->mkc", R2, L)), h2)
    return np.where(valid, d - r1 - r2, -np.inf).max(axis=1)


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.stack([quat2mat(qi) for qi in q])


# --------------------------------------------------------------------------------------------
# Test kernels
# --------------------------------------------------------------------------------------------


@wp.kernel
def _cardan_from_warp_quat_kernel(q: wp.array(dtype=wp.quat), out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    out[i] = geo.cardan_xyz_from_quat(q[i])


@wp.kernel
def _quat_from_wxyz_to_matrix_kernel(q: wp.array(dtype=wp.vec4), out: wp.array(dtype=wp.mat33)):
    i = wp.tid()
    v = q[i]
    out[i] = wp.quat_to_matrix(geo.quat_from_wxyz(v[0], v[1], v[2], v[3]))


@wp.kernel
def _obb_pairs_kernel(
    c1: wp.array(dtype=wp.vec3),
    R1: wp.array(dtype=wp.mat33),
    h1: wp.array(dtype=wp.vec3),
    c2: wp.array(dtype=wp.vec3),
    R2: wp.array(dtype=wp.mat33),
    h2: wp.array(dtype=wp.vec3),
    out: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    out[i] = wp.where(geo.obb_overlap(c1[i], R1[i], h1[i], c2[i], R2[i], h2[i]), 1, 0)


def cardan_via_qpos(quats_wxyz: np.ndarray) -> np.ndarray:
    """Runs the public qpos kernel on a fake free-joint qpos (pos, quat wxyz, 2 joint slots)."""
    n = len(quats_wxyz)
    qpos = np.zeros((n, 9), dtype=np.float32)
    qpos[:, :3] = 0.3  # pelvis position, must be ignored
    qpos[:, 3:7] = quats_wxyz
    qpos[:, 7:] = 7.0
    qpos_wp = wp.array(qpos, dtype=float, device=DEVICE)
    out = wp.zeros(n, dtype=wp.vec3, device=DEVICE)
    geo.cardan_xyz_from_qpos(qpos_wp, 3, out)
    return out.numpy().astype(np.float64)


def obb_pairs(c1, R1, h1, c2, R2, h2) -> np.ndarray:
    arrs = [
        wp.array(np.asarray(x, dtype=np.float32), dtype=dt, device=DEVICE)
        for x, dt in zip(
            (c1, R1, h1, c2, R2, h2), (wp.vec3, wp.mat33, wp.vec3, wp.vec3, wp.mat33, wp.vec3)
        )
    ]
    out = wp.zeros(len(c1), dtype=wp.int32, device=DEVICE)
    wp.launch(_obb_pairs_kernel, dim=len(c1), inputs=arrs, outputs=[out], device=DEVICE)
    return out.numpy()


def one_pair(c1, R1, h1, c2, R2, h2) -> tuple[int, float]:
    """(kernel flag, reference margin) for a single pair."""
    args = [np.asarray(x, dtype=np.float64)[None] for x in (c1, R1, h1, c2, R2, h2)]
    return int(obb_pairs(*args)[0]), float(np_sat_margin(*args)[0])


# --------------------------------------------------------------------------------------------
# Cardan angles
# --------------------------------------------------------------------------------------------


def test_cardan_random_angles_match_numpy_construction():
    rng = np.random.default_rng(0)
    n = 2000
    ang = np.stack(
        [
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-np.pi / 2 + 0.1, np.pi / 2 - 0.1, n),
            rng.uniform(-np.pi, np.pi, n),
        ],
        axis=1,
    )
    quats = np.stack([mat2quat_wxyz(cardan_matrix(*a)) for a in ang])
    # Flip half the quaternions' sign (same rotation) and scale some (not unit).
    quats[::2] *= -1.0
    quats[1::4] *= 1.7

    got = cardan_via_qpos(quats)
    assert np.all(np.isfinite(got))
    err = np.abs(wrap(got - ang))
    assert err.max() < 1e-5, err.max()

    # Same through the Warp-convention (x, y, z, w) entry point.
    q_xyzw = np.ascontiguousarray(quats[:, [1, 2, 3, 0]], dtype=np.float32)
    out = wp.zeros(n, dtype=wp.vec3, device=DEVICE)
    wp.launch(
        _cardan_from_warp_quat_kernel,
        dim=n,
        inputs=[wp.array(q_xyzw, dtype=wp.quat, device=DEVICE)],
        outputs=[out],
        device=DEVICE,
    )
    assert np.abs(wrap(out.numpy() - ang)).max() < 1e-5


def test_quat_from_wxyz_agrees_with_warp_convention():
    """wp.quat_to_matrix(quat_from_wxyz(MuJoCo quat)) must be MuJoCo's rotation matrix."""
    rng = np.random.default_rng(1)
    R = random_rotations(rng, 50)
    q = np.stack([mat2quat_wxyz(r) for r in R]).astype(np.float32)
    out = wp.zeros(50, dtype=wp.mat33, device=DEVICE)
    wp.launch(
        _quat_from_wxyz_to_matrix_kernel,
        dim=50,
        inputs=[wp.array(q, dtype=wp.vec4, device=DEVICE)],
        outputs=[out],
        device=DEVICE,
    )
    np.testing.assert_allclose(out.numpy(), R, atol=1e-5)


@pytest.mark.parametrize(
    "angles",
    [
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.7),  # yaw only
        (0.0, 0.0, -2.9),
        (0.4, 0.0, 0.0),  # roll only
        (0.0, -0.6, 0.0),  # pitch only
        (0.0, 1.2, 0.0),
        (np.pi / 4 + 0.01, 0.0, 0.0),  # just past the paper's termination threshold
    ],
)
def test_cardan_single_axis_rotations(angles):
    a, b, g = angles
    # Quaternions built by hand from axis-angle, independent of the matrix path.
    q = np.array([1.0, 0.0, 0.0, 0.0])
    for axis, ang in ((0, a), (1, b), (2, g)):
        qa = np.zeros(4)
        qa[0] = np.cos(ang / 2)
        qa[1 + axis] = np.sin(ang / 2)
        res = np.zeros(4)
        mujoco.mju_mulQuat(res, q, qa)  # intrinsic: right-multiply
        q = res
    got = cardan_via_qpos(q[None])[0]
    np.testing.assert_allclose(got, angles, atol=1e-6)


def test_cardan_yaw_only_is_pure_gamma():
    g = np.linspace(-3.1, 3.1, 63)
    q = np.stack([np.cos(g / 2), 0 * g, 0 * g, np.sin(g / 2)], axis=1)
    got = cardan_via_qpos(q)
    np.testing.assert_allclose(got[:, :2], 0.0, atol=1e-6)
    np.testing.assert_allclose(got[:, 2], g, atol=1e-6)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_cardan_gimbal_lock_is_finite_and_consistent(sign):
    rng = np.random.default_rng(2)
    cases = []
    for _ in range(20):
        a, g = rng.uniform(-np.pi, np.pi, 2)
        for db in (0.0, 1e-7, 1e-5, 1e-3):
            cases.append((a, sign * (np.pi / 2 - db), g))
    ang = np.array(cases)
    R = np.stack([cardan_matrix(*c) for c in ang])
    got = cardan_via_qpos(np.stack([mat2quat_wxyz(r) for r in R]))
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got[:, 1], ang[:, 1], atol=2e-4)
    # Angles are not unique at the lock; the rotation they describe must be.
    R_back = np.stack([cardan_matrix(*c) for c in got])
    np.testing.assert_allclose(R_back, R, atol=1e-4)


def test_cardan_zero_quaternion_gives_zeros():
    got = cardan_via_qpos(np.zeros((1, 4)))
    np.testing.assert_array_equal(got, 0.0)


# --------------------------------------------------------------------------------------------
# OBB separating-axis test
# --------------------------------------------------------------------------------------------


def test_obb_random_pairs_match_numpy_sat():
    rng = np.random.default_rng(3)
    m = 2000
    R1, R2 = random_rotations(rng, m), random_rotations(rng, m)
    h1 = rng.uniform(0.02, 0.3, (m, 3))
    h2 = rng.uniform(0.02, 0.3, (m, 3))
    c1 = rng.uniform(-1.0, 1.0, (m, 3))
    u = rng.normal(size=(m, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    # Distance up to 1.3x the sum of circumscribed radii (overlap impossible beyond 1x).
    dist = rng.uniform(0.0, 1.3, (m, 1)) * (np.linalg.norm(h1, axis=1) + np.linalg.norm(h2, axis=1))[:, None]
    c2 = c1 + u * dist

    margin = np_sat_margin(c1, R1, h1, c2, R2, h2)
    ref = (margin <= 0.0).astype(np.int32)
    got = obb_pairs(c1, R1, h1, c2, R2, h2)

    keep = np.abs(margin) > 1e-5
    assert keep.sum() > 0.99 * m
    frac = ref[keep].mean()
    assert 0.3 < frac < 0.7, frac  # the sample exercises both outcomes
    # Pairs separated only by an edge-edge axis must be present too.
    face_margin = np_sat_margin(c1, R1, h1, c2, R2, h2, faces_only=True)
    assert np.sum(keep & (margin > 0) & (face_margin <= 0)) > 20
    bad = np.flatnonzero(keep & (got != ref))
    assert bad.size == 0, (bad[:10], margin[bad[:10]])
    # the C MuJoCo side's twin (deploy/sim2sim.py, the leg-overlap check of its rollouts) agrees too
    from warp_humanoid.deploy.sim2sim import obb_overlap

    twin = np.array([obb_overlap(c1[i], R1[i], h1[i], c2[i], R2[i], h2[i]) for i in range(m)], dtype=np.int32)
    bad = np.flatnonzero(keep & (twin != ref))
    assert bad.size == 0, (bad[:10], margin[bad[:10]])


def test_obb_identical_and_far_apart():
    R = random_rotations(np.random.default_rng(4), 1)[0]
    h = np.array([0.1, 0.2, 0.3])
    c = np.array([0.5, -0.2, 0.9])
    assert one_pair(c, R, h, c, R, h)[0] == 1
    assert one_pair(c, R, h, c + [2.0, 0.0, 0.0], R, h)[0] == 0
    # Small box fully inside a big one.
    assert one_pair(c, R, h, c + 0.01, R @ rz(0.3), 0.1 * h)[0] == 1
    # Face-to-face touching counts as overlap (exact in float32 for axis-aligned boxes).
    assert one_pair(np.zeros(3), np.eye(3), [0.5] * 3, [1.0, 0, 0], np.eye(3), [0.5] * 3)[0] == 1


@pytest.mark.parametrize(
    "rot1, crit",
    [
        (np.eye(3), 0.5 + np.sqrt(0.5)),  # face against a 45-degree edge
        (rz(np.pi / 4), np.sqrt(2.0)),  # edge against edge, both rotated
    ],
)
def test_obb_unit_cubes_rotated_45_about_z(rot1, crit):
    h = np.full(3, 0.5)
    R2 = rz(np.pi / 4)
    for dx, expect in ((-1e-3, 1), (1e-3, 0)):
        c2 = np.array([crit + dx, 0.0, 0.0])
        flag, margin = one_pair(np.zeros(3), rot1, h, c2, R2, h)
        assert (margin > 0) == (expect == 0)  # the reference agrees with geometry
        assert flag == expect, (dx, margin)


def test_obb_edge_edge_only_cross_axis_separates():
    # A: cube turned 45 deg about z -> vertical edge at x = +sqrt(2)/2.
    # B: cube turned 45 deg about y -> edge along y at x = d - sqrt(2)/2.
    # Along x (= z_A x y_B) they separate for d > sqrt(2); all face axes need d > 1.914.
    h = np.full(3, 0.5)
    RA, RB = rz(np.pi / 4), ry(np.pi / 4)
    for d, expect in ((1.5, 0), (1.8, 0), (1.40, 1)):
        args = (np.zeros(3), RA, h, np.array([d, 0.0, 0.0]), RB, h)
        batch = [np.asarray(x, dtype=np.float64)[None] for x in args]
        assert np_sat_margin(*batch, faces_only=True)[0] <= 0.0  # faces alone say "overlap"
        assert one_pair(*args)[0] == expect, d


def test_obb_parallel_edges_are_robust():
    """Equal or nearly equal orientations make some cross products ~0; results must hold."""
    rng = np.random.default_rng(5)
    m = 500
    R1 = random_rotations(rng, m)
    tiny = np.stack([rx(e1) @ ry(e2) for e1, e2 in rng.uniform(-1e-5, 1e-5, (m, 2))])
    R2 = np.where(np.arange(m)[:, None, None] % 2 == 0, R1, R1 @ tiny)
    h1 = rng.uniform(0.05, 0.3, (m, 3))
    h2 = rng.uniform(0.05, 0.3, (m, 3))
    c1 = np.zeros((m, 3))
    # Offset along a random face normal of box 1 by the touching distance +- 0.01.
    k = rng.integers(0, 3, m)
    n = R1[np.arange(m), :, k]
    reach = h1[np.arange(m), k] + np.abs(np.einsum("ma,mac->mc", n, R2) * h2).sum(axis=1)
    sgn = rng.choice([-1.0, 1.0], m)
    c2 = c1 + n * (reach + sgn * 0.01)[:, None]
    margin = np_sat_margin(c1, R1, h1, c2, R2, h2)
    got = obb_pairs(c1, R1, h1, c2, R2, h2)
    np.testing.assert_array_equal(got, (sgn < 0).astype(np.int32))
    np.testing.assert_array_equal(got, (margin <= 0).astype(np.int32))


# --------------------------------------------------------------------------------------------
# Batched leg overlap kernel reading mujoco_warp-style geom arrays
# --------------------------------------------------------------------------------------------

NGEOM = 7
IDS = np.array([5, 1, 3, 6], dtype=np.int32)  # [l_foot, l_rod, r_foot, r_rod]


def _random_worlds(rng: np.random.Generator, n: int):
    xpos = rng.uniform(-0.25, 0.25, (n, NGEOM, 3))
    xmat = random_rotations(rng, n * NGEOM).reshape(n, NGEOM, 3, 3)
    size = rng.uniform(0.03, 0.15, (n, NGEOM, 3))
    return xpos, xmat, size


def _reference_flags(xpos, xmat, size_per_world) -> tuple[np.ndarray, np.ndarray]:
    """(flags, min |margin| over the 4 left-right pairs) per world."""
    flags = np.zeros(len(xpos), dtype=np.int32)
    closest = np.full(len(xpos), np.inf)
    for i in IDS[:2]:
        for j in IDS[2:]:
            mg = np_sat_margin(
                xpos[:, i], xmat[:, i], size_per_world[:, i], xpos[:, j], xmat[:, j], size_per_world[:, j]
            )
            flags |= (mg <= 0).astype(np.int32)
            closest = np.minimum(closest, np.abs(mg))
    return flags, closest


def _run_leg_overlap(xpos, xmat, half_sizes_np, ndim: int) -> np.ndarray:
    n = len(xpos)
    xpos_wp = wp.array(xpos.astype(np.float32), dtype=wp.vec3, device=DEVICE)
    xmat_wp = wp.array(xmat.astype(np.float32), dtype=wp.mat33, device=DEVICE)
    ids_wp = wp.array(IDS, dtype=wp.int32, device=DEVICE)
    hs_wp = wp.array(half_sizes_np.astype(np.float32), dtype=wp.vec3, device=DEVICE)
    assert hs_wp.ndim == ndim
    out = wp.full(n, 7, dtype=wp.int32, device=DEVICE)  # garbage: every entry must be written
    geo.leg_overlap(xpos_wp, xmat_wp, ids_wp, hs_wp, out)
    return out.numpy()


@pytest.mark.parametrize("layout", ["per_box", "geom_size_batched", "geom_size_shared"])
def test_leg_overlap_matches_reference(layout):
    rng = np.random.default_rng(6)
    n = 600
    xpos, xmat, size = _random_worlds(rng, n)
    if layout == "per_box":
        hs = size[0, IDS]  # (4,), same in every world
        size_w = np.broadcast_to(size[:1], size.shape).copy()
        got = _run_leg_overlap(xpos, xmat, hs, ndim=1)
    elif layout == "geom_size_batched":
        size_w = size  # (nworld, ngeom), like a randomised m.geom_size
        got = _run_leg_overlap(xpos, xmat, size, ndim=2)
    else:
        size_w = np.broadcast_to(size[:1], size.shape).copy()
        got = _run_leg_overlap(xpos, xmat, size[:1], ndim=2)  # (1, ngeom)
    ref, closest = _reference_flags(xpos, xmat, size_w)
    keep = closest > 1e-5
    assert keep.sum() > 0.98 * n
    assert 0.2 < ref[keep].mean() < 0.8
    np.testing.assert_array_equal(got[keep], ref[keep])


def test_leg_overlap_ignores_same_side_and_other_geoms():
    n = 3
    xpos = np.zeros((n, NGEOM, 3))
    xmat = np.tile(np.eye(3), (n, NGEOM, 1, 1))
    size = np.full((n, NGEOM, 3), 0.05)
    # Spread the four boxes far apart; geoms not in IDS all sit at the origin on top of l_foot.
    for k, g in enumerate(IDS):
        xpos[:, g] = [k * 1.0, 0.0, 0.0]
    xpos[1, IDS[1]] = xpos[1, IDS[0]] + [0.05, 0.0, 0.0]  # world 1: l_foot/l_rod overlap only
    xpos[2, IDS[3]] = xpos[2, IDS[1]] + [0.0, 0.09, 0.0]  # world 2: l_rod/r_rod overlap
    got = _run_leg_overlap(xpos, xmat, size, ndim=2)
    np.testing.assert_array_equal(got, [0, 0, 1])
