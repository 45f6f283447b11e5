"""Torque-speed envelopes of the motors: an assumed model closer to a real motor than a flat limit.

The robot spec gives each motor a flat torque limit (``MotorSpec.torque_limit``, the actuator's
``forcerange``). A real motor behind a gearbox delivers its peak torque only up to a knee speed;
above it the back-EMF of the supply voltage lets the available torque fall, linearly to zero at
the no-load speed (the paper's Sect. 6 asks for this torque-speed profile and the gear ratio).
:class:`TorqueSpeedEnvelope` is that profile at the joint:

    tau_max(|qd|) = tau_peak                                          for |qd| <= qd_knee
                  = tau_peak (qd_free - |qd|) / (qd_free - qd_knee)    for qd_knee < |qd| < qd_free
                  = 0                                                  for |qd| >= qd_free

Assumption, not from the paper: the paper gives neither speeds nor gear ratios. The constants of
:data:`ASSUMED_ENVELOPES` take tau_peak = the spec's torque limit and speeds typical of
quasi-direct-drive actuators of that torque class (larger torque, lower speed). The envelope is
the same in both directions of rotation and for driving and braking (a conservative choice:
braking a motor usually allows more torque). It is used to count limit hits
(``analysis.physics_rate``), not in the simulation, whose actuators keep the flat limit.

Light: NumPy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TorqueSpeedEnvelope:
    """Peak torque up to a knee speed, then linear to zero at the no-load speed (joint side).

    ``peak_torque`` [N m] > 0; ``knee_speed`` [rad/s] >= 0; ``no_load_speed`` [rad/s] >
    ``knee_speed``."""

    peak_torque: float
    knee_speed: float
    no_load_speed: float

    def __post_init__(self) -> None:
        vals = (self.peak_torque, self.knee_speed, self.no_load_speed)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
            raise ValueError(f"TorqueSpeedEnvelope needs finite numbers, got {vals}")
        if not (self.peak_torque > 0.0 and 0.0 <= self.knee_speed < self.no_load_speed):
            raise ValueError("TorqueSpeedEnvelope needs peak_torque > 0 and 0 <= knee_speed < no_load_speed, "
                             f"got {self.peak_torque}, {self.knee_speed}, {self.no_load_speed}")

    def available_torque(self, speed) -> np.ndarray:
        """tau_max [N m] at joint speed ``speed`` [rad/s] (any shape; the sign is ignored)."""
        s = np.abs(np.asarray(speed, dtype=np.float64))
        fall = (self.no_load_speed - s) / (self.no_load_speed - self.knee_speed)
        return self.peak_torque * np.clip(fall, 0.0, 1.0)

    def ratio(self, torque, speed) -> np.ndarray:
        """|torque| / tau_max(speed): > 1 beyond the envelope; inf where tau_max = 0 and torque != 0,
        0 where both are 0."""
        tau = np.abs(np.asarray(torque, dtype=np.float64))
        avail = self.available_torque(speed)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = tau / avail
        return np.where(tau == 0.0, 0.0, r)


ASSUMED_ENVELOPES: dict[str, TorqueSpeedEnvelope] = {
    # motor joint: peak = spec torque limit [N m], knee speed, no-load speed [rad/s] (assumed)
    "hip_yaw": TorqueSpeedEnvelope(90.0, 10.0, 20.0),
    "hip_roll": TorqueSpeedEnvelope(150.0, 8.0, 16.0),
    "hip_pitch": TorqueSpeedEnvelope(250.0, 8.0, 16.0),
    "knee_motor": TorqueSpeedEnvelope(250.0, 8.0, 16.0),
    "ankle_upper_motor": TorqueSpeedEnvelope(100.0, 10.0, 20.0),
    "ankle_lower_motor": TorqueSpeedEnvelope(100.0, 10.0, 20.0),
    "shoulder_pitch": TorqueSpeedEnvelope(40.0, 12.0, 24.0),
}
"""Assumed envelopes by motor joint (``RobotSpec.motors`` keys). Peak torques are the spec's
limits; the knee and no-load speeds are assumptions (not from the paper), at about the speed
range that the knee and hip reach when running at 10 km/h."""


def envelopes_for(motor_names, envelopes: dict[str, TorqueSpeedEnvelope] = ASSUMED_ENVELOPES
                  ) -> tuple[TorqueSpeedEnvelope, ...]:
    """The envelope of each motor of ``motor_names`` (``l_hip_yaw``, ``r_knee_motor``, ...)."""
    out = []
    for name in motor_names:
        joint = name[2:] if name[:2] in ("l_", "r_") else name
        if joint not in envelopes:
            raise ValueError(f"no torque-speed envelope for motor {name!r}; known joints: {', '.join(envelopes)}")
        out.append(envelopes[joint])
    return tuple(out)


def envelope_ratio(envelopes, torque, speed) -> np.ndarray:
    """|torque| / tau_max(speed) per motor, (..., M) for torques and speeds (..., M)."""
    torque, speed = np.asarray(torque, dtype=np.float64), np.asarray(speed, dtype=np.float64)
    if torque.shape != speed.shape or torque.shape[-1:] != (len(envelopes),):
        raise ValueError(f"torque {torque.shape} and speed {speed.shape} must both be (..., {len(envelopes)})")
    return np.stack([e.ratio(torque[..., i], speed[..., i]) for i, e in enumerate(envelopes)], axis=-1)


__all__ = ["ASSUMED_ENVELOPES", "TorqueSpeedEnvelope", "envelope_ratio", "envelopes_for"]
