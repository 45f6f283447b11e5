"""The fused state/observation/termination kernel (Sect. 3.5): one thread per world writes both
observation groups (policy, critic), the reward inputs and the reset mask.

What goes where in the two rows is declared once in ``envs/observation_layout.py``; the kernel
receives each entry's column offset in :class:`ObsParams` (:func:`obs_params`; -1 for an entry
the task's observation does not hold), so the order and sizes live only there. Termination
limits and cause names: ``envs/terminations.py``. The omnidirectional command generator
(``envs/commands.py``) runs here too (:func:`command_kernel`), before the observation.

Geometry (``EnvConfig.geometry``): "paper" reports world v_x, the Cardan X1Y2Z3 angles and y
to the reward and the terminations; "heading" reports the velocities in the heading frame, the
tilt (roll, pitch, 0) of R = Rz(psi) Rx(roll) Ry(pitch) (:func:`heading_tilt`: yaw-free, equal
to the Cardan roll and pitch when the Cardan yaw is zero) and y = 0 (no corridor).

Terrain (``EnvConfig.terrain``): y is measured from the world's spawn point, dz and the sole
heights from the ground under the pelvis / sole (``terrain_kernels.ground_height``); without a
terrain both references are 0 and the values are those of the flat plane.

Frames and units: world x forward, y left, z up (Sect. 2.1); SI units. Pelvis linear velocity is
in the world frame (free-joint qvel[0:3]); pelvis angular velocity is in the pelvis (body) frame
(free-joint qvel[3:6], what an IMU gyro measures). mujoco_warp stores quaternions (w, x, y, z).

Timing: qpos/qvel-derived quantities are those after the last physics substep; body, geom and
contact quantities (foot heights, foot velocities, contact forces, box poses) come from that
substep's forward pass, i.e. they are at most one physics step (1 ms) old.
"""

from __future__ import annotations

import warp as wp

from warp_humanoid.envs.observation_layout import ObservationLayout, critic_layout, policy_layout
from warp_humanoid.envs.terminations import CAUSES, N_CAUSES, TerminationLimits
from warp_humanoid.envs.terrain_kernels import TerrainGrid, ground_height, speed_cap_at
from warp_humanoid.robot.geometry import cardan_xyz_from_quat, quat_from_wxyz

wp.set_module_options({"enable_backward": False})  # never differentiated: no adjoint code, half the compile time


@wp.struct
class ObsParams:
    pelvis_qadr: int      # qpos address of the free joint (x, y, z, qw, qx, qy, qz)
    pelvis_dadr: int      # qvel address (vx, vy, vz world; wx, wy, wz body)
    init_z: float         # pelvis height of the init keyframe [m]
    control_dt: float     # T_s [s]
    clock_period: float   # T [s]
    weight: float         # G [N]
    max_ep_len: int       # control steps
    max_lateral: float    # Sect. 3.5 limits (TerminationLimits)
    min_dz: float
    max_tilt: float
    # column offsets of the layout's entries (observation_layout.py); o_clock = -1 without clock
    o_y: int
    o_dz: int
    o_euler: int
    o_lin_vel: int
    o_ang_vel: int
    o_motor_q: int
    o_motor_qd: int
    o_prev_actions: int
    o_clock: int
    o_vx_cmd: int
    o_gravity: int
    o_lin_vel_heading: int
    o_command: int
    o_height_scan: int    # -1 without the height scan (envs/height_scan.py)
    heading_geom: int     # 1: EnvConfig.geometry == "heading"
    cmd_source: int       # 0: the schedules (cmd_start, ...); 1: the generator's per-world command (cmd_gen)
    n_policy: int         # policy row length = the critic row's leading copy
    o_foot_force: int     # critic row
    o_foot_vel: int
    o_foot_height: int
    o_passive_q: int
    o_true_y: int         # critic row, the sensor observation's privileged pelvis state (-1: absent)
    o_true_dz: int
    o_true_euler: int
    o_true_lin_vel: int
    n_critic: int


