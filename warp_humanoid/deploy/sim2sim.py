"""Sim-to-sim: run an exported ONNX policy in C MuJoCo (double precision) instead of mujoco_warp.

Same MJCF (``assets/humanoid_{variant}.xml``), same init keyframe, same control period
(``decimation = control_dt / physics_dt`` ``mj_step`` substeps with ctrl held; the physics step is
the metadata's ``physics_dt`` unless a rollout is given another that divides ``control_dt``,
:func:`policy_model`), same PD: the
model's position actuators, fed the Eq. (7) targets computed from the ONNX metadata. The
observation is built from the C MuJoCo state as the Warp kernel (``envs/observations.py``)
builds it, in the layout both read (``envs/observation_layout.py``, for the metadata's motor
names and clock flag), which the ``obs_layout`` stored in the ONNX file must match:

* ``y`` = pelvis world y [m]; ``dz`` = pelvis z minus the init keyframe's pelvis z [m]; on a
  terrain (``EnvConfig.terrain``, the same heightfield model: ``envs/terrain_model.task_model``)
  y from the spawn point and dz from the ground under the pelvis, as the Warp env measures them;
* ``euler`` = Cardan X1Y2Z3 (roll, pitch, yaw) of the free-joint quaternion (w, x, y, z) [rad];
* ``lin_vel`` = free-joint qvel[0:3], WORLD frame [m/s]; ``ang_vel`` = qvel[3:6], BODY (pelvis)
  frame [rad/s], what an IMU gyro measures;
* ``motor_q`` / ``motor_qd`` = motor joint qpos / qvel [rad, rad/s], in ``motor_names`` order;
* ``prev_actions`` = the previous policy output clipped to [-1, 1] (zeros after a reset);
* ``clock`` = cos, sin of 2 pi t / T with t = control steps since reset x T_s;
* ``vx_cmd`` = forward velocity command [m/s] at time t;
* the "omni" observation's ``gravity`` = R^T (0, 0, -1), ``lin_vel_heading`` = the world velocity
  turned by -psi about z, ``command`` = (v_x, v_y, yaw rate) (:func:`heading_tilt` for psi);
* ``height_scan`` = each sole centre's height above the ground at heading-frame points around the
  feet (``envs/height_scan.py``), from ``d.geom_xpos`` of the sole spheres.

Every entry but the height scan uses only qpos/qvel, so the observation matches the Warp one to
float32 precision on identical states (``tests/deploy/test_sim2sim.py``); the height scan reads the
sole-sphere positions of the last forward pass, which both engines hold after a step. Terminations
are those of Sect. 3.5, with the limits of the task's ``EnvConfig`` (``envs/terminations.py``).

This module imports neither Warp nor torch at import time (NumPy, mujoco, onnxruntime): the
deployment example builds its observations with it. Only :func:`rollout_mujoco` (through
``metrics.Rollout``) and :func:`task_config` pull in the rest of the package.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import mujoco
import numpy as np

from warp_humanoid.deploy.export import META_KEY
from warp_humanoid.envs.config import timestep_overrides
from warp_humanoid.envs.height_scan import height_scan as scan_heights, scan_offsets
from warp_humanoid.envs.integrator import DEFAULT_INTEGRATOR
from warp_humanoid.envs.observation_layout import (ENTRY, POLICY_ENTRIES, ObservationLayout, observation_layout,
                                                   observation_of_metadata)
from warp_humanoid.envs.terminations import TerminationLimits, termination_cause
from warp_humanoid.envs.terrain import Ground, TerrainConfig
from warp_humanoid.envs.terrain_model import task_model
from warp_humanoid.robot.names import SIDES, bounding_box_names, sole_sphere_names

INIT_KEY = "init"
HIP_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch")
REQUIRED_META = ("variant", "motor_names", "action_scale", "action_offset", "control_dt", "physics_dt",
                 "clock_period", "clock", "obs_layout", "num_obs", "num_actions")


# ----------------------------------------------------------------------------- policy + metadata

def check_metadata(meta: dict) -> dict:
    """Validate the deployment metadata of an ONNX policy (see ``export.deployment_metadata``);
    returns it. Raises ValueError naming what is missing or inconsistent."""
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise ValueError(f"policy metadata lacks {', '.join(missing)}: re-export it with warp_humanoid.deploy.export")
    M = int(meta["num_actions"])
    for k in ("motor_names", "action_scale", "action_offset"):
        if len(meta[k]) != M:
            raise ValueError(f"metadata {k!r} has {len(meta[k])} entries, num_actions = {M}")
    end = 0
    for name, a, b in meta["obs_layout"]:
        if name not in POLICY_ENTRIES:
            raise ValueError(f"metadata obs_layout has entry {name!r}, unknown to this observation builder "
                             f"(known: {', '.join(POLICY_ENTRIES)})")
        size = ENTRY[name].columns_for(M)
        if a != end or b - a != size:
            raise ValueError(f"metadata obs_layout entry {name!r} = [{a}, {b}) is not contiguous or not of size {size}")
        end = b
    if end != int(meta["num_obs"]):
        raise ValueError(f"metadata obs_layout covers {end} entries, num_obs = {meta['num_obs']}")
    if ("clock" in [e[0] for e in meta["obs_layout"]]) != bool(meta["clock"]):
        raise ValueError("metadata 'clock' flag disagrees with the obs_layout")
    expected = layout_of(meta).metadata()
    if [list(e) for e in meta["obs_layout"]] != expected:
        raise ValueError(f"metadata obs_layout {[e[0] for e in meta['obs_layout']]} is not this package's order "
                         f"{[e[0] for e in expected]}")
    if "height_scan" in [e[0] for e in expected]:
        offsets = meta.get("height_scan_offsets")
        if offsets is None or np.shape(offsets) != scan_offsets().shape or not np.allclose(offsets, scan_offsets()):
            raise ValueError("metadata height_scan_offsets differ from this package's scan points "
                             "(envs/height_scan.py): re-export the policy")
    return meta


def layout_of(meta: dict) -> ObservationLayout:
    """The observation layout of a policy: the one the Warp env builds for the metadata's motor
    names, clock flag and observation (named by its entries; the same object, ``observation_layout``
    is cached)."""
    clock = bool(meta["clock"])
    return observation_layout(meta["motor_names"], clock,
                              observation_of_metadata([e[0] for e in meta["obs_layout"]], clock))


def open_onnx_session(path: str | Path):
    """An onnxruntime CPU session of the ONNX file ``path``; a missing or corrupt file is an error
    that names it (FileNotFoundError, ValueError) instead of onnxruntime's ``InvalidProtobuf``."""
    import onnxruntime as ort

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"policy {str(path)!r} does not exist")
    try:
        return ort.InferenceSession(str(p), providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime raises InvalidProtobuf, Fail, InvalidGraph, ... for a file that is no model
        raise ValueError(f"policy {str(path)!r} is not a readable ONNX model ({type(e).__name__}); re-export it "
                         "with play --export") from None


def read_policy_metadata(path: str | Path) -> dict:
    """The validated ``warp_humanoid`` metadata of the ONNX file ``path`` (errors name the file)."""
    try:
        return metadata_from_session(open_onnx_session(path))
    except ValueError as e:
        if str(path) in str(e):
            raise
        raise ValueError(f"policy {str(path)!r}: {e}") from None


def metadata_from_session(session) -> dict:
    """The ``warp_humanoid`` metadata of an onnxruntime ``InferenceSession`` (validated)."""
    props = session.get_modelmeta().custom_metadata_map
    if META_KEY not in props:
        raise ValueError(f"the ONNX model has no {META_KEY!r} metadata: it was not exported by warp_humanoid")
    return check_metadata(json.loads(props[META_KEY]))


class OnnxRuntimePolicy:
    """onnxruntime (CPU) policy: obs (N, num_obs) or (num_obs,) float32 -> raw actions, same
    leading shape; ``metadata`` is the validated deployment metadata of the file."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.session = open_onnx_session(self.path)
        self.metadata = metadata_from_session(self.session)
        self.input_name = self.session.get_inputs()[0].name

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        out = self.session.run(None, {self.input_name: x[None] if single else x})[0]
        return out[0] if single else out


def actions_to_targets(actions: np.ndarray, meta: dict) -> tuple[np.ndarray, np.ndarray]:
    """(clipped actions, motor position targets [rad]) from raw policy outputs, Eq. (7):
    target = offset + scale * clip(a, -1, 1). Non-finite actions become 0, as in the Warp env."""
    a = np.asarray(actions, dtype=np.float64)
    a = np.where(np.isfinite(a), a, 0.0)
    c = float(meta.get("action_clip", 1.0))
    a = np.clip(a, -c, c)
    return a, np.asarray(meta["action_offset"]) + np.asarray(meta["action_scale"]) * a


# ----------------------------------------------------------------------------- observation

def cardan_xyz_from_quat_wxyz(q) -> np.ndarray:
    """Cardan angles (alpha, beta, gamma), X1Y2Z3 (R = Rx Ry Rz), of a body-to-world quaternion
    in MuJoCo order (w, x, y, z); the NumPy twin of ``geometry.cardan_xyz_from_quat``, same
    gimbal-lock rule (|cos beta|^2 < 1e-10: gamma = 0). Broadcasts over leading dimensions."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    n2 = w * w + x * x + y * y + z * z
    s = 2.0 / np.where(n2 < 1e-30, 1.0, n2)
    r00 = 1.0 - s * (y * y + z * z)
    r01 = s * (x * y - w * z)
    r02 = s * (x * z + w * y)
    cb2 = r00 * r00 + r01 * r01
    beta = np.arctan2(np.clip(r02, -1.0, 1.0), np.sqrt(cb2))
    gamma = np.where(cb2 >= 1e-10, np.arctan2(-r01, r00), 0.0)
    r10 = s * (x * y + w * z)
    r11 = 1.0 - s * (x * x + z * z)
    r20 = s * (x * z - w * y)
    r21 = s * (y * z + w * x)
    sg, cg = np.sin(gamma), np.cos(gamma)
    alpha = np.arctan2(r20 * sg + r21 * cg, r10 * sg + r11 * cg)
    out = np.stack([alpha, beta, gamma], -1)
    return np.where((n2 < 1e-30)[..., None], 0.0, out)


def command_at(schedule: Sequence[tuple[float, ...]], t: float) -> float:
    """Piecewise-constant command: vx of the last segment (start_s, vx[, vy, yaw_rate]) with start <= t."""
    v = schedule[0][1]
    for seg in schedule:
        if seg[0] <= t:
            v = seg[1]
    return float(v)


def command3_at(schedule: Sequence[tuple[float, ...]], t: float) -> np.ndarray:
    """(v_x, v_y, yaw rate) of the last segment with start <= t; a (start, vx) segment commands
    no v_y and no turn."""
    seg = schedule[0]
    for s in schedule:
        if s[0] <= t:
            seg = s
    return np.array([seg[1], 0.0, 0.0] if len(seg) == 2 else seg[1:4], dtype=np.float64)


def rotation_from_quat_wxyz(q) -> np.ndarray:
    """Body-to-world rotation matrix (3, 3) of a MuJoCo-ordered quaternion (normalised first)."""
    q = np.asarray(q, dtype=np.float64)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q / max(np.linalg.norm(q), 1e-300))
    return R.reshape(3, 3)


