"""The RSL-RL ``VecEnv`` of the humanoid: N mujoco_warp worlds stepped on one device.

One ``step`` = write the actions into a persistent buffer, run the control step (captured once
as a CUDA graph on CUDA, called directly on CPU) and wrap the result buffers as torch tensors
(zero-copy views, cloned once for the caller). The control step, all on device:

1. clip a to [-1, 1] (RSL-RL's Gaussian samples are unbounded), PD targets of Eq. (7) -> ctrl;
2. ``decimation`` mujoco_warp steps; the position actuators apply Eq. (8) every substep with
   the model's gains and torque limits (forcerange); evaluations may turn on
   ``set_substep_recording``, which records every substep (``envs/substep_recorder.py``);
3. overflow state -> sticky flag; episode counters; non-finite state detection;
4. per-foot contact forces, fused observation / termination kernel, leg-box overlap;
5. rewards (RewardComputer), reward of non-finite worlds set to 0, episode statistics;
6. masked reset of ended worlds: on a terrain first the curriculum's level move and the new
   spawn points (``envs/terrain_kernels.py``), then ``reset_data(mask)``, the ground geoms moved
   into each world's frame (its patch centre at the origin), init keyframe + noise (moved to the
   spawn point), reward state,
   kinematics and body velocities of the new states (``mjw.kinematics``, ``com_pos``,
   ``com_vel``: what the observation reads), observations of the reset worlds. No collision or
   constraint solve here (a full ``mjw.forward`` costs about one of the 25 substeps): the next
   ``mjw.step`` starts with its own forward pass, which also restores the shared contact count
   that resetting world 0 zeroes. So the first observation of an episode reports zero foot
   contact force (privileged critic input only; the policy's Table 1 observation has none).

Returned observations of ended worlds are those of their new episode (RSL-RL convention);
rewards, dones and ``time_outs`` belong to the step that ended them.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from warp_humanoid.robot.geometry import leg_overlap
from warp_humanoid.robot.names import SIDES, bounding_box_names, motor_names, sole_sphere_names
from warp_humanoid.envs.rewards import STEP_TERM_NAMES, TERM_NAMES, RewardComputer, RewardInputs, ServoInputs
from warp_humanoid.envs.rewards.terms import logged_terms
from warp_humanoid.robot.spec import default_spec
from warp_humanoid.envs import observations as ob
from warp_humanoid.envs.observation_layout import observation_layout
from warp_humanoid.envs import resets as rs
from warp_humanoid.envs import step_kernels as sk
from warp_humanoid.envs.commands import command_seed
from warp_humanoid.envs.config import EnvConfig, segment_command
from warp_humanoid.envs.height_scan import scan_offsets
from warp_humanoid.envs.sim import ControlStepGraph, Simulation, preload_step_modules
from warp_humanoid.envs.kernel_pruning import select_kernels
from warp_humanoid.envs.terrain_model import ground_geom_ids, task_model
from warp_humanoid.envs.terrain import has_speed_caps
from warp_humanoid.envs.terrain_kernels import TerrainState


class HumanoidVecEnv(VecEnv):
    """RSL-RL vectorised environment (rsl-rl-lib 5.5 interface).

    Attributes: ``num_envs``, ``num_actions`` (12 legs / 14 wbc), ``max_episode_length``
    (control steps), ``episode_length_buf`` (torch int32 (N,); assigning a tensor copies it
    into the device buffer that drives the time limit), ``device`` (torch device string),
    ``cfg`` (:class:`EnvConfig`), ``obs_layout`` (:class:`ObservationLayout`), ``policy_layout`` /
    ``critic_layout`` (name -> slice, derived from it),
    ``reward_terms`` (name of each ``rewards.REWARD_TERMS`` entry -> its weighted (N,) of the last step,
    views), ``sim`` (:class:`Simulation`).
    """

    def __init__(self, cfg: EnvConfig, device: str = "cpu") -> None:
        self.cfg = cfg
        self.wp_device = wp.get_device(device)
        self.device = str(wp.device_to_torch(self.wp_device))
        self.num_envs = N = cfg.num_envs
        self.build_timing: dict[str, float] = {}
        """Wall-clock seconds of the build's phases, in order (``timing.json`` of a training run)."""
        mark = [time.perf_counter()]

        def lap(phase: str) -> None:
            now = time.perf_counter()
            self.build_timing[phase] = round(now - mark[0], 3)
            mark[0] = now

        # before any mujoco_warp module loads, for the model Simulation builds (its integrator too)
        select_kernels(task_model(cfg.variant, cfg.terrain, cfg.integrator), cfg.prune_kernels)
        preload_step_modules(self.wp_device)   # CPU cold start: the step's modules compiled in parallel (no-op on CUDA)
        lap("step_modules_preload")
        rz_cfg = cfg.randomization
        if rz_cfg is not None:
            from warp_humanoid.envs.randomization import randomization_columns
            from warp_humanoid.envs.randomizer import BATCH_FIELDS, Randomizer
        self.sim = sim = Simulation(cfg.variant, N, self.wp_device, cfg.nconmax, cfg.njmax, cfg.size_safety_factor,
                                    cfg.timestep, BATCH_FIELDS if rz_cfg is not None else (), cfg.prune_kernels,
                                    cfg.terrain, cfg.integrator, cfg.broadphase, cfg.solver_iterations)
        lap("simulation")  # MJCF -> MjModel, put_model, make_data
        mjm = sim.mjm
        self.motor_names = motor_names(cfg.variant)
        self.num_actions = M = len(self.motor_names)
        act_names = tuple(mjm.actuator(i).name for i in range(mjm.nu))
        if act_names != self.motor_names:
            raise RuntimeError(f"model actuators {act_names} are not the motors {self.motor_names} in order")
        self.control_dt = sim.timestep * cfg.decimation
        if not math.isclose(cfg.reward.control_dt, self.control_dt, rel_tol=1e-9, abs_tol=1e-12):
            raise ValueError(f"reward.control_dt = {cfg.reward.control_dt} s but decimation x timestep = "
                             f"{cfg.decimation} x {sim.timestep} = {self.control_dt} s; set both consistently")
        self.max_episode_length = cfg.max_episode_length(sim.timestep)
        if self.max_episode_length < 1:
            raise ValueError(f"episode_length_s = {cfg.episode_length_s} s is shorter than one control step")
        self.robot_weight = float(default_spec().weight())
        self.obs_layout = observation_layout(self.motor_names, cfg.clock, cfg.observation)
        self.policy_layout = self.obs_layout.policy_slices()
        self.critic_layout = self.obs_layout.critic_slices()
        self.num_obs = self.obs_layout.num_policy
        self.num_critic_obs = self.obs_layout.num_critic

        with wp.ScopedDevice(self.wp_device):
            self._build_indices()
            self._allocate(N, M)
            ground = ground_geom_ids(mjm) if cfg.terrain is not None else []
            self.terrain = TerrainState(cfg.terrain, N, self.control_dt, ground, mjm.geom_pos[ground], seed=cfg.seed)
            self.randomizer = None if rz_cfg is None else Randomizer(
                rz_cfg, sim, self.motor_names, cfg.seed, cfg.decimation, self.control_dt, cfg.reward.period,
                *randomization_columns(self.obs_layout, rz_cfg))
            self.rewards = RewardComputer(cfg.reward, N, M, cfg.variant == "wbc", self.wp_device)
            self._reward_inputs = RewardInputs(
                vx=self._vx, vx_cmd=self._vx_cmd, y=self._y, dz=self._dz, euler=self._euler, motor_q=self._motor_q,
                motor_qd=self._motor_qd, motor_tau=sim.d.actuator_force, foot_vel=self._foot_vel,
                foot_fn=self._foot_fn, foot_z=self._foot_z, t=self._t, actions=self._act, prev_actions=self._act1,
                prev_prev_actions=self._act2, robot_weight=self.robot_weight, vel=self._vel, cmd=self._cmd,
                servo=ServoInputs(sim.d.ctrl, sim.m.actuator_gainprm, sim.m.actuator_biasprm,
                                  sim.m.actuator_forcerange))
        self._torch_views()
        lap("buffers")
        self.substep_recorder = None    # physics-rate record, off unless an evaluation turns it on
        # the torque_limit term's per-substep torque peaks (training too), when it has a weight
        self._torque_recorder = self._new_recorder(torque_only=True) if cfg.reward.w_torque_limit != 0.0 else None
        self._bind_peak_ratio()
        self._graph = ControlStepGraph(self._control_step, self.wp_device, cfg.capture_graph)
        if self._graph.enabled:
            self._graph.warmup()        # eager run: loads every module before capture
        lap("warmup")                   # on CUDA: the compilation of every module the step launches
        self.reset()                    # undoes the warm-up: every world, counter and statistic
        lap("reset")
        self._graph.capture()
        lap("graph_capture")
        self._step_count = 0

    # ------------------------------------------------------------------ setup
    def _build_indices(self) -> None:
        mjm, cfg = self.sim.mjm, self.cfg
        jq = lambda name: int(mjm.jnt_qposadr[mjm.joint(name).id])
        jd = lambda name: int(mjm.jnt_dofadr[mjm.joint(name).id])
        i32 = lambda v: wp.array(np.asarray(v, dtype=np.int32), dtype=wp.int32)
        f32 = lambda v: wp.array(np.asarray(v, dtype=np.float32), dtype=float)
        pelvis = mjm.joint("pelvis").id
        key = mjm.key("init")
        self._key_qpos = f32(key.qpos)
        self._key_ctrl = f32(key.ctrl)
        sole = [mjm.geom(n).id for s in SIDES for n in sole_sphere_names(s)]
        feet = [mjm.body(f"{s}_foot").id for s in SIDES]
        geom_foot = np.full(mjm.ngeom, -1, dtype=np.int32)
        for k, g in enumerate(sole):
            geom_foot[g] = k // 4
        self._geom_foot = i32(geom_foot)
        self._box_ids = i32([mjm.geom(n).id for s in SIDES for n in bounding_box_names(s)])
        ix = ob.ObsIndex()
        ix.motor_qadr = i32([jq(n) for n in self.motor_names])
        ix.motor_dadr = i32([jd(n) for n in self.motor_names])
        ix.passive_qadr = i32([jq(n) for n in self.obs_layout.block("passive_q").joints])
        ix.sole_geom = i32(sole)
        ix.sole_radius = f32([mjm.geom_size[g][0] for g in sole])
        ix.foot_body = i32(feet)
        ix.foot_root = i32([mjm.body_rootid[b] for b in feet])
        scheds = cfg.command_schedules
        width = max(len(s) for s in scheds)
        start = np.full((len(scheds), width), 1e9, dtype=np.float32)   # padding never starts
        vel = np.zeros((3, len(scheds), width), dtype=np.float32)
        for r, s in enumerate(scheds):
            start[r, :len(s)] = [seg[0] for seg in s]
            vel[:, r, :len(s)] = np.array([segment_command(seg) for seg in s], dtype=np.float32).T
        ix.cmd_start = wp.array(start, dtype=float)
        ix.cmd_vx, ix.cmd_vy, ix.cmd_wz = (wp.array(v, dtype=float) for v in vel)
        ix.cmd_choice = wp.zeros(self.num_envs, dtype=wp.int32)
        ix.cmd_scale = wp.ones(self.num_envs, dtype=float)
        ix.cmd_gen = wp.zeros((self.num_envs, 3), dtype=float)
        ix.scan_offsets = wp.array(scan_offsets().astype(np.float32), dtype=wp.vec2)
        self._ix = ix
        p = ob.obs_params(self.obs_layout, cfg.termination)
        p.pelvis_qadr = int(mjm.jnt_qposadr[pelvis])
        p.pelvis_dadr = int(mjm.jnt_dofadr[pelvis])
        p.init_z = float(key.qpos[p.pelvis_qadr + 2])
        p.control_dt = float(self.control_dt)
        p.clock_period = float(cfg.reward.period)
        p.weight = self.robot_weight
        p.max_ep_len = int(self.max_episode_length)
        p.cmd_source = 0 if cfg.commands is None else 1
        self._p = p
        self._cmd_params = None if cfg.commands is None else self._command_params(p.pelvis_qadr)
        hips = [f"{s}_{j}" for s in SIDES for j in ("hip_yaw", "hip_roll", "hip_pitch")]
        self._hip_qadr = i32([jq(n) for n in hips])
        self._hip_act = i32([self.motor_names.index(n) for n in hips])
        lo, hi = mjm.actuator_ctrlrange[:, 0], mjm.actuator_ctrlrange[:, 1]
        if not np.all(mjm.actuator_ctrllimited) or not np.all(hi > lo):
            raise RuntimeError("every actuator needs a ctrlrange (the motor limits of Eq. 7)")
        self.ctrl_lower, self.ctrl_upper = lo.astype(np.float64).copy(), hi.astype(np.float64).copy()
        self._ctrl_lo, self._ctrl_hi = f32(lo), f32(hi)

    def _command_params(self, pelvis_qadr: int) -> ob.CommandParams:
        c = self.cfg.commands
        cp = ob.CommandParams()
        cp.lo = wp.vec3(c.vx_range[0], c.vy_range[0], c.yaw_rate_range[0])
        cp.hi = wp.vec3(c.vx_range[1], c.vy_range[1], c.yaw_rate_range[1])
        cp.resample_lo, cp.resample_hi = float(c.resample_s[0]), float(c.resample_s[1])
        cp.standing, cp.heading = float(c.standing_fraction), float(c.heading_fraction)
        cp.gain, cp.max_yaw_rate = float(c.heading_gain), float(c.max_yaw_rate)
        cp.fast, cp.fast_lo = float(c.fast_fraction), float(c.fast_vx)
        cp.seed = command_seed(self.cfg.seed)
        cp.control_dt = float(self.control_dt)
        cp.pelvis_qadr = int(pelvis_qadr)
        return cp

    def _allocate(self, N: int, M: int) -> None:
        z = lambda *shape, dtype=float: wp.zeros(shape, dtype=dtype)
        self._actions_in = z(N, M)
        self._act, self._act1, self._act2 = z(N, M), z(N, M), z(N, M)
        self._obs_policy = z(N, self.num_obs)
        self._obs_critic = z(N, self.num_critic_obs)
        self._vx, self._vx_cmd, self._y, self._dz, self._t = z(N), z(N), z(N), z(N), z(N)
        self._euler = z(N, 3)
        self._vel, self._cmd = z(N, 3), z(N, 3)   # reward inputs: (v_x, v_y, yaw rate) and the command
        self._cmd_capped = wp.zeros(N, dtype=wp.int32)   # 1: the terrain's speed cap holds the command
        # command generator state (envs/commands.py): draws so far, next draw time [s], heading mode and target
        self._cmd_draws, self._cmd_next_t = z(N, dtype=wp.int32), z(N)
        self._cmd_heading_on, self._cmd_heading_target = z(N, dtype=wp.int32), z(N)
        self._motor_q, self._motor_qd = z(N, M), z(N, M)
        self._foot_vel, self._foot_fn, self._foot_z = z(N, 6), z(N, 2), z(N, 2)
        self._foot_contact = z(N, 2, dtype=wp.int32)
        self._overlap = z(N, dtype=wp.int32)
        self._ep_steps = z(N, dtype=wp.int32)
        self._ep_len_buf = z(N, dtype=wp.int32)
        self._nonfinite = z(N, dtype=wp.int32)
        self._causes = z(N, ob.N_CAUSES, dtype=wp.int32)
        self._done = z(N, dtype=wp.int32)
        self._time_out = z(N, dtype=wp.int32)
        self._step_terms = z(len(STEP_TERM_NAMES), N)  # w_k r_k of the environment-step terms, one row each
        self._reset_mask = z(N, dtype=wp.bool)
        self._all_mask = wp.array(np.ones(N, dtype=bool), dtype=wp.bool)
        K = len(TERM_NAMES)
        self._ep_sum, self._last_ep, self._has_last = z(N, K), z(N, K), z(N)
        self._rng_counter = z(1, dtype=wp.int32)
        self._nonfinite_actions = z(1, dtype=wp.int32)
        self._contact_ids = wp.array(np.arange(self.sim.naconmax, dtype=np.int32), dtype=wp.int32)
        self._contact_force = wp.zeros(self.sim.naconmax, dtype=wp.spatial_vector)

    def _torch_views(self) -> None:
        t = wp.to_torch
        self._t_actions_in = t(self._actions_in)
        self._t_obs_policy, self._t_obs_critic = t(self._obs_policy), t(self._obs_critic)
        self._t_total, self._t_terms = t(self.rewards.total), t(self.rewards.terms)
        self._t_done, self._t_time_out, self._t_causes = t(self._done), t(self._time_out), t(self._causes)
        self._t_ep_len_buf = t(self._ep_len_buf)
        self._t_last_ep, self._t_has_last = t(self._last_ep), t(self._has_last)
        self._t_overlap, self._t_foot_contact = t(self._overlap), t(self._foot_contact)
        self._t_nonfinite_actions = t(self._nonfinite_actions)
        self._t_cmd, self._t_vel = t(self._cmd), t(self._vel)
        self._t_euler, self._t_motor_q = t(self._euler), t(self._motor_q)
        self._t_cmd_gen, self._t_cmd_next_t = t(self._ix.cmd_gen), t(self._cmd_next_t)
        self._t_cmd_heading_on, self._t_cmd_heading_target = t(self._cmd_heading_on), t(self._cmd_heading_target)
        self._t_terrain_level = t(self.terrain.level) if self.terrain.on else None
        self._t_cmd_capped = t(self._cmd_capped) if self.terrain.on and has_speed_caps(self.terrain.cfg) else None
        self.reward_terms = {name: self._t_terms[:, k] for k, name in enumerate(TERM_NAMES)}
        t_step_terms = t(self._step_terms)
        self.reward_terms.update({name: t_step_terms[k] for k, name in enumerate(STEP_TERM_NAMES)})

    # ------------------------------------------------------------------ device work
    def _observe(self, mask: wp.array, update_done: bool, contacts: bool = True) -> None:
        """Observations, contact quantities and termination flags of the worlds in ``mask``;
        ``contacts=False`` (after a reset, where no collision pass ran) reports zero foot force."""
        d = self.sim.d
        wp.launch(sk.zero_foot_force_kernel, self.num_envs, inputs=[mask], outputs=[self._foot_fn])
        if contacts:
            mjw.contact_force(self.sim.m, d, self._contact_ids, False, self._contact_force)
            wp.launch(sk.accumulate_foot_force_kernel, self.sim.naconmax,
                      inputs=[mask, d.nacon, self.sim.naconmax, d.contact.worldid, d.contact.geom,
                              self._contact_force, self._geom_foot], outputs=[self._foot_fn])
        wp.launch(ob.observe_kernel, self.num_envs,
                  inputs=[self._p, self._ix, mask, 1 if update_done else 0, d.qpos, d.qvel, d.geom_xpos, d.cvel,
                          d.subtree_com, self._ep_steps, self._ep_len_buf, self._foot_fn, self._act, self._nonfinite,
                          self.terrain.grid, self.terrain.origin],
                  outputs=[self._obs_policy, self._obs_critic, self._vx, self._vx_cmd, self._vel, self._cmd,
                           self._cmd_capped, self._y,
                           self._dz, self._euler,
                           self._motor_q, self._motor_qd, self._foot_vel, self._foot_z, self._foot_contact, self._t,
                           self._causes, self._done, self._time_out, self._reset_mask])
        if self.randomizer is not None:
            self.randomizer.observe(mask, self._obs_policy, self._obs_critic)

    def _draw_commands(self, mask: wp.array, redraw: bool) -> None:
        """The command generator's step (new draws where due, heading mode); no-op without one."""
        if self._cmd_params is None:
            return
        wp.launch(ob.command_kernel, self.num_envs,
                  inputs=[self._cmd_params, mask, 1 if redraw else 0, self._ep_steps, self.sim.d.qpos, self._cmd_draws,
                          self._cmd_next_t, self._cmd_heading_on, self._cmd_heading_target],
                  outputs=[self._ix.cmd_gen])

    def _reset_masked(self, judge: bool = True) -> None:
        """Reset the worlds in ``_reset_mask`` (device only, graph-capturable). On a terrain their
        spawn points follow their patches, after the curriculum's level move where ``judge``
        (episodes that ran: not a full reset)."""
        sim, cfg = self.sim, self.cfg
        self.terrain.before_reset(self._reset_mask, judge, sim.d.qpos, self._p.pelvis_qadr, self._done,
                                  self._time_out)
        mjw.reset_data(sim.m, sim.d, reset=self._reset_mask)
        sim.scrub_nonfinite(self._reset_mask, self._nonfinite)
        self.terrain.place_ground(self._reset_mask, sim.d.geom_xpos)
        if self.randomizer is not None:
            self.randomizer.draw(self._reset_mask)   # the reset worlds sit at qpos0 here
        wp.launch(rs.reset_init_kernel, self.num_envs,
                  inputs=[self._reset_mask, self._key_qpos, self._key_ctrl, self._hip_qadr, self._hip_act,
                          float(cfg.init_noise_hip), float(cfg.init_noise_yaw), self._p.pelvis_qadr, int(cfg.seed),
                          self._rng_counter, len(cfg.command_schedules), *cfg.schedule_scale, self.terrain.origin],
                  outputs=[sim.d.qpos, sim.d.ctrl, self._act, self._act1, self._act2, self._ep_steps,
                           self._ep_len_buf, self._ep_sum, self._ix.cmd_choice, self._ix.cmd_scale])
        wp.launch(rs.advance_rng_kernel, 1, outputs=[self._rng_counter])
        if self.randomizer is not None:
            self.randomizer.after_reset(self._reset_mask)
        self.rewards.reset(self._reset_mask)
        mjw.kinematics(sim.m, sim.d)
        mjw.com_pos(sim.m, sim.d)
        mjw.com_vel(sim.m, sim.d)
        self._draw_commands(self._reset_mask, redraw=True)
        self._observe(self._reset_mask, update_done=False, contacts=False)

    def _actuate_and_simulate(self) -> None:
        """Eq. (7) targets from the actions, then ``decimation`` physics substeps (PD in the
        actuators) and the overflow record: the part of a control step that is physics."""
        sim, N, M = self.sim, self.num_envs, self.num_actions
        d = sim.d
        self._nonfinite_actions.zero_()
        wp.launch(sk.apply_actions_kernel, (N, M), inputs=[self._actions_in, self._ctrl_lo, self._ctrl_hi],
                  outputs=[self._act, self._act1, self._act2, d.ctrl, self._nonfinite_actions])
        rz, rec = self.randomizer, self._active_recorder()
        if rz is not None:
            rz.push(self._ep_steps, self._p.pelvis_dadr)
            rz.actuate()
        if rec is not None:
            rec.begin()
        sim.step(self.cfg.decimation, self._after_substep_hook())
        sim.record_overflow()

    def _after_substep_hook(self) -> Callable[[int], None] | None:
        """What runs between the substeps: the substep record, then the randomizer's delayed targets."""
        rz, rec = self.randomizer, self._active_recorder()
        if rz is None:
            return None if rec is None else rec.record
        if rec is None:
            return rz.after_substep

        def hook(i: int) -> None:
            rec.record(i)          # reads substep i's ctrl before the next one is written
            rz.after_substep(i)
        return hook

    def _evaluate_step(self) -> None:
        """Episode clocks, observations, contacts, leg overlap, rewards and terminations of the
        state the substeps reached: our kernels of a control step."""
        sim, N = self.sim, self.num_envs
        d = sim.d
        wp.launch(sk.advance_kernel, N, inputs=[d.qpos, d.qvel], outputs=[self._ep_steps, self._ep_len_buf,
                                                                           self._nonfinite])
        self._draw_commands(self._all_mask, redraw=False)
        self._observe(self._all_mask, update_done=True)
        self.terrain.after_step(self._cmd)
        leg_overlap(d.geom_xpos, d.geom_xmat, self._box_ids, sim.m.geom_size, self._overlap)
        self.rewards.compute(self._reward_inputs)
        wp.launch(sk.episode_stats_kernel, N,
                  inputs=[self._nonfinite, self._done, self._time_out, self._overlap,
                          sk.step_term_weights(self.cfg.reward), self._ep_steps],
                  outputs=[self.rewards.terms, self.rewards.total, self._ep_sum, self._last_ep, self._has_last,
                           self._step_terms])

    def control_step_parts(self) -> dict[str, Callable[[], None]]:
        """The device work of one control step as its three parts, in order: ``physics``,
        ``kernels`` (ours) and ``reset``. ``_control_step`` runs exactly these;
        scripts/benchmark.py times them one by one."""
        return {"physics": self._actuate_and_simulate, "kernels": self._evaluate_step,
                "reset": self._reset_masked}

    def _control_step(self) -> None:
        for part in self.control_step_parts().values():
            part()

    def _run_on_device(self, fn) -> None:
        """Run ``fn`` on Warp's stream, ordered after/before the current torch stream on CUDA."""
        if not self.wp_device.is_cuda:
            fn()
            return
        torch_stream = wp.stream_from_torch(torch.cuda.current_stream(self.device))
        warp_stream = wp.get_stream(self.wp_device)
        warp_stream.wait_stream(torch_stream)
        fn()
        torch_stream.wait_stream(warp_stream)

    # ------------------------------------------------------------------ VecEnv API
    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Control steps since reset as seen by the time limit (torch int32 view of the device buffer)."""
        return self._t_ep_len_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        value = torch.as_tensor(value, device=self.device)
        if value.shape != (self.num_envs,):
            raise ValueError(f"episode_length_buf must have shape ({self.num_envs},), got {tuple(value.shape)}")
        self._t_ep_len_buf.copy_(value.to(torch.int32))

    def get_observations(self) -> TensorDict:
        """Current observations: groups ``policy`` (N, 50/56/48/54) and ``critic`` (policy + 16
        privileged values), fresh copies."""
        return TensorDict({"policy": self._t_obs_policy.clone(), "critic": self._t_obs_critic.clone()},
                          batch_size=[self.num_envs], device=self.device)

    def reset(self) -> TensorDict:
        """Reset every world (new episodes, zero statistics and overflow flag); returns the observations."""
        def fn():
            self._reset_mask.fill_(True)
            self._last_ep.zero_()
            self._has_last.zero_()
            self._causes.zero_()
            self._done.zero_()
            self._time_out.zero_()
            self._nonfinite.fill_(1)  # a full reset scrubs every world (state edited from outside)
            self._overlap.zero_()
            self._rng_counter.zero_()
            if self.randomizer is not None:
                self.randomizer.restart()
            self._cmd_draws.zero_()
            self.rewards.total.zero_()
            self.rewards.terms.zero_()
            self.terrain.restart()
            self._reset_masked(judge=False)
            self._nonfinite.zero_()
            self._reset_mask.fill_(False)
            self.sim.clear_overflow()
        with wp.ScopedDevice(self.wp_device):
            self._run_on_device(fn)
        return self.get_observations()

    def curriculum_state(self):
        """The terrain level of every world (int32 NumPy (N,)) on a terrain with a curriculum, else
        None: what a checkpoint keeps so that ``--resume`` continues the curriculum."""
        if not (self.terrain.on and self.terrain.cfg.curriculum):
            return None
        return self.terrain.level.numpy().copy()

    def resume_curriculum(self, levels) -> TensorDict:
        """Restart every world at ``levels`` (``curriculum_state`` of a checkpoint; validated by
        ``TerrainState.resume_levels``) and return the observations of the new episodes."""
        self.terrain.resume_levels(levels)
        return self.reset()

    def reset_worlds(self, mask: torch.Tensor) -> TensorDict:
        """Reset only the worlds where ``mask`` (bool (N,)) is True, as an ended episode would be
        reset inside ``step``; the other worlds are untouched. Returns the observations."""
        mask = torch.as_tensor(mask, device=self.device)
        if mask.dtype != torch.bool or tuple(mask.shape) != (self.num_envs,):
            raise ValueError(f"mask must be a bool tensor of shape ({self.num_envs},), got {mask.dtype} "
                             f"{tuple(mask.shape)}")
        wp.to_torch(self._reset_mask).copy_(mask)  # on torch's stream; _run_on_device orders Warp after it
        with wp.ScopedDevice(self.wp_device):
            self._run_on_device(lambda: self._reset_masked(judge=False))
        return self.get_observations()

    def observe_state(self) -> TensorDict:
        """Recompute kinematics (``mjw.forward``), observations and the termination flags of the
        current simulator state without stepping or resetting (for tools and tests that edit
        ``sim.d.qpos``). Returns the observations; flags are in ``termination_causes``."""
        def fn():
            mjw.forward(self.sim.m, self.sim.d)
            self._nonfinite.zero_()
            self._observe(self._all_mask, update_done=True)
        with wp.ScopedDevice(self.wp_device):
            self._run_on_device(fn)
        return self.get_observations()

    @property
    def termination_causes(self) -> dict[str, torch.Tensor]:
        """Cause -> (N,) int32 flags of the last evaluation ("lateral", "fall", "orientation",
        "time_out", "nonfinite"); views."""
        return {c: self._t_causes[:, i] for i, c in enumerate(ob.CAUSES)}

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        if not isinstance(actions, torch.Tensor):
            raise TypeError(f"actions must be a torch.Tensor, got {type(actions).__name__}")
        if tuple(actions.shape) != (self.num_envs, self.num_actions):
            raise ValueError(f"actions must have shape ({self.num_envs}, {self.num_actions}), got {tuple(actions.shape)}")
        self._t_actions_in.copy_(actions)
        self._run_on_device(self._graph)
        self._step_count += 1
        k = self.cfg.overflow_check_interval
        if k and self._step_count % k == 0:
            self.sim.check_overflow()
        extras = {"time_outs": self._t_time_out.bool(), "log": self._episode_log()}
        return self.get_observations(), self._t_total.clone(), self._t_done.long(), extras

    @property
    def command(self) -> torch.Tensor:
        """(N, 3) command of the last evaluation: v_x, v_y [m/s] (heading frame in the "heading"
        geometry), yaw rate [rad/s]; a view."""
        return self._t_cmd

    @property
    def gait_phase(self) -> torch.Tensor:
        """(N,) phase of the gait clock in [0, 1) at the last evaluation: the fractional part of
        episode time / ``reward.period`` (the clock observation is cos, sin of 2 pi x phase); a copy."""
        t = wp.to_torch(self._ep_steps).double() * self.control_dt
        return torch.remainder(t / self.cfg.reward.period, 1.0).float()

    @property
    def pelvis_velocity(self) -> torch.Tensor:
        """(N, 3) pelvis v_x, v_y [m/s] in the frame the command is given in (world; the heading frame
        in the "heading" geometry) and yaw rate [rad/s], of the last evaluation: what the tracking
        terms compare with :attr:`command`, free of observation noise, whatever the policy observes; a view."""
        return self._t_vel

    @property
    def pelvis_euler(self) -> torch.Tensor:
        """(N, 3) pelvis roll, pitch, yaw [rad] of the last evaluation: Cardan X1Y2Z3 to world; in the
        "heading" geometry roll and pitch of the heading frame and yaw 0. Noise-free; a view."""
        return self._t_euler

    @property
    def motor_positions(self) -> torch.Tensor:
        """(N, M) motor joint angles [rad] of the last evaluation, in ``motor_names`` order, noise-free; a view."""
        return self._t_motor_q

    @property
    def command_resample_time(self) -> torch.Tensor:
        """(N,) episode time [s] of each world's next command draw (generator tasks); a view."""
        return self._t_cmd_next_t

    def set_command(self, command, worlds: torch.Tensor | None = None, heading=None) -> None:
        """Hold the command (v_x [m/s], v_y [m/s], yaw rate [rad/s]) in ``worlds`` (bool (N,), None:
        all) until their next reset: the generator draws no new one there and heading mode is off.
        ``command``: (3,) or (N, 3). With ``heading`` (target heading [rad], world z, counter-clockwise;
        a number or (N,)) ``command`` is (v_x, v_y), (2,) or (N, 2), and heading mode is on: the
        yaw-rate command is clamp(heading_gain * wrap(heading - psi), +-max|yaw rate|) of the task's
        ``CommandConfig``, now and every control step (``observations.command_kernel``). The
        observations show it from the next step (or call ``observe_state``). Only for tasks with a
        command generator (``EnvConfig.commands``)."""
        if self._cmd_params is None:
            raise ValueError(f"set_command needs a task with a command generator (EnvConfig.commands); this "
                             "task follows its command_schedule")
        n = 3 if heading is None else 2
        what = "(v_x, v_y, yaw rate)" if heading is None else "(v_x, v_y) with a target heading"
        c = torch.as_tensor(command, dtype=torch.float32, device=self.device)
        if c.shape not in ((n,), (self.num_envs, n)):
            raise ValueError(f"command must be {what}, shape ({n},) or ({self.num_envs}, {n}), got {tuple(c.shape)}")
        if not bool(torch.isfinite(c).all()):
            raise ValueError(f"command must be finite {what}, got {c.tolist()}")
        sel = torch.ones(self.num_envs, dtype=torch.bool, device=self.device) if worlds is None else \
            torch.as_tensor(worlds, device=self.device)
        if sel.dtype != torch.bool or tuple(sel.shape) != (self.num_envs,):
            raise ValueError(f"worlds must be None or a bool tensor of shape ({self.num_envs},)")
        if heading is None:
            self._t_cmd_gen[sel] = c.expand(self.num_envs, 3)[sel]
        else:
            h = torch.as_tensor(heading, dtype=torch.float32, device=self.device)
            if h.shape not in ((), (self.num_envs,)) or not bool(torch.isfinite(h).all()):
                raise ValueError(f"heading must be a finite target heading [rad], a number or shape ({self.num_envs},), "
                                 f"got {h.tolist()}")
            self._t_cmd_gen[sel, :2] = c.expand(self.num_envs, 2)[sel]
            self._t_cmd_heading_target[sel] = h.expand(self.num_envs)[sel]
        self._t_cmd_next_t[sel] = 1.0e30
        self._t_cmd_heading_on[sel] = 0 if heading is None else 1
        if heading is not None:   # the yaw-rate command of the current state, by the kernel's law
            mask = wp.array(sel.cpu().numpy(), dtype=wp.bool, device=self.wp_device)
            with wp.ScopedDevice(self.wp_device):
                self._run_on_device(lambda: self._draw_commands(mask, redraw=False))

    def set_substep_recording(self, on: bool) -> None:
        """Turn the physics-rate record (``envs/substep_recorder.py``: peak unclamped PD torque /
        limit and / assumed torque-speed envelope, clamp flags, per-substep foot contact,
        loop-closure residual of each control step, in ``substep_recorder``) on or off; the
        control-step graph is captured again. It reads the state only: the simulation is the same
        either way."""
        if bool(on) == (self.substep_recorder is not None):
            return
        self.substep_recorder = self._new_recorder(torque_only=False) if on else None
        self._bind_peak_ratio()
        self._graph = ControlStepGraph(self._control_step, self.wp_device, self.cfg.capture_graph)
        self._graph.capture()

    def _new_recorder(self, torque_only: bool):
        """A SubstepRecorder of this env's motors (columns in ``motor_names`` order)."""
        from warp_humanoid.envs.substep_recorder import SubstepRecorder

        mjm = self.sim.mjm
        act_ids = np.array([mjm.actuator(n).id for n in self.motor_names])
        with wp.ScopedDevice(self.wp_device):
            return SubstepRecorder(self.sim, act_ids, self._geom_foot.numpy(), self.cfg.decimation, torque_only)

    def _active_recorder(self):
        """The recorder the substeps feed: the full one while recording, else the torque-only one
        of a torque_limit term, else None."""
        return self.substep_recorder if self.substep_recorder is not None else self._torque_recorder

    def _bind_peak_ratio(self) -> None:
        """Point the torque_limit term at the active recorder's per-substep peaks (both recorders
        compute the same ``peak_ratio``), or at the end state when the term has no weight (no
        torque-only recorder)."""
        on = self._torque_recorder is not None
        self._reward_inputs.servo.peak_ratio = self._active_recorder().peak_ratio if on else None

    def check_overflow(self) -> None:
        """Raise SimulationOverflowError if any step so far overflowed the contact/constraint buffers."""
        self.sim.check_overflow()

    # ------------------------------------------------------------------ logging
    def _episode_log(self) -> dict[str, torch.Tensor]:
        """Sync-free log scalars: the per-step mean of each weighted reward term over the last
        completed episode of every world that completed one (``Episode_Reward/<term>``),
        this step's termination counts by cause, non-finite resets and the leg-overlap rate; on a
        terrain with a curriculum its level distribution, with speed caps the share of worlds whose
        command a cap holds (``Curriculum/*``)."""
        has = self._t_has_last
        means = (self._t_last_ep * has[:, None]).sum(0) / has.sum().clamp(min=1.0)
        logged = logged_terms(self.cfg.reward.weight)
        log = {f"Episode_Reward/{name}": means[k] for k, name in enumerate(TERM_NAMES) if name in logged}
        # an environment-step term (termination: one step per failed episode) logs this step's mean
        log.update({f"Episode_Reward/{name}": self.reward_terms[name].mean() for name in STEP_TERM_NAMES})
        counts = self._t_causes.sum(0).float()
        for i, cause in enumerate(ob.CAUSES[:4]):
            log[f"Episode_Termination/{cause}"] = counts[i]
        log["nonfinite_resets"] = counts[4]
        log["Metrics/leg_overlap_rate"] = self._t_overlap.float().mean()
        log["Metrics/nonfinite_actions"] = self._t_nonfinite_actions[0].float()
        if self._t_terrain_level is not None:   # the level distribution: mean, highest row, share on the top row
            level = self._t_terrain_level
            log["Curriculum/terrain_level"] = level.float().mean()
            log["Curriculum/terrain_level_max"] = level.max().float()
            log["Curriculum/terrain_top_fraction"] = (level == self.terrain.cfg.num_rows - 1).float().mean()
        if self._t_cmd_capped is not None:      # worlds whose command a patch's speed cap holds now
            log["Curriculum/command_capped_fraction"] = self._t_cmd_capped.float().mean()
        return log

    @property
    def foot_contact(self) -> torch.Tensor:
        """(N, 2) int32 per-foot in-contact flag (summed sole normal force > 0), left, right."""
        return self._t_foot_contact

    @property
    def leg_overlap(self) -> torch.Tensor:
        """(N,) int32: 1 where a left leg box overlaps a right leg box (Sect. 2.4), last step."""
        return self._t_overlap

    def close(self) -> None:
        self._graph = None


__all__ = ["HumanoidVecEnv"]