OFFSET_ENTRIES = ("y", "dz", "euler", "lin_vel", "ang_vel", "motor_q", "motor_qd", "prev_actions", "clock", "vx_cmd",
                  "gravity", "lin_vel_heading", "command", "height_scan", "foot_force", "foot_vel", "foot_height",
                  "passive_q", "true_y", "true_dz", "true_euler", "true_lin_vel")
"""The entries whose offsets ``ObsParams`` carries (``o_<name>``): what the kernel knows how to compute."""
WRITTEN_ELSEWHERE = ("randomization",)
"""Critic entries another kernel writes (``envs/randomizer.py``: the drawn model parameters)."""
ALWAYS_WRITTEN = ("motor_q", "motor_qd", "prev_actions", "foot_force", "foot_vel", "foot_height", "passive_q")
"""Entries the kernel writes unconditionally: every observation must hold them."""


def obs_params(layout: ObservationLayout, limits: TerminationLimits) -> ObsParams:
    """ObsParams with the column offsets of ``layout`` (-1 for the entries it lacks) and the
    termination ``limits`` filled in; the caller sets the model addresses, timing, clock,
    geometry and command-source fields."""
    names = {b.name for b in layout.policy + layout.critic}
    unknown, missing = names - set(OFFSET_ENTRIES) - set(WRITTEN_ELSEWHERE), set(ALWAYS_WRITTEN) - names
    if unknown or missing:
        raise ValueError(f"the observation layout's entries {sorted(names)} do not fit the kernel: it cannot write "
                         f"{sorted(unknown)} and always writes {sorted(missing)}")
    p = ObsParams()
    p.max_lateral = float(limits.max_lateral)
    p.min_dz = float(limits.min_height_change)
    p.max_tilt = float(limits.max_tilt)
    p.heading_geom = 1 if limits.yaw_free else 0
    for name in OFFSET_ENTRIES:
        setattr(p, "o_" + name, -1)
    for b in layout.policy + layout.critic:
        if b.name not in WRITTEN_ELSEWHERE:
            setattr(p, "o_" + b.name, b.start)
    p.n_policy = layout.num_policy
    p.n_critic = layout.num_critic
    return p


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
    cmd_vy: wp.array2d(dtype=float)         # (P, S) [m/s] (zero for (start, vx) segments)
    cmd_wz: wp.array2d(dtype=float)         # (P, S) yaw rate [rad/s]
    cmd_choice: wp.array(dtype=wp.int32)    # (N,) schedule of each world's episode (drawn at reset)
    cmd_scale: wp.array(dtype=float)        # (N,) factor on that schedule's commands (drawn at reset)
    cmd_gen: wp.array2d(dtype=float)        # (N, 3) generator command (vx, vy, yaw rate), cmd_source 1
    scan_offsets: wp.array(dtype=wp.vec2)   # (NUM_SCAN,) heading-frame (dx, dy) of the height scan points [m]


@wp.func
def command_at(t: float, start: wp.array2d(dtype=float), vx: wp.array2d(dtype=float), row: int) -> float:
    """Piecewise-constant schedule ``row``: value of the last segment with start <= t."""
    v = vx[row, 0]
    for s in range(start.shape[1]):
        if start[row, s] <= t:
            v = vx[row, s]
    return v


@wp.func
def pelvis_rotation(qw: float, qx: float, qy: float, qz: float) -> wp.mat33:
    """Body-to-world rotation matrix of a MuJoCo-ordered (w, x, y, z) quaternion (normalised first)."""
    q = quat_from_wxyz(qw, qx, qy, qz)
    n = wp.length(q)
    if n > 0.0:
        q = q / n
    return wp.quat_to_matrix(q)


