"""The height scan: the ground measured at points around each foot (terrain, Sect. 6).

A blind policy (``wbc_terrain``) feels the terrain only through its contacts. The height scan adds
what a foot-mounted range sensor or an elevation map gives a robot: at each scan point, the height
of the foot's sole centre above the ground there [m]. The points sit in the **heading frame** (world
turned by the pelvis heading psi about z) around each sole centre (the mean of its four sole-sphere
centres), so they look ahead of the foot whichever way the robot faces: ``SCAN_X`` along the heading
(toe ahead) times ``SCAN_Y`` across it. On flat ground every value is the sole-sphere radius while a
foot stands; a step up ahead reads lower values, a step down higher ones.

Mirror (``observation_layout``): the right foot's point k is the left foot's point k reflected in
the heading frame's y, so the left-right mirror swaps the two feet's blocks column for column
(``swap_sides``). The Warp observation kernel (``envs/observations.py``) and the C MuJoCo observation
builder (``deploy/sim2sim.py``) both read :func:`scan_offsets`; :func:`height_scan` is their NumPy
reference. Light: NumPy only.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

SCAN_X = (-0.1, 0.05, 0.2, 0.35)
"""Offsets [m] along the heading from the sole centre: behind the heel, under the foot, one and two
foot lengths ahead (the stairs' treads are 0.3 m or more, ``terrain.StairsPatch``)."""
SCAN_Y = (0.05, -0.05)
"""Offsets [m] across the heading, left foot (left then right of the sole centre); the right foot
takes them mirrored (-0.05, 0.05)."""
POINTS_PER_FOOT = len(SCAN_X) * len(SCAN_Y)
NUM_SCAN = 2 * POINTS_PER_FOOT
"""Columns of the ``height_scan`` observation entry: left foot's points, then the right foot's."""


def scan_offsets() -> np.ndarray:
    """(NUM_SCAN, 2) heading-frame (dx, dy) offsets [m] from the sole centres: the left foot's points
    (x-major: ``SCAN_X`` outer, ``SCAN_Y`` inner), then the right foot's, the same with dy negated."""
    left = np.array([(x, y) for x in SCAN_X for y in SCAN_Y], dtype=np.float64)
    return np.concatenate([left, left * np.array([1.0, -1.0])])


def scan_points(sole_centres: np.ndarray, psi: float) -> np.ndarray:
    """(NUM_SCAN, 2) world (x, y) of the scan points [m] of the sole centres (2, 3) (left, right) at
    the pelvis heading ``psi`` [rad]."""
    c, s = math.cos(psi), math.sin(psi)
    off = scan_offsets()
    rot = np.stack([c * off[:, 0] - s * off[:, 1], s * off[:, 0] + c * off[:, 1]], axis=1)
    foot = np.repeat(np.arange(2), POINTS_PER_FOOT)
    return np.asarray(sole_centres, dtype=np.float64)[foot, :2] + rot


def height_scan(sole_centres: np.ndarray, psi: float, ground: Callable[[float, float], float]) -> np.ndarray:
    """(NUM_SCAN,) height [m] of each foot's sole centre above the ground at its scan points:
    sole-centre z minus ``ground(x, y)`` (world heights [m]) at :func:`scan_points`."""
    pts = scan_points(sole_centres, psi)
    z = np.asarray(sole_centres, dtype=np.float64)[np.repeat(np.arange(2), POINTS_PER_FOOT), 2]
    return np.array([z[k] - ground(float(p[0]), float(p[1])) for k, p in enumerate(pts)])


__all__ = ["SCAN_X", "SCAN_Y", "POINTS_PER_FOOT", "NUM_SCAN", "scan_offsets", "scan_points", "height_scan"]
