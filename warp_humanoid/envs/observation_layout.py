"""The observation layout, declared once (Table 1 and the critic's privileged state).

Every reader derives from :data:`ENTRIES`: the Warp observation kernel (its write offsets), the
critic group, the ONNX metadata (``obs_layout``), the sim-to-sim / deployment observation builder,
the mirror-symmetry augmentation and the warm-start column names.

Frames and units: world x forward, y left, z up (Sect. 2.1); SI units. The ``policy`` group is
Table 1 in its order; the ``critic`` group is the policy observation followed by the
critic-only privileged entries. Per-motor entries have one column per motor, in the model
variant's motor order (``robot.names.motor_names``). This module imports neither Warp nor torch.

Mirror (left-right reflection M = diag(1, -1, 1) of the world y axis, with the gait clock shifted
by half a period): ``mirrored[..., i] = sign[i] * x[..., perm[i]]``. An entry mirrors by
``"sign"`` (each component keeps its column, times a sign), ``"half_period"`` (the clock: t + T/2
negates cos and sin), ``"swap_sides"`` (left block and right block exchange, times a sign per
component of one side) or ``"twin_joints"`` (each joint column takes its twin's column, times the
joint's axis sign, which the caller reads from the model: ``rl.symmetry.hinge_mirror_signs``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Literal, Mapping, Sequence

from warp_humanoid.envs.height_scan import NUM_SCAN, POINTS_PER_FOOT
from warp_humanoid.envs.randomization import PRIVILEGED
from warp_humanoid.robot.names import PASSIVE_JOINTS, SIDES

PER_MOTOR = "per_motor"
"""``ObsEntry.size`` of an entry with one column per motor."""
GROUPS = ("policy", "critic")
MIRROR_KINDS = ("sign", "half_period", "swap_sides", "twin_joints")


@dataclass(frozen=True)
class Mirror:
    """How an entry maps under the left-right mirror (see the module docstring)."""

    kind: Literal["sign", "half_period", "swap_sides", "twin_joints"]
    sign: tuple[float, ...] = ()
    """Per component ("sign", "half_period") or per component of one side ("swap_sides")."""

    def __post_init__(self) -> None:
        if self.kind not in MIRROR_KINDS:
            raise ValueError(f"unknown mirror kind {self.kind!r}; allowed: {', '.join(MIRROR_KINDS)}")
        if (self.kind == "twin_joints") == bool(self.sign):
            raise ValueError(f"mirror kind {self.kind!r}: signs come from the joint axes for 'twin_joints' "
                             "and are required for every other kind")


@dataclass(frozen=True)
class ObsEntry:
    """One named block of the observation."""

    name: str
    size: int | str
    """Number of columns, or ``PER_MOTOR`` (one per motor)."""
    unit: str
    frame: str
    paper: str
    """Where the paper defines it (Table 1), or why it is there."""
    mirror: Mirror
    group: Literal["policy", "critic"]
    """"policy": Table 1 (actor and critic); "critic": privileged, critic only."""
    clock_only: bool = False
    """Present only when the task observes the clock (``EnvConfig.clock``)."""
    joints: tuple[str, ...] = ()
    """Joint names of the columns of a fixed-size ``twin_joints`` entry."""
    optional: bool = False
    """Critic-only entry present only in the observations that ask for it (:data:`CRITIC_EXTRAS`)."""

    def __post_init__(self) -> None:
        if self.group not in GROUPS:
            raise ValueError(f"entry {self.name!r}: unknown group {self.group!r}; allowed: {', '.join(GROUPS)}")
        if self.optional and self.group != "critic":
            raise ValueError(f"entry {self.name!r}: only critic-only entries can be optional")
        if self.size != PER_MOTOR and not (isinstance(self.size, int) and self.size >= 1):
            raise ValueError(f"entry {self.name!r}: size must be an int >= 1 or {PER_MOTOR!r}, got {self.size!r}")
        if self.mirror.kind == "twin_joints" and self.size != PER_MOTOR and len(self.joints) != self.size:
            raise ValueError(f"entry {self.name!r}: a twin_joints entry of size {self.size} needs {self.size} joints")
        n = None if self.size == PER_MOTOR else self.size
        if self.mirror.kind in ("sign", "half_period") and len(self.mirror.sign) != n:
            raise ValueError(f"entry {self.name!r}: {len(self.mirror.sign)} mirror signs for {self.size} columns")
        if self.mirror.kind == "swap_sides" and (n is None or 2 * len(self.mirror.sign) != n):
            raise ValueError(f"entry {self.name!r}: swap_sides needs one sign per component of one side")

    def columns_for(self, num_motors: int) -> int:
        """Concrete number of columns for ``num_motors`` motors."""
        return num_motors if self.size == PER_MOTOR else int(self.size)


def _sign(*s: float) -> Mirror:
    return Mirror("sign", tuple(s))


ENTRIES: tuple[ObsEntry, ...] = (
    ObsEntry("y", 1, "m", "world", "Table 1: pelvis lateral displacement y", _sign(-1.0), "policy"),
    ObsEntry("dz", 1, "m", "world", "Table 1: pelvis height change (z minus the init keyframe's)", _sign(1.0),
             "policy"),
    ObsEntry("euler", 3, "rad", "pelvis to world, Cardan X1Y2Z3 (roll, pitch, yaw)",
             "Table 1: pelvis orientation alpha, beta, gamma", _sign(-1.0, 1.0, -1.0), "policy"),
    ObsEntry("gravity", 3, "1 (unit vector)", "pelvis body: R^T (0, 0, -1)",
             "projected gravity: the pelvis tilt without its heading (Sect. 6 omnidirectional walking)",
             _sign(1.0, -1.0, 1.0), "policy"),
    ObsEntry("lin_vel", 3, "m/s", "world (free-joint qvel[0:3])", "Table 1: pelvis linear velocities",
             _sign(1.0, -1.0, 1.0), "policy"),
    ObsEntry("lin_vel_heading", 3, "m/s", "heading frame (world turned by the pelvis heading psi about z)",
             "pelvis linear velocity in the frame the command is given in (Sect. 6)", _sign(1.0, -1.0, 1.0),
             "policy"),
    ObsEntry("ang_vel", 3, "rad/s", "pelvis body (free-joint qvel[3:6], an IMU gyro)",
             "Table 1: pelvis angular velocities", _sign(-1.0, 1.0, -1.0), "policy"),
    ObsEntry("motor_q", PER_MOTOR, "rad", "joint", "Table 1: joint angles", Mirror("twin_joints"), "policy"),
    ObsEntry("motor_qd", PER_MOTOR, "rad/s", "joint", "Table 1: joint angular velocities", Mirror("twin_joints"),
             "policy"),
    ObsEntry("prev_actions", PER_MOTOR, "1 (clipped to [-1, 1])", "motor", "Table 1: previous actions a_{t-1}",
             Mirror("twin_joints"), "policy"),
    ObsEntry("clock", 2, "1", "cos, sin of 2 pi t / T", "Table 1: clock phases", Mirror("half_period", (-1.0, -1.0)),
             "policy", clock_only=True),
    ObsEntry("vx_cmd", 1, "m/s", "world x", "Table 1: velocity command v_x^cmd", _sign(1.0), "policy"),
    ObsEntry("command", 3, "m/s, m/s, rad/s", "heading frame: v_x, v_y; yaw rate about world z",
             "omnidirectional velocity command (Sect. 6)", _sign(1.0, -1.0, -1.0), "policy"),
    ObsEntry("height_scan", NUM_SCAN, "m", "heading frame around each sole centre; left foot's points, then the "
             "right foot's (envs/height_scan.py)", "terrain (Sect. 6): each sole centre's height above the ground "
             "at points around and ahead of the foot", Mirror("swap_sides", (1.0,) * POINTS_PER_FOOT), "policy"),
    ObsEntry("foot_force", 2, "1 (fraction of the weight G)", "contact normal; left, right",
             "privileged: sole contact normal forces", Mirror("swap_sides", (1.0,)), "critic"),
    ObsEntry("foot_vel", 6, "m/s", "world; left xyz, right xyz", "privileged: sole-centre velocities",
             Mirror("swap_sides", (1.0, -1.0, 1.0)), "critic"),
    ObsEntry("foot_height", 2, "m", "world z; left, right",
             "privileged: lowest sole sphere bottom above the ground", Mirror("swap_sides", (1.0,)), "critic"),
    ObsEntry("passive_q", 6, "rad", "joint; left then right",
             "privileged: passive joint angles of the four-bar linkages", Mirror("twin_joints"), "critic",
             joints=tuple(f"{s}_{j}" for s in SIDES for j in PASSIVE_JOINTS)),
    ObsEntry("true_y", 1, "m", "world", "privileged: the pelvis lateral displacement the sensor policy does not see",
             _sign(-1.0), "critic", optional=True),
    ObsEntry("true_dz", 1, "m", "world", "privileged: the pelvis height change the sensor policy does not see",
             _sign(1.0), "critic", optional=True),
    ObsEntry("true_euler", 3, "rad", "pelvis to world, Cardan X1Y2Z3 (roll, pitch, yaw)",
             "privileged: the pelvis orientation with its yaw", _sign(-1.0, 1.0, -1.0), "critic", optional=True),
    ObsEntry("true_lin_vel", 3, "m/s", "world (free-joint qvel[0:3])",
             "privileged: the pelvis linear velocity, which no sensor measures", _sign(1.0, -1.0, 1.0), "critic",
             optional=True),
    ObsEntry("randomization", len(PRIVILEGED), "SI (randomization.PRIVILEGED)", "pelvis frame for the COM offset",
             "privileged: the world's drawn model parameters (written by envs/randomizer.py; zero without "
             "randomization)", _sign(*(-1.0 if n == "com_offset_y" else 1.0 for n in PRIVILEGED)), "critic",
             optional=True),
)
"""Every observation entry, in row order: the policy group, then the critic-only ones. A task's
``observation`` (:data:`OBSERVATIONS`) selects which policy entries its rows hold."""

ENTRY = {e.name: e for e in ENTRIES}
POLICY_ENTRIES = tuple(e.name for e in ENTRIES if e.group == "policy")
_SCAN_OF = {"sensor": "sensor_scan", "sensor_omni": "sensor_omni_scan"}
"""Each sensor-only observation and its height-scan counterpart: the same entries plus ``height_scan``."""
_OWN_ENTRIES: dict[str, tuple[str, ...]] = {
    "paper": ("y", "dz", "euler", "lin_vel", "ang_vel", "motor_q", "motor_qd", "prev_actions", "clock", "vx_cmd"),
    "omni": ("gravity", "lin_vel_heading", "ang_vel", "motor_q", "motor_qd", "prev_actions", "clock", "command"),
    "sensor": ("gravity", "ang_vel", "motor_q", "motor_qd", "prev_actions", "clock", "vx_cmd"),
    "sensor_omni": ("gravity", "ang_vel", "motor_q", "motor_qd", "prev_actions", "clock", "command"),
}
OBSERVATIONS: dict[str, tuple[str, ...]] = {
    **_OWN_ENTRIES, **{scan: _OWN_ENTRIES[base] + ("height_scan",) for base, scan in _SCAN_OF.items()}}
"""Policy entries of each named observation (``EnvConfig.observation``), placed in ``ENTRIES`` order.
``paper``: Table 1. ``omni``: heading-free, for steering: the tilt as projected gravity, the
velocity in the heading frame and the (v_x, v_y, yaw rate) command; no world y, dz or yaw.
``sensor``: what an IMU (projected gravity, gyro) and the motor encoders measure, the previous
actions, the clock and the v_x command; no world y, dz, linear velocity or Euler angles (Sect. 6:
observations a real robot can measure). ``sensor_omni``: the same measurements with the
(v_x, v_y, yaw rate) command of ``omni`` instead of v_x alone (a steerable sensor-only policy).
``sensor_scan``, ``sensor_omni_scan``: ``sensor`` / ``sensor_omni`` plus the height scan around the
feet (``envs/height_scan.py``; a terrain policy that sees the ground, against the blind one)."""
_OWN_CRITIC_EXTRAS: dict[str, tuple[str, ...]] = {
    "paper": (),
    "omni": (),
    "sensor": ("true_y", "true_dz", "true_euler", "true_lin_vel", "randomization"),
    "sensor_omni": ("true_y", "true_dz", "true_euler", "true_lin_vel", "randomization"),
}
CRITIC_EXTRAS: dict[str, tuple[str, ...]] = {
    **_OWN_CRITIC_EXTRAS, **{scan: _OWN_CRITIC_EXTRAS[base] for base, scan in _SCAN_OF.items()}}
"""Optional critic-only entries of each named observation: the sensor observations' critic gets
the true pelvis state its policy lacks and the drawn model parameters (with or without the scan)."""
WITH_HEIGHT_SCAN: dict[str, str] = {**_SCAN_OF, **{scan: scan for scan in _SCAN_OF.values()}}
"""The height-scan counterpart of each sensor-only observation (``tasks/scenarios.HEIGHT_SCAN``)."""
SENSOR_ONLY: dict[str, str] = {"paper": "sensor", "omni": "sensor_omni", **{obs: obs for obs in WITH_HEIGHT_SCAN}}
"""The sensor-only counterpart of each named observation: the same command entry (v_x alone or
the 3-axis command), the pelvis state reduced to what an IMU and the encoders measure."""
CRITIC_COPY = "policy"
"""Name of the critic row's leading block, a copy of the policy observation."""