def heading_tilt(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, psi) of R = Rz(psi) Rx(roll) Ry(pitch) [rad], the NumPy twin of
    ``observations.heading_tilt``: the yaw-free tilt (from R's last row only) and the heading."""
    return np.array([math.asin(min(1.0, max(-1.0, R[2, 1]))), math.atan2(-R[2, 0], R[2, 2]),
                     math.atan2(-R[0, 1], R[1, 1])])


def heading_velocity(R: np.ndarray, lin_vel_world, ang_vel_body) -> np.ndarray:
    """(v_x, v_y, yaw rate): the world velocity in the heading frame [m/s] and the angular
    velocity about world z [rad/s] (what the omnidirectional command asks for)."""
    psi = heading_tilt(R)[2]
    c, s = math.cos(psi), math.sin(psi)
    v = np.asarray(lin_vel_world, dtype=np.float64)
    return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], float(R[2] @ np.asarray(ang_vel_body))])


ENTRY_INPUTS: dict[str, tuple[str, ...]] = {
    "y": ("y",), "dz": ("dz",), "euler": ("quat_wxyz",), "gravity": ("quat_wxyz",), "lin_vel": ("lin_vel_world",),
    "lin_vel_heading": ("quat_wxyz", "lin_vel_world", "ang_vel_body"), "ang_vel": ("ang_vel_body",),
    "motor_q": ("motor_q",), "motor_qd": ("motor_qd",), "prev_actions": ("prev_actions",), "clock": ("t",),
    "vx_cmd": ("vx_cmd",), "command": ("command",), "height_scan": ("height_scan",),
}
"""The :func:`build_observation` inputs each policy entry reads: y, dz and the world linear
velocity come from a state estimator, the quaternion and gyro from the IMU, the motor angles and
velocities from the encoders, the height scan from a range sensor or an elevation map."""


