"""Task table of the paper's scenarios (Sect. 5) and their registration."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Callable, Optional

from warp_humanoid.analysis.targets import (CourseTargets, GaitTargets, RobustnessTargets, TaskTargets, TerrainTargets,
                                            TerrainTest)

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
SPEED10_TARGETS = TaskTargets(GaitTargets(segment_tol=0.15, pelvis_rms_deg=3.0, limit_step_fraction=0.01,
                                          aerial_phase=True, no_stance_touchdown=True))
"""10 km/h (Sect. 5.3, Fig. 17): within 0.15 m/s of 2.78 m/s, a motor at its force limit in <= 1 %
of control steps, pelvis roll / pitch <= 3 deg RMS, 2 Hz with an aerial phase and no touchdown
inside stance, survival."""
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
class Capability:
    """One capability a task composes (Sect. 6): the EnvConfig fields it sets, the reward weights
    it adds and the change it makes to the training recipes. A task lists its capabilities in
    ``Scenario.capabilities``; they apply in that order, each seeing the fields of those before it."""

    name: str
    description: str
    env: Optional[Callable[[dict], dict]] = None
    """EnvConfig keyword arguments so far (``variant``, ``clock``, ``command_schedule``, ...,
    ``observation``) -> the ones this capability sets (fresh objects on every call); None: none."""
    reward: dict = field(default_factory=dict)
    """Reward weights added under the task's own ``reward_overrides`` (which win on the same key)."""
    recipes: Optional[Callable[[dict], dict]] = None
    """Training recipes by preset name -> this capability's version of them; None: unchanged."""


def _steering_env(fields: dict) -> dict:
    from warp_humanoid.envs.commands import CommandConfig, course_schedule

    return {"commands": CommandConfig(), "observation": "omni", "geometry": "heading",
            "command_schedule": fields["command_schedule"] or course_schedule()}


def _robust_env(fields: dict) -> dict:
    from warp_humanoid.envs.observation_layout import sensor_only
    from warp_humanoid.envs.randomization import RandomizationConfig

    return {"randomization": RandomizationConfig(), "observation": sensor_only(fields.get("observation", "paper")),
            "geometry": "heading"}


HEIGHT_SCAN_NOISE = 0.02
"""Half-width [m] of the uniform noise on each height-scan value (an elevation map's error)."""


def _height_scan_env(fields: dict) -> dict:
    import dataclasses

    from warp_humanoid.envs.observation_layout import with_height_scan

    out = {"observation": with_height_scan(fields.get("observation", "paper"))}
    if fields.get("randomization") is not None:
        r = fields["randomization"]
        out["randomization"] = dataclasses.replace(r, obs_noise={**r.obs_noise, "height_scan": HEIGHT_SCAN_NOISE})
    return out


def _recipes_at_model_step(recipes: dict) -> dict:
    import dataclasses

    return {name: dataclasses.replace(r, env=dataclasses.replace(r.env, timestep=None)) for name, r in recipes.items()}


def _default_recipes() -> dict:
    from warp_humanoid.envs.registry import default_recipes

    return default_recipes()


STEERING_REWARD = {"w_vy_tracking": 0.25, "w_yaw_rate_tracking": 0.25}
"""Weights of the v_y and yaw-rate tracking terms in the steering tasks: those of Table 2's v_x
tracking (0.25), so each commanded axis counts alike."""

LIMITS_REWARD = {"w_torque_limit": -1.0, "w_orientation_speed": -0.05}
"""Weights of the motor-limit terms (beyond the paper) in the ``*_limits`` tasks; chosen, not tuned
(the fine-tune measured with them is in docs/results.md, "Motor limits and contacts at the physics rate").
torque_limit: one motor 20 % past its limit at any physics substep of a control step costs 0.09 per
step, twice the power term at 2 kW;
orientation_speed: the orientation weight grows from -0.07 to -0.21 at 10 km/h.
The ``stance_liftoff`` term (a foot without contact in full stance) is left at 0: it suppresses the
aerial phase that 10 km/h needs. Fine-tuning a 30 M-step ``sym10_limits`` policy with it at -0.1, two
seeds kept an aerial phase in 0.4-1.1 % of control steps at 1 ms (bound: >= 2 %); without it, 3.8-4.2 %,
with no touchdown inside stance either way (one H200, ``docs/data/sweeps/sym10_limits_liftoff.json``)."""