def sensor_only(observation: str) -> str:
    """The sensor-only counterpart of ``observation`` (:data:`SENSOR_ONLY`)."""
    return SENSOR_ONLY[check_observation(observation)]


def with_height_scan(observation: str) -> str:
    """``observation`` with the height scan (:data:`WITH_HEIGHT_SCAN`); ValueError for an
    observation that is not sensor-only (the scan completes what a robot measures)."""
    if check_observation(observation) not in WITH_HEIGHT_SCAN:
        raise ValueError(f"the height scan goes with a sensor-only observation ({', '.join(WITH_HEIGHT_SCAN)}), "
                         f"not {observation!r}")
    return WITH_HEIGHT_SCAN[observation]


def twin(name: str) -> str:
    """The other side's name of a sided joint or motor (``l_hip_roll`` <-> ``r_hip_roll``)."""
    side, sep, rest = name.partition("_")
    if not sep or side not in SIDES:
        raise ValueError(f"{name!r} has no side prefix; allowed prefixes: {', '.join(s + '_' for s in SIDES)}")
    return f"{SIDES[1 - SIDES.index(side)]}_{rest}"


@dataclass(frozen=True)
class Block:
    """One entry placed in a row: columns [start, stop) and their names."""

    entry: ObsEntry
    start: int
    stop: int
    joints: tuple[str, ...]
    """Joint (motor) name of each column of a ``twin_joints`` entry; empty otherwise."""

    @property
    def name(self) -> str:
        return self.entry.name

    @property
    def slice(self) -> slice:
        return slice(self.start, self.stop)

    @property
    def columns(self) -> tuple[str, ...]:
        """``name/joint`` for joint columns, ``name[i]`` otherwise."""
        if self.joints:
            return tuple(f"{self.name}/{j}" for j in self.joints)
        return tuple(f"{self.name}[{i}]" for i in range(self.stop - self.start))

    def mirror(self, joint_sign: Mapping[str, float]) -> tuple[list[int], list[float]]:
        """(perm, sign) of this block in row indices; ``joint_sign``: joint name -> +1 / -1."""
        m, n, a = self.entry.mirror, self.stop - self.start, self.start
        if m.kind in ("sign", "half_period"):
            return list(range(a, a + n)), list(m.sign)
        if m.kind == "swap_sides":
            h = n // 2
            return [a + (i + h) % n for i in range(n)], [m.sign[i % h] for i in range(n)]
        index = {j: i for i, j in enumerate(self.joints)}
        missing = [j for j in self.joints if j not in joint_sign]
        if missing:
            raise ValueError(f"entry {self.name!r}: no mirror sign for joint(s) {', '.join(missing)}")
        return [a + index[twin(j)] for j in self.joints], [float(joint_sign[j]) for j in self.joints]