def policy_inputs(meta: dict) -> tuple[str, ...]:
    """The :func:`build_observation` inputs the policy of ``meta`` needs (its ``obs_layout``
    entries' :data:`ENTRY_INPUTS`, in first-use order): what a deployment must measure."""
    out: list[str] = []
    for b in layout_of(meta).policy:
        out += [k for k in ENTRY_INPUTS[b.name] if k not in out]
    return tuple(out)


def build_observation(meta: dict, *, quat_wxyz, ang_vel_body, motor_q, motor_qd, prev_actions, t: float,
                      vx_cmd: float, y: Optional[float] = None, dz: Optional[float] = None, lin_vel_world=None,
                      command=None, height_scan=None) -> np.ndarray:
    """The policy observation (float32, (num_obs,)) from sensor-level quantities, in the order of
    the policy's observation layout (:func:`layout_of`, which ``check_metadata`` holds the file's
    ``obs_layout`` to); only the entries of that layout are computed (:func:`policy_inputs`), so
    ``y``, ``dz`` and ``lin_vel_world`` may be None for a policy that does not observe them.
    Units and frames as in the module docstring; ``t`` = control steps since the episode (or
    controller) start x control_dt [s]; ``command``: (v_x, v_y, yaw rate) of the "omni"
    observation (None: (vx_cmd, 0, 0)); ``height_scan``: (NUM_SCAN,) [m] of the scan observations
    (:func:`height_scan_from_mujoco`)."""
    M = int(meta["num_actions"])
    given = {"y": y, "dz": dz, "quat_wxyz": quat_wxyz, "lin_vel_world": lin_vel_world, "ang_vel_body": ang_vel_body,
             "motor_q": motor_q, "motor_qd": motor_qd, "prev_actions": prev_actions, "t": t, "vx_cmd": vx_cmd,
             "command": [vx_cmd, 0.0, 0.0] if command is None else command, "height_scan": height_scan}
    layout = layout_of(meta)
    missing = [k for k in policy_inputs(meta) if given[k] is None]
    if missing:
        raise ValueError(f"the policy's observation ({', '.join(b.name for b in layout.policy)}) needs "
                         f"{', '.join(missing)}")
    R = lambda: rotation_from_quat_wxyz(quat_wxyz)
    parts = {
        "y": lambda: [y], "dz": lambda: [dz], "euler": lambda: cardan_xyz_from_quat_wxyz(quat_wxyz),
        "gravity": lambda: -R()[2], "lin_vel": lambda: lin_vel_world,
        "lin_vel_heading": lambda: np.r_[heading_velocity(R(), lin_vel_world, ang_vel_body)[:2], lin_vel_world[2]],
        "ang_vel": lambda: ang_vel_body, "motor_q": lambda: motor_q, "motor_qd": lambda: motor_qd,
        "prev_actions": lambda: prev_actions, "vx_cmd": lambda: [vx_cmd], "command": lambda: given["command"],
        "height_scan": lambda: height_scan,
        "clock": lambda: [math.cos(2.0 * math.pi * t / float(meta["clock_period"])),
                          math.sin(2.0 * math.pi * t / float(meta["clock_period"]))],
    }
    obs = np.empty(layout.num_policy, dtype=np.float64)
    for b in layout.policy:
        v = np.asarray(parts[b.name](), dtype=np.float64).reshape(-1)
        if v.size != b.stop - b.start:
            raise ValueError(f"observation entry {b.name!r} has {v.size} values, the layout wants {b.stop - b.start} "
                             f"(num_actions = {M})")
        obs[b.slice] = v
    return obs.astype(np.float32)


