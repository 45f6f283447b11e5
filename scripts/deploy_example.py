"""The minimal control loop of a robot running an exported policy, without Warp or torch.

    python scripts/deploy_example.py --policy policies/sym6/policy.onnx --steps 400 --vx 1.667

A steerable policy (``wbc_deploy``, ``wbc_omni``: its observation holds the ``command`` entry) also
takes ``--vy`` [m/s, left positive, heading frame] and ``--yaw-rate`` [rad/s about world z,
counter-clockwise positive]; a command outside the metadata's ``command_ranges`` (what the policy
was trained on) is refused, as are ``--vy`` / ``--yaw-rate`` for a policy that observes v_x alone.
``--heading RAD`` (instead of ``--yaw-rate``) steers it to a target heading [rad, about world z,
counter-clockwise positive, the frame of the pelvis heading psi]: every control step the yaw-rate
command follows the heading law of the metadata (``heading_gain``, ``heading_max_yaw_rate``;
``commands.heading_yaw_rate``, the training generator's heading mode) from psi as the IMU
quaternion gives it, so the whole command comes from the sensors and the operator's target.

Every control period (T_s from the ONNX metadata, 25 ms):

1. read the motor encoders (angles, velocities) and the pelvis state (IMU quaternion and gyro; the
   world-frame linear velocity, lateral position and height change from a state estimator only if
   the policy's observation holds them, ``sim2sim.policy_inputs``: the "sensor" and "sensor_omni"
   policies need none);
2. build the observation in the layout the policy was trained on (``envs/observation_layout.py``,
   which the metadata's ``obs_layout`` must match; ``warp_humanoid.deploy.sim2sim.build_observation``,
   the same code the sim-to-sim check uses);
3. run the ONNX network with onnxruntime;
4. clip the actions to [-1, 1] and map them to motor position targets with the metadata's
   ``action_offset`` / ``action_scale`` (Eq. 7); the motor drivers track them with the PD gains
   ``kp`` / ``kd`` and ``torque_limit`` of the metadata (Eq. 8);
5. report the knee and ankle joint angles, which have no encoders (they sit behind the four-bar
   linkages), by forward kinematics of the motor angles (``LegKinematics.forward``). Its printed
   difference to the simulated joints is the soft loop constraints' compliance under load, up to a
   few hundredths of a radian on the ankle roll while walking (docs/deployment.md), not an FK error.

Here a C MuJoCo simulation of the robot stands in for the hardware (``SimulatedRobot``): its
position actuators are the motor drivers, and its passive joint angles check the kinematics.
``--sensor-noise`` adds the uniform noise the policy was trained with to what it observes (the
metadata's ``randomization.obs_noise``, per observed entry), ``--encoder-offsets`` gives each motor
encoder a constant offset b drawn once per run uniformly within the metadata's
+-``randomization.encoder_offset`` [rad] (the policy reads q + b, the drivers drive q + b to the
target) and ``--latency-ms L`` makes the drivers apply each new target L ms late; ``--latency-ms
training`` draws L once per run as the training draws it per world (``randomization.latency_s``
rounded to physics steps, ``RandomizationConfig.latency_steps``, a whole number of steps drawn
uniformly between). ``--imperfect training`` is all three at once: the robot runs as imperfectly
as the training's sensors and drivers, its draws seeded by ``--seed`` and printed. Each is refused
for a policy whose metadata records none of it (trained without). The imperfections are
``analysis/robustness.MujocoPerturbation``, the robustness evaluation's code.
Nothing imported here pulls in Warp or torch (``--check-imports`` asserts it).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import mujoco
import numpy as np

from warp_humanoid.analysis.robustness import MujocoPerturbation
from warp_humanoid.cli.errors import UserError, add_debug_option, tool_main, user_input
from warp_humanoid.deploy.sim2sim import (ModelIndex, actions_to_targets, build_observation, check_model_matches,
                                          heading_tilt, heading_velocity, height_scan_from_mujoco, layout_of,
                                          metadata_from_session, open_onnx_session, policy_inputs, reset_to_init,
                                          rotation_from_quat_wxyz)
from warp_humanoid.envs.commands import heading_yaw_rate
from warp_humanoid.envs.randomization import NO_RANDOMIZATION, RandomizationConfig, stream_seed
from warp_humanoid.envs.terrain import Ground
from warp_humanoid.robot.kinematics import LegKinematics
from warp_humanoid.robot.mjcf import load_model
from warp_humanoid.robot.names import PASSIVE_JOINTS, SIDES

LINKAGE_MOTORS = ("knee_motor", "ankle_upper_motor", "ankle_lower_motor")
TRAINING = "training"
"""The value of ``--imperfect`` and ``--latency-ms`` that asks for the imperfections of the training."""


class SimulatedRobot:
    """C MuJoCo stand-in for the robot's drivers: sensors in, motor targets out."""

    def __init__(self, meta: dict, seed: int = 0, imperfect: Optional[MujocoPerturbation] = None):
        """``imperfect``: sensor noise, encoder offsets and actuation latency (:func:`imperfections`;
        the offsets are drawn here, at its ``begin``); None: ideal."""
        self.m = load_model(meta["variant"])
        self.d = mujoco.MjData(self.m)
        self.substeps = check_model_matches(self.m, meta)
        self.ix = ModelIndex.from_model(self.m, meta)
        reset_to_init(self.m, self.d, np.random.default_rng(seed), 0.02, 0.02)
        self.imperfect = imperfect
        self.targets = self.d.ctrl[self.ix.actuator_ids].copy()
        if imperfect is not None:
            imperfect.begin(self.d, self.ix.actuator_ids, 0)
        jq = lambda n: self.m.jnt_qposadr[mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, n)]
        self.passive_qadr = {s: [jq(f"{s}_{j}") for j in PASSIVE_JOINTS] for s in SIDES}
        # what the elevation map of a height-scan policy sees: the flat floor (None: the policy reads no scan)
        self.floor = Ground(None) if "height_scan" in policy_inputs(meta) else None

    def read_sensors(self) -> dict:
        """Encoders [rad, rad/s] and pelvis state: position y and height change dz [m] (state
        estimator), quaternion (w, x, y, z), world linear velocity [m/s], body angular velocity [rad/s];
        the height scan [m] of a terrain policy (an elevation map's reading; here the flat floor).
        The simulation's true values: an imperfect robot's noise and encoder offsets come in :meth:`sense`."""
        q, v, a, b = self.d.qpos, self.d.qvel, self.ix.pelvis_qadr, self.ix.pelvis_dadr
        out = {"motor_q": q[self.ix.motor_qadr].copy(), "motor_qd": v[self.ix.motor_dadr].copy(),
               "y": float(q[a + 1]), "dz": float(q[a + 2] - self.ix.init_z), "quat_wxyz": q[a + 3:a + 7].copy(),
               "lin_vel_world": v[b:b + 3].copy(), "ang_vel_body": v[b + 3:b + 6].copy()}
        if self.floor is not None:
            out["height_scan"] = height_scan_from_mujoco(self.d, self.ix, self.floor)
        return out

    def send_targets(self, targets: np.ndarray) -> None:
        self.targets = np.asarray(targets, dtype=np.float64).copy()

    def wait_control_period(self) -> None:
        """One control period: the drivers track the newest targets, or with a latency the ones of
        the physics substep that many ms ago (less the encoder offsets: they drive q + b to them)."""
        for k in range(self.substeps):
            ctrl = self.targets if self.imperfect is None else self.imperfect.ctrl(self.targets, k)
            self.d.ctrl[self.ix.actuator_ids] = ctrl
            mujoco.mj_step(self.m, self.d)

    def sense(self, obs: np.ndarray) -> np.ndarray:
        """The observation as the robot's sensors deliver it: with the training's noise and the encoder
        offsets on ``motor_q`` if imperfect."""
        return obs if self.imperfect is None else self.imperfect.observe(obs)

    def passive_joints(self, side: str) -> np.ndarray:
        """Ground truth of the simulation (not available on hardware)."""
        return self.d.qpos[self.passive_qadr[side]].copy()


