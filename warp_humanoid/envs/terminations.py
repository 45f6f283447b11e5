"""Episode terminations (Sect. 3.5): the limits, the cause names and their NumPy reference.

An episode ends when the pelvis leaves the corridor (|y| > 1 m), falls (dz <= -0.5 m, dz = pelvis
z minus the init keyframe's; on a terrain, ``EnvConfig.terrain``, y is measured from the world's
spawn point and dz from the ground under the pelvis), tilts (a Cardan angle beyond pi/4 in magnitude), reaches the time
limit, or its state turns non-finite (reset on the spot). The Warp kernel
(``envs/observations.py``) and the C MuJoCo sim-to-sim rollout (``deploy/sim2sim.py``) both read
these limits from the task's ``EnvConfig`` through :class:`TerminationLimits`. Light: no Warp,
no torch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

GEOMETRIES = ("paper", "heading")
"""``EnvConfig.geometry``: "paper" (Sect. 3.5 as published) or "heading" (yaw-free: no lateral
corridor, the tilt limit on the heading frame's roll and pitch, any heading allowed)."""
CAUSES = ("lateral", "fall", "orientation", "time_out", "nonfinite")
"""Columns of the per-world cause flags, in the kernel's order."""
N_CAUSES = len(CAUSES)


@dataclass(frozen=True)
class TerminationLimits:
    """The Sect. 3.5 limits; the defaults of ``EnvConfig.max_lateral`` etc."""

    max_lateral: float = 1.0
    """Terminate if |y| > max_lateral [m]."""
    min_height_change: float = -0.5
    """Terminate if dz <= min_height_change [m]."""
    max_tilt: float = math.pi / 4
    """Terminate if |alpha|, |beta| or |gamma| > max_tilt [rad] (yaw-free: |roll| or |pitch| of the
    heading frame, ``robot.geometry.heading_tilt``)."""
    yaw_free: bool = False
    """The "heading" geometry: no lateral limit, no yaw limit."""

    def __post_init__(self) -> None:
        for name in ("max_lateral", "max_tilt"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        v = self.min_height_change
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v < 0):
            raise ValueError(f"min_height_change must be a finite number < 0 [m], got {v!r}")

    @classmethod
    def of(cls, cfg) -> "TerminationLimits":
        """The limits of an ``EnvConfig`` (its flat fields ``max_lateral``, ``min_height_change``,
        ``max_tilt``)."""
        return cls(cfg.max_lateral, cfg.min_height_change, cfg.max_tilt, getattr(cfg, "geometry", "paper") == "heading")


def termination_cause(y: float, dz: float, euler, finite: bool,
                      limits: TerminationLimits = TerminationLimits()) -> Optional[str]:
    """The cause name (of :data:`CAUSES`) that ends the episode now, or None. ``y``, ``dz`` [m],
    ``euler`` Cardan angles [rad] (yaw-free limits: the heading frame's roll and pitch, and ``y``
    is not read); the time limit is the caller's. A non-finite state wins, as in the kernel."""
    if not finite:
        return "nonfinite"
    if not limits.yaw_free and abs(y) > limits.max_lateral:
        return "lateral"
    if dz <= limits.min_height_change:
        return "fall"
    if np.any(np.abs(np.asarray(euler)) > limits.max_tilt):
        return "orientation"
    return None


__all__ = ["GEOMETRIES", "CAUSES", "N_CAUSES", "TerminationLimits", "termination_cause"]
