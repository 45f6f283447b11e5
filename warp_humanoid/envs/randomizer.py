"""The Warp side of ``envs/randomization.py``: per-world draws at reset, derived mass fields,
actuation latency and encoder offset, pushes and observation noise, all on the device.

Imported and launched only when ``EnvConfig.randomization`` is set: the paper's tasks launch none
of it. Every array is allocated before the control-step graph is captured and written in place.

Draws (``Randomizer.draw``, in the masked reset after ``reset_data``, while the reset worlds sit
at ``qpos0``): model fields per world (``put_model`` batch sizes, :data:`BATCH_FIELDS`) from the
nominal values, then the derived fields that ``mj_setConst`` computes at ``qpos0`` (body subtree
mass, dof and body inverse weights), written for the reset worlds only.

Latency: the target of control step n acts from physics step n * decimation + k on. A history of
the last ``D`` targets (D = ceil(k_max / decimation) + 1) gives substep i the target of
``ceil((k - i) / decimation)`` control steps ago (0 once i >= k).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import warp as wp
from mujoco_warp._src.types import vec10

from warp_humanoid.envs.mass_derived import MassDerived
from warp_humanoid.envs.randomization import PRIVILEGED, TERMS, RandomizationConfig, stream_seed
from warp_humanoid.envs.terrain_model import friction_geom_ids

wp.set_module_options({"enable_backward": False})  # never differentiated: no adjoint code, half the compile time

BATCH_FIELDS = ("geom_friction", "body_mass", "body_inertia", "body_ipos", "body_subtreemass", "body_invweight0",
                "dof_armature", "dof_damping", "dof_invweight0", "actuator_gainprm", "actuator_biasprm",
                "actuator_forcerange")
"""Model fields that carry one row per world when randomization is on."""
NPRIV = len(PRIVILEGED)
seed_vec = wp.types.vector(length=len(TERMS), dtype=wp.int32)
"""One RNG-stream seed per ``randomization.TERMS`` entry."""


@wp.struct
class DrawParams:
    friction: wp.vec2
    mass_scale: wp.vec2
    com_offset: float
    payload: wp.vec2
    armature_scale: wp.vec2
    damping_scale: wp.vec2
    kp_scale: wp.vec2
    kd_scale: wp.vec2
    torque_scale: wp.vec2
    encoder_offset: float
    latency: wp.vec2i        # physics steps
    seeds: seed_vec          # one stream per TERMS entry
    pelvis: int              # body id
    timestep: float


@wp.func
def _uniform(rng: wp.uint32, r: wp.vec2) -> float:
    return r[0] + (r[1] - r[0]) * wp.randf(rng)


@wp.kernel
def draw_kernel(p: DrawParams, mask: wp.array(dtype=wp.bool), counter: wp.array(dtype=wp.int32),
                friction_geoms: wp.array(dtype=wp.int32), hinge_dofs: wp.array(dtype=wp.int32),
                motor_act: wp.array(dtype=wp.int32),
                nom_friction: wp.array(dtype=wp.vec3), nom_mass: wp.array(dtype=float),
                nom_inertia: wp.array(dtype=wp.vec3), nom_ipos: wp.array(dtype=wp.vec3),
                nom_armature: wp.array(dtype=float), nom_damping: wp.array(dtype=float),
                nom_gain: wp.array(dtype=vec10), nom_bias: wp.array(dtype=vec10), nom_force: wp.array(dtype=wp.vec2),
                geom_friction: wp.array2d(dtype=wp.vec3), body_mass: wp.array2d(dtype=float),
                body_inertia: wp.array2d(dtype=wp.vec3), body_ipos: wp.array2d(dtype=wp.vec3),
                dof_armature: wp.array2d(dtype=float), dof_damping: wp.array2d(dtype=float),
                gainprm: wp.array2d(dtype=vec10), biasprm: wp.array2d(dtype=vec10),
                forcerange: wp.array2d(dtype=wp.vec2), latency: wp.array(dtype=wp.int32),
                encoder: wp.array2d(dtype=float), priv: wp.array2d(dtype=float)):
    """Draw every model term of the masked worlds, each from its own stream (``p.seeds``)."""
    w = wp.tid()
    if not mask[w]:
        return
    sub = counter[0] * mask.shape[0] + w
    # friction: one coefficient per world on the ground geoms and the soles
    rng = wp.rand_init(p.seeds[0], sub)
    mu = _uniform(rng, p.friction)
    for j in range(friction_geoms.shape[0]):
        gid = friction_geoms[j]
        f = nom_friction[gid]
        geom_friction[w, gid] = wp.vec3(mu, f[1], f[2])
    # link masses and inertias (one scale per link), pelvis COM offset and payload
    rng = wp.rand_init(p.seeds[1], sub)
    msum = float(0.0)
    mnom = float(0.0)
    for b in range(nom_mass.shape[0]):
        s = _uniform(rng, p.mass_scale)
        body_mass[w, b] = nom_mass[b] * s
        body_inertia[w, b] = nom_inertia[b] * s
        msum += nom_mass[b] * s
        mnom += nom_mass[b]
    rng = wp.rand_init(p.seeds[2], sub)
    off = wp.vec3(0.0)
    for i in range(3):
        off[i] = p.com_offset * (2.0 * wp.randf(rng) - 1.0)
    for b in range(nom_ipos.shape[0]):
        body_ipos[w, b] = nom_ipos[b]
    body_ipos[w, p.pelvis] = nom_ipos[p.pelvis] + off
    rng = wp.rand_init(p.seeds[3], sub)
    load = _uniform(rng, p.payload)
    body_mass[w, p.pelvis] = body_mass[w, p.pelvis] + load
    # joint armature and damping (hinge dofs)
    rng = wp.rand_init(p.seeds[4], sub)
    rng_d = wp.rand_init(p.seeds[5], sub)
    for j in range(hinge_dofs.shape[0]):
        dof = hinge_dofs[j]
        dof_armature[w, dof] = nom_armature[dof] * _uniform(rng, p.armature_scale)
        dof_damping[w, dof] = nom_damping[dof] * _uniform(rng_d, p.damping_scale)
    # PD gains and torque limits of the motors
    rng_p = wp.rand_init(p.seeds[6], sub)
    rng_v = wp.rand_init(p.seeds[7], sub)
    rng_t = wp.rand_init(p.seeds[8], sub)
    rng_e = wp.rand_init(p.seeds[9], sub)
    kps = float(0.0)
    kds = float(0.0)
    tqs = float(0.0)
    nm = motor_act.shape[0]
    for i in range(nm):
        a = motor_act[i]
        sp = _uniform(rng_p, p.kp_scale)
        sd = _uniform(rng_v, p.kd_scale)
        st = _uniform(rng_t, p.torque_scale)
        gv = vec10(nom_gain[a])
        bv = vec10(nom_bias[a])
        gv[0] = gv[0] * sp
        bv[1] = bv[1] * sp
        bv[2] = bv[2] * sd
        gainprm[w, a] = gv
        biasprm[w, a] = bv
        forcerange[w, a] = nom_force[a] * st
        encoder[w, i] = p.encoder_offset * (2.0 * wp.randf(rng_e) - 1.0)
        kps += sp
        kds += sd
        tqs += st
    rng = wp.rand_init(p.seeds[10], sub)
    k = p.latency[0] + wp.min(int(wp.randf(rng) * float(p.latency[1] - p.latency[0] + 1)), p.latency[1] - p.latency[0])
    latency[w] = k
    # privileged critic values (PRIVILEGED order)
    priv[w, 0] = mu
    priv[w, 1] = msum / mnom
    priv[w, 2] = load
    priv[w, 3] = off[0]
    priv[w, 4] = off[1]
    priv[w, 5] = off[2]
    priv[w, 6] = kps / float(nm)
    priv[w, 7] = kds / float(nm)
    priv[w, 8] = tqs / float(nm)
    priv[w, 9] = float(k) * p.timestep


@wp.kernel
def fill_history_kernel(mask: wp.array(dtype=wp.bool), ctrl: wp.array2d(dtype=float), motor_act: wp.array(dtype=wp.int32),
                        hist: wp.array3d(dtype=float)):
    """After a reset: every delayed target of the world is its reset target."""
    w = wp.tid()
    if not mask[w]:
        return
    for d in range(hist.shape[1]):
        for i in range(hist.shape[2]):
            hist[w, d, i] = ctrl[w, motor_act[i]]


@wp.func
def _lag(k: int, i: int, dec: int) -> int:
    """Control steps back of the target that acts at substep i for a latency of k physics steps."""
    if i >= k:
        return 0
    return (k - i + dec - 1) // dec


@wp.kernel
def push_history_kernel(ctrl: wp.array2d(dtype=float), motor_act: wp.array(dtype=wp.int32),
                        hist: wp.array3d(dtype=float)):
    """Control step start (after Eq. 7 wrote ctrl): shift the target history, newest at 0."""
    w, i = wp.tid()
    a = motor_act[i]
    for d in range(hist.shape[1] - 1, 0, -1):
        hist[w, d, i] = hist[w, d - 1, i]
    hist[w, 0, i] = ctrl[w, a]


@wp.kernel
def delayed_ctrl_kernel(substep: int, dec: int, latency: wp.array(dtype=wp.int32), hist: wp.array3d(dtype=float),
                        encoder: wp.array2d(dtype=float), motor_act: wp.array(dtype=wp.int32),
                        ctrl: wp.array2d(dtype=float)):
    """ctrl of physics substep ``substep``: the delayed target, minus the encoder offset (the PD
    drives the measured angle q + b to the target)."""
    w, i = wp.tid()
    lag = wp.min(_lag(latency[w], substep, dec), hist.shape[1] - 1)
    ctrl[w, motor_act[i]] = hist[w, lag, i] - encoder[w, i]


@wp.kernel
def push_kernel(seed: int, ep_steps: wp.array(dtype=wp.int32), first: int, interval: int, stagger_n: int,
                stagger_steps: float, speed: wp.vec2, lateral: int, pelvis_dadr: int,
                push_count: wp.array(dtype=wp.int32), qvel: wp.array2d(dtype=float),
                last_push: wp.array2d(dtype=float)):
    """At the start of a control step: a world whose episode has reached a push time gets a
    horizontal pelvis velocity impulse (world frame, free-joint qvel[0:2])."""
    w = wp.tid()
    s = ep_steps[w] - first
    if stagger_n > 0:
        s = s - int(wp.floor(float(w % stagger_n) * stagger_steps + 0.5))
    if s < 0 or s % interval != 0:
        return
    rng = wp.rand_init(seed, push_count[w] * ep_steps.shape[0] + w)
    push_count[w] = push_count[w] + 1
    v = _uniform(rng, speed)
    dx = float(0.0)
    dy = float(0.0)
    if lateral != 0:
        dy = wp.where(wp.randf(rng) < 0.5, -v, v)
    else:
        ang = 2.0 * wp.pi * wp.randf(rng)
        dx = v * wp.cos(ang)
        dy = v * wp.sin(ang)
    qvel[w, pelvis_dadr] = qvel[w, pelvis_dadr] + dx
    qvel[w, pelvis_dadr + 1] = qvel[w, pelvis_dadr + 1] + dy
    last_push[w, 0] = dx
    last_push[w, 1] = dy


@wp.kernel
def observe_noise_kernel(mask: wp.array(dtype=wp.bool), seed: int, counter: wp.array(dtype=wp.int32),
                         cols: wp.array(dtype=wp.int32), half: wp.array(dtype=float),
                         enc_cols: wp.array(dtype=wp.int32), encoder: wp.array2d(dtype=float),
                         priv: wp.array2d(dtype=float), priv_col: int,
                         obs_policy: wp.array2d(dtype=float), obs_critic: wp.array2d(dtype=float)):
    """After the observation kernel: uniform noise of half-width ``half[j]`` on policy column
    ``cols[j]``, the encoder offsets on the motor-angle columns, and the drawn parameters into the
    critic's privileged columns (``priv_col`` < 0: none). The critic's policy copy stays clean."""
    w = wp.tid()
    if not mask[w]:
        return
    rng = wp.rand_init(seed, counter[0] * mask.shape[0] + w)
    for j in range(cols.shape[0]):
        c = cols[j]
        obs_policy[w, c] = obs_policy[w, c] + half[j] * (2.0 * wp.randf(rng) - 1.0)
    for i in range(enc_cols.shape[0]):
        obs_policy[w, enc_cols[i]] = obs_policy[w, enc_cols[i]] + encoder[w, i]
    if priv_col >= 0:
        for j in range(priv.shape[1]):
            obs_critic[w, priv_col + j] = priv[w, j]


@wp.kernel
def any_masked_kernel(mask: wp.array(dtype=wp.bool), flag: wp.array(dtype=wp.int32)):
    """flag[0] = 1 if any world is masked (flag zeroed before; every writer writes 1)."""
    w = wp.tid()
    if mask[w]:
        flag[0] = 1


@wp.kernel
def advance_counter_kernel(counter: wp.array(dtype=wp.int32)):
    counter[0] = counter[0] + 1


class Randomizer:
    """Per-world randomization of one ``HumanoidVecEnv`` (built after its Simulation, whose model
    was put with :data:`BATCH_FIELDS` batched). Public arrays (device): ``latency`` (N,) physics
    steps, ``encoder`` (N, M) rad, ``privileged`` (N, len(PRIVILEGED)), ``last_push`` (N, 2) m/s."""

    def __init__(self, cfg: RandomizationConfig, sim, motor_names, seed: int, decimation: int, control_dt: float,
                 gait_period: float, noise_columns: dict[str, slice], encoder_columns: slice,
                 privileged_column: int) -> None:
        cfg.check_against(sim.timestep, decimation)
        self.cfg, self.sim, self.dec = cfg, sim, int(decimation)
        mjm, m, N = sim.mjm, sim.m, sim.num_envs
        self.num_envs = N
        i32 = lambda v: wp.array(np.asarray(v, dtype=np.int32), dtype=wp.int32)
        self._friction_geoms = i32(friction_geom_ids(mjm))
        hinge = [j for j in range(mjm.njnt) if mjm.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
        self._hinge_dofs = i32([mjm.jnt_dofadr[j] for j in hinge])
        self._motor_act = i32([mjm.actuator(n).id for n in motor_names])
        M = len(motor_names)
        # nominal rows (row 0 of the batched fields as put_model tiled them)
        self._nominal = {f: wp.clone(getattr(m, f)[0]) for f in
                         ("geom_friction", "body_mass", "body_inertia", "body_ipos", "dof_armature", "dof_damping",
                          "actuator_gainprm", "actuator_biasprm", "actuator_forcerange")}
        p = DrawParams()
        for f in ("friction", "mass_scale", "payload", "armature_scale", "damping_scale", "kp_scale", "kd_scale",
                  "torque_scale"):
            setattr(p, f, wp.vec2(*getattr(cfg, f)))
        p.com_offset = float(cfg.com_offset)
        p.encoder_offset = float(cfg.encoder_offset)
        kmin, kmax = cfg.latency_steps(sim.timestep)
        p.latency = wp.vec2i(kmin, kmax)
        p.pelvis = int(mjm.body("pelvis").id)
        p.timestep = float(sim.timestep)
        self._p = p
        self.set_seed(seed)
        self.latency = wp.zeros(N, dtype=wp.int32)
        self.encoder = wp.zeros((N, M), dtype=float)
        self.privileged = wp.zeros((N, NPRIV), dtype=float)
        self.last_push = wp.zeros((N, 2), dtype=float)
        self._push_count = wp.zeros(N, dtype=wp.int32)
        self._draw_counter = wp.zeros(1, dtype=wp.int32)
        self._any_reset = wp.zeros(1, dtype=wp.int32)
        self._noise_counter = wp.zeros(1, dtype=wp.int32)
        self.history_depth = max(1, math.ceil(kmax / self.dec)) + 1
        self._hist = wp.zeros((N, self.history_depth, M), dtype=float)
        self.delays = kmax > 0 or cfg.encoder_offset > 0
        # pushes in control steps
        self._push_first = int(round((cfg.push_first_s or cfg.push_interval_s) / control_dt))
        self._push_interval = max(1, int(round(cfg.push_interval_s / control_dt))) if cfg.pushes else 0
        self._stagger = float(gait_period / control_dt / max(cfg.push_phase_stagger, 1))
        # observation noise columns
        cols, half = [], []
        for name, sl in noise_columns.items():
            for c in range(sl.start, sl.stop):
                cols.append(c)
                half.append(cfg.obs_noise[name])
        self._noise_cols, self._noise_half = i32(cols), wp.array(np.asarray(half, np.float32), dtype=float)
        self._enc_cols = i32(list(range(encoder_columns.start, encoder_columns.stop)) if cfg.encoder_offset > 0 else [])
        self._priv_col = int(privileged_column)
        self.recompute_mass = cfg.randomizes_mass
        self._mass_derived = MassDerived(sim) if self.recompute_mass else None

    # ------------------------------------------------------------------ reset

    def set_seed(self, seed: int) -> None:
        """Key every stream (the model terms, pushes, observation noise) by ``seed``, as a new
        randomizer of that seed; the kernels read the keys as launch arguments, so a captured
        graph must be captured again."""
        self._p.seeds = seed_vec(*[stream_seed(seed, t) for t in TERMS])
        self._seed_push = stream_seed(seed, "push")
        self._seed_noise = stream_seed(seed, "obs_noise")

    def restart(self) -> None:
        """Rewind every stream (a full env reset): the same seed then gives the same draws again."""
        for a in (self._draw_counter, self._noise_counter, self._push_count, self.last_push):
            a.zero_()

    def draw(self, mask: wp.array) -> None:
        """New draws for the worlds in ``mask`` (just reset by ``reset_data``, so at qpos0), then
        their derived mass fields. Both run only if some world is masked: a device-side branch
        (``wp.capture_if``, a conditional node of the captured graph), so a control step in which
        no world resets skips the mass-matrix solves without a host synchronisation."""
        self._any_reset.zero_()
        wp.launch(any_masked_kernel, self.num_envs, inputs=[mask], outputs=[self._any_reset])
        wp.capture_if(self._any_reset, on_true=self._draw_masked, mask=mask)
        wp.launch(advance_counter_kernel, 1, outputs=[self._draw_counter])

    def _draw_masked(self, mask: wp.array) -> None:
        m, nz = self.sim.m, self._nominal
        N = self.num_envs
        wp.launch(draw_kernel, N,
                  inputs=[self._p, mask, self._draw_counter, self._friction_geoms, self._hinge_dofs, self._motor_act,
                          nz["geom_friction"], nz["body_mass"], nz["body_inertia"], nz["body_ipos"],
                          nz["dof_armature"], nz["dof_damping"], nz["actuator_gainprm"], nz["actuator_biasprm"],
                          nz["actuator_forcerange"]],
                  outputs=[m.geom_friction, m.body_mass, m.body_inertia, m.body_ipos, m.dof_armature, m.dof_damping,
                           m.actuator_gainprm, m.actuator_biasprm, m.actuator_forcerange, self.latency, self.encoder,
                           self.privileged])
        if self.recompute_mass:
            self.recompute_derived(mask)

    def recompute_derived(self, mask: wp.array) -> None:
        """``body_subtreemass``, ``dof_invweight0`` and ``body_invweight0`` of the masked worlds from
        their current model fields at their current ``qpos`` (qpos0 right after ``reset_data``), as
        ``mj_setConst`` computes them (``envs/mass_derived.py``: four kernels of their own, which
        return at once for an unmasked world). Every world's kinematics and mass matrix are
        recomputed from its own state (the next physics step recomputes them anyway); only the
        masked worlds' model rows change."""
        self._mass_derived.recompute(mask)

    def after_reset(self, mask: wp.array) -> None:
        """Fill the delayed-target history of the reset worlds with their reset targets."""
        if self.delays:
            wp.launch(fill_history_kernel, self.num_envs, inputs=[mask, self.sim.d.ctrl, self._motor_act],
                      outputs=[self._hist])

    # ------------------------------------------------------------------ control step
    def push(self, ep_steps: wp.array, pelvis_dadr: int) -> None:
        """Pelvis velocity impulses of the worlds at a push time (before the substeps)."""
        if not self._push_interval:
            return
        c = self.cfg
        wp.launch(push_kernel, self.num_envs,
                  inputs=[self._seed_push, ep_steps, self._push_first, self._push_interval, c.push_phase_stagger,
                          self._stagger, wp.vec2(*c.push_speed), 1 if c.push_lateral else 0, pelvis_dadr],
                  outputs=[self._push_count, self.sim.d.qvel, self.last_push])

    def actuate(self) -> None:
        """After Eq. (7) wrote the targets into ctrl: record them and write substep 0's ctrl."""
        if not self.delays:
            return
        N, M = self.num_envs, self._motor_act.shape[0]
        wp.launch(push_history_kernel, (N, M), inputs=[self.sim.d.ctrl, self._motor_act], outputs=[self._hist])
        self._delayed(0)

    def _delayed(self, substep: int) -> None:
        wp.launch(delayed_ctrl_kernel, (self.num_envs, self._motor_act.shape[0]),
                  inputs=[substep, self.dec, self.latency, self._hist, self.encoder, self._motor_act],
                  outputs=[self.sim.d.ctrl])

    def after_substep(self, i: int) -> None:
        """Between substeps i and i + 1: the ctrl of substep i + 1 (only where a latency can
        still switch the target)."""
        if self.delays and i + 1 < self.dec and i + 1 <= self.latency_max:
            self._delayed(i + 1)

    @property
    def latency_max(self) -> int:
        return self.cfg.latency_steps(self.sim.timestep)[1]

    def observe(self, mask: wp.array, obs_policy: wp.array, obs_critic: wp.array) -> None:
        """Noise and encoder offsets on the policy row, drawn parameters into the critic row."""
        wp.launch(observe_noise_kernel, self.num_envs,
                  inputs=[mask, self._seed_noise, self._noise_counter, self._noise_cols, self._noise_half,
                          self._enc_cols, self.encoder, self.privileged, self._priv_col],
                  outputs=[obs_policy, obs_critic])
        wp.launch(advance_counter_kernel, 1, outputs=[self._noise_counter])


__all__ = ["Randomizer", "BATCH_FIELDS"]