def latency_option(text: str) -> float | str:
    """The value of ``--latency-ms``: a latency [ms], or ``training`` (drawn from the metadata's range)."""
    if text == TRAINING:
        return TRAINING
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither a latency [ms] nor {TRAINING!r}") from None


def _trained_without(meta: dict, asked_by: str, what: str, key: str) -> UserError:
    return UserError(f"{asked_by}: the policy of task {meta['task']!r} was trained without {what} "
                     f"(no randomization.{key} in its metadata)")


@dataclass(frozen=True)
class TrainingLatency:
    """An actuation latency drawn as the training draws one per world: a whole number of physics
    steps, uniform over ``RandomizationConfig.latency_steps`` of the metadata's ``latency_s``."""

    steps: int
    """The drawn latency [physics steps of ``physics_dt``]."""
    range_steps: tuple[int, int]
    """(min, max) [physics steps]: ``latency_s`` rounded to steps."""
    physics_dt: float
    """The simulated robot's physics step [s] (the metadata's ``physics_dt``)."""

    @property
    def ms(self) -> float:
        """The drawn latency [ms]."""
        return self.steps * self.physics_dt * 1e3


def draw_training_latency(meta: dict, seed: int, asked_by: str = "--latency-ms training") -> TrainingLatency:
    """The latency of one run: k uniform over the integers of ``latency_steps(physics_dt)`` of the
    metadata's ``randomization.latency_s`` (the training's per-world draw, ``randomizer.draw_kernel``,
    at the simulated robot's step), from the ``"latency"`` stream of ``seed``. UserError if the
    metadata records no latency range, or one of 0 ms (trained without)."""
    lat = (meta.get("randomization") or {}).get("latency_s")
    if not lat or max(lat) <= 0.0:
        raise _trained_without(meta, asked_by, "actuation latency", "latency_s above 0 ms")
    with user_input(f"{asked_by}: the metadata's randomization.latency_s: "):
        cfg = RandomizationConfig(**{**NO_RANDOMIZATION, "latency_s": tuple(lat), "allow_long_latency": True})
    dt = float(meta["physics_dt"])
    lo, hi = cfg.latency_steps(dt)
    k = int(np.random.default_rng(stream_seed(seed, "latency")).integers(lo, hi + 1))
    return TrainingLatency(k, (lo, hi), dt)


