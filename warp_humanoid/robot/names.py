"""Public names of joints, motors and contact geoms (part of the interface: ONNX metadata,
deployment code and tests rely on them).

Motor order is the paper's Table 1 order: left leg θ_L1..θ_L6, then right leg θ_R1..θ_R6,
then (``wbc`` variant only) left and right shoulder pitch.
"""

from __future__ import annotations

SIDES = ("l", "r")

LEG_MOTORS = ("hip_yaw", "hip_roll", "hip_pitch", "knee_motor", "ankle_upper_motor", "ankle_lower_motor")
"""Per-leg motor joints, in Table 1 order (θ_1..θ_6)."""

PASSIVE_JOINTS = ("knee_pitch", "ankle_pitch", "ankle_roll")
"""Per-leg joints driven through the four-bar linkages (not actuated)."""

SHOULDER_MOTORS = ("shoulder_pitch",)

MIRROR_SIGN = {"hip_yaw": -1.0, "hip_roll": -1.0, "hip_pitch": 1.0, "knee_motor": 1.0,
               "ankle_upper_motor": 1.0, "ankle_lower_motor": 1.0, "shoulder_pitch": 1.0}
"""Sign relating a left joint angle to its right twin in a sagittally mirrored posture
(Sect. 3.4.3: hip yaw and hip roll flip sign, every pitch-axis joint keeps it)."""


def motor_names(variant: str) -> tuple[str, ...]:
    """Motor (actuated joint) names of a model variant, in action/observation order."""
    if variant not in ("legs", "wbc"):
        raise ValueError(f"unknown model variant {variant!r}; allowed: 'legs', 'wbc'")
    names = [f"{s}_{m}" for s in SIDES for m in LEG_MOTORS]
    if variant == "wbc":
        names += [f"{s}_{m}" for s in SIDES for m in SHOULDER_MOTORS]
    return tuple(names)


def sole_sphere_names(side: str) -> tuple[str, ...]:
    """The four sole-corner contact spheres of one foot (toe/heel x outer/inner)."""
    return tuple(f"{side}_sole_{a}_{b}" for a in ("toe", "heel") for b in ("outer", "inner"))


def bounding_box_names(side: str) -> tuple[str, str]:
    """The two non-colliding bounding boxes of one leg used by the leg-leg overlap test."""
    return (f"{side}_foot_box", f"{side}_ankle_upper_rod_box")