STEERING = Capability(
    "steering", "the (v_x, v_y, yaw rate) command generator (envs/commands.py, default ranges, with standing), "
    "the 3-axis command in the observation, the yaw-free heading geometry, v_y / yaw-rate tracking "
    "(STEERING_REWARD); an empty schedule becomes the scripted course (evaluations' default)",
    env=_steering_env, reward=STEERING_REWARD)
"""Omnidirectional walking: ``schedule`` is then only the default of evaluations (empty: the
scripted course, ``commands.COURSE``)."""

ROBUST = Capability(
    "robust", "domain randomization, sensor noise, latency and pushes at the training ranges "
    "(RandomizationConfig()), the sensor-only counterpart of the observation, the yaw-free heading geometry, "
    "v_y / yaw-rate tracking toward the command (STEERING_REWARD)",
    env=_robust_env, reward=STEERING_REWARD)
"""A policy that observes neither its world position nor its heading is not asked to hold them (no
|y| corridor or yaw limit, no y or yaw penalty; v_x tracked in the heading frame); v_y and yaw-rate
tracking toward the command (zero without ``STEERING``) take their place. Trained with the paper
geometry, the one ``wbc_varying_robust`` run (H100, 10 M steps) ended with 4.7 lateral-corridor
terminations to 0.5 falls in its last logged iteration."""

HEIGHT_SCAN = Capability(
    "height_scan", "the ground height around and ahead of each foot in the observation (envs/height_scan.py), "
    f"with +-{HEIGHT_SCAN_NOISE:g} m of noise where the task randomizes", env=_height_scan_env)
"""The terrain policy that sees the ground: the sensor-only observation's ``*_scan`` counterpart
(``observation_layout.with_height_scan``); after ``ROBUST``, whose observation it extends."""

LIMITS = Capability("limits", "the torque-limit (per physics substep) and speed-scaled orientation terms "
                    "(LIMITS_REWARD)", reward=LIMITS_REWARD)


def _implicit_above_model_step(recipes: dict) -> dict:
    import dataclasses

    from warp_humanoid.robot.spec import default_spec

    model_step = default_spec().timestep

    def implicit(env):
        fields = {**env.fields, "integrator": "implicitfast"}
        return env if env.timestep is None or env.timestep <= model_step else dataclasses.replace(env, fields=fields)

    return {name: dataclasses.replace(r, env=implicit(r.env)) for name, r in recipes.items()}


IMPLICIT_DAMPING = Capability(
    "implicit_damping", "every training recipe coarser than the model's 1 ms step (the fast recipe's 2.5 ms) "
    "integrates the damping implicitly (env.integrator=implicitfast)", recipes=_implicit_above_model_step)
"""The fix for policies that hold only at the step they trained at: with explicit Euler at 2.5 ms
the ankle servos ring (kd dt / I about 1.9, ``envs/integrator.py``), a 30 M-step ``sym10_limits``
policy learnt that ringing and fell within 1.9 s at 1 ms in every world; the same task trained at
2.5 ms with ``implicitfast`` survived at 0.5 ms, 1 ms and 2.5 ms in all six runs measured (two
sweeps, one H100 and one H200, ``docs/data/sweeps/sym10_limits*.json``). The evaluation at the
training step uses the training integrator (``sweep/evaluation.py``)."""

MODEL_STEP = Capability(
    "model_step", "every training recipe at the model's 1 ms physics step (the evaluation step): the fast "
    "recipe's 2.5 ms is dropped", recipes=_recipes_at_model_step)