def imperfections(meta: dict, sensor_noise: bool, latency_ms: float, seed: int, encoder_offsets: bool = False,
                  asked_by: Optional[str] = None) -> Optional[MujocoPerturbation]:
    """The sensor noise (the metadata's training half-widths), the encoder offsets (half-width the
    metadata's ``encoder_offset`` [rad]; each motor's drawn at ``begin``, constant for the run) and
    the actuation latency [ms] of the simulated robot, or None for none. UserError for a negative
    latency, or noise / offsets asked of a policy whose metadata records none (trained without);
    ``asked_by``: the option a refusal names (None: ``--sensor-noise`` / ``--encoder-offsets``)."""
    if not (np.isfinite(latency_ms) and latency_ms >= 0.0):
        raise UserError(f"--latency-ms {latency_ms:g} must be a finite latency >= 0")
    r = meta.get("randomization") or {}
    noise = (r.get("obs_noise") or {}) if sensor_noise else {}
    if sensor_noise and not noise:
        raise _trained_without(meta, asked_by or "--sensor-noise", "sensor noise", "obs_noise")
    offset = float(r.get("encoder_offset") or 0.0) if encoder_offsets else 0.0
    if encoder_offsets and not offset > 0.0:
        raise _trained_without(meta, asked_by or "--encoder-offsets", "encoder offsets", "encoder_offset above 0")
    if not noise and offset == 0.0 and latency_ms == 0.0:
        return None
    cfg = RandomizationConfig(**{**NO_RANDOMIZATION, "latency_s": (latency_ms / 1e3, latency_ms / 1e3),
                                 "allow_long_latency": True, "obs_noise": dict(noise), "encoder_offset": offset})
    return MujocoPerturbation(cfg, meta, seed)


def check_command(meta: dict, command: tuple[float, float, float]) -> tuple[float, float, float]:
    """The command (v_x, v_y, yaw rate) if the policy of ``meta`` can take it: a policy observing
    v_x alone takes no v_y or yaw rate, and none outside the metadata's ``command_ranges`` (absent
    in files exported before they were recorded: unchecked). UserError otherwise."""
    names = ("--vx", "--vy", "--yaw-rate")
    if not all(np.isfinite(command)):
        raise UserError(f"the command {command} must be finite")
    if "command" not in [b.name for b in layout_of(meta).policy] and any(command[1:]):
        raise UserError(f"the policy of task {meta['task']!r} observes v_x alone: --vy and --yaw-rate must be 0")
    for name, axis, value in zip(names, ("vx", "vy", "yaw_rate"), command):
        lo, hi = (meta.get("command_ranges") or {}).get(axis, (-np.inf, np.inf))
        if not lo - 1e-9 <= value <= hi + 1e-9:
            raise UserError(f"{name} {value:g} is outside the range [{lo:g}, {hi:g}] the policy of task "
                            f"{meta['task']!r} was trained on (metadata command_ranges)")
    return tuple(float(c) for c in command)