@dataclass(frozen=True)
class ModelIndex:
    """Addresses in a C MjModel of everything the observation and the rollout read."""

    pelvis_qadr: int
    pelvis_dadr: int
    init_z: float
    motor_qadr: np.ndarray
    motor_dadr: np.ndarray
    actuator_ids: np.ndarray
    sole_geoms: np.ndarray
    """(2, 4) geom ids of the sole spheres, left foot then right (``names.sole_sphere_names``)."""

    @classmethod
    def from_model(cls, m: mujoco.MjModel, meta: dict) -> "ModelIndex":
        def jid(name):
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if i < 0:
                raise ValueError(f"the model has no joint {name!r} named in the policy metadata")
            return i
        pelvis = jid("pelvis")
        key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, INIT_KEY)
        if key < 0:
            raise ValueError(f"the model has no keyframe {INIT_KEY!r}")
        qadr = int(m.jnt_qposadr[pelvis])
        acts = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in meta["motor_names"]]
        if min(acts) < 0:
            raise ValueError(f"the model lacks actuators of {meta['motor_names']}")
        soles = np.array([[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in sole_sphere_names(s)]
                          for s in SIDES])
        if soles.min() < 0:
            raise ValueError("the model lacks the sole spheres of names.sole_sphere_names")
        return cls(qadr, int(m.jnt_dofadr[pelvis]), float(m.key_qpos[key, qadr + 2]),
                   np.array([m.jnt_qposadr[jid(n)] for n in meta["motor_names"]]),
                   np.array([m.jnt_dofadr[jid(n)] for n in meta["motor_names"]]), np.array(acts), soles)


TASK_TERRAIN = "task"
"""``terrain`` argument of the rollouts: the terrain of the task's ``EnvConfig`` (a terrain task's
training grid). Their default is None, the flat plane: every target but a terrain test's is a
flat-ground target (issue 47: a terrain policy "keeps every flat-ground target"), and the grid's
flat first row is a heightfield, whose per-prism contacts in C MuJoCo change how the feet are held
(docs/results.md, "Terrain"); ``evaluate --terrain`` names the test terrains."""


def task_ground(task: str, terrain=TASK_TERRAIN) -> Ground:
    """The ground a C MuJoCo rollout of ``task`` runs on: ``terrain`` None (flat), a
    ``TerrainConfig``, a preset name of ``envs.terrain.TERRAINS``, or :data:`TASK_TERRAIN` (the
    task's ``EnvConfig.terrain``)."""
    if isinstance(terrain, str) and terrain == TASK_TERRAIN:
        return Ground(task_config(task).terrain)
    return Ground(TerrainConfig.of(terrain))


def pelvis_y_dz(qpos, index: "ModelIndex", ground: Ground, origin) -> tuple[float, float]:
    """(y [m] from the spawn point ``origin`` (x, y, z), dz [m]: pelvis z minus the ground height
    under the pelvis minus the init keyframe's pelvis height): what the terminations and the
    observation read; on the flat plane world y and z minus the keyframe's z."""
    a = index.pelvis_qadr
    return (float(qpos[a + 1] - origin[1]),
            float(qpos[a + 2] - ground.height(qpos[a], qpos[a + 1]) - index.init_z))


def height_scan_from_mujoco(d: mujoco.MjData, index: "ModelIndex", ground: Ground) -> np.ndarray:
    """The ``height_scan`` entry (``envs/height_scan.py``) of a C MuJoCo state: the sole centres (mean
    of each foot's sole-sphere ``geom_xpos``) above ``ground`` at the scan points of the pelvis heading."""
    a = index.pelvis_qadr
    psi = heading_tilt(rotation_from_quat_wxyz(d.qpos[a + 3:a + 7]))[2]
    return scan_heights(d.geom_xpos[index.sole_geoms].mean(axis=1), psi, ground.height)


def observation_from_mujoco(m: mujoco.MjModel, d: mujoco.MjData, prev_actions, t: float, vx_cmd: float,
                            metadata: dict, index: Optional[ModelIndex] = None, command=None,
                            ground: Optional[Ground] = None, origin=None) -> np.ndarray:
    """The Warp env's policy observation computed from a C MuJoCo state (float32 (num_obs,)).

    ``prev_actions``: the last clipped actions (zeros at episode start); ``t``: control steps
    since reset x control_dt [s]; ``vx_cmd``: command [m/s]; ``index``: precomputed addresses
    (computed from ``m`` if None); ``command``: (v_x, v_y, yaw rate) for the "omni" observation;
    ``ground``, ``origin``: the terrain and the spawn point (None: the flat plane, the origin).
    Reads ``d.qpos`` / ``d.qvel``, and ``d.geom_xpos`` for a height scan."""
    ix = index or ModelIndex.from_model(m, metadata)
    a, v = ix.pelvis_qadr, ix.pelvis_dadr
    ground = ground or Ground(None)
    y, dz = pelvis_y_dz(d.qpos, ix, ground, np.zeros(3) if origin is None else origin)
    scan = height_scan_from_mujoco(d, ix, ground) if "height_scan" in policy_inputs(metadata) else None
    return build_observation(metadata, y=y, dz=dz, quat_wxyz=d.qpos[a + 3:a + 7],
                             lin_vel_world=d.qvel[v:v + 3], ang_vel_body=d.qvel[v + 3:v + 6],
                             motor_q=d.qpos[ix.motor_qadr], motor_qd=d.qvel[ix.motor_dadr],
                             prev_actions=prev_actions, t=t, vx_cmd=vx_cmd, command=command, height_scan=scan)


