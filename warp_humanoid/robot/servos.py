"""The motors' force-limited PD position servos as a compiled MjModel declares them (Eq. 8).

MuJoCo clamps an actuator's force to ``forcerange``, so its ``actuator_force`` never shows by how
much the PD law asked for more; :func:`unclamped_pd_torque` recomputes the force before the clamp
from the actuator's gain and bias, which the physics-rate metrics (``analysis/physics_rate.py``)
and the Warp substep recorder (``envs/substep_recorder.py``) compare with the limits. NumPy only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np


@dataclass(frozen=True)
class PDParameters:
    """Force-limited position servos of the motors (columns in motor order): force =
    gain ctrl + b0 + b1 length + b2 velocity before the clamp (Eq. (8): gain = kp, b1 = -kp,
    b2 = -kd), ctrl clipped to [ctrl_lo, ctrl_hi], force clamped to [force_lo, force_hi] [N m]."""

    gain: np.ndarray      # (M,)
    bias: np.ndarray      # (M, 3) b0, b1, b2
    ctrl_lo: np.ndarray   # (M,) [rad]
    ctrl_hi: np.ndarray   # (M,) [rad]
    force_lo: np.ndarray  # (M,) < 0 [N m]
    force_hi: np.ndarray  # (M,) > 0 [N m]

    @classmethod
    def from_model(cls, mjm: mujoco.MjModel, act_ids: Sequence[int]) -> "PDParameters":
        """The servos ``act_ids`` of ``mjm``; ValueError unless each has a fixed gain, an affine
        bias, no activation dynamics, a ctrlrange and a forcerange around 0."""
        ids = np.asarray(act_ids, dtype=np.int64)
        bad = [mjm.actuator(int(i)).name for i in ids
               if mjm.actuator_gaintype[i] != mujoco.mjtGain.mjGAIN_FIXED
               or mjm.actuator_biastype[i] != mujoco.mjtBias.mjBIAS_AFFINE
               or mjm.actuator_dyntype[i] != mujoco.mjtDyn.mjDYN_NONE
               or not mjm.actuator_forcelimited[i] or not mjm.actuator_ctrllimited[i]
               or not mjm.actuator_forcerange[i, 0] < 0.0 < mjm.actuator_forcerange[i, 1]]
        if bad:
            raise ValueError(f"actuators {bad} are not force-limited PD position servos (fixed gain, affine bias, "
                             "no dynamics, ctrlrange, forcerange around 0): their unclamped PD torque is undefined")
        return cls(mjm.actuator_gainprm[ids, 0].copy(), mjm.actuator_biasprm[ids, 0:3].copy(),
                   mjm.actuator_ctrlrange[ids, 0].copy(), mjm.actuator_ctrlrange[ids, 1].copy(),
                   mjm.actuator_forcerange[ids, 0].copy(), mjm.actuator_forcerange[ids, 1].copy())


def unclamped_pd_torque(pd: PDParameters, ctrl: np.ndarray, length: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """The actuator force before the forcerange clamp [N m], (..., M): Eq. (8)'s
    kp (target - q) - kd qd with MuJoCo's ctrl clipping."""
    u = np.clip(ctrl, pd.ctrl_lo, pd.ctrl_hi)
    return pd.gain * u + pd.bias[:, 0] + pd.bias[:, 1] * length + pd.bias[:, 2] * velocity


def limit_ratio(pd: PDParameters, torque: np.ndarray) -> np.ndarray:
    """|torque| / the forcerange bound of its sign, (..., M); > 1 where the clamp acts."""
    return np.where(torque >= 0.0, torque / pd.force_hi, torque / pd.force_lo)


def substep_torque_extremes(pd: PDParameters, torque: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(peak ratio, clamped) over the substep axis -2 of unclamped torques (..., S, M): the
    largest :func:`limit_ratio` and whether the torque left forcerange at any substep."""
    ratio = limit_ratio(pd, torque)
    clamped = (torque > pd.force_hi) | (torque < pd.force_lo)
    return ratio.max(axis=-2), clamped.any(axis=-2)


__all__ = ["PDParameters", "unclamped_pd_torque", "limit_ratio", "substep_torque_extremes"]