"""At 2.5 ms the explicit Euler damping of the ankle servos rings (kd dt / I about 1.9,
docs/performance.md), and policies trained only there can fall at 1 ms (a 2.5 ms-trained
``wbc_varying_limits`` policy did; 5 M steps of fine-tuning at 1 ms fixed it). The other levers: a
2.5 ms sweep fine-tuned at 1 ms as its next stage (``sweep --from-sweep DIR --grid timestep=0.001``),
or training at 2.5 ms with the damping integrated implicitly (``env.integrator=implicitfast``)."""


@dataclass(frozen=True)
class Scenario:
    """One row of the task table: the environment (``env_config``) and the agent (``recipes``)."""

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
    capabilities: tuple[Capability, ...] = ()
    """What the task adds to its row, in order (``STEERING``, ``ROBUST``, ``LIMITS``, ``MODEL_STEP``)."""
    terrain: Optional[str] = None
    """A terrain of ``envs.terrain.TERRAINS`` (``EnvConfig.terrain``); None: the flat plane."""

    def env_config(self) -> EnvConfig:
        """A fresh EnvConfig of this row: its fields, each capability's in order, then the reward of
        ``TERMINATION_REWARD``, the capabilities' weights and the row's ``reward_overrides`` (last wins)."""
        from warp_humanoid.envs.config import EnvConfig
        from warp_humanoid.envs.rewards import RewardConfig

        fields = {"variant": self.variant, "clock": self.clock, "command_schedule": self.schedule,
                  "alt_command_schedules": self.alt_schedules}
        reward = {"w_termination": TERMINATION_REWARD}
        for c in self.capabilities:
            fields.update(c.env(dict(fields)) if c.env is not None else {})
            reward.update(c.reward)
        reward.update(self.reward_overrides)
        if self.terrain is not None:
            fields["terrain"] = self.terrain
        return EnvConfig(reward=RewardConfig(tracking=self.tracking, **reward), **fields)

    def recipes(self) -> dict:
        """The training recipes of this row by preset name: ``agent``'s (or the shared ones),
        changed by each capability in order."""
        out = self.agent() if self.agent is not None else _default_recipes()
        for c in self.capabilities:
            out = out if c.recipes is None else c.recipes(out)
        return out

    @property
    def agent_factory(self) -> Optional[Callable[[], dict]]:
        """What the registry stores as the task's agent: None (the shared recipes) when neither
        ``agent`` nor a capability changes them."""
        if self.agent is None and all(c.recipes is None for c in self.capabilities):
            return None
        return self.recipes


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


def compose(base: str, name: str, paper: str, description: str, *capabilities: Capability,
            targets: Optional[TaskTargets] = None) -> Scenario:
    """The row ``base`` (of ``SCENARIOS`` or ``STEERING_SCENARIOS``) under ``name`` with
    ``capabilities`` added after its own, judged by ``targets`` (None: the base row's)."""
    row = next(s for s in SCENARIOS + STEERING_SCENARIOS if s.name == base)
    return replace(row, name=name, paper=paper, description=description,
                   capabilities=row.capabilities + capabilities, targets=row.targets if targets is None else targets)


STEERING_SCENARIOS: tuple[Scenario, ...] = (
    Scenario("wbc_omni", "beyond the paper (Sect. 6 future work)", "wbc", (), tracking="absmod",
             capabilities=(STEERING,), targets=STEERING_TARGETS,
             description="wbc, steerable: v_x -1.1..2.8 m/s, v_y +-0.5 m/s, yaw rate +-1 rad/s, resampled"),
    Scenario("legs_omni", "beyond the paper (Sect. 6 future work)", "legs", (), tracking="absmod",
             capabilities=(STEERING,), targets=STEERING_TARGETS,
             description="legs, steerable: v_x -1.1..2.8 m/s, v_y +-0.5 m/s, yaw rate +-1 rad/s, resampled"),
)
"""Omnidirectional tasks (Sect. 6): the paper's gait structure (2 Hz clock, foot cycle, symmetry)
with a drawn (v_x, v_y, yaw rate) command; v_x tracks with absmod as ``wbc_varying`` does (its
range reaches 10 km/h, Sect. 5.3), v_y and the yaw rate with exp(-2 e^2)."""


