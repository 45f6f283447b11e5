"""Task table of the paper's scenarios (Sect. 5) and their registration."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Callable, Optional

from warp_humanoid.analysis.targets import CourseTargets, GaitTargets, RobustnessTargets, TaskTargets

if TYPE_CHECKING:  # imported where used: ``import warp_humanoid`` imports this table, so no import back at load
    from warp_humanoid.envs.config import EnvConfig

KMH = 1.0 / 3.6  # [m/s per km/h]

TERMINATION_REWARD = -50.0
"""Beyond the paper, in every task: reward of the step on which an episode fails (Sect. 3.5
conditions; not time-outs). With Table 2 alone, a robot that has not learnt to walk collects
penalties far larger than the 0.005 alive bonus (about -0.35 per step while the actions are still
noisy: action rate/smoothness and foot cycle), so ending the episode is the best return and PPO
learns to fall: without this term the mean episode length of sym6 (fast preset, one H200) fell
from 24 to 6 control steps in 150 iterations."""


def kmh_schedule(starts_s: tuple[float, ...], speeds_kmh: tuple[float, ...]) -> tuple[tuple[float, float], ...]:
    """Piecewise-constant command (start [s], v_x^cmd [m/s]) from speeds in km/h."""
    return tuple((float(t), v * KMH) for t, v in zip(starts_s, speeds_kmh))


SYM6_TARGETS = TaskTargets(GaitTargets(segment_tol=0.1, pelvis_rms_deg=2.0, pelvis_yaw=True, symmetry_rad=0.05,
                                        no_overlap=True))
"""The sym6 bar of Sect. 5.2 at 6 km/h: v_x within 0.1 m/s, 2 Hz with clock agreement >= 85 %,
mirror symmetry <= 0.05 rad, pelvis roll / pitch / yaw < 2 deg RMS, no leg overlap, survival."""
SPEED10_TARGETS = TaskTargets(GaitTargets(segment_tol=0.15, pelvis_rms_deg=3.0, limit_step_fraction=0.01))
"""10 km/h (Sect. 5.3, Fig. 17): within 0.15 m/s of 2.78 m/s, a motor at its force limit in <= 1 %
of control steps, pelvis roll / pitch <= 3 deg RMS, 2 Hz, survival."""
VARYING_TARGETS = TaskTargets(GaitTargets(segment_tol=0.15, top_speed_tol=0.10, standing_tol=0.03,
                                          limit_step_fraction=0.01))
"""One policy for schedules a-d: every segment within 0.15 m/s (10 km/h within 0.10), standing
drift <= 0.03 m/s, limit hits <= 1 %, 2 Hz."""
STEERING_TARGETS = TaskTargets(gait=None, course=CourseTargets())
"""Steering: per-axis errors <= 0.15 m/s and 0.2 rad/s on every course segment, tilt < 2.5 deg RMS,
clock agreement >= 85 %, survival."""

SCHEDULE_A = kmh_schedule((0, 7, 14), (6, 8, 10))
SCHEDULE_B = kmh_schedule((0, 5, 10, 15), (0, 2, 4, 6))
SCHEDULE_C = kmh_schedule((0, 4, 8, 12, 16), (0, 2, 4, 2, 0))
SCHEDULE_D = kmh_schedule((0, 4, 8, 12, 16), (0, -2, -4, -2, 0))


@dataclass(frozen=True)
class Scenario:
    """One row of the task table: the environment (``env_config``) and the agent (``agent``)."""

    name: str
    paper: str
    variant: str
    schedule: tuple[tuple[float, float], ...]
    tracking: str = "exp2"
    clock: bool = True
    reward_overrides: dict = field(default_factory=dict)
    description: str = ""
    alt_schedules: tuple = ()
    agent: Optional[Callable[[], dict]] = None
    """Training recipes by preset name (``warp_humanoid.rl.presets.TrainingRecipe``); None: the
    shared ``paper``, ``fast`` and ``fast24`` recipes."""
    targets: TaskTargets = TaskTargets()
    """The bar its policies are judged by (``analysis/targets.py``): every segment within 0.15 m/s,
    2 Hz with clock agreement >= 85 %, survival, unless the row says otherwise."""
    steering: bool = False
    """Omnidirectional: the command generator (``envs/commands.py``, default ranges), the "omni"
    observation and the yaw-free "heading" geometry; ``schedule`` is then only the default of
    evaluations (empty: the scripted course, ``commands.COURSE``)."""
    robust: bool = False
    """Domain randomization, sensor noise, latency and pushes at the training ranges
    (``envs/randomization.RandomizationConfig()``), the "sensor" observation and the yaw-free
    "heading" geometry: a policy that observes neither its world position nor its heading is not
    asked to hold them (no |y| corridor or yaw limit, no y or yaw penalty; v_x tracked in the
    heading frame); v_y and yaw-rate tracking toward the zero command (``STEERING_REWARD``) take
    their place. Trained with the paper geometry, the one ``wbc_varying_robust`` run (H100, 10 M
    steps) ended with 4.7 lateral-corridor terminations to 0.5 falls in its last logged iteration."""
    terrain: Optional[str] = None
    """A terrain of ``envs.terrain.TERRAINS`` (``EnvConfig.terrain``); None: the flat plane."""

    def env_config(self) -> EnvConfig:
        """A fresh EnvConfig of this row, with ``TERMINATION_REWARD`` under its reward overrides."""
        from warp_humanoid.envs.config import EnvConfig
        from warp_humanoid.envs.rewards import RewardConfig

        reward = {"w_termination": TERMINATION_REWARD, **self.reward_overrides}
        steer, schedule = {}, self.schedule
        if self.steering:
            from warp_humanoid.envs.commands import CommandConfig, course_schedule

            steer = {"commands": CommandConfig(), "observation": "omni", "geometry": "heading"}
            schedule = schedule or course_schedule()
        if self.robust:
            from warp_humanoid.envs.randomization import RandomizationConfig

            steer = {**steer, "randomization": RandomizationConfig(), "observation": "sensor", "geometry": "heading"}
            reward = {**STEERING_REWARD, **reward}
        if self.terrain is not None:
            steer = {**steer, "terrain": self.terrain}
        return EnvConfig(variant=self.variant, clock=self.clock, command_schedule=schedule,
                         alt_command_schedules=self.alt_schedules,
                         reward=RewardConfig(tracking=self.tracking, **reward), **steer)


SCENARIOS: tuple[Scenario, ...] = (
    Scenario("sym6", "Sect. 5.2", "legs", kmh_schedule((0,), (6,)), targets=SYM6_TARGETS, description="legs, 6 km/h from standstill"),
    Scenario("sym6_noclock", "Fig. 11 ablation", "legs", kmh_schedule((0,), (6,)), clock=False, targets=SYM6_TARGETS,
             description="legs, 6 km/h, no clock phases in the observation"),
    Scenario("sym10_exp2", "Sect. 5.3, Fig. 15", "legs", kmh_schedule((0,), (10,)), tracking="exp2",
             targets=SPEED10_TARGETS,
             description="legs, 10 km/h from standstill, exp(-2e^2) tracking (the paper's failure case)"),
    Scenario("sym10_exp05", "Sect. 5.3, Fig. 15", "legs", kmh_schedule((0,), (10,)), tracking="exp05",
             targets=SPEED10_TARGETS,
             description="legs, 10 km/h, exp(-0.5e^2) tracking"),
    Scenario("sym10_min", "Sect. 5.3, Fig. 15", "legs", kmh_schedule((0,), (10,)), tracking="min",
             targets=SPEED10_TARGETS,
             description="legs, 10 km/h, min(v/v_cmd, 1) tracking"),
    Scenario("sym10", "Sect. 5.3", "legs", kmh_schedule((0,), (10,)), tracking="absmod", targets=SPEED10_TARGETS,
             description="legs, 10 km/h, 1-|v/v_cmd-1| tracking (the paper's choice)"),
    Scenario("wbc6", "Sect. 5.4", "wbc", kmh_schedule((0,), (6,)), targets=SYM6_TARGETS, description="whole-body coordination, 6 km/h"),
    Scenario("wbc10", "Sect. 5.4", "wbc", kmh_schedule((0,), (10,)), tracking="absmod", targets=SPEED10_TARGETS,
             description="whole-body coordination, 10 km/h, absmod tracking"),
    Scenario("wbc_varying_a", "Sect. 5.5, Fig. 21a", "wbc", SCHEDULE_A, description="wbc, 6/8/10 km/h (0, 7, 14 s)"),
    Scenario("wbc_varying_b", "Sect. 5.5, Fig. 21b", "wbc", SCHEDULE_B, description="wbc, 0/2/4/6 km/h (every 5 s)"),
    Scenario("wbc_varying_c", "Sect. 5.5, Fig. 21c", "wbc", SCHEDULE_C, description="wbc, 0/2/4/2/0 km/h (every 4 s)"),
    Scenario("wbc_varying_d", "Sect. 5.5, Fig. 21d", "wbc", SCHEDULE_D,
             description="wbc, 0/-2/-4/-2/0 km/h (every 4 s), walking backwards"),
    # wbc_varying (ours, not a paper scenario) tracks with absmod, the paper's choice where the robot must
    # reach 10 km/h (Sect. 5.3), not Table 2's exp2 that the a-d cases keep: every walking wbc_varying policy
    # of this project was trained with absmod; from scratch with exp2 the runs stood (docs/results.md).
    Scenario("wbc_varying", "beyond the paper (Sect. 6 future work)", "wbc", SCHEDULE_A,
             alt_schedules=(SCHEDULE_B, SCHEDULE_C, SCHEDULE_D), tracking="absmod", targets=VARYING_TARGETS,
             description="wbc, one policy for all four schedules a-d, one drawn per episode, absmod tracking"),
)


STEERING_REWARD = {"w_vy_tracking": 0.25, "w_yaw_rate_tracking": 0.25}
"""Weights of the v_y and yaw-rate tracking terms in the steering tasks: those of Table 2's v_x
tracking (0.25), so each commanded axis counts alike."""

STEERING_SCENARIOS: tuple[Scenario, ...] = (
    Scenario("wbc_omni", "beyond the paper (Sect. 6 future work)", "wbc", (), tracking="absmod", steering=True,
             reward_overrides=STEERING_REWARD, targets=STEERING_TARGETS,
             description="wbc, steerable: v_x -1.1..2.8 m/s, v_y +-0.5 m/s, yaw rate +-1 rad/s, resampled"),
    Scenario("legs_omni", "beyond the paper (Sect. 6 future work)", "legs", (), tracking="absmod", steering=True,
             reward_overrides=STEERING_REWARD, targets=STEERING_TARGETS,
             description="legs, steerable: v_x -1.1..2.8 m/s, v_y +-0.5 m/s, yaw rate +-1 rad/s, resampled"),
)
"""Omnidirectional tasks (Sect. 6): the paper's gait structure (2 Hz clock, foot cycle, symmetry)
with a drawn (v_x, v_y, yaw rate) command; v_x tracks with absmod as ``wbc_varying`` does (its
range reaches 10 km/h, Sect. 5.3), v_y and the yaw rate with exp(-2 e^2)."""


def _robust(name: str, targets: TaskTargets) -> Scenario:
    base = next(s for s in SCENARIOS if s.name == name)
    return replace(base, name=f"{name}_robust", paper="beyond the paper (Sect. 6 future work)", robust=True,
                   targets=targets,
                   description=f"{name} with domain randomization, noise, latency, pushes; sensor-only observation")


ROBUST_SCENARIOS: tuple[Scenario, ...] = (
    _robust("wbc_varying", TaskTargets(GaitTargets(segment_tol=0.15, top_speed_tol=0.2, pelvis_rms_deg=2.5),
                                       robustness=RobustnessTargets(schedules=("wbc_varying_b", "wbc_varying_a")))),
    _robust("sym6", replace(SYM6_TARGETS, robustness=RobustnessTargets())),
)
"""Robust tasks (Sect. 6): the commands and reward of their nominal task, plus randomization of
friction, masses, pelvis COM, armature, damping, PD gains, torque limits, encoder offsets,
0-20 ms actuation latency, pelvis pushes and sensor noise (``envs/randomization.py``), a
policy that observes only what an IMU and the joint encoders measure ("sensor" observation), and
the yaw-free "heading" geometry with v_y / yaw-rate tracking toward zero (``Scenario.robust``)."""


TERRAIN_SCENARIOS: tuple[Scenario, ...] = (
    replace(ROBUST_SCENARIOS[0], name="wbc_terrain", terrain="training",
            description="wbc_varying_robust on the training terrain grid (slopes, stairs, rough ground) with the "
                        "level curriculum; blind (sensor-only observation, no height scan)"),
)
"""Terrain tasks (Sect. 6, issue 47): a robust task on ``terrain.TERRAINS["training"]``: 10 levels
of slopes (0-10 deg), stairs (0-6 cm) and rough ground (+-0-3 cm) next to flat patches, one
row harder / easier per reset by the curriculum."""


LIMITS_REWARD = {"w_torque_limit": -1.0, "w_stance_liftoff": -0.1, "w_orientation_speed": -0.05}
"""Weights of the motor-limit terms (beyond the paper) in the ``*_limits`` tasks; chosen, not tuned
(the fine-tune measured with them is in docs/results.md, "Motor limits and contacts at the physics rate").
torque_limit: one motor 20 % past its limit at any physics substep of a control step costs 0.09 per
step, twice the power term at 2 kW;
stance_liftoff: 0.1 per foot and step without contact in full stance;
orientation_speed: the orientation weight grows from -0.07 to -0.21 at 10 km/h."""


def _limits(name: str) -> Scenario:
    base = next(s for s in SCENARIOS if s.name == name)
    return replace(base, name=f"{name}_limits", paper="beyond the paper (issue: motor limits)",
                   reward_overrides={**base.reward_overrides, **LIMITS_REWARD},
                   description=f"{name} with the torque-limit, stance lift-off and speed-scaled orientation terms")


LIMITS_SCENARIOS: tuple[Scenario, ...] = (_limits("sym10"), _limits("wbc10"), _limits("wbc_varying"))
"""Tasks with the motor-limit levers: their nominal task plus ``LIMITS_REWARD``."""


def register_all() -> None:
    """Register every scenario of ``SCENARIOS``, ``STEERING_SCENARIOS``, ``ROBUST_SCENARIOS``,
    ``TERRAIN_SCENARIOS`` and ``LIMITS_SCENARIOS`` (idempotent)."""
    from warp_humanoid.envs.registry import register_task

    for s in SCENARIOS + STEERING_SCENARIOS + ROBUST_SCENARIOS + TERRAIN_SCENARIOS + LIMITS_SCENARIOS:
        register_task(s.name, s.env_config, f"{s.description} [{s.paper}]", agent=s.agent, targets=s.targets,
                      overwrite=True)
