"""The robot's single source of truth: dimensions, masses, joint limits, motor limits, gains and
the fitted linkage geometry.

The MJCF generator (:mod:`warp_humanoid.robot.mjcf`), the closed-form kinematics
(:mod:`warp_humanoid.robot.kinematics`), the environment and the ONNX metadata all read their numbers
from here. Frames follow the paper (Sect. 2.1): x forward, y to the robot's left, z up; with all
joint angles zero every body frame is parallel to the world frame.

Sign conventions of the joints (both legs use the same axes, so a sagittally mirrored posture has
negated hip yaw / hip roll / ankle roll and equal pitch angles):

* hip yaw about +z, hip roll about +x, hip pitch about +y (negative = thigh forward, flexion);
* knee pitch about +y (positive = flexion, shank swings back); ankle pitch about +y
  (positive = toe down), then ankle roll about +x of the u-joint;
* every motor joint of a linkage (knee motor, ankle upper/lower motor) is a crank pitch joint whose
  angle is the paper's nominal crank rotation Δα = α - α0 (Eqs. 1 and 6).

The linkage points (Figs. 3-5) are stored for the right leg; the left leg is their mirror image
(y -> -y). They come from ``assets/linkage_fit.json``, written by ``scripts/fit_linkages.py``,
which fits them so that the kinematics table reproduces the paper's Table 4.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

ASSETS_DIR = Path(__file__).resolve().parents[2] / "assets"
LINKAGE_FIT_FILE = ASSETS_DIR / "linkage_fit.json"
GRAVITY = 9.81


@dataclass(frozen=True)
class Limits:
    """Closed joint range [rad]."""

    lower: float
    upper: float

    def mirrored(self) -> "Limits":
        """Range of the left twin of a right roll/yaw joint (angle negated)."""
        return Limits(-self.upper, -self.lower)


@dataclass(frozen=True)
class KneeLinkage:
    """Planar four-bar of the knee (Fig. 3), in the thigh frame with origin at the knee axis B.

    ``a_point`` is the knee-motor axis A (on the thigh), ``c_point`` the crank-rod joint C and
    ``d_point`` the rod-shank joint D, both at zero knee and motor angle (D is fixed to the shank).
    Only x and z matter (the mechanism is planar); ``y`` is the plane's lateral offset.
    """

    a_point: tuple[float, float]
    c_point: tuple[float, float]
    d_point: tuple[float, float]
    y: float = 0.0


@dataclass(frozen=True)
class AnkleRod:
    """One spatial four-bar of the ankle (Figs. 4-5), right leg, shank frame with origin at the
    u-joint centre U.

    ``n_point``: point N on the motor (crank pitch) axis; ``p_point``: crank-rod joint P at zero
    angles (same y as N); ``q_point``: rod-foot joint Q in the foot frame (equal to the shank frame
    at zero angles).
    """

    n_point: tuple[float, float, float]
    p_point: tuple[float, float, float]
    q_point: tuple[float, float, float]


@dataclass(frozen=True)
class LinkageGeometry:
    knee: KneeLinkage
    ankle_upper: AnkleRod
    ankle_lower: AnkleRod


@dataclass(frozen=True)
class BodyDims:
    """Segment dimensions [m] and masses [kg]."""

    hip_half_width: float = 0.09      # lateral offset of each hip yaw axis from the pelvis centre
    hip_yaw_drop: float = 0.06        # pelvis origin -> hip yaw link
    hip_roll_drop: float = 0.06       # hip yaw link -> hip centre (roll and pitch axes)
    thigh_length: float = 0.40        # hip centre -> knee axis
    shank_length: float = 0.40        # knee axis -> ankle centre
    ankle_height: float = 0.07        # ankle centre -> sole
    foot_toe: float = 0.15            # ankle centre -> toe (x)
    foot_heel: float = 0.07           # ankle centre -> heel (-x)
    foot_half_width: float = 0.05
    sole_sphere_radius: float = 0.01
    torso_height: float = 0.48
    head_radius: float = 0.10
    arm_length: float = 0.55
    shoulder_half_width: float = 0.20
    shoulder_height: float = 0.42     # pelvis origin -> shoulder axis

    m_pelvis: float = 8.0
    m_torso: float = 17.0             # with head
    m_arm: float = 3.0
    m_hip_yaw_link: float = 1.2
    m_hip_roll_link: float = 1.5
    m_thigh: float = 5.5              # with the knee motor
    m_shank: float = 3.0              # with both ankle motors
    m_ujoint: float = 0.1
    m_foot: float = 1.0
    m_crank: float = 0.08
    m_rod: float = 0.04

    @property
    def leg_length(self) -> float:
        """Hip centre to sole [m]."""
        return self.thigh_length + self.shank_length + self.ankle_height


@dataclass(frozen=True)
class MotorSpec:
    """PD gains (Eq. 8) and torque limit of one motor."""

    kp: float
    kd: float
    torque_limit: float   # [N m]
    armature: float       # reflected rotor inertia [kg m^2]


@dataclass(frozen=True)
class RobotSpec:
    body: BodyDims = field(default_factory=BodyDims)
    linkage: LinkageGeometry = field(default_factory=lambda: load_linkage_geometry())
    # Joint limits of the right leg [rad]; left yaw/roll limits are mirrored.
    hip_yaw: Limits = Limits(-0.35, 0.35)
    hip_roll: Limits = Limits(-0.35, 0.35)
    hip_pitch: Limits = Limits(-1.75, 0.75)
    knee_pitch: Limits = Limits(0.0, 1.3963)       # Table 4, Δβ
    ankle_pitch: Limits = Limits(-1.0472, 0.1745)  # Table 4, Δθ
    ankle_roll: Limits = Limits(-0.1745, 0.1745)   # Table 4, Δφ
    shoulder_pitch: Limits = Limits(-1.0, 1.0)
    # Initial knee-forward pose (Fig. 2, Table 4), identical for both legs.
    init_hip_pitch: float = -0.4363
    init_knee_pitch: float = 0.8727
    init_ankle_pitch: float = -0.4363
    motors: dict[str, MotorSpec] = field(default_factory=lambda: {
        "hip_yaw": MotorSpec(100.0, 10.0, 90.0, 0.03),
        "hip_roll": MotorSpec(100.0, 10.0, 150.0, 0.03),
        "hip_pitch": MotorSpec(100.0, 10.0, 250.0, 0.03),
        "knee_motor": MotorSpec(100.0, 10.0, 250.0, 0.03),
        "ankle_upper_motor": MotorSpec(100.0, 10.0, 100.0, 0.01),
        "ankle_lower_motor": MotorSpec(100.0, 10.0, 100.0, 0.01),
        "shoulder_pitch": MotorSpec(20.0, 2.0, 40.0, 0.01),
    })
    # Equality (loop-closure) stiffness: the default solref is too soft for loops (NOTES.md).
    loop_solref: tuple[float, float] = (0.004, 1.0)
    loop_solimp: tuple[float, float, float] = (0.99, 0.999, 0.001)
    timestep: float = 0.001  # [s], Sect. 3.1
    solver_iterations: int = 20  # Newton; converges in 1-3 on this model (NOTES.md)
    ls_iterations: int = 10

    def joint_limits(self, side: str, joint: str) -> Limits:
        """Physical range of a non-linkage joint (``hip_*``, ``knee_pitch``, ``ankle_*``,
        ``shoulder_pitch``) on side ``'l'`` or ``'r'``."""
        if side not in ("l", "r"):
            raise ValueError(f"side must be 'l' or 'r', got {side!r}")
        lim = getattr(self, joint)
        if side == "l" and joint in ("hip_yaw", "hip_roll", "ankle_roll"):
            return lim.mirrored()
        return lim

    def total_mass(self) -> float:
        """Total mass [kg]; both variants carry the same arms (fixed or on shoulder joints)."""
        b = self.body
        leg = (b.m_hip_yaw_link + b.m_hip_roll_link + b.m_thigh + b.m_shank + b.m_ujoint + b.m_foot
               + 3 * b.m_crank + 3 * b.m_rod)
        return b.m_pelvis + b.m_torso + 2 * b.m_arm + 2 * leg

    def weight(self) -> float:
        """Robot weight G [N] (the normaliser of the foot contact force, Eq. 9)."""
        return self.total_mass() * GRAVITY


def _tuple(v) -> tuple[float, ...]:
    return tuple(float(x) for x in v)


def load_linkage_geometry(path: Path = LINKAGE_FIT_FILE) -> LinkageGeometry:
    """Read the fitted linkage points (right leg) written by ``scripts/fit_linkages.py``."""
    data = json.loads(Path(path).read_text())["geometry"]
    k = data["knee"]
    rods = {name: AnkleRod(_tuple(data[name]["n_point"]), _tuple(data[name]["p_point"]),
                           _tuple(data[name]["q_point"])) for name in ("ankle_upper", "ankle_lower")}
    return LinkageGeometry(KneeLinkage(_tuple(k["a_point"]), _tuple(k["c_point"]), _tuple(k["d_point"]),
                                       float(k.get("y", 0.0))), rods["ankle_upper"], rods["ankle_lower"])


@lru_cache(maxsize=1)
def default_spec() -> RobotSpec:
    return RobotSpec()


def mirror_y(p) -> np.ndarray:
    """Mirror a point about the sagittal plane (the left leg's linkage points)."""
    p = np.array(p, dtype=float)
    p[..., 1] *= -1.0
    return p


def table4() -> dict[str, dict[str, float]]:
    """The paper's Table 4 (right knee and ankle, nominal angles [rad]) — the fit's target."""
    rows = {"knee_pitch": (0.8727, 0.0, 1.3963), "knee_motor": (1.1624, 0.0, 2.0346),
            "ankle_pitch": (-0.4363, -1.0472, 0.1745), "ankle_roll": (0.0, -0.1745, 0.1745),
            "ankle_upper_motor": (-0.6561, -1.6960, 0.5950),
            "ankle_lower_motor": (-0.6935, -1.6301, 0.4801)}
    return {k: {"initial": v[0], "lower": v[1], "upper": v[2]} for k, v in rows.items()}


__all__ = ["Limits", "KneeLinkage", "AnkleRod", "LinkageGeometry", "BodyDims", "MotorSpec", "RobotSpec",
           "default_spec", "load_linkage_geometry", "mirror_y", "table4", "GRAVITY"]
