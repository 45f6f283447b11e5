"""The MJCF model: up to date with the source of truth, topology and names, mirror symmetry, and
agreement of the simulated closed loops (C MuJoCo and mujoco_warp) with our closed-form IK."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import warp as wp

from warp_humanoid.robot.kinematics import LegKinematics
from warp_humanoid.robot.mjcf import ROD_HINGE_RANGE, asset_path, connect_gaps, load_model, model_xml
from warp_humanoid.robot.names import bounding_box_names, motor_names, sole_sphere_names
from warp_humanoid.robot.spec import default_spec

LINKAGE_JOINTS = ("knee_pitch", "ankle_pitch", "ankle_roll")
LINKAGE_MOTORS = ("knee_motor", "ankle_upper_motor", "ankle_lower_motor")


def qadr(m, name):
    return m.joint(name).qposadr[0]


@pytest.mark.parametrize("variant", ["legs", "wbc"])
def test_committed_mjcf_is_up_to_date(variant):
    assert asset_path(variant).read_text() == model_xml(variant), (
        "assets are stale: run `python -m warp_humanoid.robot.mjcf` and commit the result")


@pytest.mark.parametrize("variant,ndof,nu", [("legs", 18, 12), ("wbc", 20, 14)])
def test_topology_and_names(variant, ndof, nu):
    m = load_model(variant)
    # independent DoFs = all DoFs minus the 3 constraints of each of the 6 connect loops
    assert m.nv - 3 * m.neq == ndof
    assert m.neq == 6 and all(m.eq_type[e] == mujoco.mjtEq.mjEQ_CONNECT for e in range(m.neq))
    assert m.nu == nu and tuple(m.actuator(i).name for i in range(m.nu)) == motor_names(variant)
    assert m.joint("pelvis").type == mujoco.mjtJoint.mjJNT_FREE
    for s in ("l", "r"):
        for j in ("hip_yaw", "hip_roll", "hip_pitch") + LINKAGE_JOINTS + LINKAGE_MOTORS:
            assert m.joint(f"{s}_{j}").limited
        for g in sole_sphere_names(s) + bounding_box_names(s):
            m.geom(g)
    assert m.opt.timestep == 0.001 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    # every hinge is limited; only the 8 sole spheres can collide, and only with the floor
    assert all(m.jnt_limited[j] for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE)
    colliding = {m.geom(g).name for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]}
    assert colliding == {"floor"} | {n for s in ("l", "r") for n in sole_sphere_names(s)}
    spec = default_spec()
    assert 45.0 <= spec.total_mass() <= 60.0 and abs(m.body_subtreemass[1] - spec.total_mass()) < 1e-9
    assert 0.85 <= spec.body.leg_length <= 0.9


def test_model_is_mirror_symmetric():
    m = load_model("wbc")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_kinematics(m, d)
    flip = np.diag([1.0, -1.0, 1.0])
    for b in range(m.nbody):
        name = m.body(b).name
        if not name.startswith("l_"):
            continue
        r = m.body("r_" + name[2:]).id
        assert np.allclose(m.body_pos[b], flip @ m.body_pos[r], atol=1e-12), name
        assert np.isclose(m.body_mass[b], m.body_mass[r]) and np.allclose(m.body_inertia[b], m.body_inertia[r])
        assert np.allclose(d.xpos[b], flip @ d.xpos[r], atol=1e-9), name  # also in the init pose
    for j in range(m.njnt):
        name = m.joint(j).name
        if name.startswith("l_"):
            r = m.joint("r_" + name[2:]).id
            # same axes on both sides: a mirrored posture negates yaw/roll and keeps pitch
            axis_l, axis_r = m.jnt_axis[j], m.jnt_axis[r]
            assert np.allclose(axis_l, axis_r * np.array([1, -1, 1])) or np.allclose(axis_l, axis_r), name
            lo, hi = m.jnt_range[j]
            rlo, rhi = m.jnt_range[r]
            if any(k in name for k in ("hip_yaw", "hip_roll", "ankle_roll")):
                assert np.isclose(lo, -rhi) and np.isclose(hi, -rlo), name
            elif "_rod_u" not in name:
                assert np.isclose(lo, rlo) and np.isclose(hi, rhi), name


def test_init_keyframe_closes_loops_and_stands_on_soles():
    m = load_model("legs")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    # the XML stores the keyframe with limited precision: sub-micrometre gaps remain
    assert np.abs(connect_gaps(m, d)).max() < 2e-6
    for s in ("l", "r"):
        # soles flat on the floor (Table 4's rounded angles leave the foot 1e-4 rad off level)
        bottoms = [d.geom_xpos[m.geom(g).id][2] - m.geom_size[m.geom(g).id][0] for g in sole_sphere_names(s)]
        assert abs(min(bottoms)) < 1e-6 and max(bottoms) < 5e-5
        leg = LegKinematics(side=s)
        jq = np.array([d.qpos[qadr(m, f"{s}_{j}")] for j in LINKAGE_JOINTS])
        mq = np.array([d.qpos[qadr(m, f"{s}_{j}")] for j in LINKAGE_MOTORS])
        assert np.abs(leg.inverse(jq) - mq).max() < 1e-5
        assert np.allclose(d.ctrl[[m.actuator(f"{s}_{j}").id for j in LINKAGE_MOTORS]], mq)


def _settle_targets(n, seed):
    """Random joint targets inside the limits (kept 0.05 rad away from the stops)."""
    spec, rng = default_spec(), np.random.default_rng(seed)
    out = []
    for _ in range(n):
        t = {}
        for s in ("l", "r"):
            for j in LINKAGE_JOINTS:
                lim = spec.joint_limits(s, j)
                t[f"{s}_{j}"] = rng.uniform(lim.lower + 0.05, lim.upper - 0.05)
        out.append(t)
    return out


def _apply_targets(m, ctrl, target):
    for s in ("l", "r"):
        mot = LegKinematics(side=s).inverse(np.array([target[f"{s}_{j}"] for j in LINKAGE_JOINTS]))
        for name, v in zip(LINKAGE_MOTORS, mot):
            ctrl[m.actuator(f"{s}_{name}").id] = v


def _ik_error(m, qpos):
    err = 0.0
    for s in ("l", "r"):
        jq = np.array([qpos[qadr(m, f"{s}_{j}")] for j in LINKAGE_JOINTS])
        mq = np.array([qpos[qadr(m, f"{s}_{j}")] for j in LINKAGE_MOTORS])
        err = max(err, float(np.abs(LegKinematics(side=s).inverse(jq) - mq).max()))
    return err


def _rod_hinge_margin(m, qpos):
    """Smallest distance [rad] of any rod universal-joint angle from its stop."""
    return min(ROD_HINGE_RANGE[m.joint(j).name[-2:]] - abs(qpos[m.jnt_qposadr[j]])
               for j in range(m.njnt) if "_rod_u" in m.joint(j).name)


def test_ik_agrees_with_c_mujoco_settled_loops():
    """Drive the motors to IK(targets), let C MuJoCo settle the closed loops (no gravity, fixed
    pelvis), and check that the motor angles reached equal our IK of the joint angles reached."""
    m = load_model("legs", fixed_base=True)
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    for target in _settle_targets(8, seed=0):
        mujoco.mj_resetDataKeyframe(m, d, 0)
        _apply_targets(m, d.ctrl, target)
        for _ in range(1500):
            mujoco.mj_step(m, d)
        assert _ik_error(m, d.qpos) < 2e-3
        reached = np.array([d.qpos[qadr(m, k)] for k in target])
        assert np.abs(reached - np.array(list(target.values()))).max() < 0.05  # it went where we sent it
        assert _rod_hinge_margin(m, d.qpos) > 0.1


def test_ik_agrees_with_mujoco_warp_settled_loops():
    import mujoco_warp as mjw
    m = load_model("legs", fixed_base=True)
    m.opt.gravity[:] = 0.0
    targets = _settle_targets(4, seed=1)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    ctrl = np.tile(d.ctrl, (len(targets), 1))
    for i, t in enumerate(targets):
        _apply_targets(m, ctrl[i], t)
    with wp.ScopedDevice("cpu"):
        mw = mjw.put_model(m)
        dw = mjw.put_data(m, d, nworld=len(targets), nconmax=8, njmax=64)
        wp.copy(dw.ctrl, wp.array(ctrl.astype(np.float32)))
        for _ in range(1200):
            mjw.step(mw, dw)
        qpos = dw.qpos.numpy()
    for i in range(len(targets)):
        assert _ik_error(m, qpos[i]) < 2e-3


def test_loop_gap_below_1mm_during_walking_like_motion():
    """Fixed pelvis under gravity, all motors following 2 Hz sinusoids over most of their range."""
    m = load_model("legs", fixed_base=True)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    mid, amp = (lo + hi) / 2, 0.4 * (hi - lo)
    phase = np.where(np.arange(m.nu) < 6, 0.0, np.pi)  # legs in anti-phase
    worst = 0.0
    for k in range(2000):
        t = k * m.opt.timestep
        d.ctrl[:] = mid + amp * np.sin(2 * np.pi * 2.0 * t + phase) * min(1.0, t / 0.25)
        mujoco.mj_step(m, d)
        worst = max(worst, float(np.linalg.norm(connect_gaps(m, d), axis=1).max()))
    assert worst < 1e-3, worst
    assert _rod_hinge_margin(m, d.qpos) > 0.1


def test_mujoco_warp_matches_c_mujoco_free_model():
    import mujoco_warp as mjw
    m = load_model("legs")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    with wp.ScopedDevice("cpu"):
        mw = mjw.put_model(m)
        dw = mjw.put_data(m, d, nworld=1, nconmax=16, njmax=128)
        for _ in range(300):
            mjw.step(mw, dw)
        qw = dw.qpos.numpy()[0]
    for _ in range(300):
        mujoco.mj_step(m, d)
    assert d.ncon == 8  # both feet on the ground
    assert np.abs(qw - d.qpos).max() < 1e-4