# ----------------------------------------------------------------------------- C MuJoCo episode pieces

def reset_to_init(m: mujoco.MjModel, d: mujoco.MjData, rng: np.random.Generator, noise_hip: float = 0.0,
                  noise_yaw: float = 0.0, origin=None) -> None:
    """The Warp env's reset in C MuJoCo: init keyframe (qpos, zero qvel, ctrl), the pelvis moved by
    the spawn point ``origin`` (x, y, ground height [m]; None: none), uniform noise of
    half-width ``noise_hip`` [rad] on the six hip joints (their PD targets follow) and
    ``noise_yaw`` [rad] on the pelvis heading, then ``mj_forward``. (NumPy's RNG, not Warp's:
    the same distribution, not the same draws.)"""
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, INIT_KEY))
    if origin is not None:
        p = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "pelvis")]
        d.qpos[p:p + 3] += np.asarray(origin, dtype=np.float64)
    for s in SIDES:
        for j in HIP_JOINTS:
            name = f"{s}_{j}"
            q = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]
            d.qpos[q] += noise_hip * rng.uniform(-1.0, 1.0)
            d.ctrl[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)] = d.qpos[q]
    psi = noise_yaw * rng.uniform(-1.0, 1.0)
    a = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "pelvis")] + 3
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.array([math.cos(0.5 * psi), 0.0, 0.0, math.sin(0.5 * psi)]), d.qpos[a:a + 4].copy())
    d.qpos[a:a + 4] = out
    mujoco.mj_forward(m, d)