def _robust(name: str, targets: TaskTargets) -> Scenario:
    return compose(name, f"{name}_robust", "beyond the paper (Sect. 6 future work)",
                   f"{name} with domain randomization, noise, latency, pushes; sensor-only observation", ROBUST,
                   targets=targets)


ROBUST_SCENARIOS: tuple[Scenario, ...] = (
    _robust("wbc_varying", TaskTargets(GaitTargets(segment_tol=0.15, top_speed_tol=0.2, pelvis_rms_deg=2.5),
                                       robustness=RobustnessTargets(schedules=("wbc_varying_b", "wbc_varying_a")))),
    _robust("sym6", replace(SYM6_TARGETS, robustness=RobustnessTargets())),
)
"""Robust tasks (Sect. 6): the commands and reward of their nominal task, plus randomization of
friction, masses, pelvis COM, armature, damping, PD gains, torque limits, encoder offsets,
0-20 ms actuation latency, pelvis pushes and sensor noise (``envs/randomization.py``), a
policy that observes only what an IMU and the joint encoders measure ("sensor" observation), and
the yaw-free "heading" geometry with v_y / yaw-rate tracking toward zero (``ROBUST``)."""


TERRAIN_TARGETS = TerrainTargets((
    TerrainTest("slope_up_10deg", speeds_kmh=(4.0,), speed_tol=0.2, survival_up_to_kmh=4.0),
    TerrainTest("slope_down_10deg", speeds_kmh=(4.0,), speed_tol=0.2, survival_up_to_kmh=4.0),
    TerrainTest("steps_up_6cm", survival=0.95, survival_up_to_kmh=4.0),
    TerrainTest("steps_down_6cm", survival=0.95, survival_up_to_kmh=4.0),
    TerrainTest("rough_3cm", pelvis_rms_deg=3.0),
), geometry="boxes")
"""The blind terrain bar (issue 47), each test on schedule b (standing, 2, 4, 6 km/h for 5 s each):
10 deg slopes up and down survived through the 4 km/h segment, which tracks within 0.2 m/s; 6 cm
steps up and down survived through standing, 2 and 4 km/h by >= 95 % of worlds; +-3 cm rough ground
survived through all of b (6 km/h included) with pelvis roll and pitch < 3 deg RMS. Survival on
slopes and steps is judged at the end of the 4 km/h segment (``TerrainTest.survival_up_to_kmh``),
the speeds the issue names for them. Judged on ``boxes``: a riser is a vertical face, as on real stairs, and C MuJoCo
gives a sole sphere one contact per box, where on a heightfield it gives one per prism it reaches
(up to 6 at one point, so the support's stiffness depends on where a foot lands; docs/results.md,
"Terrain"). Rough ground is a heightfield on either ground."""

_WBC_TERRAIN = replace(ROBUST_SCENARIOS[0], name="wbc_terrain", terrain="training",
                       targets=replace(ROBUST_SCENARIOS[0].targets, terrain=TERRAIN_TARGETS),
                       description="wbc_varying_robust on the training terrain grid (slopes, stairs, rough ground) "
                                   "with the level curriculum; blind (sensor-only observation, no height scan)")