def imu_heading(quat_wxyz) -> float:
    """The pelvis heading psi [rad] about world z, counter-clockwise positive, in [-pi, pi], of the
    IMU's body-to-world quaternion (w, x, y, z): the yaw of R = Rz(psi) Rx(roll) Ry(pitch), the psi
    the training's heading frame and heading mode use (``sim2sim.heading_tilt``)."""
    return float(heading_tilt(rotation_from_quat_wxyz(quat_wxyz))[2])


@dataclass(frozen=True)
class FixedCommand:
    """A held (v_x, v_y) [m/s, heading frame] and yaw rate [rad/s, world z, counter-clockwise
    positive]: the command of every control step, whatever the IMU reads."""

    vx: float
    vy: float
    yaw_rate: float

    def command(self, quat_wxyz) -> tuple[float, float, float]:
        return (self.vx, self.vy, self.yaw_rate)

    def describe(self) -> str:
        return f"command (vx, vy, yaw rate) = ({self.vx:.3f}, {self.vy:.3f}, {self.yaw_rate:.3f}) (m/s, m/s, rad/s)"

    def status(self, quat_wxyz, command: tuple[float, float, float]) -> str:
        """What a printed control step adds about the steering: nothing for a held command."""
        return ""


@dataclass(frozen=True)
class HeadingCommand:
    """Heading mode: a held (v_x, v_y) [m/s, heading frame] and a target heading [rad, world z,
    counter-clockwise positive] whose yaw-rate command [rad/s] follows the heading law of the
    policy's metadata each control step."""

    vx: float
    vy: float
    target: float
    gain: float
    """``heading_gain`` [1/s]: yaw-rate command per radian of heading error."""
    max_yaw_rate: float
    """``heading_max_yaw_rate`` [rad/s]: the clamp of the yaw-rate command."""

    def command(self, quat_wxyz) -> tuple[float, float, float]:
        """(v_x, v_y, yaw rate) for a robot whose IMU reads ``quat_wxyz``:
        ``heading_yaw_rate(target, imu_heading(quat_wxyz), gain, max_yaw_rate)``."""
        return (self.vx, self.vy, heading_yaw_rate(self.target, imu_heading(quat_wxyz), self.gain,
                                                   self.max_yaw_rate))

    def describe(self) -> str:
        return (f"command (vx, vy) = ({self.vx:.3f}, {self.vy:.3f}) m/s, target heading {self.target:+.3f} rad: "
                f"yaw rate = clip({self.gain:g} * wrap(target - psi), +-{self.max_yaw_rate:g}) rad/s, psi from "
                "the IMU quaternion")

    def status(self, quat_wxyz, command: tuple[float, float, float]) -> str:
        """The IMU heading and this step's yaw-rate command, for a printed control step."""
        return f"psi {imu_heading(quat_wxyz):+.3f} rad, yaw-rate command {command[2]:+.3f} rad/s  "


def heading_command(meta: dict, vx: float, vy: float, target: float) -> HeadingCommand:
    """The heading mode of ``--heading target`` [rad] with ``--vx`` / ``--vy`` for the policy of
    ``meta``; UserError for a non-finite target, a policy observing v_x alone, a metadata without
    ``heading_gain`` / ``heading_max_yaw_rate`` (exported before they were recorded, or a task
    without a command generator) or with invalid ones, or a (v_x, v_y) outside ``command_ranges``."""
    if not math.isfinite(target):
        raise UserError(f"--heading {target!r} must be a finite angle [rad]")
    if "command" not in [b.name for b in layout_of(meta).policy]:
        raise UserError(f"--heading: the policy of task {meta['task']!r} observes v_x alone; heading mode needs a "
                        "steerable policy (its observation holds the command entry)")
    gain, clamp = meta.get("heading_gain"), meta.get("heading_max_yaw_rate")
    if gain is None or clamp is None:
        raise UserError(f"--heading: the metadata of the policy of task {meta['task']!r} has no heading_gain / "
                        "heading_max_yaw_rate (exported before they were recorded, or trained without a command "
                        "generator); re-export it, or give --yaw-rate")
    if not (math.isfinite(gain) and gain > 0.0 and math.isfinite(clamp) and clamp >= 0.0):
        raise UserError(f"--heading: the metadata's heading_gain {gain!r} must be finite and > 0 [1/s] and its "
                        f"heading_max_yaw_rate {clamp!r} finite and >= 0 [rad/s]")
    vx, vy, _ = check_command(meta, (vx, vy, 0.0))
    return HeadingCommand(vx, vy, float(target), float(gain), float(clamp))