class FootSensors:
    """Per-foot sole contact normal force (sum over the four sole spheres of the contact-frame
    normal component of ``mj_contactForce``, as the env does) [N], foot body positions [m] and the
    left/right leg bounding-box overlap flag (Sect. 2.4)."""

    def __init__(self, m: mujoco.MjModel):
        gid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)
        self.geom_foot = [-1] * m.ngeom                    # foot (0 left, 1 right) of each geom, -1: none
        for k, s in enumerate(SIDES):
            for n in sole_sphere_names(s):
                self.geom_foot[gid(n)] = k
        self.foot_body = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{s}_foot") for s in SIDES])
        self.boxes = [[gid(n) for n in bounding_box_names(s)] for s in SIDES]
        self._f = np.zeros(6)

    def normal_forces(self, m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
        fn, foot = [0.0, 0.0], self.geom_foot
        for i, (g1, g2) in enumerate(d.contact.geom.tolist()):   # one read of the contact array
            side = foot[g1] if foot[g1] >= 0 else foot[g2]
            if side >= 0:
                mujoco.mj_contactForce(m, d, i, self._f)
                fn[side] += self._f[0]
        return np.array(fn)

    def overlap(self, m: mujoco.MjModel, d: mujoco.MjData) -> bool:
        for gi in self.boxes[0]:
            for gj in self.boxes[1]:
                if obb_overlap(d.geom_xpos[gi], d.geom_xmat[gi].reshape(3, 3), m.geom_size[gi],
                               d.geom_xpos[gj], d.geom_xmat[gj].reshape(3, 3), m.geom_size[gj]):
                    return True
        return False


_NEXT, _PREV = [1, 2, 0], [2, 0, 1]
"""Component orders of the cross product u x v = u[next] v[prev] - u[prev] v[next] (np.cross is
several times slower on 3-vectors)."""


def obb_overlap(c1, R1, h1, c2, R2, h2) -> bool:
    """Separating-axis test of two oriented boxes (columns of R = box axes in world, h =
    half-extents); touching counts as overlap. NumPy twin of ``geometry.obb_overlap``: the 15
    candidate axes (each box's 3 face normals, their 9 cross products, near-parallel pairs
    skipped) tested at once."""
    a, b = np.asarray(R1).T, np.asarray(R2).T
    cross = (a[:, None, _NEXT] * b[None, :, _PREV] - a[:, None, _PREV] * b[None, :, _NEXT]).reshape(9, 3)
    axes = np.concatenate([a, b, cross[(cross * cross).sum(axis=1) > 1e-6]])
    reach = np.abs(axes @ a.T) @ np.asarray(h1) + np.abs(axes @ b.T) @ np.asarray(h2)
    return not bool((np.abs(axes @ (np.asarray(c2) - np.asarray(c1))) > reach).any())


class MujocoEpisode:
    """One C MuJoCo instance run by a policy one control step at a time, the command given per
    step (interactive play, the scripted course). ``policy``: ONNX path or a callable with a
    ``metadata`` attribute; ``limits``: termination limits (None: the metadata task's);
    ``physics_dt``: the physics step [s] (None: the metadata's, :func:`policy_model`); ``terrain``:
    the ground (:func:`task_ground`; None, the default: the flat plane; the instance spawns where
    world 0 of one would); ``integrator``: None = the model's Euler (:func:`policy_model`)."""

    def __init__(self, policy, seed: int = 0, noise_hip: float = 0.02, noise_yaw: float = 0.02,
                 limits: Optional[TerminationLimits] = None, physics_dt: Optional[float] = None,
                 terrain=None, integrator: Optional[str] = None):
        self.policy = OnnxRuntimePolicy(policy) if isinstance(policy, (str, Path)) else policy
        self.meta = check_metadata(self.policy.metadata)
        self.limits = task_config(self.meta["task"]).termination if limits is None else limits
        self.ground = task_ground(self.meta["task"], terrain)
        self.origin = self.ground.spawn(0, 1)
        self.m = policy_model(self.meta, physics_dt, self.ground.cfg, integrator)
        self.decimation = check_model_matches(self.m, self.meta)
        self.index = ModelIndex.from_model(self.m, self.meta)
        self.feet = FootSensors(self.m)
        self.control_dt = float(self.meta["control_dt"])
        self.noise = (noise_hip, noise_yaw)
        self.d = mujoco.MjData(self.m)
        self.reset(seed)

    def reset(self, seed: int = 0) -> None:
        reset_to_init(self.m, self.d, np.random.default_rng(seed), *self.noise, origin=self.origin)
        self.prev = np.zeros(int(self.meta["num_actions"]))
        self.steps = 0

    @property
    def time(self) -> float:
        """Control steps since reset x control_dt [s]."""
        return self.steps * self.control_dt

    def step(self, command) -> None:
        """One control step under ``command`` (v_x, v_y [m/s], yaw rate [rad/s]), its planar part held
        to the terrain's speed cap under the pelvis (``Ground.command``), as the Warp env does."""
        a = self.index.pelvis_qadr
        c = self.ground.command(self.d.qpos[a], self.d.qpos[a + 1], command)
        obs = observation_from_mujoco(self.m, self.d, self.prev, self.time, float(c[0]), self.meta, self.index,
                                      command=c, ground=self.ground, origin=self.origin)
        self.prev, targets = actions_to_targets(self.policy(obs[None])[0], self.meta)
        self.d.ctrl[self.index.actuator_ids] = targets
        for _ in range(self.decimation):
            mujoco.mj_step(self.m, self.d)
        self.steps += 1

    def rotation(self) -> np.ndarray:
        a = self.index.pelvis_qadr
        return rotation_from_quat_wxyz(self.d.qpos[a + 3:a + 7])

    def velocity(self) -> np.ndarray:
        """(v_x, v_y [m/s] in the heading frame, yaw rate [rad/s] about world z)."""
        v = self.index.pelvis_dadr
        return heading_velocity(self.rotation(), self.d.qvel[v:v + 3], self.d.qvel[v + 3:v + 6])

    def tilt(self) -> np.ndarray:
        """(roll, pitch, psi) of the heading frame [rad] (:func:`heading_tilt`)."""
        return heading_tilt(self.rotation())

    def contact(self) -> np.ndarray:
        """(2,) bool sole contact (left, right)."""
        return self.feet.normal_forces(self.m, self.d) > 0.0

    def termination(self) -> Optional[str]:
        """The Sect. 3.5 cause that ends the episode now (yaw-free limits: heading-frame tilt), or None."""
        a = self.index.pelvis_qadr
        q = self.d.qpos
        finite = bool(np.all(np.isfinite(q)) and np.all(np.isfinite(self.d.qvel)))
        if not finite:
            return "nonfinite"
        angles = self.tilt()[:2] if self.limits.yaw_free else cardan_xyz_from_quat_wxyz(q[a + 3:a + 7])
        return termination_cause(*pelvis_y_dz(q, self.index, self.ground, self.origin), angles, finite, self.limits)


# ----------------------------------------------------------------------------- rollout

def task_config(task: str):
    """The ``EnvConfig`` of a registered task: its command schedule and termination limits."""
    from warp_humanoid.envs.registry import make_task_config

    return make_task_config(task)


def check_policy_task(meta: dict, task: str) -> None:
    """Raise ValueError if a policy cannot run the observations of ``task`` (other model variant
    or clock setting), as ``policy_io.load_policy`` does for the Warp env."""
    from warp_humanoid.envs.registry import make_task_config

    cfg = make_task_config(task)
    if (cfg.variant, bool(cfg.clock)) != (meta["variant"], bool(meta["clock"])):
        raise ValueError(f"policy of task {meta.get('task')!r} (variant {meta['variant']!r}, clock {meta['clock']}) "
                         f"cannot run task {task!r} (variant {cfg.variant!r}, clock {cfg.clock}): it belongs to "
                         "another task")


def policy_model(meta: dict, physics_dt: Optional[float] = None, terrain=None,
                 integrator: Optional[str] = None) -> mujoco.MjModel:
    """The C model of the policy's variant on ``terrain`` (a ``TerrainConfig``; None: the flat
    floor, ``envs/terrain_model.task_model``), stepping at ``physics_dt`` [s]; None keeps the
    metadata's ``physics_dt`` (the model's own step at export, 1 ms). Any step that divides the
    control period runs the same control law (:func:`check_model_matches` derives the decimation);
    the metadata's ``training_physics_dt``, where given, is the step the policy learnt at.
    ``integrator`` (``envs/integrator.py``): None keeps the model's Euler, the robot-independent
    judge, whatever the policy trained with (the metadata's ``training_integrator``)."""
    m = task_model(meta["variant"], terrain, integrator or DEFAULT_INTEGRATOR)
    m.opt.timestep = float(meta["physics_dt"] if physics_dt is None else physics_dt)
    return m


def check_model_matches(m: mujoco.MjModel, meta: dict) -> int:
    """Check the C model against the policy metadata (actuators, motor limits) and return the
    decimation: the ``mj_step`` substeps of one control period at the model's timestep, which
    must divide ``control_dt`` (ValueError otherwise)."""
    ix = ModelIndex.from_model(m, meta)
    dec = timestep_overrides(float(m.opt.timestep), float(meta["control_dt"]))["decimation"]
    if "motor_lower" in meta:
        lo, hi = m.actuator_ctrlrange[ix.actuator_ids, 0], m.actuator_ctrlrange[ix.actuator_ids, 1]
        if not (np.allclose(lo, meta["motor_lower"], atol=1e-6) and np.allclose(hi, meta["motor_upper"], atol=1e-6)):
            raise ValueError("the model's actuator ctrlrange differs from the policy's motor limits: the ONNX "
                             "was exported for another version of the robot model")
    return dec


def pelvis_angles_and_vx(quat_wxyz, qvel_free, yaw_free: bool) -> tuple[np.ndarray, float]:
    """What a rollout records of the pelvis, as the Warp env's ``pelvis_euler`` and
    ``pelvis_velocity[:, 0]`` define it: Cardan X1Y2Z3 angles and world v_x, or, in the yaw-free
    "heading" geometry, (roll, pitch, 0) of the heading frame and v_x in the heading frame.
    ``qvel_free``: the free joint's 6 velocities (world linear, body angular)."""
    if not yaw_free:
        return cardan_xyz_from_quat_wxyz(quat_wxyz), float(qvel_free[0])
    R = rotation_from_quat_wxyz(quat_wxyz)
    roll, pitch, _ = heading_tilt(R)
    return np.array([roll, pitch, 0.0]), float(heading_velocity(R, qvel_free[:3], qvel_free[3:6])[0])


def rollout_mujoco(policy: str | Path | Callable, duration_s: float, num_instances: int = 1,
                   schedule: Optional[Sequence[tuple[float, float]]] = None, seed: int = 0,
                   noise_hip: float = 0.02, noise_yaw: float = 0.02, qpos_frames: Optional[list] = None,
                   task: Optional[str] = None, limits: Optional[TerminationLimits] = None,
                   physics_rate: bool = False, perturb=None, physics_dt: Optional[float] = None,
                   terrain=None, integrator: Optional[str] = None):
    """Run ``policy`` (ONNX path, or a callable obs -> actions with a ``metadata`` dict attribute)
    for ``duration_s`` seconds in ``num_instances`` independent C MuJoCo instances, one after
    the other, and record a ``metrics.Rollout`` (the same arrays ``rollout.record_rollout`` records,
    so ``gait_metrics`` apply).

    ``schedule``: command segments (start_s, vx); None = the first schedule of ``task`` (default:
    the metadata's task), which must fit the policy (:func:`check_policy_task`); ``limits``:
    the Sect. 3.5 termination limits, None = that task's (``EnvConfig.termination``).
    Instance i resets with NumPy seed ``seed + i`` and the reset noise half-widths (the Warp env's
    defaults). An instance that terminates (Sect. 3.5) stops there: ``alive`` is False from that
    step on and its later samples repeat the terminal ones. ``qpos_frames`` (a list) receives
    instance 0's qpos every control step. ``physics_rate``: also record every ``mj_step``
    (``physics_rate.MujocoSubstepRecorder``) into ``Rollout.physics``. ``perturb``: a fixed test
    perturbation (``analysis.robustness.MujocoPerturbation``) applied to the model, the targets,
    the pelvis velocity and the observations as the Warp env applies it. ``physics_dt``: the
    physics step [s], None = the metadata's (:func:`policy_model`); the control period stays
    ``control_dt``, so a finer step runs more substeps per control step. ``terrain``: the ground
    (:func:`task_ground`: by default the flat plane, :data:`TASK_TERRAIN` the task's); instance i
    spawns where world i of ``num_instances`` Warp worlds would (``Ground.spawn``), its terminations
    measure dz from the ground under the pelvis, and its command is held to the speed cap of the
    patch under the pelvis (``Ground.command``; ``vx_cmd`` records the held command). ``integrator``: None = the model's Euler (:func:`policy_model`)."""
    from warp_humanoid.analysis.metrics import Rollout
    from warp_humanoid.analysis.physics_rate import MujocoSubstepRecorder, PhysicsRateRecord
    from warp_humanoid.robot.spec import default_spec

    pol = OnnxRuntimePolicy(policy) if isinstance(policy, (str, Path)) else policy
    meta = check_metadata(pol.metadata)
    steps = int(round(duration_s / float(meta["control_dt"])))
    if steps < 2:
        raise ValueError(f"duration_s = {duration_s} s is shorter than two control periods ({meta['control_dt']} s)")
    if isinstance(num_instances, bool) or not isinstance(num_instances, int) or num_instances < 1:
        raise ValueError(f"num_instances must be an int >= 1, got {num_instances!r}")
    if task is not None and task != meta.get("task"):
        check_policy_task(meta, task)
    if schedule is None or limits is None:
        cfg = task_config(task or meta["task"])
        schedule = cfg.command_schedule if schedule is None else schedule
        limits = cfg.termination if limits is None else limits
    schedule = tuple((float(t0), float(v)) for t0, v in schedule)
    if not schedule or schedule[0][0] != 0.0:
        raise ValueError(f"schedule must be (start_s, vx) segments, the first starting at 0 s, got {schedule!r}")
    ground = task_ground(task or meta["task"], terrain)
    m = policy_model(meta, physics_dt, ground.cfg, integrator)
    if perturb is not None:
        if not math.isclose(float(perturb.physics_dt), float(m.opt.timestep), rel_tol=1e-9):
            raise ValueError(f"the perturbation counts substeps of {perturb.physics_dt} s, the rollout steps "
                             f"{m.opt.timestep} s: give both the same physics_dt")
        perturb.apply_model(m)
    dec = check_model_matches(m, meta)
    ix = ModelIndex.from_model(m, meta)
    feet = FootSensors(m)
    dt, M, W = float(meta["control_dt"]), int(meta["num_actions"]), num_instances
    rec = {"vx": np.zeros((steps, W)), "vx_cmd": np.zeros((steps, W)), "euler": np.zeros((steps, W, 3)),
           "motor_q": np.zeros((steps, W, M)), "tau": np.zeros((steps, W, M)), "fn": np.zeros((steps, W, 2)),
           "foot_pos": np.zeros((steps, W, 2, 3)), "contact": np.zeros((steps, W, 2), bool),
           "overlap": np.zeros((steps, W), bool), "alive": np.zeros((steps, W), bool)}
    sub = MujocoSubstepRecorder(m, ix.actuator_ids, dec) if physics_rate else None
    if sub is not None:
        rec.update({"peak_ratio": np.zeros((steps, W, M)), "clamped": np.zeros((steps, W, M), bool),
                    "sub_contact": np.zeros((steps, W, dec, 2), bool), "loop_residual": np.zeros((steps, W)),
                    "envelope_ratio": np.zeros((steps, W, M))})
    a0, v0 = ix.pelvis_qadr, ix.pelvis_dadr
    for w in range(W):
        d = mujoco.MjData(m)
        origin = ground.spawn(w, W)
        reset_to_init(m, d, np.random.default_rng(seed + w), noise_hip, noise_yaw, origin=origin)
        if perturb is not None:
            perturb.begin(d, ix.actuator_ids, w)
        prev = np.zeros(M)
        vx_cmd = ground.command(d.qpos[a0], d.qpos[a0 + 1], [command_at(schedule, 0.0)])[0]
        for k in range(steps):
            obs = observation_from_mujoco(m, d, prev, k * dt, vx_cmd, meta, ix, ground=ground, origin=origin)
            if perturb is not None:
                obs = perturb.observe(obs)
                perturb.push(d, k, v0, float(meta["clock_period"]))
            prev, targets = actions_to_targets(pol(obs[None])[0], meta)
            d.ctrl[ix.actuator_ids] = targets
            fn = None
            for s in range(dec):
                if perturb is not None:
                    d.ctrl[ix.actuator_ids] = perturb.ctrl(targets, s)
                mujoco.mj_step(m, d)
                if sub is not None:
                    fn = feet.normal_forces(m, d)
                    sub.record(d, s, fn > 0.0)
            if sub is not None:
                (rec["peak_ratio"][k, w], rec["clamped"][k, w], rec["sub_contact"][k, w],
                 rec["loop_residual"][k, w]) = sub.finish()
                rec["envelope_ratio"][k, w] = sub.last_envelope_ratio
            if w == 0 and qpos_frames is not None:
                qpos_frames.append(d.qpos.copy())
            t = (k + 1) * dt
            euler, vx = pelvis_angles_and_vx(d.qpos[a0 + 3:a0 + 7], d.qvel[v0:v0 + 6], limits.yaw_free)
            fn = feet.normal_forces(m, d) if fn is None else fn   # the last substep's, recorded already
            rec["vx"][k, w], rec["euler"][k, w] = vx, euler
            # the command at t, after the step: recorded, and what the next step observes
            vx_cmd = ground.command(d.qpos[a0], d.qpos[a0 + 1], [command_at(schedule, t)])[0]
            rec["vx_cmd"][k, w] = vx_cmd
            rec["motor_q"][k, w], rec["tau"][k, w] = d.qpos[ix.motor_qadr], d.actuator_force[ix.actuator_ids]
            rec["fn"][k, w], rec["contact"][k, w] = fn, fn > 0.0
            rec["foot_pos"][k, w] = d.xpos[feet.foot_body]
            rec["overlap"][k, w] = feet.overlap(m, d)
            finite = bool(np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)))
            cause = termination_cause(*pelvis_y_dz(d.qpos, ix, ground, origin), euler, finite, limits)
            rec["alive"][k, w] = cause is None
            if cause is not None:
                for key in rec:
                    if key != "alive":
                        rec[key][k + 1:, w] = rec[key][k, w]
                break
    limits = m.actuator_forcerange[ix.actuator_ids, 1]
    physics = None if sub is None else PhysicsRateRecord(
        physics_dt=float(m.opt.timestep), peak_ratio=rec["peak_ratio"], clamped=rec["clamped"],
        contact=rec["sub_contact"], loop_residual=rec["loop_residual"], envelope_ratio=rec["envelope_ratio"])
    return Rollout(t=(np.arange(steps) + 1) * dt, vx=rec["vx"], vx_cmd=rec["vx_cmd"], pelvis_euler=rec["euler"],
                   motor_q=rec["motor_q"], motor_tau=rec["tau"], torque_limit=limits, foot_fn=rec["fn"],
                   foot_pos=rec["foot_pos"], contact=rec["contact"], overlap=rec["overlap"], alive=rec["alive"],
                   robot_weight=float(default_spec().weight()), wbc=meta["variant"] == "wbc", physics=physics)


__all__ = ["META_KEY", "check_metadata", "layout_of", "open_onnx_session", "read_policy_metadata", "metadata_from_session",
           "OnnxRuntimePolicy", "actions_to_targets", "cardan_xyz_from_quat_wxyz", "command_at", "command3_at",
           "rotation_from_quat_wxyz", "heading_tilt", "heading_velocity", "pelvis_angles_and_vx", "MujocoEpisode",
           "build_observation", "ENTRY_INPUTS", "policy_inputs",
           "ModelIndex", "height_scan_from_mujoco", "observation_from_mujoco", "reset_to_init", "termination_cause",
           "FootSensors", "obb_overlap",
           "task_config", "check_policy_task", "policy_model", "check_model_matches", "rollout_mujoco",
           "TASK_TERRAIN", "task_ground", "pelvis_y_dz"]
