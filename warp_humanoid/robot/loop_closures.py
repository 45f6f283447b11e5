"""The loop closures of the legs as a compiled MjModel declares them: its ``connect`` equalities.

Each four-bar linkage of a knee or an ankle is closed by a ``connect`` equality that pins an anchor
of one body to an anchor of another (Sect. 2); :func:`loop_gaps` measures how far apart the
anchors drifted [m], the check that the simulated linkages stay closed. NumPy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class LoopAnchors:
    """The anchors of the ``connect`` equalities (the loop closures) of a model, stacked for one
    gather per call: ``bodies`` (2E,) body1 of each, then body2; ``points`` (2E, 3) the anchors in
    those bodies' frames (``eq_data[0:3]``, then ``eq_data[3:6]``)."""

    bodies: np.ndarray
    points: np.ndarray

    @classmethod
    def from_model(cls, mjm: mujoco.MjModel, connect_ids: np.ndarray) -> "LoopAnchors":
        ids = np.asarray(connect_ids, dtype=np.int64)
        return cls(np.concatenate([mjm.eq_obj1id[ids], mjm.eq_obj2id[ids]]),
                   np.concatenate([mjm.eq_data[ids, 0:3], mjm.eq_data[ids, 3:6]]))


def loop_gaps(anchors: LoopAnchors, xpos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    """Gap |p1 - p2| [m] of each loop closure, (..., E), from the frames of the anchor bodies
    ``anchors.bodies``: positions ``xpos`` (..., 2E, 3) and rotation matrices ``xmat`` (..., 2E, 9)
    (MjData's row-major ``xmat``), for one step or a stack of substeps."""
    n = anchors.bodies.size // 2
    p = xpos + (xmat.reshape(*xmat.shape[:-1], 3, 3) @ anchors.points[:, :, None])[..., 0]
    gap = p[..., :n, :] - p[..., n:, :]
    return np.sqrt((gap * gap).sum(axis=-1))


def connect_equalities(mjm: mujoco.MjModel) -> np.ndarray:
    """Ids of the ``connect`` equality constraints (the loop closures)."""
    return np.array([e for e in range(mjm.neq) if mjm.eq_type[e] == mujoco.mjtEq.mjEQ_CONNECT], dtype=np.int64)


__all__ = ["LoopAnchors", "loop_gaps", "connect_equalities"]