@wp.func
def sole_centre(ix: ObsIndex, geom_xpos: wp.array2d(dtype=wp.vec3), w: int, s: int) -> wp.vec3:
    """World position [m] of foot ``s``'s (0 left, 1 right) sole centre: the mean of its four sole-sphere centres."""
    c = wp.vec3(0.0)
    for j in range(4):
        c = c + geom_xpos[w, ix.sole_geom[4 * s + j]]
    return c * 0.25


@wp.func
def heading_tilt(R: wp.mat33) -> wp.vec3:
    """(roll, pitch, psi) of R = Rz(psi) Rx(roll) Ry(pitch) [rad]: the heading psi (the body y
    axis's direction in the ground plane, minus 90 deg) and the tilt of the heading frame.
    roll and pitch read only R's last row (gravity in the body frame), so a rotation about world
    z leaves them unchanged; with psi = 0, R = Rx(roll) Ry(pitch) is the Cardan X1Y2Z3 rotation of
    zero yaw, so they equal its alpha and beta."""
    roll = wp.asin(wp.clamp(R[2, 1], -1.0, 1.0))
    pitch = wp.atan2(-R[2, 0], R[2, 2])
    psi = wp.atan2(-R[0, 1], R[1, 1])
    return wp.vec3(roll, pitch, psi)


@wp.func
def wrap_angle(a: float) -> float:
    """``a`` wrapped to [-pi, pi) [rad]."""
    return a - 2.0 * wp.pi * wp.floor((a + wp.pi) / (2.0 * wp.pi))


@wp.struct
class CommandParams:
    """Device copy of ``commands.CommandConfig`` (see there) plus the seed and timing."""

    lo: wp.vec3              # lower bounds of (vx, vy, yaw rate)
    hi: wp.vec3              # upper bounds
    resample_lo: float       # [s]
    resample_hi: float       # [s]
    standing: float          # probability of a standing draw
    heading: float           # probability of a heading-mode draw
    gain: float              # heading mode [1/s]
    max_yaw_rate: float      # heading mode clamp [rad/s]
    fast: float              # probability of a top-band v_x
    fast_lo: float           # lower end of the top v_x band [m/s] (upper: hi[0])
    seed: int                # commands.command_seed(EnvConfig.seed)
    control_dt: float        # T_s [s]
    pelvis_qadr: int


@wp.kernel
def command_kernel(cp: CommandParams, mask: wp.array(dtype=wp.bool), redraw: int, ep_steps: wp.array(dtype=wp.int32),
                   qpos: wp.array2d(dtype=float), draws: wp.array(dtype=wp.int32), next_t: wp.array(dtype=float),
                   heading_on: wp.array(dtype=wp.int32), heading_target: wp.array(dtype=float),
                   cmd: wp.array2d(dtype=float)):
    """The command generator (``envs/commands.py``), one thread per world in ``mask``: a new draw
    if ``redraw`` (a reset) or the episode time t reached ``next_t``, then, in heading mode, the
    yaw-rate command from the heading error. Every draw consumes the same nine numbers of the
    world's stream (seed ``cp.seed``, offset draws * N + w), so it is reproducible by seed; the
    top-band v_x numbers come last, so that the others do not depend on ``cp.fast``."""
    w = wp.tid()
    if not mask[w]:
        return
    t = float(ep_steps[w]) * cp.control_dt
    if redraw != 0 or t >= next_t[w]:
        rng = wp.rand_init(cp.seed, draws[w] * cmd.shape[0] + w)
        draws[w] = draws[w] + 1
        c = wp.vec3(0.0)
        for i in range(3):
            c[i] = cp.lo[i] + wp.randf(rng) * (cp.hi[i] - cp.lo[i])
        standing = wp.randf(rng) < cp.standing
        heading = wp.randf(rng) < cp.heading
        target = (2.0 * wp.randf(rng) - 1.0) * wp.pi
        wait = cp.resample_lo + wp.randf(rng) * (cp.resample_hi - cp.resample_lo)
        fast = wp.randf(rng) < cp.fast
        vx_fast = cp.fast_lo + wp.randf(rng) * (cp.hi[0] - cp.fast_lo)
        if fast:
            c[0] = vx_fast
        on = int(0)
        if standing:
            c = wp.vec3(0.0)
        elif heading:
            on = 1
        for i in range(3):
            cmd[w, i] = c[i]
        heading_on[w] = on
        heading_target[w] = target
        next_t[w] = t + wait
    if heading_on[w] != 0:
        a = cp.pelvis_qadr
        R = pelvis_rotation(qpos[w, a + 3], qpos[w, a + 4], qpos[w, a + 5], qpos[w, a + 6])
        psi = heading_tilt(R)[2]
        cmd[w, 2] = wp.clamp(cp.gain * wrap_angle(heading_target[w] - psi), -cp.max_yaw_rate, cp.max_yaw_rate)


