"""RewardComputer: per-world reward state on device and the one-launch reward evaluation."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import warp as wp
from mujoco_warp._src.types import vec10

from warp_humanoid.envs.rewards.config import RewardConfig
from warp_humanoid.envs.rewards.kernels import NUM_LEG_MOTORS, make_params, reset_kernel, reward_kernel
from warp_humanoid.envs.rewards.terms import TERM_NAMES


@dataclass
class ServoInputs:
    """The motors' position servos, actuator i = motor column i (the ``torque_limit`` term).

    ``ctrl`` (N, M) float32: the PD targets as applied [rad] (within ctrlrange: Eq. (7) maps
    the clipped actions into it); ``gainprm`` / ``biasprm`` (W, M) vec10 and ``forcerange``
    (W, M) vec2: MuJoCo's actuator parameters (Eq. (8): gainprm[0] = kp, biasprm[1] = -kp,
    biasprm[2] = -kd; torque limits [N m]), W = 1 or one row per world (domain randomisation).
    """

    ctrl: wp.array
    gainprm: wp.array
    biasprm: wp.array
    forcerange: wp.array
    peak_ratio: Optional[wp.array] = None
    """(N, M) float32: each motor's largest |unclamped PD torque| / limit over the physics
    substeps of the control step (``SubstepRecorder.peak_ratio``); the term then penalises the
    peaks between control samples. None: the torque of the end state (ctrl, q, qd above)."""


@dataclass
class RewardInputs:
    """Per-world state of one control step (all float32 warp arrays, N worlds, M motors).

    Motor columns follow ``names.motor_names``: 0-5 left leg, 6-11 right leg (hip_yaw, hip_roll,
    hip_pitch, knee_motor, ankle_upper_motor, ankle_lower_motor), 12/13 left/right shoulder pitch.
    """

    vx: wp.array  # (N,) pelvis forward velocity, world x [m/s]
    vx_cmd: wp.array  # (N,) forward velocity command [m/s] (negative: walk backwards)
    y: wp.array  # (N,) pelvis lateral displacement [m]
    dz: wp.array  # (N,) pelvis height change [m]
    euler: wp.array  # (N, 3) float32 or (N,) vec3: Cardan X1Y2Z3 angles alpha, beta, gamma [rad]
    motor_q: wp.array  # (N, M) motor joint angles [rad]
    motor_qd: wp.array  # (N, M) motor joint velocities [rad/s]
    motor_tau: wp.array  # (N, M) motor torques [N m]
    foot_vel: wp.array  # (N, 6) or (N, 2, 3) float32, or (N, 2) vec3: left, right foot velocity [m/s]
    foot_fn: wp.array  # (N, 2) summed normal contact force per foot (left, right) [N]
    foot_z: wp.array  # (N, 2) sole height above ground (left, right) [m]
    t: wp.array  # (N,) episode time [s], 0 at reset (the gait clock)
    actions: wp.array  # (N, M) a_t
    prev_actions: wp.array  # (N, M) a_{t-1}
    prev_prev_actions: wp.array  # (N, M) a_{t-2}
    robot_weight: float  # G = m g [N], > 0
    vel: Optional[wp.array] = None  # (N, 3) v_x, v_y [m/s], yaw rate about world z [rad/s]; None: zeros
    cmd: Optional[wp.array] = None  # (N, 3) command v_x, v_y [m/s], yaw rate [rad/s]; None: zeros
    servo: Optional[ServoInputs] = None  # PD servos for the torque_limit term; None: zero torques


class RewardComputer:
    """Evaluates r = sum_k w_k r_k of Table 2 for N worlds in one fused kernel launch.

    Owns the Algorithm 1 state: a ring buffer ``ring_buffer`` (N, n, 12) of the leg motor angles
    (n = round(T/T_s)) and the per-world sample counter ``counter`` (N,) int32. Outputs are
    preallocated and written in place (CUDA-graph friendly): ``terms`` (N, len(TERM_NAMES)) holds
    the WEIGHTED terms w_k r_k in ``term_names`` order, ``total`` (N,) their sum.

    Algorithm 1 per world and call: j = c mod n, Theta[j] = theta (12 leg angles), stats if
    c >= 3n else 0, c += 1. Once active, c is kept in [3n, 4n) by subtracting n (same j, same
    branch as the unbounded counter, no int32 overflow on endless evaluation runs).
    """

    def __init__(self, cfg: RewardConfig, num_envs: int, num_motors: int, wbc: bool,
                 device: Optional[wp.DeviceLike] = None) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        need = 14 if wbc else NUM_LEG_MOTORS
        if num_motors < need:
            raise ValueError(f"num_motors={num_motors} but {'wbc' if wbc else 'legs'} needs >= {need} "
                             "(12 leg motors, then left/right shoulder pitch)")
        self.cfg = cfg
        self.num_envs = int(num_envs)
        self.num_motors = int(num_motors)
        self.wbc = bool(wbc)
        self.device = wp.get_device(device)
        self._params = make_params(cfg, self.wbc)  # snapshot: later edits of cfg have no effect
        n = cfg.window_size
        self.ring_buffer = wp.zeros((num_envs, n, NUM_LEG_MOTORS), dtype=wp.float32, device=self.device)
        self.counter = wp.zeros(num_envs, dtype=wp.int32, device=self.device)
        self.terms = wp.zeros((num_envs, len(TERM_NAMES)), dtype=wp.float32, device=self.device)
        self.total = wp.zeros(num_envs, dtype=wp.float32, device=self.device)
        self._zeros3 = wp.zeros((num_envs, 3), dtype=wp.float32, device=self.device)  # absent vel / cmd inputs
        self._no_servo = ServoInputs(   # absent servo inputs: zero gains, so tau_pd = 0
            wp.zeros((num_envs, num_motors), dtype=wp.float32, device=self.device),
            wp.zeros((1, num_motors), dtype=vec10, device=self.device),
            wp.zeros((1, num_motors), dtype=vec10, device=self.device),
            wp.zeros((1, num_motors), dtype=wp.vec2, device=self.device))
        self._no_peak = wp.zeros((1, num_motors), dtype=wp.float32, device=self.device)  # unused with use_peak 0

    @property
    def term_names(self) -> tuple[str, ...]:
        return TERM_NAMES

    @property
    def window_size(self) -> int:
        return self.cfg.window_size

    def reset(self, mask: Optional[wp.array] = None) -> None:
        """Zero ring buffer and counter of the worlds with a nonzero ``mask`` (bool or int32, (N,));
        ``None`` resets all worlds. One kernel launch, no host loop."""
        if mask is None:
            self.ring_buffer.zero_()
            self.counter.zero_()
            return
        if mask.shape != (self.num_envs,) or mask.dtype not in (wp.bool, wp.int32):
            raise ValueError(f"reset mask must be a bool or int32 array of shape ({self.num_envs},), "
                             f"got dtype {mask.dtype} shape {mask.shape}")
        self._check_device(mask, "mask")
        wp.launch(reset_kernel, self.num_envs, inputs=[mask, self.ring_buffer, self.counter],
                  device=self.device)

    def compute(self, inputs: RewardInputs) -> None:
        """Push motor angles into the ring buffer, then write ``terms`` and ``total`` (one launch)."""
        if not inputs.robot_weight > 0.0:
            raise ValueError(f"robot_weight G must be > 0 [N], got {inputs.robot_weight!r}")
        N, M = self.num_envs, self.num_motors
        vec = [self._arr(getattr(inputs, k), (N,), k) for k in ("vx", "vx_cmd", "y", "dz")]
        euler = self._arr(inputs.euler, (N, 3), "euler")
        mot = [self._arr(getattr(inputs, k), (N, M), k) for k in ("motor_q", "motor_qd", "motor_tau")]
        foot_vel = self._arr(inputs.foot_vel, (N, 6), "foot_vel")
        foot_fn = self._arr(inputs.foot_fn, (N, 2), "foot_fn")
        foot_z = self._arr(inputs.foot_z, (N, 2), "foot_z")
        t = self._arr(inputs.t, (N,), "t")
        acts = [self._arr(getattr(inputs, k), (N, M), k) for k in ("actions", "prev_actions", "prev_prev_actions")]
        vel_cmd = [self._zeros3 if getattr(inputs, k) is None else self._arr(getattr(inputs, k), (N, 3), k)
                   for k in ("vel", "cmd")]
        servo = self._servo(inputs.servo)
        wp.launch(reward_kernel, N,
                  inputs=[self._params, float(inputs.robot_weight), *vec, euler, *mot, *servo, foot_vel, foot_fn,
                          foot_z, t, *acts, *vel_cmd, self.ring_buffer, self.counter, self.terms, self.total],
                  device=self.device)

    def _servo(self, servo: Optional[ServoInputs]) -> list[wp.array]:
        """The servo arguments of the kernel (ctrl, gainprm, biasprm, forcerange, peak ratio, use_peak), validated."""
        if servo is None:
            servo = self._no_servo
        out = [self._arr(servo.ctrl, (self.num_envs, self.num_motors), "servo.ctrl")]
        for name, dtype in (("gainprm", vec10), ("biasprm", vec10), ("forcerange", wp.vec2)):
            a = getattr(servo, name)
            if not isinstance(a, wp.array):
                raise TypeError(f"input servo.{name} must be a warp array, got {type(a).__name__}")
            self._check_device(a, f"servo.{name}")
            if a.dtype != dtype or a.ndim != 2 or a.shape[1] != self.num_motors or a.shape[0] not in (1, self.num_envs):
                raise ValueError(f"input servo.{name} must be a {dtype.__name__} array of shape (1 or "
                                 f"{self.num_envs}, {self.num_motors}), got {a.dtype.__name__} {a.shape}")
            out.append(a)
        if servo.peak_ratio is None:
            out += [self._no_peak, 0]
        else:
            out += [self._arr(servo.peak_ratio, (self.num_envs, self.num_motors), "servo.peak_ratio"), 1]
        return out

    def _check_device(self, a: wp.array, name: str) -> None:
        if a.device != self.device:
            raise ValueError(f"input {name} is on {a.device}, rewards on {self.device}")

    def _arr(self, a: wp.array, shape: tuple[int, ...], name: str) -> wp.array:
        """Validate an input and view it as float32 of ``shape`` (vec3 arrays and (N, 2, 3) foot
        velocities are reinterpreted without a copy)."""
        if not isinstance(a, wp.array):
            raise TypeError(f"input {name} must be a warp array, got {type(a).__name__}")
        self._check_device(a, name)
        if a.dtype == wp.vec3:
            a = a.view(wp.float32)
        if a.dtype != wp.float32:
            raise ValueError(f"input {name} must be float32 (or vec3), got {a.dtype}")
        if a.shape != shape:
            size = 1
            for s in shape:
                size *= s
            if a.size != size or a.shape[0] != shape[0] or not a.is_contiguous:
                raise ValueError(f"input {name} has shape {a.shape}, expected {shape}")
            a = a.reshape(shape)
        return a