@dataclass(frozen=True)
class ObservationLayout:
    """The concrete layout of one (motor list, clock) setting: both groups' blocks."""

    motor_names: tuple[str, ...]
    clock: bool
    observation: str
    """Name of the policy entry selection (:data:`OBSERVATIONS`)."""
    policy: tuple[Block, ...]
    critic: tuple[Block, ...]
    """Critic-only blocks, at their offsets in the critic row (after the policy copy)."""

    @property
    def num_policy(self) -> int:
        return self.policy[-1].stop

    @property
    def num_critic(self) -> int:
        return self.critic[-1].stop

    def block(self, name: str) -> Block:
        """The block of entry ``name`` (policy or critic-only)."""
        for b in self.policy + self.critic:
            if b.name == name:
                return b
        raise ValueError(f"entry {name!r} is not in this layout; present: "
                         f"{', '.join(b.name for b in self.policy + self.critic)}")

    def policy_slices(self) -> dict[str, slice]:
        """Entry name -> columns of the ``policy`` row."""
        return {b.name: b.slice for b in self.policy}

    def critic_slices(self) -> dict[str, slice]:
        """``critic`` row: ``"policy"`` (the copy) then the critic-only entries."""
        return {CRITIC_COPY: slice(0, self.num_policy), **{b.name: b.slice for b in self.critic}}

    def policy_columns(self) -> list[str]:
        return [c for b in self.policy for c in b.columns]

    def critic_columns(self) -> list[str]:
        return self.policy_columns() + [c for b in self.critic for c in b.columns]

    def metadata(self) -> list[list]:
        """The ONNX metadata's ``obs_layout``: [name, start, stop] of each policy entry."""
        return [[b.name, b.start, b.stop] for b in self.policy]

    def mirror(self, group: str, joint_sign: Mapping[str, float]) -> tuple[list[int], list[float]]:
        """(perm, sign) of the ``group`` row ("policy" or "critic") under the left-right mirror."""
        if group not in GROUPS:
            raise ValueError(f"unknown observation group {group!r}; allowed: {', '.join(GROUPS)}")
        perm, sign = [], []
        for b in self.policy + (self.critic if group == "critic" else ()):
            p, s = b.mirror(joint_sign)
            perm += p
            sign += s
        return perm, sign