@wp.kernel
def observe_kernel(
    p: ObsParams, ix: ObsIndex, mask: wp.array(dtype=wp.bool), update_done: int,
    qpos: wp.array2d(dtype=float), qvel: wp.array2d(dtype=float), geom_xpos: wp.array2d(dtype=wp.vec3),
    cvel: wp.array2d(dtype=wp.spatial_vector), subtree_com: wp.array2d(dtype=wp.vec3),
    ep_steps: wp.array(dtype=wp.int32), ep_len_buf: wp.array(dtype=wp.int32), foot_fn: wp.array2d(dtype=float),
    act: wp.array2d(dtype=float), nonfinite: wp.array(dtype=wp.int32), grid: TerrainGrid,
    origin: wp.array(dtype=wp.vec3),
    # outputs
    obs_policy: wp.array2d(dtype=float), obs_critic: wp.array2d(dtype=float),
    vx: wp.array(dtype=float), vx_cmd: wp.array(dtype=float), vel_out: wp.array2d(dtype=float),
    cmd_out: wp.array2d(dtype=float), cmd_capped: wp.array(dtype=wp.int32), y_out: wp.array(dtype=float),
    dz_out: wp.array(dtype=float), euler_out: wp.array2d(dtype=float), motor_q: wp.array2d(dtype=float),
    motor_qd: wp.array2d(dtype=float), foot_vel: wp.array2d(dtype=float), foot_z: wp.array2d(dtype=float),
    foot_contact: wp.array2d(dtype=wp.int32), t_out: wp.array(dtype=float),
    causes: wp.array2d(dtype=wp.int32), done: wp.array(dtype=wp.int32), time_out: wp.array(dtype=wp.int32),
    reset_mask: wp.array(dtype=wp.bool),
):
    """One world: the policy row (Table 1 or the task's observation), privileged critic row
    (columns at the layout's offsets in ``p``; the sensor observation's ``true_*`` entries are the
    paper's y, dz, Cardan angles and world velocity), the reward inputs (``vel_out``: v_x, v_y and the
    world-z yaw rate, heading frame in the "heading" geometry; ``cmd_out``: the command, its planar
    part held to the terrain's speed cap under the pelvis, ``terrain.speed_caps``; ``cmd_capped``: 1
    where the cap held it) and,
    if ``update_done``, the Sect. 3.5 terminations and the reset mask. Worlds with mask False are
    left untouched (the post-reset pass recomputes only the reset worlds)."""
    w = wp.tid()
    if not mask[w]:
        return
    a0 = p.pelvis_qadr
    d0 = p.pelvis_dadr
    # on a terrain: y from the spawn point, dz from the ground under the pelvis (flat: both 0)
    y = qpos[w, a0 + 1] - origin[w][1]
    dz = qpos[w, a0 + 2] - ground_height(grid, w, qpos[w, a0], qpos[w, a0 + 1]) - p.init_z
    e = cardan_xyz_from_quat(quat_from_wxyz(qpos[w, a0 + 3], qpos[w, a0 + 4], qpos[w, a0 + 5], qpos[w, a0 + 6]))
    R = pelvis_rotation(qpos[w, a0 + 3], qpos[w, a0 + 4], qpos[w, a0 + 5], qpos[w, a0 + 6])
    h = heading_tilt(R)
    ch = wp.cos(h[2])
    sh = wp.sin(h[2])
    vxw = qvel[w, d0]
    vyw = qvel[w, d0 + 1]
    vel_h = wp.vec3(ch * vxw + sh * vyw, -sh * vxw + ch * vyw, qvel[w, d0 + 2])
    yaw_rate = R[2, 0] * qvel[w, d0 + 3] + R[2, 1] * qvel[w, d0 + 4] + R[2, 2] * qvel[w, d0 + 5]
    t = float(ep_steps[w]) * p.control_dt
    cmd = float(0.0)
    cmd_vy = float(0.0)
    cmd_wz = float(0.0)
    if p.cmd_source == 0:
        row = ix.cmd_choice[w]
        scale = ix.cmd_scale[w]
        cmd = scale * command_at(t, ix.cmd_start, ix.cmd_vx, row)
        cmd_vy = scale * command_at(t, ix.cmd_start, ix.cmd_vy, row)
        cmd_wz = scale * command_at(t, ix.cmd_start, ix.cmd_wz, row)
    else:
        cmd = ix.cmd_gen[w, 0]
        cmd_vy = ix.cmd_gen[w, 1]
        cmd_wz = ix.cmd_gen[w, 2]
    # the terrain's speed cap over the pelvis: planar speed held to it, direction kept (flat: inf)
    cap = speed_cap_at(grid, w, qpos[w, a0], qpos[w, a0 + 1])
    speed = wp.sqrt(cmd * cmd + cmd_vy * cmd_vy)
    cmd_capped[w] = 0
    if speed > cap:
        cmd = cmd * (cap / speed)
        cmd_vy = cmd_vy * (cap / speed)
        cmd_capped[w] = 1
    nm = ix.motor_qadr.shape[0]

    if p.o_y >= 0:
        obs_policy[w, p.o_y] = y
    if p.o_dz >= 0:
        obs_policy[w, p.o_dz] = dz
    if p.o_true_y >= 0:
        obs_critic[w, p.o_true_y] = y
    if p.o_true_dz >= 0:
        obs_critic[w, p.o_true_dz] = dz
    if p.o_true_lin_vel >= 0:
        for i in range(3):
            obs_critic[w, p.o_true_lin_vel + i] = qvel[w, d0 + i]
    if p.o_true_euler >= 0:
        for i in range(3):
            obs_critic[w, p.o_true_euler + i] = e[i]
    if p.heading_geom != 0:
        e = wp.vec3(h[0], h[1], 0.0)
        y = 0.0
    for i in range(3):
        if p.o_euler >= 0:
            obs_policy[w, p.o_euler + i] = e[i]
        euler_out[w, i] = e[i]
    if p.o_gravity >= 0:
        for i in range(3):
            obs_policy[w, p.o_gravity + i] = -R[2, i]
    if p.o_lin_vel >= 0:
        for i in range(3):
            obs_policy[w, p.o_lin_vel + i] = qvel[w, d0 + i]
    if p.o_lin_vel_heading >= 0:
        for i in range(3):
            obs_policy[w, p.o_lin_vel_heading + i] = vel_h[i]
    for i in range(3):
        obs_policy[w, p.o_ang_vel + i] = qvel[w, d0 + 3 + i]
    for i in range(nm):
        q = qpos[w, ix.motor_qadr[i]]
        obs_policy[w, p.o_motor_q + i] = q
        motor_q[w, i] = q
    for i in range(nm):
        qd = qvel[w, ix.motor_dadr[i]]
        obs_policy[w, p.o_motor_qd + i] = qd
        motor_qd[w, i] = qd
    for i in range(nm):
        obs_policy[w, p.o_prev_actions + i] = act[w, i]
    if p.o_clock >= 0:
        ph = 2.0 * wp.pi * t / p.clock_period
        obs_policy[w, p.o_clock] = wp.cos(ph)
        obs_policy[w, p.o_clock + 1] = wp.sin(ph)
    if p.o_vx_cmd >= 0:
        obs_policy[w, p.o_vx_cmd] = cmd
    if p.o_command >= 0:
        obs_policy[w, p.o_command] = cmd
        obs_policy[w, p.o_command + 1] = cmd_vy
        obs_policy[w, p.o_command + 2] = cmd_wz
    if p.o_height_scan >= 0:  # envs/height_scan.py: sole-centre z minus the ground at heading-frame points
        npf = ix.scan_offsets.shape[0] // 2
        for s in range(2):
            c = sole_centre(ix, geom_xpos, w, s)
            for j in range(npf):
                k = s * npf + j
                o = ix.scan_offsets[k]
                gx = c[0] + ch * o[0] - sh * o[1]
                gy = c[1] + sh * o[0] + ch * o[1]
                obs_policy[w, p.o_height_scan + k] = c[2] - ground_height(grid, w, gx, gy)

    finite = int(1)
    for i in range(p.n_policy):
        ov = obs_policy[w, i]
        obs_critic[w, i] = ov
        if not wp.isfinite(ov):
            finite = 0

    # privileged: foot forces / G, sole-centre velocities, sole heights, passive joints
    for s in range(2):
        fn = foot_fn[w, s]
        obs_critic[w, p.o_foot_force + s] = fn / p.weight
        foot_contact[w, s] = wp.where(fn > 0.0, 1, 0)
    for s in range(2):
        zmin = float(1.0e10)
        for j in range(4):
            gp = geom_xpos[w, ix.sole_geom[4 * s + j]]
            zmin = wp.min(zmin, gp[2] - ix.sole_radius[4 * s + j] - ground_height(grid, w, gp[0], gp[1]))
        c = sole_centre(ix, geom_xpos, w, s)
        b = ix.foot_body[s]
        cv = cvel[w, b]
        fv = wp.spatial_bottom(cv) + wp.cross(wp.spatial_top(cv), c - subtree_com[w, ix.foot_root[s]])
        for i in range(3):
            foot_vel[w, 3 * s + i] = fv[i]
            obs_critic[w, p.o_foot_vel + 3 * s + i] = fv[i]
        foot_z[w, s] = zmin
        obs_critic[w, p.o_foot_height + s] = zmin
    for i in range(6):
        obs_critic[w, p.o_passive_q + i] = qpos[w, ix.passive_qadr[i]]
    for i in range(p.n_policy, p.n_critic):
        if not wp.isfinite(obs_critic[w, i]):
            finite = 0

    if p.heading_geom != 0:
        vx[w] = vel_h[0]
        vel_out[w, 0] = vel_h[0]
        vel_out[w, 1] = vel_h[1]
    else:
        vx[w] = qvel[w, d0]
        vel_out[w, 0] = vxw
        vel_out[w, 1] = vyw
    vel_out[w, 2] = yaw_rate
    vx_cmd[w] = cmd
    cmd_out[w, 0] = cmd
    cmd_out[w, 1] = cmd_vy
    cmd_out[w, 2] = cmd_wz
    y_out[w] = y
    dz_out[w] = dz
    t_out[w] = t

    if update_done != 0:
        bad = int(0)
        if nonfinite[w] != 0 or finite == 0:
            bad = 1
            nonfinite[w] = 1
        lateral = wp.where(p.heading_geom == 0 and wp.abs(y) > p.max_lateral, 1, 0)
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


__all__ = ["policy_layout", "critic_layout", "CAUSES", "N_CAUSES", "ObsParams", "ObsIndex", "CommandParams",
           "obs_params", "command_kernel", "sole_centre", "heading_tilt", "pelvis_rotation", "observe_kernel"]
