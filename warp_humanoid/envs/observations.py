"""Observation layout (Table 1) and the fused state/observation/termination kernel (Sect. 3.5):
one thread per world writes both groups (policy, critic), the reward inputs and the reset mask.

Frames and units: world x forward, y left, z up (Sect. 2.1); SI units. Pelvis linear velocity is
in the world frame (free-joint qvel[0:3]); pelvis angular velocity is in the pelvis (body) frame
(free-joint qvel[3:6], what an IMU gyro measures). mujoco_warp stores quaternions (w, x, y, z).

Timing: qpos/qvel-derived quantities are those after the last physics substep; body, geom and
contact quantities (foot heights, foot velocities, contact forces, box poses) come from that
substep's forward pass, i.e. they are at most one physics step (1 ms) old.
"""

from __future__ import annotations

import warp as wp

from warp_humanoid.robot.geometry import cardan_xyz_from_quat, quat_from_wxyz

wp.set_module_options({"enable_backward": False})  # never differentiated: no adjoint code, half the compile time

N_CAUSES = 5
CAUSES = ("lateral", "fall", "orientation", "time_out", "nonfinite")
"""Columns of the per-world cause flags: |y| > 1 m, dz <= -0.5 m, a Cardan angle > pi/4,
the time limit, and a non-finite state (reset on the spot)."""


def policy_layout(num_motors: int, clock: bool) -> dict[str, slice]:
    """Index ranges of the ``policy`` observation (Table 1 order); 50 / 56 / 48 / 54 entries for
    legs / wbc with clock and legs / wbc without."""
    sizes = [("y", 1), ("dz", 1), ("euler", 3), ("lin_vel", 3), ("ang_vel", 3), ("motor_q", num_motors),
             ("motor_qd", num_motors), ("prev_actions", num_motors)]
    if clock:
        sizes.append(("clock", 2))
    sizes.append(("vx_cmd", 1))
    return _slices(sizes)


def critic_layout(num_motors: int, clock: bool) -> dict[str, slice]:
    """``critic`` = the policy observation followed by privileged state: foot normal forces / G
    (left, right), foot sole-centre velocities (world, left xyz then right xyz), foot heights
    (lowest sole sphere bottom above ground, left, right) and the passive joint angles
    (knee pitch, ankle pitch, ankle roll; left then right)."""
    n = sum(s.stop - s.start for s in policy_layout(num_motors, clock).values())
    sizes = [("policy", n), ("foot_force", 2), ("foot_vel", 6), ("foot_height", 2), ("passive_q", 6)]
    return _slices(sizes)


def _slices(sizes) -> dict[str, slice]:
    out, k = {}, 0
    for name, n in sizes:
        out[name] = slice(k, k + n)
        k += n
    return out


@wp.struct
class ObsParams:
    pelvis_qadr: int      # qpos address of the free joint (x, y, z, qw, qx, qy, qz)
    pelvis_dadr: int      # qvel address (vx, vy, vz world; wx, wy, wz body)
    init_z: float         # pelvis height of the init keyframe [m]
    control_dt: float     # T_s [s]
    clock: int
    clock_period: float   # T [s]
    weight: float         # G [N]
    max_ep_len: int       # control steps
    max_lateral: float
    min_dz: float
    max_tilt: float


@wp.struct
class ObsIndex:
    motor_qadr: wp.array(dtype=wp.int32)    # (M,)
    motor_dadr: wp.array(dtype=wp.int32)    # (M,)
    passive_qadr: wp.array(dtype=wp.int32)  # (6,)
    sole_geom: wp.array(dtype=wp.int32)     # (8,) left 4 then right 4
    sole_radius: wp.array(dtype=float)      # (8,)
    foot_body: wp.array(dtype=wp.int32)     # (2,)
    foot_root: wp.array(dtype=wp.int32)     # (2,) root body of each foot's tree
    cmd_start: wp.array2d(dtype=float)      # (P, S) segment start times [s] of P schedules (padded: +1e9)
    cmd_vx: wp.array2d(dtype=float)         # (P, S) [m/s]
    cmd_choice: wp.array(dtype=wp.int32)    # (N,) schedule of each world's episode (drawn at reset)


@wp.func
def command_at(t: float, start: wp.array2d(dtype=float), vx: wp.array2d(dtype=float), row: int) -> float:
    """Piecewise-constant schedule ``row``: value of the last segment with start <= t."""
    v = vx[row, 0]
    for s in range(start.shape[1]):
        if start[row, s] <= t:
            v = vx[row, s]
    return v