def _place(entries: Sequence[ObsEntry], start: int, motors: tuple[str, ...]) -> tuple[Block, ...]:
    out, k = [], start
    for e in entries:
        n = e.columns_for(len(motors))
        joints = motors if e.size == PER_MOTOR and e.mirror.kind == "twin_joints" else e.joints
        out.append(Block(e, k, k + n, joints))
        k += n
    return tuple(out)


@lru_cache(maxsize=None)
def _layout(motors: tuple[str, ...], clock: bool, observation: str) -> ObservationLayout:
    names = OBSERVATIONS[observation] + CRITIC_EXTRAS[observation]
    chosen = [e for e in ENTRIES if (clock or not e.clock_only)
              and (e.name in names or (e.group == "critic" and not e.optional))]
    policy = _place([e for e in chosen if e.group == "policy"], 0, motors)
    critic = _place([e for e in chosen if e.group == "critic"], policy[-1].stop, motors)
    return ObservationLayout(motors, clock, observation, policy, critic)


def check_observation(observation: str) -> str:
    """``observation`` if it names an entry of :data:`OBSERVATIONS`, else a ValueError."""
    if observation not in OBSERVATIONS:
        raise ValueError(f"unknown observation {observation!r}; allowed: {', '.join(OBSERVATIONS)}")
    return observation


