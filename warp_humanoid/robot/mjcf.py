"""Generate the humanoid MJCF from :mod:`warp_humanoid.robot.spec` with ``mujoco.MjSpec``.

Topology (Sect. 2.2, Fig. 2), per leg: pelvis -> hip yaw -> hip roll -> hip pitch (thigh) ->
knee pitch (shank) -> ankle pitch (u-joint body) -> ankle roll (foot). The knee motor on the thigh
drives a crank AC; the rod CD hangs from C on a two-hinge universal joint and is closed onto the
shank lever at D by a ``connect`` equality (together a spherical-spherical rod without its idle
spin). The ankle upper and lower motors on the shank drive cranks NP; rods PQ are closed onto the
foot at Q the same way. All joint angles zero is a consistent closed configuration; the ``init``
keyframe holds the knee-forward initial pose of Table 4 with the loops closed.

Only the eight sole spheres collide (with the floor); two non-colliding boxes per leg (foot and
ankle upper rod) serve the leg-leg overlap test (Sect. 2.4).

    python -m warp_humanoid.robot.mjcf            # rewrite assets/humanoid_{legs,wbc}.xml
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from warp_humanoid.robot.kinematics import LegKinematics
from warp_humanoid.robot.names import bounding_box_names, sole_sphere_names
from warp_humanoid.robot.spec import ASSETS_DIR, RobotSpec, default_spec

VARIANTS = ("legs", "wbc")
LINKAGE_MOTOR_MARGIN = 0.05  # crank joint range beyond the actuated range [rad]: the passive joints' stops bind first
# Universal-joint ranges of every rod [rad] (tests check they are never reached): the pitch hinge
# follows the crank's large rotation relative to the nearly parallel rod, the tilt hinge stays small.
ROD_HINGE_RANGE = {"u1": 2.8, "u2": 0.8}


def asset_path(variant: str) -> Path:
    if variant not in VARIANTS:
        raise ValueError(f"unknown model variant {variant!r}; allowed: {', '.join(VARIANTS)}")
    return ASSETS_DIR / f"humanoid_{variant}.xml"


def _box_inertia(m: float, half: tuple[float, float, float]) -> list[float]:
    x, y, z = (2.0 * h for h in half)
    return [m * (y * y + z * z) / 12.0, m * (x * x + z * z) / 12.0, m * (x * x + y * y) / 12.0]


def _set_inertial(body, mass: float, com, half) -> None:
    body.explicitinertial = True
    body.mass = mass
    body.ipos = list(com)
    body.inertia = _box_inertia(mass, half)


def _quat_z_to(v: np.ndarray) -> list[float]:
    """Quaternion rotating +z onto direction v (for capsules/boxes along a rod)."""
    v = v / np.linalg.norm(v)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, v)
    s = np.linalg.norm(axis)
    if s < 1e-12:
        return [1.0, 0.0, 0.0, 0.0] if v[2] > 0 else [0.0, 1.0, 0.0, 0.0]
    ang = np.arctan2(s, float(z @ v))
    axis /= s
    return [float(np.cos(ang / 2))] + list(np.sin(ang / 2) * axis)


def _visual(body, gtype, size, pos=(0, 0, 0), quat=None, rgba=(0.7, 0.7, 0.75, 1), name=None, fromto=None):
    g = body.add_geom()
    if name:
        g.name = name
    g.type = gtype
    g.size = list(size) + [0.0] * (3 - len(size))
    if fromto is not None:
        g.fromto = list(fromto)
    else:
        g.pos = list(pos)
        if quat is not None:
            g.quat = list(quat)
    g.contype = 0
    g.conaffinity = 0
    g.rgba = list(rgba)
    g.group = 1
    g.mass = 0.0
    return g


def _hinge(body, name, axis, limits, armature=0.0, damping=0.0):
    j = body.add_joint()
    j.name = name
    j.type = mujoco.mjtJoint.mjJNT_HINGE
    j.axis = list(axis)
    j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    j.range = [float(limits[0]), float(limits[1])]
    j.armature = armature
    j.damping = [damping, 0.0, 0.0]
    return j


def _rod(parent, name: str, pos: np.ndarray, vec: np.ndarray, spec: RobotSpec, box_name: str | None = None):
    """A rod body hanging from ``pos`` (in the parent/crank frame) along ``vec`` on a universal
    joint: first a pitch hinge (y), then a hinge perpendicular to y and the rod."""
    rod = parent.add_body()
    rod.name = name
    rod.pos = list(pos)
    length = float(np.linalg.norm(vec))
    _set_inertial(rod, spec.body.m_rod, vec / 2, (0.005, 0.005, length / 2))
    e2 = np.cross([0.0, 1.0, 0.0], vec)
    e2 /= np.linalg.norm(e2)
    for suffix, axis in (("u1", [0.0, 1.0, 0.0]), ("u2", e2)):
        lim = ROD_HINGE_RANGE[suffix]
        _hinge(rod, f"{name}_{suffix}", axis, (-lim, lim), armature=5e-4, damping=0.02)
    _visual(rod, mujoco.mjtGeom.mjGEOM_CAPSULE, [0.006], fromto=[0, 0, 0, *vec], rgba=(0.85, 0.55, 0.2, 1))
    if box_name:
        g = _visual(rod, mujoco.mjtGeom.mjGEOM_BOX, [0.015, 0.015, length / 2], pos=vec / 2, quat=_quat_z_to(vec),
                    rgba=(0.2, 0.8, 0.2, 0.15), name=box_name)
        g.group = 3
    return rod


def _crank(parent, name: str, pos, tip: np.ndarray, axis, limits, spec: RobotSpec, motor):
    crank = parent.add_body()
    crank.name = f"{name}_crank"
    crank.pos = list(pos)
    _set_inertial(crank, spec.body.m_crank, tip / 2, (0.01, 0.01, max(float(np.linalg.norm(tip)) / 2, 0.01)))
    _hinge(crank, name, axis, limits, armature=motor.armature)
    _visual(crank, mujoco.mjtGeom.mjGEOM_CAPSULE, [0.009], fromto=[0, 0, 0, *tip], rgba=(0.3, 0.3, 0.35, 1))
    return crank


def _connect(spec_m, name, body1, body2, anchor, spec: RobotSpec):
    e = spec_m.add_equality()
    e.name = name
    e.type = mujoco.mjtEq.mjEQ_CONNECT
    e.objtype = mujoco.mjtObj.mjOBJ_BODY
    e.name1, e.name2 = body1, body2
    data = np.zeros(12)
    data[0:3] = anchor
    e.data = data.tolist()
    e.solref = list(spec.loop_solref)
    e.solimp = list(spec.loop_solimp) + [0.5, 2.0]


def _leg(sm: mujoco.MjSpec, pelvis, side: str, spec: RobotSpec, motor_ranges: dict[str, tuple[float, float]]):
    b = spec.body
    ys = 1.0 if side == "l" else -1.0
    leg = LegKinematics(spec, side)
    lim = lambda j: (spec.joint_limits(side, j).lower, spec.joint_limits(side, j).upper)
    mot = spec.motors
    passive = dict(armature=0.001, damping=0.1)

    yaw = pelvis.add_body()
    yaw.name = f"{side}_hip_yaw_link"
    yaw.pos = [0.0, ys * b.hip_half_width, -b.hip_yaw_drop]
    _set_inertial(yaw, b.m_hip_yaw_link, (0, 0, -0.03), (0.04, 0.04, 0.04))
    _hinge(yaw, f"{side}_hip_yaw", (0, 0, 1), lim("hip_yaw"), mot["hip_yaw"].armature)
    _visual(yaw, mujoco.mjtGeom.mjGEOM_CYLINDER, [0.04, 0.03], pos=(0, 0, -0.03))

    roll = yaw.add_body()
    roll.name = f"{side}_hip_roll_link"
    roll.pos = [0.0, 0.0, -b.hip_roll_drop]
    _set_inertial(roll, b.m_hip_roll_link, (0, 0, 0), (0.05, 0.04, 0.04))
    _hinge(roll, f"{side}_hip_roll", (1, 0, 0), lim("hip_roll"), mot["hip_roll"].armature)
    _visual(roll, mujoco.mjtGeom.mjGEOM_CYLINDER, [0.045, 0.05], quat=(0.7071068, 0, 0.7071068, 0))

    thigh = roll.add_body()
    thigh.name = f"{side}_thigh"
    _set_inertial(thigh, b.m_thigh, (0, 0, -0.15), (0.06, 0.06, b.thigh_length / 2))
    _hinge(thigh, f"{side}_hip_pitch", (0, 1, 0), lim("hip_pitch"), mot["hip_pitch"].armature)
    _visual(thigh, mujoco.mjtGeom.mjGEOM_CAPSULE, [0.05], fromto=[0, 0, 0, 0, 0, -b.thigh_length])

    # knee four-bar (Fig. 3): points given relative to the knee axis B at (0, 0, -thigh_length)
    k = leg.knee
    knee_origin = np.array([0.0, 0.0, -b.thigh_length])
    kr = motor_ranges["knee_motor"]
    crank = _crank(thigh, f"{side}_knee_motor", knee_origin + k.a_point, k.c_point - k.a_point, (0, k.s_alpha, 0),
                   (kr[0] - LINKAGE_MOTOR_MARGIN, kr[1] + LINKAGE_MOTOR_MARGIN), spec, mot["knee_motor"])
    _rod(crank, f"{side}_knee_rod", k.c_point - k.a_point, k.d_point - k.c_point, spec)

    shank = thigh.add_body()
    shank.name = f"{side}_shank"
    shank.pos = knee_origin.tolist()
    _set_inertial(shank, b.m_shank, (0, 0, -0.12), (0.045, 0.045, b.shank_length / 2))
    _hinge(shank, f"{side}_knee_pitch", (0, 1, 0), lim("knee_pitch"), **passive)
    _visual(shank, mujoco.mjtGeom.mjGEOM_CAPSULE, [0.04], fromto=[0, 0, 0, 0, 0, -b.shank_length])
    _visual(shank, mujoco.mjtGeom.mjGEOM_CAPSULE, [0.008], fromto=[0, 0, 0, *k.d_point], rgba=(0.3, 0.3, 0.35, 1))

    # ankle spatial four-bars (Figs. 4-5): points relative to the u-joint centre U
    ankle_origin = np.array([0.0, 0.0, -b.shank_length])
    for rod_name, rc in (("ankle_upper", leg.upper), ("ankle_lower", leg.lower)):
        r = motor_ranges[f"{rod_name}_motor"]
        c = _crank(shank, f"{side}_{rod_name}_motor", ankle_origin + rc.n_point, rc.p_point - rc.n_point, (0, 1, 0),
                   (r[0] - LINKAGE_MOTOR_MARGIN, r[1] + LINKAGE_MOTOR_MARGIN), spec, mot[f"{rod_name}_motor"])
        box = bounding_box_names(side)[1] if rod_name == "ankle_upper" else None
        _rod(c, f"{side}_{rod_name}_rod", rc.p_point - rc.n_point, rc.q_point - rc.p_point, spec, box)

    uj = shank.add_body()
    uj.name = f"{side}_ankle_ujoint"
    uj.pos = ankle_origin.tolist()
    _set_inertial(uj, b.m_ujoint, (0, 0, 0), (0.02, 0.02, 0.02))
    _hinge(uj, f"{side}_ankle_pitch", (0, 1, 0), lim("ankle_pitch"), **passive)

    foot = uj.add_body()
    foot.name = f"{side}_foot"
    half = ((b.foot_toe + b.foot_heel) / 2, b.foot_half_width, 0.025)
    centre = ((b.foot_toe - b.foot_heel) / 2, 0.0, -b.ankle_height + 0.025)
    _set_inertial(foot, b.m_foot, centre, half)
    _hinge(foot, f"{side}_ankle_roll", (1, 0, 0), lim("ankle_roll"), **passive)
    _visual(foot, mujoco.mjtGeom.mjGEOM_BOX, half, pos=centre, rgba=(0.35, 0.35, 0.4, 1))
    g = _visual(foot, mujoco.mjtGeom.mjGEOM_BOX, [half[0] + 0.005, half[1] + 0.005, half[2] + 0.005], pos=centre,
                rgba=(0.2, 0.8, 0.2, 0.15), name=bounding_box_names(side)[0])
    g.group = 3
    rad = b.sole_sphere_radius
    for name in sole_sphere_names(side):
        x = b.foot_toe - rad if "_toe_" in name else -b.foot_heel + rad
        y = (ys if name.endswith("outer") else -ys) * (b.foot_half_width - rad)
        s = foot.add_geom()
        s.name = name
        s.type = mujoco.mjtGeom.mjGEOM_SPHERE
        s.size = [rad, 0, 0]
        s.pos = [x, y, -b.ankle_height + rad]
        s.contype, s.conaffinity, s.condim = 1, 0, 3
        s.mass = 0.0
        s.rgba = [0.9, 0.2, 0.2, 1]

    for loop, body2, anchor in (("knee", f"{side}_shank", k.d_point - k.c_point),
                                ("ankle_upper", f"{side}_foot", leg.upper.q_point - leg.upper.p_point),
                                ("ankle_lower", f"{side}_foot", leg.lower.q_point - leg.lower.p_point)):
        _connect(sm, f"{side}_{loop}_loop", f"{side}_{loop}_rod", body2, anchor, spec)


def motor_ranges(spec: RobotSpec, side: str) -> dict[str, tuple[float, float]]:
    """Actuated range of every motor of one side: hip and shoulder joints use their joint limits,
    linkage motors the IK image of the joint-limit box (the kinematics table)."""
    out = {j: (spec.joint_limits(side, j).lower, spec.joint_limits(side, j).upper)
           for j in ("hip_yaw", "hip_roll", "hip_pitch", "shoulder_pitch")}
    out.update(LegKinematics(spec, side).motor_limits())
    return out


def build_spec(variant: str = "legs", spec: RobotSpec | None = None, fixed_base: bool = False) -> mujoco.MjSpec:
    """The MjSpec of a model variant. ``fixed_base`` welds the pelvis to the world (tests, tools)."""
    asset_path(variant)  # validates the name
    spec = spec or default_spec()
    b = spec.body
    sm = mujoco.MjSpec()
    sm.modelname = f"warp_humanoid_{variant}"
    sm.option.timestep = spec.timestep
    sm.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    sm.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    sm.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    sm.option.iterations = spec.solver_iterations
    sm.option.ls_iterations = spec.ls_iterations
    sm.compiler.degree = False
    sm.visual.global_.offwidth = 1280
    sm.visual.global_.offheight = 720

    floor = sm.worldbody.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [0, 0, 0.05]
    floor.contype, floor.conaffinity, floor.condim = 0, 1, 3
    floor.rgba = [0.55, 0.6, 0.65, 1]
    light = sm.worldbody.add_light()
    light.pos = [0, 0, 4]
    light.dir = [0, 0, -1]

    pelvis = sm.worldbody.add_body()
    pelvis.name = "pelvis"
    pelvis.pos = [0.0, 0.0, b.leg_length + b.hip_yaw_drop + b.hip_roll_drop]
    if not fixed_base:
        fj = pelvis.add_freejoint()
        fj.name = "pelvis"
    _set_inertial(pelvis, b.m_pelvis, (0, 0, -0.02), (0.1, 0.15, 0.07))
    _visual(pelvis, mujoco.mjtGeom.mjGEOM_BOX, [0.1, 0.15, 0.07], pos=(0, 0, -0.02))
    pelvis.add_site().name = "imu"
    cam = pelvis.add_camera()
    cam.name = "track"
    cam.mode = mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    cam.pos = [0.0, -3.0, 0.3]
    cam.quat = [0.7071068, 0.7071068, 0.0, 0.0]

    torso = pelvis.add_body()
    torso.name = "torso"
    torso.pos = [0.0, 0.0, 0.05]
    _set_inertial(torso, b.m_torso, (0, 0, 0.22), (0.1, 0.16, b.torso_height / 2))
    _visual(torso, mujoco.mjtGeom.mjGEOM_BOX, [0.1, 0.16, 0.18], pos=(0, 0, 0.2))
    _visual(torso, mujoco.mjtGeom.mjGEOM_SPHERE, [b.head_radius], pos=(0, 0, b.torso_height + 0.05))

    for side in ("l", "r"):
        ys = 1.0 if side == "l" else -1.0
        arm = torso.add_body()
        arm.name = f"{side}_arm"
        arm.pos = [0.0, ys * b.shoulder_half_width, b.shoulder_height - 0.05]
        _set_inertial(arm, b.m_arm, (0, 0, -b.arm_length / 2), (0.04, 0.04, b.arm_length / 2))
        if variant == "wbc":
            lim = spec.joint_limits(side, "shoulder_pitch")
            _hinge(arm, f"{side}_shoulder_pitch", (0, 1, 0), (lim.lower, lim.upper), spec.motors["shoulder_pitch"].armature)
        _visual(arm, mujoco.mjtGeom.mjGEOM_CAPSULE, [0.035], fromto=[0, 0, 0, 0, 0, -b.arm_length])

    ranges = {side: motor_ranges(spec, side) for side in ("l", "r")}
    for side in ("l", "r"):
        _leg(sm, pelvis, side, spec, ranges[side])

    from warp_humanoid.robot.names import motor_names
    for name in motor_names(variant):
        side, joint = name[0], name[2:]
        m = spec.motors[joint]
        act = sm.add_actuator()
        act.name = name
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=m.kp, kv=m.kd)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = list(ranges[side][joint])
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-m.torque_limit, m.torque_limit]
    _add_init_key(sm, variant, spec, fixed_base)
    return sm


def close_loops(m: mujoco.MjModel, d: mujoco.MjData, free_dofs: np.ndarray, iters: int = 30) -> float:
    """Adjust the qpos entries ``free_dofs`` (rod hinges) so that all ``connect`` loops close
    (Gauss-Newton on the anchor gaps, finite-difference Jacobian). Returns the final max gap [m]."""
    def gaps():
        mujoco.mj_kinematics(m, d)
        return connect_gaps(m, d).ravel()

    for _ in range(iters):
        r = gaps()
        if np.abs(r).max() < 1e-12:
            break
        J = np.zeros((r.size, free_dofs.size))
        for c, i in enumerate(free_dofs):
            d.qpos[i] += 1e-7
            J[:, c] = (gaps() - r) / 1e-7
            d.qpos[i] -= 1e-7
        d.qpos[free_dofs] -= np.linalg.lstsq(J, r, rcond=None)[0]
    return float(np.abs(gaps()).max())


def connect_gaps(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """World-frame gap vectors (neq, 3) of all connect constraints (needs up-to-date kinematics)."""
    out = []
    for e in range(m.neq):
        if m.eq_type[e] != mujoco.mjtEq.mjEQ_CONNECT:
            continue
        b1, b2 = m.eq_obj1id[e], m.eq_obj2id[e]
        p1 = d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ m.eq_data[e, 0:3]
        p2 = d.xpos[b2] + d.xmat[b2].reshape(3, 3) @ m.eq_data[e, 3:6]
        out.append(p1 - p2)
    return np.array(out)


def initial_joint_angles(variant: str, spec: RobotSpec) -> dict[str, float]:
    """Named joint angles of the initial knee-forward pose (Table 4), motors from our IK."""
    q = {}
    for side in ("l", "r"):
        leg = LegKinematics(spec, side)
        jnt = leg.initial_joint()
        mot = leg.inverse(jnt)
        q.update({f"{side}_hip_pitch": spec.init_hip_pitch, f"{side}_knee_pitch": jnt[0],
                  f"{side}_ankle_pitch": jnt[1], f"{side}_ankle_roll": jnt[2], f"{side}_knee_motor": mot[0],
                  f"{side}_ankle_upper_motor": mot[1], f"{side}_ankle_lower_motor": mot[2]})
    return q


def _add_init_key(sm: mujoco.MjSpec, variant: str, spec: RobotSpec, fixed_base: bool) -> None:
    m = sm.compile()
    d = mujoco.MjData(m)
    for name, val in initial_joint_angles(variant, spec).items():
        d.qpos[m.joint(name).qposadr[0]] = val
    rods = np.array([m.jnt_qposadr[j] for j in range(m.njnt) if "_rod_u" in m.joint(j).name])
    gap = close_loops(m, d, rods)
    if gap > 1e-9:
        raise RuntimeError(f"could not close the loops in the initial pose (gap {gap:.2e} m)")
    if not fixed_base:
        mujoco.mj_kinematics(m, d)
        sole = [m.geom(n).id for s in ("l", "r") for n in sole_sphere_names(s)]
        lowest = min(d.geom_xpos[g][2] - m.geom_size[g][0] for g in sole)
        d.qpos[2] -= lowest
    key = sm.add_key()
    key.name = "init"
    key.qpos = d.qpos.tolist()
    ctrl = np.zeros(m.nu)
    for a in range(m.nu):
        ctrl[a] = d.qpos[m.jnt_qposadr[m.actuator_trnid[a, 0]]]
    key.ctrl = ctrl.tolist()


def model_xml(variant: str, spec: RobotSpec | None = None) -> str:
    return build_spec(variant, spec).to_xml()


def load_model(variant: str = "legs", fixed_base: bool = False) -> mujoco.MjModel:
    """Compile a variant: from the committed XML (the file users open), or in memory for fixed-base."""
    if fixed_base:
        return build_spec(variant, fixed_base=True).compile()
    return mujoco.MjModel.from_xml_path(str(asset_path(variant)))


def write_assets() -> list[Path]:
    out = []
    for v in VARIANTS:
        p = asset_path(v)
        p.write_text(model_xml(v))
        out.append(p)
    return out


if __name__ == "__main__":
    for p in write_assets():
        print(f"wrote {p}")