@wp.kernel
def observe_kernel(
    p: ObsParams, ix: ObsIndex, mask: wp.array(dtype=wp.bool), update_done: int,
    qpos: wp.array2d(dtype=float), qvel: wp.array2d(dtype=float), geom_xpos: wp.array2d(dtype=wp.vec3),
    cvel: wp.array2d(dtype=wp.spatial_vector), subtree_com: wp.array2d(dtype=wp.vec3),
    ep_steps: wp.array(dtype=wp.int32), ep_len_buf: wp.array(dtype=wp.int32), foot_fn: wp.array2d(dtype=float),
    act: wp.array2d(dtype=float), nonfinite: wp.array(dtype=wp.int32),
    # outputs
    obs_policy: wp.array2d(dtype=float), obs_critic: wp.array2d(dtype=float),
    vx: wp.array(dtype=float), vx_cmd: wp.array(dtype=float), y_out: wp.array(dtype=float),
    dz_out: wp.array(dtype=float), euler_out: wp.array2d(dtype=float), motor_q: wp.array2d(dtype=float),
    motor_qd: wp.array2d(dtype=float), foot_vel: wp.array2d(dtype=float), foot_z: wp.array2d(dtype=float),
    foot_contact: wp.array2d(dtype=wp.int32), t_out: wp.array(dtype=float),
    causes: wp.array2d(dtype=wp.int32), done: wp.array(dtype=wp.int32), time_out: wp.array(dtype=wp.int32),
    reset_mask: wp.array(dtype=wp.bool),
):
    """One world: Table 1 observation (policy row), privileged critic row, the reward inputs and,
    if ``update_done``, the Sect. 3.5 terminations and the reset mask. Worlds with mask False are
    left untouched (the post-reset pass recomputes only the reset worlds)."""
    w = wp.tid()
    if not mask[w]:
        return
    a0 = p.pelvis_qadr
    d0 = p.pelvis_dadr
    y = qpos[w, a0 + 1]
    dz = qpos[w, a0 + 2] - p.init_z
    e = cardan_xyz_from_quat(quat_from_wxyz(qpos[w, a0 + 3], qpos[w, a0 + 4], qpos[w, a0 + 5], qpos[w, a0 + 6]))
    t = float(ep_steps[w]) * p.control_dt
    cmd = command_at(t, ix.cmd_start, ix.cmd_vx, ix.cmd_choice[w])
    nm = ix.motor_qadr.shape[0]

    k = int(0)
    obs_policy[w, k] = y
    k += 1
    obs_policy[w, k] = dz
    k += 1
    for i in range(3):
        obs_policy[w, k] = e[i]
        euler_out[w, i] = e[i]
        k += 1
    for i in range(6):
        obs_policy[w, k] = qvel[w, d0 + i]
        k += 1
    for i in range(nm):
        q = qpos[w, ix.motor_qadr[i]]
        obs_policy[w, k] = q
        motor_q[w, i] = q
        k += 1
    for i in range(nm):
        qd = qvel[w, ix.motor_dadr[i]]
        obs_policy[w, k] = qd
        motor_qd[w, i] = qd
        k += 1
    for i in range(nm):
        obs_policy[w, k] = act[w, i]
        k += 1
    if p.clock != 0:
        ph = 2.0 * wp.pi * t / p.clock_period
        obs_policy[w, k] = wp.cos(ph)
        k += 1
        obs_policy[w, k] = wp.sin(ph)
        k += 1
    obs_policy[w, k] = cmd
    k += 1

    finite = int(1)
    for i in range(k):
        ov = obs_policy[w, i]
        obs_critic[w, i] = ov
        if not wp.isfinite(ov):
            finite = 0

    # privileged: foot forces / G, sole-centre velocities, sole heights, passive joints
    for s in range(2):
        fn = foot_fn[w, s]
        obs_critic[w, k + s] = fn / p.weight
        foot_contact[w, s] = wp.where(fn > 0.0, 1, 0)
    for s in range(2):
        c = wp.vec3(0.0)
        zmin = float(1.0e10)
        for j in range(4):
            g = ix.sole_geom[4 * s + j]
            gp = geom_xpos[w, g]
            c = c + gp
            zmin = wp.min(zmin, gp[2] - ix.sole_radius[4 * s + j])
        c = c * 0.25
        b = ix.foot_body[s]
        cv = cvel[w, b]
        fv = wp.spatial_bottom(cv) + wp.cross(wp.spatial_top(cv), c - subtree_com[w, ix.foot_root[s]])
        for i in range(3):
            foot_vel[w, 3 * s + i] = fv[i]
            obs_critic[w, k + 2 + 3 * s + i] = fv[i]
        foot_z[w, s] = zmin
        obs_critic[w, k + 8 + s] = zmin
    for i in range(6):
        obs_critic[w, k + 10 + i] = qpos[w, ix.passive_qadr[i]]
    for i in range(k, k + 16):
        if not wp.isfinite(obs_critic[w, i]):
            finite = 0

    vx[w] = qvel[w, d0]
    vx_cmd[w] = cmd
    y_out[w] = y
    dz_out[w] = dz
    t_out[w] = t

    if update_done != 0:
        bad = int(0)
        if nonfinite[w] != 0 or finite == 0:
            bad = 1
            nonfinite[w] = 1
        lateral = wp.where(wp.abs(y) > p.max_lateral, 1, 0)
        fall = wp.where(dz <= p.min_dz, 1, 0)
        tilt = int(0)
        for i in range(3):
            if wp.abs(e[i]) > p.max_tilt:
                tilt = 1
        terminated = int(0)
        if bad != 0 or lateral != 0 or fall != 0 or tilt != 0:
            terminated = 1
        limit = wp.where(ep_len_buf[w] >= p.max_ep_len, 1, 0)
        tout = wp.where(terminated == 0 and limit != 0, 1, 0)
        causes[w, 0] = lateral * (1 - bad)
        causes[w, 1] = fall * (1 - bad)
        causes[w, 2] = tilt * (1 - bad)
        causes[w, 3] = tout
        causes[w, 4] = bad
        dn = wp.where(terminated != 0 or limit != 0, 1, 0)
        done[w] = dn
        time_out[w] = tout
        reset_mask[w] = dn != 0


__all__ = ["policy_layout", "critic_layout", "CAUSES", "N_CAUSES", "ObsParams", "ObsIndex", "observe_kernel"]
