"""Typed configuration of the locomotion environment (Sects. 3.1-3.5).

All quantities are SI (m, s, rad, m/s). The physics timestep is read from the compiled model
(``robot_spec.timestep`` = 1 ms, Sect. 3.1) unless ``EnvConfig.timestep`` overrides it; the
control period is ``decimation * timestep`` (25 x 1 ms = T_s = 25 ms by default).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Optional, Union

from warp_humanoid.envs.commands import CommandConfig
from warp_humanoid.envs.fields import field_names, refuse_unknown_fields, replace_fields
from warp_humanoid.envs.broadphase import DEFAULT_BROADPHASE, check_broadphase
from warp_humanoid.envs.integrator import DEFAULT_INTEGRATOR, check_integrator
from warp_humanoid.envs.observation_layout import check_observation
from warp_humanoid.envs.randomization import RandomizationConfig
from warp_humanoid.envs.rewards import RewardConfig
from warp_humanoid.envs.terminations import GEOMETRIES, TerminationLimits
from warp_humanoid.envs.terrain import TerrainConfig

VARIANTS = ("legs", "wbc")
SIX_KMH = 6.0 / 3.6  # [m/s]


@dataclass
class EnvConfig:
    """Everything that defines one training task (the registry maps a name to a factory of these)."""

    variant: str = "legs"
    """Model variant: "legs" (12 motors) or "wbc" (12 + 2 shoulder pitch motors)."""
    num_envs: int = 4096
    """Number of parallel worlds (``make_env`` overrides it with its argument)."""
    decimation: int = 25
    """Physics steps per control step: T_s = decimation * timestep (25 x 1 ms, Sect. 3.1)."""
    timestep: Optional[float] = None
    """Physics timestep override [s]; None keeps the model's (``robot_spec.timestep``, 1 ms, the
    paper's). Keep ``decimation * timestep`` = ``reward.control_dt`` (25 ms), e.g. 2.5 ms x 10 or
    5 ms x 5; ``docs/performance.md`` records what larger steps do to the loops and the gait."""
    integrator: str = DEFAULT_INTEGRATOR
    """Physics integrator (``envs/integrator.py``): "euler", the model's (explicit actuator
    damping: the ankle servos ring at a 2.5 ms step), or "implicitfast" (damping implicit, about
    the same cost per step), set on the model before ``put_model``."""
    broadphase: str = DEFAULT_BROADPHASE
    """mujoco_warp's collision broad phase (``envs/broadphase.py``): "nxn" (every candidate pair,
    mujoco_warp's choice for this robot), "sap_tile" or "sap_segmented" (sort and sweep). The
    same contacts either way; a cost setting for grounds of many geoms (the box terrain)."""
    solver_iterations: Optional[int] = None
    """Cap on the constraint solver's Newton iterations per physics step; None keeps the model's
    (20, which Newton never reaches: it converges in 1-3). mujoco_warp iterates every world until
    the slowest one converges, so a cap of 2 bounds what the slowest world costs all others; the
    loops stay within 1 mm at 2, not at 1 (``docs/performance.md``). C MuJoCo evaluation keeps 20."""
    episode_length_s: float = 20.0
    """Time limit [s]; max_episode_length = round(episode_length_s / T_s) control steps (800)."""
    clock: bool = True
    """Include the clock phases cos(2 pi t/T), sin(2 pi t/T) in the observation (T = reward.period)."""
    observation: str = "paper"
    """Policy observation entries (``observation_layout.OBSERVATIONS``): "paper" (Table 1),
    "omni" (projected gravity, heading-frame velocity, the (v_x, v_y, yaw rate) command),
    "sensor" (IMU and encoders only; the critic gets the true pelvis state and the drawn
    randomization parameters) or "sensor_omni" ("sensor" with the 3-axis command)."""
    geometry: str = "paper"
    """"paper": world-frame v_x, Cardan X1Y2Z3 angles and the |y| corridor (Sects. 3.4-3.5).
    "heading" (yaw-free, for steering): velocities in the heading frame, tilt = roll / pitch of
    the heading frame in reward, termination and metrics, no lateral or yaw termination
    (``envs/terminations.py``)."""
    commands: Optional[CommandConfig] = None
    """On-device command generator (``envs/commands.py``); None follows ``command_schedule``."""
    command_schedule: tuple[tuple[float, ...], ...] = ((0.0, SIX_KMH),)
    """Piecewise-constant velocity command: segments (start_time_s, vx_cmd [m/s]) or (start_time_s,
    vx, vy [m/s], yaw rate [rad/s]), the first starting at 0 s, start times strictly increasing;
    t is the episode time (0 at reset). Used when ``commands`` is None."""
    alt_command_schedules: tuple[tuple[tuple[float, float], ...], ...] = ()
    """Further schedules (same format). With any given, every episode draws its schedule
    uniformly from (command_schedule, *alt_command_schedules) at reset (one policy for several
    velocity profiles, the ``wbc_varying`` task)."""
    schedule_scale: tuple[float, float] = (1.0, 1.0)
    """(low, high) of a factor [1] drawn per world and episode at reset that multiplies every
    command of its schedule: a training setting that commands past the schedules' top speed, so
    that 10 km/h is not the edge of what the policy learns (evaluations keep 1). Only with
    ``command_schedule`` (a generator's range is ``commands.vx_range``)."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    """Reward weights and gait clock (Table 2); ``reward.control_dt`` must equal T_s."""
    init_noise_hip: float = 0.02
    """Half-width [rad] of the uniform noise added at reset to the six hip joints (yaw, roll,
    pitch of both legs) of the init keyframe; their PD targets follow. The hips are outside the
    four-bar loops, so the loops stay closed."""
    init_noise_yaw: float = 0.02
    """Half-width [rad] of the uniform noise on the pelvis heading (rotation about world z) at
    reset; it changes no height, so the feet stay on the ground."""
    seed: int = 0
    """Seed of the on-device reset noise (Warp's counter-based RNG)."""
    max_lateral: float = TerminationLimits.max_lateral
    """Termination if |y| > max_lateral [m] (Sect. 3.5; default: ``TerminationLimits``)."""
    min_height_change: float = TerminationLimits.min_height_change
    """Termination if dz <= min_height_change [m] (Sect. 3.5; default: ``TerminationLimits``)."""
    max_tilt: float = TerminationLimits.max_tilt
    """Termination if |alpha|, |beta| or |gamma| > max_tilt [rad] (Sect. 3.5; default: ``TerminationLimits``)."""
    nconmax: Optional[int] = None
    """Contacts per world to allocate (the pool holds nconmax * num_envs); None: from the model."""
    njmax: Optional[int] = None
    """Constraint rows per world to allocate; None: from the model."""
    size_safety_factor: float = 1.5
    """Safety factor on the model-derived worst-case nconmax / njmax."""
    overflow_check_interval: int = 200
    """Check the contact/constraint overflow state every this many control steps (one host
    sync); 0 = only when ``check_overflow()`` is called."""
    capture_graph: bool = True
    """Capture the control step once as a graph and replay it: a CUDA graph on GPU, Warp's CPU
    capture on the CPU (which skips the per-launch Python cost: about 5x faster mujoco_warp steps
    measured on this project's 2-core CI machine). False runs every launch eagerly."""
    prune_kernels: bool = True
    """Remove from mujoco_warp's Warp modules the kernels this model never launches (flex,
    tendon, RK4, implicit, sleep, fluid, ... paths; ``envs/kernel_pruning.py``) before they
    compile: a cold start compiles less, the physics is the same. Changes the module hashes, so
    every tool uses the same setting and shares one kernel cache."""
    parallel_compile: bool = False
    """CUDA only: with an empty Warp kernel cache, compile the modules this environment launches
    in parallel worker processes before building it (``envs/precompile.py``, run by ``make_env`` /
    ``build_env``), instead of one
    after another at their first launches. Does nothing once they are cached, or on a CPU.
    Off by default: it runs on a GPU, but a fresh ``wbc_varying`` start on an H100 with 16 cores
    compiled for 51.6 s with it against 39.8 s without (docs/performance.md)."""
    randomization: Optional[RandomizationConfig] = None
    """Domain randomization, sensor noise, latency and pushes (``envs/randomization.py``); None
    (the paper's tasks) runs none of it, and ``to_dict`` then leaves the key out."""
    terrain: Union[TerrainConfig, str, None] = None
    """Ground (``envs/terrain.py``): None, the flat plane of the paper (``to_dict`` then leaves
    the key out); a :class:`TerrainConfig`, or the name of one of ``terrain.TERRAINS`` (resolved
    here; ``--env terrain=NAME``). On a terrain each world spawns on its patch's centre and the
    fall limit, ``dz`` and the sole heights are measured from the ground under the pelvis / sole,
    the |y| corridor from the spawn point."""

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; allowed: {', '.join(VARIANTS)}")
        _check_int(self, "num_envs", 1)
        _check_int(self, "decimation", 1)
        _check_int(self, "overflow_check_interval", 0)
        for name in ("episode_length_s", "size_safety_factor"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"EnvConfig.{name} must be a finite number > 0, got {v!r}")
        try:
            self.termination
        except ValueError as e:
            raise ValueError(f"EnvConfig.{e}") from None
        for name in ("init_noise_hip", "init_noise_yaw"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"EnvConfig.{name} must be finite and >= 0, got {v!r}")
        if self.timestep is not None and not (isinstance(self.timestep, (int, float))
                                              and math.isfinite(self.timestep) and 0 < self.timestep <= 0.01):
            raise ValueError(f"EnvConfig.timestep must be None or a physics step in (0, 0.01] s, got {self.timestep!r}")
        check_integrator(self.integrator)
        check_broadphase(self.broadphase)
        v = self.solver_iterations
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 100):
            raise ValueError(f"EnvConfig.solver_iterations must be None or an int in 1..100, got {v!r}")
        for name in ("nconmax", "njmax"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or v < 1):
                raise ValueError(f"EnvConfig.{name} must be None or an int >= 1, got {v!r}")
        if not isinstance(self.reward, RewardConfig):
            raise TypeError(f"EnvConfig.reward must be a RewardConfig, got {type(self.reward).__name__}")
        check_observation(self.observation)
        if self.geometry not in GEOMETRIES:
            raise ValueError(f"unknown geometry {self.geometry!r}; allowed: {', '.join(GEOMETRIES)}")
        try:
            lo, hi = (float(x) for x in self.schedule_scale)
        except (TypeError, ValueError):
            raise ValueError(f"EnvConfig.schedule_scale must be a (low, high) pair, got {self.schedule_scale!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
            raise ValueError(f"EnvConfig.schedule_scale must be finite with 0 < low <= high, got {self.schedule_scale!r}")
        self.schedule_scale = (lo, hi)
        if isinstance(self.commands, dict):
            self.commands = CommandConfig(**self.commands)
        if self.commands is not None and not isinstance(self.commands, CommandConfig):
            raise ValueError(f"EnvConfig.commands must be None or a CommandConfig, got {type(self.commands).__name__}")
        if self.commands is not None and self.schedule_scale != (1.0, 1.0):
            raise ValueError("EnvConfig.schedule_scale scales the command schedule, but this task draws its commands "
                             "from a generator; widen commands.vx_range instead")
        self.randomization = RandomizationConfig.of(self.randomization)
        try:
            self.terrain = TerrainConfig.of(self.terrain)
        except ValueError as e:
            raise ValueError(f"EnvConfig.terrain: {e}") from None
        if self.randomization is not None:
            self.randomization.check_against(self.timestep or 0.001, self.decimation)
        self.command_schedule = _normalise_schedule(self.command_schedule)
        self.alt_command_schedules = tuple(_normalise_schedule(s) for s in self.alt_command_schedules)

    @property
    def termination(self) -> TerminationLimits:
        """The Sect. 3.5 limits of this task (validated)."""
        return TerminationLimits.of(self)

    @property
    def command_schedules(self) -> tuple[tuple[tuple[float, float], ...], ...]:
        """All schedules an episode can draw from (the first is ``command_schedule``)."""
        return (self.command_schedule, *self.alt_command_schedules)

    @property
    def command_ranges(self) -> dict[str, tuple[float, float]]:
        """(low, high) of each command axis (``commands.COMMAND_AXES``: v_x, v_y [m/s] in the heading
        frame, yaw rate [rad/s] about world z) that this task commands: the generator's ranges, or
        the span of the schedules' segments without a generator."""
        from warp_humanoid.envs.commands import COMMAND_AXES

        if self.commands is not None:
            c = self.commands
            return dict(zip(COMMAND_AXES, (c.vx_range, c.vy_range, c.yaw_rate_range)))
        cmds = [segment_command(seg) for sched in self.command_schedules for seg in sched]
        scaled = [[k * c[i] for c in cmds for k in self.schedule_scale] for i in range(len(COMMAND_AXES))]
        return {a: (min(v), max(v)) for a, v in zip(COMMAND_AXES, scaled)}

    def max_episode_length(self, timestep: float) -> int:
        """Episode limit in control steps for a physics ``timestep`` [s]."""
        return int(round(self.episode_length_s / (self.decimation * timestep)))

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (the RSL-RL logger stores it with the run); no ``randomization`` or
        ``terrain`` key when it is None and no ``schedule_scale`` at 1, so the paper's tasks write
        the keys they always wrote."""
        out = dataclasses.asdict(self)
        for name in ("randomization", "terrain"):
            if getattr(self, name) is None:
                out.pop(name)
        if self.schedule_scale == (1.0, 1.0):
            out.pop("schedule_scale")
        return out


def _check_int(cfg: EnvConfig, name: str, lo: int) -> None:
    v = getattr(cfg, name)
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise ValueError(f"EnvConfig.{name} must be an int >= {lo}, got {v!r}")


def _normalise_schedule(schedule) -> tuple[tuple[float, ...], ...]:
    try:
        segs = tuple(tuple(float(x) for x in seg) for seg in schedule)
    except (TypeError, ValueError) as e:
        raise ValueError(f"command_schedule must be a sequence of (start_time_s, vx_cmd) or (start_time_s, vx, "
                         f"vy, yaw_rate) segments, got {schedule!r}") from e
    for seg in segs:
        if len(seg) not in (2, 4):
            raise ValueError(f"a command segment is (start_time_s, vx_cmd) or (start_time_s, vx, vy, yaw_rate), "
                             f"got {seg!r}")
    if not segs:
        raise ValueError("command_schedule must have at least one (start_time_s, vx_cmd) segment")
    if segs[0][0] != 0.0:
        raise ValueError(f"the first command segment must start at 0 s, got {segs[0][0]}")
    for a, b in zip(segs, segs[1:]):
        if not b[0] > a[0]:
            raise ValueError(f"command segment start times must be strictly increasing, got {a[0]} then {b[0]}")
    for seg in segs:
        if not all(math.isfinite(x) for x in seg):
            raise ValueError(f"command segments must be finite, got {seg}")
    return segs


def segment_command(seg: tuple[float, ...]) -> tuple[float, float, float]:
    """(v_x, v_y, yaw rate) of a normalised schedule segment (a (start, vx) pair commands no v_y, no turn)."""
    return (seg[1], 0.0, 0.0) if len(seg) == 2 else (seg[1], seg[2], seg[3])


def timestep_overrides(timestep: float, control_dt: float | None = None) -> dict[str, Any]:
    """EnvConfig overrides ``{"timestep", "decimation"}`` that run the physics at ``timestep`` [s]
    while keeping the control period T_s = ``control_dt`` (default: RewardConfig's 25 ms, Sect. 3.1).
    Raises ValueError unless ``timestep`` divides T_s."""
    control_dt = RewardConfig().control_dt if control_dt is None else control_dt
    steps = control_dt / timestep if timestep > 0 else 0.0
    if not (math.isfinite(steps) and steps >= 1 and abs(steps - round(steps)) < 1e-6):
        raise ValueError(f"timestep {timestep} s must divide the control period {control_dt} s "
                         "(e.g. 0.001, 0.0025, 0.005)")
    return {"timestep": float(timestep), "decimation": int(round(steps))}


def physics_overrides(physics_dt: float | None, integrator: str | None = None) -> dict[str, Any]:
    """EnvConfig overrides of an evaluation's physics: the step ``physics_dt`` [s] with T_s kept
    (:func:`timestep_overrides`) and the ``integrator`` (``envs/integrator.py``); neither when None."""
    return {**({} if physics_dt is None else timestep_overrides(physics_dt)),
            **({"integrator": integrator} if integrator else {})}


@dataclass(frozen=True)
class EnvOverrides:
    """Typed changes to a task's EnvConfig, applied in this order: ``timestep`` (with the decimation
    that keeps T_s, ``timestep_overrides``), then ``fields`` (top-level EnvConfig fields), then
    ``reward`` (RewardConfig fields). A training recipe carries one (``warp_humanoid.rl.presets``);
    the command line's ``--timestep``, ``--env`` and ``--reward`` add theirs (``merged``)."""

    timestep: Optional[float] = None
    """Physics timestep [s]; None keeps the task's (the model's 1 ms)."""
    fields: dict[str, Any] = field(default_factory=dict)
    """EnvConfig fields by name (not ``reward``: that is ``EnvOverrides.reward``); a dotted name sets
    one field of a nested configuration (``commands.fast_fraction``, ``fields.replace_fields``)."""
    reward: dict[str, Any] = field(default_factory=dict)
    """RewardConfig fields by name, e.g. ``{"w_orientation": -0.5}``."""

    def __post_init__(self) -> None:
        if self.timestep is not None and (isinstance(self.timestep, bool)
                                          or not isinstance(self.timestep, (int, float))):
            raise ValueError(f"EnvOverrides.timestep must be None or a number [s], got {self.timestep!r}")
        refuse_unknown_fields([n for n in field_names(EnvConfig) if n != "reward"],
                              [k.partition(".")[0] for k in self.fields], "env")
        refuse_unknown_fields(RewardConfig, self.reward, "reward")

    def merged(self, later: "EnvOverrides") -> "EnvOverrides":
        """These overrides followed by ``later``'s, which win on the same key; a whole field of
        ``later`` also replaces this one's dotted keys under it (``commands`` drops ``commands.*``)."""
        fields = {k: v for k, v in self.fields.items() if k.partition(".")[0] not in later.fields}
        return EnvOverrides(timestep=self.timestep if later.timestep is None else later.timestep,
                            fields={**fields, **later.fields}, reward={**self.reward, **later.reward})

    def apply(self, cfg: EnvConfig) -> EnvConfig:
        """A new EnvConfig: ``cfg`` with these overrides (validated again by ``__post_init__``)."""
        changes: dict[str, Any] = {}
        if self.timestep is not None:
            changes.update(timestep_overrides(self.timestep))
        changes.update(self.fields)
        if self.reward:
            changes["reward"] = dataclasses.replace(cfg.reward, **self.reward)
        return replace_fields(cfg, changes, "env")

    def to_dict(self) -> dict[str, Any]:
        return {"timestep": self.timestep, "fields": dict(self.fields), "reward": dict(self.reward)}


__all__ = ["EnvConfig", "EnvOverrides", "VARIANTS", "SIX_KMH", "segment_command", "timestep_overrides",
           "physics_overrides"]
