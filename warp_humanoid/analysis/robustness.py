"""Robustness evaluation: fixed, seedable test perturbations, harder than (or outside) the
training ranges of ``envs/randomization.py``, run in both engines.

Each perturbation is one :class:`RandomizationConfig` whose ranges are single values
(``lo == hi``), so the Warp env applies it through the same per-world code as training, and
:class:`MujocoPerturbation` applies the same values to a C ``MjModel`` / ``MjData`` (model fields,
then ``mj_setConst`` for the derived mass fields; the delayed targets, pushes and observation noise
in the rollout loop of ``deploy/sim2sim.rollout_mujoco``). Rows (:func:`robustness_row`): survival
over the worlds, mean |v_x - v_x^cmd| per command segment, pelvis roll / pitch RMS and the number of
falls, from the physics-rate rollout's ``gait_metrics``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Optional

import mujoco
import numpy as np

from warp_humanoid.envs.randomization import NO_RANDOMIZATION, RandomizationConfig, stream_seed
from warp_humanoid.envs.terrain_model import friction_geom_ids

TRAINING_NOISE = RandomizationConfig().obs_noise
"""The training level of the observation noise (half-widths per entry)."""
PUSH_TIME_S = 10.0
"""Episode time [s] of the lateral test push (before the gait phase offset of the world)."""
PUSH_PHASES = 8
"""Gait phases the lateral push is repeated at: world w is pushed (w % 8) / 8 of a period later."""


@dataclass(frozen=True)
class Perturbation:
    name: str
    description: str
    fields: dict
    """RandomizationConfig fields over ``NO_RANDOMIZATION``."""

    def randomization(self) -> RandomizationConfig:
        return RandomizationConfig(**{**NO_RANDOMIZATION, **self.fields})


PERTURBATIONS: tuple[Perturbation, ...] = (
    Perturbation("nominal", "no perturbation (the same code path, every value nominal)", {}),
    Perturbation("friction_0.3", "floor and sole friction 0.3 (training 0.4-1.25)", {"friction": (0.3, 0.3)}),
    Perturbation("friction_1.5", "floor and sole friction 1.5", {"friction": (1.5, 1.5)}),
    Perturbation("mass_-20", "every link mass and inertia -20 % (training +-15 %)", {"mass_scale": (0.8, 0.8)}),
    Perturbation("mass_+20", "every link mass and inertia +20 %", {"mass_scale": (1.2, 1.2)}),
    Perturbation("payload_5kg", "5 kg point mass at the pelvis centre of mass", {"payload": (5.0, 5.0)}),
    Perturbation("kp_-30", "PD stiffness Kp -30 % on every motor (training +-20 %)", {"kp_scale": (0.7, 0.7)}),
    Perturbation("latency_30ms", "actuation latency 30 ms (training 0-20 ms)",
                 {"latency_s": (0.03, 0.03), "allow_long_latency": True}),
    Perturbation("push_lateral_0.8", f"lateral pelvis velocity impulse of 0.8 m/s at {PUSH_TIME_S:g} s, at "
                 f"{PUSH_PHASES} gait phases (world w: + (w % {PUSH_PHASES}) / {PUSH_PHASES} of a period)",
                 {"push_interval_s": 1000.0, "push_first_s": PUSH_TIME_S, "push_speed": (0.8, 0.8),
                  "push_lateral": True, "push_phase_stagger": PUSH_PHASES}),
    Perturbation("obs_noise_2x", "observation noise at twice the training level on the IMU and encoder entries",
                 {"obs_noise": {k: 2.0 * v for k, v in TRAINING_NOISE.items()}}),
)
PERTURBATION = {p.name: p for p in PERTURBATIONS}


def get_perturbation(name: str) -> Perturbation:
    if name not in PERTURBATION:
        raise ValueError(f"unknown perturbation {name!r}; known: {', '.join(PERTURBATION)}")
    return PERTURBATION[name]


def robustness_row(metrics: dict) -> dict:
    """The table row of one perturbation from its ``gait_metrics``."""
    segs = (metrics.get("velocity") or {}).get("segments") or []
    pel = metrics.get("pelvis") or {}
    return {"survival": metrics.get("survival"), "falls": metrics.get("terminated_worlds"),
            "num_worlds": metrics.get("num_worlds"),
            "segment_cmd": [s.get("cmd") for s in segs],
            "segment_abs_error": [None if s.get("mean_error") is None else abs(s["mean_error"]) for s in segs],
            "segment_rmse": [s.get("rmse") for s in segs],
            "roll_rms_deg": pel.get("roll_rms_deg"), "pitch_rms_deg": pel.get("pitch_rms_deg")}


# ----------------------------------------------------------------------------- C MuJoCo


class MujocoPerturbation:
    """One fixed perturbation (a RandomizationConfig of single values) in C MuJoCo, as the Warp
    env applies it: :meth:`apply_model` edits the model and runs ``mj_setConst``; the rollout calls
    :meth:`begin` after each reset, :meth:`push` at each control step start, :meth:`ctrl` before
    every ``mj_step`` and :meth:`observe` on each policy observation. ``physics_dt``: the step [s]
    the rollout's model runs at (None: the metadata's), which counts the substeps of the latency.

    ``encoder_offset`` > 0 (a half-width, the one term drawn here): :meth:`begin` draws each motor's
    encoder offset b [rad] uniformly in +-encoder_offset, constant until the next begin, from a
    stream of its own (``stream_seed(seed, "encoder_offset")`` and the instance), so the push and
    noise draws of ``seed`` stay those of a perturbation without it; as in training the policy
    reads q + b (:meth:`observe`) and the PD drives q + b to the target (:meth:`ctrl`: target - b)."""

    def __init__(self, cfg: RandomizationConfig, meta: dict, seed: int = 0, physics_dt: Optional[float] = None):
        for name in ("friction", "mass_scale", "payload", "armature_scale", "damping_scale", "kp_scale", "kd_scale",
                     "torque_scale", "latency_s", "push_speed"):
            lo, hi = getattr(cfg, name)
            if lo != hi:
                raise ValueError(f"MujocoPerturbation needs fixed values; RandomizationConfig.{name} = ({lo}, {hi})")
        if cfg.com_offset:
            raise ValueError("MujocoPerturbation applies no random COM offset; set RandomizationConfig.com_offset to 0")
        self.cfg, self.meta, self.seed = cfg, meta, int(seed)
        self.rng = np.random.default_rng(seed)
        # b [rad] per motor (metadata motor order) of the current instance; zeros without encoder offsets
        self.encoder_offsets = np.zeros(len(meta["motor_names"]))
        self.dt = float(meta["control_dt"])
        self.physics_dt = float(meta["physics_dt"] if physics_dt is None else physics_dt)
        self.dec = int(round(self.dt / self.physics_dt))
        self.k = int(round(cfg.latency_s[0] / self.physics_dt))
        self.hist: list[np.ndarray] = []

    def apply_model(self, m: mujoco.MjModel) -> None:
        c = self.cfg
        m.geom_friction[friction_geom_ids(m), 0] = c.friction[0]
        m.body_mass[1:] *= c.mass_scale[0]
        m.body_inertia[1:] *= c.mass_scale[0]
        m.body_mass[m.body("pelvis").id] += c.payload[0]
        hinge = [m.jnt_dofadr[j] for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
        m.dof_armature[hinge] *= c.armature_scale[0]
        m.dof_damping[hinge] *= c.damping_scale[0]
        acts = [m.actuator(n).id for n in self.meta["motor_names"]]
        m.actuator_gainprm[acts, 0] *= c.kp_scale[0]
        m.actuator_biasprm[acts, 1] *= c.kp_scale[0]
        m.actuator_biasprm[acts, 2] *= c.kd_scale[0]
        m.actuator_forcerange[acts] *= c.torque_scale[0]
        d = mujoco.MjData(m)
        mujoco.mj_setConst(m, d)   # body_subtreemass, body/dof invweight0 of the new masses

    def begin(self, d: mujoco.MjData, actuator_ids: np.ndarray, instance: int) -> None:
        """After a reset of ``instance``: the delayed targets are its reset ctrl, and its encoder
        offsets are drawn (:attr:`encoder_offsets`)."""
        self.instance = instance
        depth = max(1, math.ceil(self.k / self.dec)) + 1
        self.hist = [d.ctrl[actuator_ids].copy() for _ in range(depth)]
        if self.cfg.encoder_offset > 0:
            rng = np.random.default_rng((stream_seed(self.seed, "encoder_offset"), int(instance)))
            self.encoder_offsets = self.cfg.encoder_offset * rng.uniform(-1.0, 1.0, len(self.meta["motor_names"]))

    def push(self, d: mujoco.MjData, k: int, dadr: int, period: float) -> None:
        c = self.cfg
        if not c.pushes:
            return
        first = int(round((c.push_first_s or c.push_interval_s) / self.dt))
        interval = max(1, int(round(c.push_interval_s / self.dt)))
        s = k - first
        if c.push_phase_stagger:
            s -= int(math.floor((self.instance % c.push_phase_stagger) * period / self.dt / c.push_phase_stagger + 0.5))
        if s < 0 or s % interval:
            return
        v = c.push_speed[0]
        if c.push_lateral:
            d.qvel[dadr + 1] += v if self.rng.random() >= 0.5 else -v
        else:
            a = 2.0 * math.pi * self.rng.random()
            d.qvel[dadr] += v * math.cos(a)
            d.qvel[dadr + 1] += v * math.sin(a)

    def ctrl(self, targets: np.ndarray, substep: int) -> np.ndarray:
        """The ctrl of ``substep`` (call with substep 0 first in each control step): the delayed
        target, less the encoder offsets if any."""
        if substep == 0:
            self.hist = [np.asarray(targets, dtype=np.float64).copy()] + self.hist[:-1]
        lag = 0 if substep >= self.k else -(-(self.k - substep) // self.dec)
        target = self.hist[min(lag, len(self.hist) - 1)]
        return target - self.encoder_offsets if self.cfg.encoder_offset > 0 else target

    def observe(self, obs: np.ndarray) -> np.ndarray:
        """The policy observation as the sensors deliver it: uniform noise per entry, and the
        encoder offsets on ``motor_q`` if any (float32)."""
        from warp_humanoid.deploy.sim2sim import layout_of

        sl = layout_of(self.meta).policy_slices()
        out = np.array(obs, dtype=np.float32)
        for name, half in self.cfg.obs_noise.items():
            if name in sl and half > 0:
                n = sl[name].stop - sl[name].start
                out[sl[name]] += (half * self.rng.uniform(-1.0, 1.0, n)).astype(np.float32)
        if self.cfg.encoder_offset > 0:
            out[sl["motor_q"]] += self.encoder_offsets.astype(np.float32)
        return out


# ----------------------------------------------------------------------------- runs


def run_warp(task: str, policy: str, perturbation: Perturbation, num_envs: int, duration_s: float,
             schedule: Optional[str], device: Optional[str], seed: int = 0, physics_dt: Optional[float] = None,
             integrator: Optional[str] = None):
    """Rollout (physics rate) of ``policy`` under ``perturbation`` in the Warp env, and its reward
    config; ``physics_dt`` [s]: the physics step (None: the task's), T_s kept (``timestep_overrides``);
    ``integrator``: ``envs/integrator.py`` (None: the task's)."""
    from warp_humanoid.analysis.rollout import record_rollout
    from warp_humanoid.deploy.policy_io import load_policy
    from warp_humanoid.envs.config import physics_overrides
    from warp_humanoid.envs.make import make_env
    from warp_humanoid.envs.registry import schedule_overrides

    env = make_env(task, num_envs=num_envs, device=device, episode_length_s=duration_s + 1.0, seed=seed,
                   randomization=perturbation.randomization(), **schedule_overrides(schedule),
                   **physics_overrides(physics_dt, integrator))
    act, _ = load_policy(policy, env, task)
    return record_rollout(env, act, duration_s, physics_rate=True), env.cfg.reward


def run_mujoco(task: str, policy: str, perturbation: Perturbation, num_envs: int, duration_s: float,
               schedule: Optional[str], seed: int = 0, physics_dt: Optional[float] = None,
               integrator: Optional[str] = None):
    """The same in C MuJoCo (``rollout_mujoco`` with a :class:`MujocoPerturbation`; ``integrator``
    None: the model's Euler)."""
    from warp_humanoid.deploy.sim2sim import OnnxRuntimePolicy, rollout_mujoco
    from warp_humanoid.envs.registry import make_task_config, schedule_overrides

    cfg = make_task_config(task, **schedule_overrides(schedule))
    pol = OnnxRuntimePolicy(policy)
    perturb = MujocoPerturbation(perturbation.randomization(), pol.metadata, seed, physics_dt)
    return rollout_mujoco(pol, duration_s, num_envs, cfg.command_schedule, seed=seed, task=task, physics_rate=True,
                          perturb=perturb, physics_dt=physics_dt, integrator=integrator), cfg.reward


def robustness_table(task: str, policy: str, names, engine: str, num_envs: int, duration_s: float,
                     schedule: Optional[str], device: Optional[str] = None, seed: int = 0,
                     log: Callable[[str], None] = print, physics_dt: Optional[float] = None,
                     integrator: Optional[str] = None) -> dict:
    """{perturbation name: row} for ``names`` in ``engine`` ("warp" or "mujoco"), at the physics
    step ``physics_dt`` [s] (None: the engine's default: the task's in Warp, the policy metadata's
    in C MuJoCo) with ``integrator`` (None: the default of each); the table's ``physics_dt`` is the
    step the rollouts ran at, its ``integrator`` the one asked for."""
    from warp_humanoid.analysis.metrics import gait_metrics

    rows, used = {}, physics_dt
    for name in names:
        p = get_perturbation(name)
        if engine == "mujoco":
            rollout, reward_cfg = run_mujoco(task, policy, p, num_envs, duration_s, schedule, seed, physics_dt,
                                             integrator)
        else:
            rollout, reward_cfg = run_warp(task, policy, p, num_envs, duration_s, schedule, device, seed, physics_dt,
                                           integrator)
        used = rollout.physics.physics_dt
        rows[name] = {"description": p.description, **robustness_row(gait_metrics(rollout, reward_cfg))}
        r = rows[name]
        log(f"[robustness] {engine:6s} {name:18s} survival {r['survival']:.2f}  falls {r['falls']}  "
            f"roll/pitch RMS {_fmt(r['roll_rms_deg'])}/{_fmt(r['pitch_rms_deg'])} deg  "
            f"|v err| per segment {[_fmt(e, 3) for e in r['segment_abs_error']]}")
    return {"task": task, "policy": str(policy), "engine": engine, "num_worlds": num_envs, "duration_s": duration_s,
            "schedule": schedule, "seed": seed, "physics_dt": used, "integrator": integrator, "rows": rows}


def _fmt(x, nd: int = 2) -> str:
    return "-" if x is None else f"{x:.{nd}f}"


__all__ = ["Perturbation", "PERTURBATIONS", "PERTURBATION", "get_perturbation", "robustness_row",
           "MujocoPerturbation", "run_warp", "run_mujoco", "robustness_table", "TRAINING_NOISE"]