@tool_main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", required=True, help="ONNX file exported by warp_humanoid")
    ap.add_argument("--steps", type=int, default=200, help="control periods to run")
    ap.add_argument("--vx", type=float, default=6.0 / 3.6, help="forward velocity command [m/s], heading frame")
    ap.add_argument("--vy", type=float, default=0.0, help="lateral velocity command [m/s], left positive "
                    "(steerable policies only)")
    ap.add_argument("--yaw-rate", type=float, default=None, help="yaw-rate command [rad/s] about world z, "
                    "counter-clockwise positive (steerable policies only; default 0)")
    ap.add_argument("--heading", type=float, default=None, metavar="RAD",
                    help="target heading [rad] about world z, counter-clockwise positive: the yaw-rate command "
                    "follows the metadata's heading law from the IMU heading each step (steerable policies only; "
                    "not with --yaw-rate)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the simulated robot's initial pose noise and of "
                    "its imperfections (sensor noise, encoder offsets, drawn latency)")
    ap.add_argument("--sensor-noise", action="store_true",
                    help="the simulated sensors add the uniform noise the policy was trained with (metadata)")
    ap.add_argument("--encoder-offsets", action="store_true",
                    help="each simulated motor encoder reads q + b, b drawn once per run uniformly within the "
                    "metadata's +-encoder_offset [rad]")
    ap.add_argument("--latency-ms", type=latency_option, default=None, metavar="L",
                    help="the simulated drivers apply each target L ms late (default 0); 'training': L drawn once "
                    "per run from the metadata's latency_s range, in physics steps as the training draws it")
    ap.add_argument("--imperfect", choices=("none", TRAINING), default="none",
                    help="'training': the simulated robot has every imperfection of the training "
                    "(--sensor-noise --encoder-offsets --latency-ms training)")
    ap.add_argument("--print-every", type=int, default=40)
    ap.add_argument("--check-imports", action="store_true", help="fail if warp or torch got imported")
    add_debug_option(ap)
    args = ap.parse_args(argv)
    if args.steps < 1:
        ap.error("--steps must be >= 1")
    if args.print_every < 1:
        ap.error("--print-every must be >= 1")
    if not args.policy.endswith(".onnx"):
        raise UserError(f"--policy {args.policy!r} is not an .onnx file; give an exported policy.onnx")
    if args.heading is not None and args.yaw_rate is not None:
        raise UserError("--heading and --yaw-rate both command the yaw rate; give one of them")
    sensor_noise, encoder_offsets, latency, asked_by = args.sensor_noise, args.encoder_offsets, args.latency_ms, None
    if args.imperfect == TRAINING:
        if latency not in (None, TRAINING):
            raise UserError(f"--imperfect training draws the latency from the training's range; give no "
                            f"--latency-ms {latency:g} with it (or --latency-ms training)")
        sensor_noise, encoder_offsets, latency, asked_by = True, True, TRAINING, "--imperfect training"

    with user_input("--policy: "):
        session = open_onnx_session(args.policy)
    with user_input(f"--policy {args.policy!r}: "):
        meta = metadata_from_session(session)
    if args.heading is None:
        operator = FixedCommand(*check_command(meta, (args.vx, args.vy, args.yaw_rate or 0.0)))
    else:
        operator = heading_command(meta, args.vx, args.vy, args.heading)
    if args.imperfect == TRAINING and not meta.get("randomization"):
        raise UserError(f"--imperfect training: the policy of task {meta['task']!r} was trained without "
                        "imperfections (no randomization block in its metadata); run it without --imperfect")
    input_name = session.get_inputs()[0].name
    drawn = draw_training_latency(meta, args.seed, asked_by or "--latency-ms training") if latency == TRAINING else None
    latency_ms = drawn.ms if drawn is not None else (latency or 0.0)
    imperfect = imperfections(meta, sensor_noise, latency_ms, args.seed, encoder_offsets, asked_by)
    robot = SimulatedRobot(meta, args.seed, imperfect)
    names = meta["motor_names"]
    legs = {s: (LegKinematics(side=s), [names.index(f"{s}_{j}") for j in LINKAGE_MOTORS]) for s in SIDES}
    dt = float(meta["control_dt"])
    prev = np.zeros(int(meta["num_actions"]))
    fk_err = 0.0
    print(f"[deploy] {meta['task']} ({meta['variant']}): {meta['num_obs']} observations, {len(names)} motors, "
          f"T_s = {dt * 1e3:.0f} ms, {operator.describe()}")
    measured = [key for key in policy_inputs(meta) if key in robot.read_sensors()]   # only what the policy reads
    print(f"[deploy] the policy reads: {', '.join(measured)}")
    if meta.get("randomization"):
        r = meta["randomization"]
        observed = [b.name for b in layout_of(meta).policy]
        noise = ", ".join(f"{k} +-{v:g}" for k, v in r["obs_noise"].items() if k in observed)
        print(f"[deploy] trained with actuation latency {r['latency_s'][0] * 1e3:g}-{r['latency_s'][1] * 1e3:g} ms, "
              f"encoder offsets +-{r['encoder_offset']:g} rad, sensor noise (uniform) {noise or 'none'}")
    lat = "" if drawn is None else (f" ({drawn.steps} physics steps of {drawn.physics_dt * 1e3:g} ms, drawn "
                                    f"uniformly from the training's {drawn.range_steps[0]}-{drawn.range_steps[1]} steps)")
    print(f"[deploy] simulated robot: sensor noise {'as trained' if sensor_noise else 'none'}, "
          f"actuation latency {latency_ms:g} ms{lat}, encoder offsets {'drawn' if encoder_offsets else 'none'}")
    if encoder_offsets:
        print("[deploy] drawn encoder offsets b (the encoders read q + b) [mrad]: "
              + ", ".join(f"{n} {1e3 * x:+.2f}" for n, x in zip(names, robot.imperfect.encoder_offsets)))
    for k in range(args.steps):
        s = robot.read_sensors()
        command = operator.command(s["quat_wxyz"])
        obs = build_observation(meta, prev_actions=prev, t=k * dt, vx_cmd=command[0], command=command,
                                **{key: s[key] for key in measured})
        raw = session.run(None, {input_name: robot.sense(obs)[None]})[0][0]
        prev, targets = actions_to_targets(raw, meta)
        robot.send_targets(targets)
        robot.wait_control_period()
        joints = {side: kin.forward(robot.read_sensors()["motor_q"][idx]) for side, (kin, idx) in legs.items()}
        fk_err = max(fk_err, *(float(np.abs(joints[side] - robot.passive_joints(side)).max()) for side in SIDES))
        if k % args.print_every == 0 or k == args.steps - 1:
            j = " ".join(f"{side}: knee {joints[side][0]:+.3f} ankle {joints[side][1]:+.3f}/{joints[side][2]:+.3f}"
                         for side in SIDES)
            steer = operator.status(s["quat_wxyz"], command)
            s = robot.read_sensors()   # simulation truth, for the printout only
            v = heading_velocity(rotation_from_quat_wxyz(s["quat_wxyz"]), s["lin_vel_world"], s["ang_vel_body"])
            print(f"[deploy] t={(k + 1) * dt:6.3f} s  {steer}v (heading) = ({v[0]:+.3f}, {v[1]:+.3f}) m/s, "
                  f"yaw rate {v[2]:+.3f} rad/s  dz={s['dz']:+.3f} m  {j} rad")
    print(f"[deploy] max |FK(motor) - simulated joint| = {fk_err:.2e} rad over {args.steps} steps")
    heavy = sorted(m for m in ("warp", "torch") if m in sys.modules)
    print(f"[deploy] heavy modules imported: {heavy or 'none'}")
    if args.check_imports and heavy:
        print(f"[deploy] ERROR: {', '.join(heavy)} imported by the deployment path", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