TERRAIN_SCENARIOS: tuple[Scenario, ...] = (
    _WBC_TERRAIN,
    replace(_WBC_TERRAIN, name="wbc_terrain_scan", capabilities=_WBC_TERRAIN.capabilities + (HEIGHT_SCAN,),
            description="wbc_terrain with the height scan around the feet in the observation (not blind)"),
)
"""Terrain tasks (Sect. 6, issue 47): a robust task on ``terrain.TERRAINS["training"]``: 10 levels
of slopes (0-10 deg), stairs (0-6 cm) and rough ground (+-0-3 cm) next to flat patches, one
row harder / easier per reset by the curriculum. ``wbc_terrain_scan``: the same with ``HEIGHT_SCAN``,
the one to measure the blind policy against."""


def _limits(name: str) -> Scenario:
    return compose(name, f"{name}_limits", "beyond the paper (issue: motor limits)",
                   f"{name} with the torque-limit and speed-scaled orientation terms, implicit damping at 2.5 ms",
                   LIMITS, IMPLICIT_DAMPING)


LIMITS_SCENARIOS: tuple[Scenario, ...] = (_limits("sym10"), _limits("wbc10"), _limits("wbc_varying"))
"""Tasks with the motor-limit levers: their nominal task plus ``LIMITS_REWARD``, trained with
``IMPLICIT_DAMPING`` so that a 2.5 ms policy holds at 1 ms."""

DEPLOY_TARGETS = TaskTargets(GaitTargets(segment_tol=0.15, pelvis_rms_deg=2.5, limit_step_fraction=0.01,
                                         schedules=("wbc_varying_a", "wbc_varying_b", "wbc_varying_c",
                                                    "wbc_varying_d")),
                             course=CourseTargets(), robustness=RobustnessTargets(schedules=("wbc_varying_b",)))
"""The deployment bar: schedules a-d within 0.15 m/s per segment, a motor at its limit in <= 1 % of
control steps, pelvis < 2.5 deg RMS; the steering course per axis within 0.15 m/s and 0.2 rad/s;
each test perturbation survived with segments within 0.2 m/s (on schedule b: standing, 2-6 km/h)."""

DEPLOY_SCENARIOS: tuple[Scenario, ...] = (
    compose("wbc_omni", "wbc_deploy", "beyond the paper (Sect. 6; issue: one policy to deploy)",
            "wbc, steerable (wbc_omni) + robust, sensor-only with the 3-axis command + motor-limit terms, "
            "implicit damping at 2.5 ms", ROBUST, LIMITS, IMPLICIT_DAMPING, targets=DEPLOY_TARGETS),
)
"""The policy to deploy: ``wbc_omni``'s command generator over its full ranges with standing, the
robust tasks' randomization, noise, latency and pushes with the "sensor_omni" observation (IMU,
encoders, previous actions, clock, (v_x, v_y, yaw rate) command), ``LIMITS_REWARD`` and the fast
recipe's 2.5 ms step with the damping integrated implicitly (``IMPLICIT_DAMPING``), 2.5x cheaper per
step than the 1 ms evaluation step (``MODEL_STEP``). It holds at 1 ms: four seeds trained on at 2.5 ms
``implicitfast`` from the committed policy (14.6-18.4 M steps, one H100, sweep ``wbc_deploy_seeds``)
survive every world of schedules a-d and of the three courses at 1 ms as at 2.5 ms, with tracking
errors at the two steps within 0.06 m/s of each other."""


def register_all() -> None:
    """Register every scenario of ``SCENARIOS``, ``STEERING_SCENARIOS``, ``ROBUST_SCENARIOS``,
    ``TERRAIN_SCENARIOS``, ``LIMITS_SCENARIOS`` and ``DEPLOY_SCENARIOS`` (idempotent)."""
    from warp_humanoid.envs.registry import register_task

    for s in (SCENARIOS + STEERING_SCENARIOS + ROBUST_SCENARIOS + TERRAIN_SCENARIOS + LIMITS_SCENARIOS
              + DEPLOY_SCENARIOS):
        register_task(s.name, s.env_config, f"{s.description} [{s.paper}]", agent=s.agent_factory, targets=s.targets,
                      overwrite=True)