def observation_layout(motor_names: Sequence[str], clock: bool, observation: str = "paper") -> ObservationLayout:
    """The layout for ``motor_names`` (in action order) with or without the clock entry, of the
    policy entries ``OBSERVATIONS[observation]``; equal arguments give the same object, so every
    reader shares one."""
    motors = tuple(str(m) for m in motor_names)
    if not motors or len(set(motors)) != len(motors):
        raise ValueError(f"motor_names must be non-empty and unique, got {list(motor_names)!r}")
    return _layout(motors, bool(clock), check_observation(observation))


def observation_of_metadata(names: Sequence[str], clock: bool) -> str:
    """The name of the observation whose policy entries are ``names`` (an ONNX ``obs_layout``'s,
    in order), for the clock setting ``clock``."""
    for obs, entries in OBSERVATIONS.items():
        if tuple(n for n in entries if clock or not ENTRY[n].clock_only) == tuple(names):
            return obs
    known = "; ".join(f"{obs}: {', '.join(n for n in e if clock or not ENTRY[n].clock_only)}"
                      for obs, e in OBSERVATIONS.items())
    raise ValueError(f"the observation entries {list(names)} are none of this package's observations in "
                     f"their order ({known})")


def policy_layout(num_motors: int, clock: bool, observation: str = "paper") -> dict[str, slice]:
    """Entry name -> columns of the ``policy`` row for ``num_motors`` motors (Table 1 order for
    ``paper``: 50 / 56 / 48 / 54 columns for legs / wbc with clock and legs / wbc without)."""
    return observation_layout(_placeholder_motors(num_motors), clock, observation).policy_slices()


def critic_layout(num_motors: int, clock: bool, observation: str = "paper") -> dict[str, slice]:
    """``critic`` row: ``"policy"`` (a copy of the policy row), foot normal forces / G (left,
    right), sole-centre velocities (world, left xyz then right xyz), foot heights (left, right)
    and the passive joint angles (knee pitch, ankle pitch, ankle roll; left then right)."""
    return observation_layout(_placeholder_motors(num_motors), clock, observation).critic_slices()


def _placeholder_motors(num_motors: int) -> tuple[str, ...]:
    if isinstance(num_motors, bool) or not isinstance(num_motors, int) or num_motors < 1:
        raise ValueError(f"num_motors must be an int >= 1, got {num_motors!r}")
    return tuple(f"motor{i}" for i in range(num_motors))


__all__ = ["PER_MOTOR", "Mirror", "ObsEntry", "ENTRIES", "ENTRY", "POLICY_ENTRIES", "OBSERVATIONS", "CRITIC_EXTRAS",
           "SENSOR_ONLY", "WITH_HEIGHT_SCAN", "Block", "sensor_only", "with_height_scan",
           "ObservationLayout", "check_observation", "observation_layout", "observation_of_metadata", "policy_layout", "critic_layout", "twin"]
