"""The reward terms, each declared once: name, default weight, paper reference, unit, meaning.

The total reward of a control step is r = sum_k w_k r_k (Sect. 3.4). Everything else derives
from ``REWARD_TERMS``: the ``w_<name>`` fields of ``RewardConfig``, the slots of the fused reward
kernel and of the environment-step kernel, the keys of ``env.reward_terms`` and the
``Episode_Reward/<name>`` log names. Adding a term means one ``RewardTerm`` here plus the code
that computes its unweighted value r_k in the kernel named by ``applied_in``.

Light: imports neither Warp nor torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

REWARD_KERNEL = "reward_kernel"
"""``applied_in`` of a term computed by ``rewards.kernels.reward_kernel`` (column of ``RewardComputer.terms``)."""
ENV_STEP = "env_step"
"""``applied_in`` of a term that the environment applies in ``step_kernels.episode_stats_kernel``,
because only the environment knows its condition (terminations, the leg-box test)."""

AppliedIn = Literal["reward_kernel", "env_step"]


@dataclass(frozen=True)
class RewardTerm:
    """One term w_k r_k of the reward.

    ``weight`` is the default w_k (the ``w_<name>`` field of ``RewardConfig``); ``unit`` is the
    unit of the UNWEIGHTED r_k in SI ("1": dimensionless); ``applied_in`` is ``REWARD_KERNEL``
    or ``ENV_STEP``.
    """

    name: str
    weight: float
    paper: str
    unit: str
    description: str
    applied_in: AppliedIn = REWARD_KERNEL
    optional: bool = False
    """Beyond the paper and off (weight 0) by default: computed always, logged
    (``Episode_Reward/<name>``) only by tasks that weight it, so the paper's tasks log Table 2."""

    @property
    def field_name(self) -> str:
        """Name of the weight field in ``RewardConfig`` and in ``config.json``."""
        return f"w_{self.name}"


REWARD_TERMS: tuple[RewardTerm, ...] = (
    RewardTerm("velocity_tracking", 0.25, "Table 2, Sect. 3.4.1", "1",
               "pelvis forward velocity tracking exp(-2 e^2), e = v_x - v_cmd, or the alternative of "
               "RewardConfig.tracking (Sect. 3.4.1, 5.3)"),
    RewardTerm("power", -0.00002, "Table 2, Sect. 3.4.1", "W",
               "power consumption sum_i |tau_i thetadot_i| over all motors"),
    RewardTerm("alive", 0.2, "Table 2, Sect. 3.4.1", "s",
               "alive bonus T_s (the control period RewardConfig.control_dt)"),
    RewardTerm("lateral", -1.0, "Table 2, Sect. 3.4.1", "m^2",
               "pelvis lateral displacement y^2"),
    RewardTerm("vertical", -5.0, "Table 2, Sect. 3.4.1", "m^2",
               "pelvis height change dz^2"),
    RewardTerm("orientation", -0.07, "Table 2, Sect. 3.4.1", "rad",
               "pelvis orientation deviation |alpha| + |beta| + |gamma| (Cardan X1Y2Z3 angles)"),
    RewardTerm("foot_cycle", -0.07, "Table 2, Sect. 3.4.2, Eqs. (10)-(11), Fig. 8", "m/s (stance), 1 (swing)",
               "foot periodic cycle: sum over feet of w_stance ||v_foot|| + w_swing (|f_N/G| "
               "+ 40 (z_apex - z_foot)^2 below 6 km/h)"),
    RewardTerm("symmetry", -0.05, "Table 2, Sect. 3.4.3, Algorithm 1", "1",
               "gait symmetry sum over leg pairs of 2 - exp(-20 dmu^2) - exp(-20 dsigma^2), zero for "
               "the first 3 periods"),
    RewardTerm("wbc", -0.5, "Table 2, Sect. 3.4.4, Eq. (12)", "rad^2",
               "whole-body coordination: squared shoulder pitch errors to the Eq. (12) references "
               "(zero unless the wbc variant)"),
    RewardTerm("action_rate", -0.004, "Table 2, Sect. 3.4.5", "1",
               "action rate ||a_t - a_{t-1}||^2 over all normalized actions"),
    RewardTerm("action_smoothness", -0.004, "Table 2, Sect. 3.4.5", "1",
               "action smoothness ||a_t - 2 a_{t-1} + a_{t-2}||^2 over all normalized actions"),
    RewardTerm("vy_tracking", 0.0, "not in the paper; Sect. 6 omnidirectional walking", "1",
               "lateral velocity tracking exp(-2 e^2), e = v_y - v_y^cmd [m/s] in the heading frame "
               "(Table 2's function on the y axis; zero commands make the ratio functions undefined)",
               optional=True),
    RewardTerm("yaw_rate_tracking", 0.0, "not in the paper; Sect. 6 omnidirectional walking", "1",
               "yaw-rate tracking exp(-2 e^2), e = omega_z - omega_z^cmd [rad/s] about world z",
               optional=True),
    RewardTerm("torque_limit", 0.0, "beyond the paper, issue: motor limits (Sect. 5.3 torques within limits)", "1",
               "torque near the motor limit: sum_i max(0, |tau_pd,i| / tau_max,i - f)^2 over all motors, "
               "tau_pd = kp (target - q) - kd qd the unclamped PD torque of Eq. (8) at its largest over "
               "the control step's physics substeps (envs/substep_recorder.py), tau_max the "
               "forcerange bound of its sign, f = RewardConfig.torque_limit_fraction",
               optional=True),
    RewardTerm("stance_liftoff", 0.0, "beyond the paper, issue: motor limits (Fig. 8 stance without contact)", "1",
               "lift-off inside stance: number of feet with no sole contact force (f_N = 0) while the "
               "Fig. 8 stance weight is >= RewardConfig.liftoff_min_stance_weight (1: outside the ramps)",
               optional=True),
    RewardTerm("orientation_speed", 0.0, "beyond the paper, issue: motor limits (orientation at speed)", "rad m/s",
               "speed-scaled orientation deviation |v_cmd| (|alpha| + |beta| + |gamma|): with it the "
               "orientation weight is w_orientation + w_orientation_speed |v_cmd|",
               optional=True),
    RewardTerm("termination", 0.0, "not in the paper; Sect. 3.5 terminations", "1",
               "1 on the step on which an episode fails (any Sect. 3.5 termination; not a time-out, "
               "not a non-finite reset); 0 weight = Table 2 as published", ENV_STEP),
    RewardTerm("leg_overlap", 0.0, "not in the paper; Sect. 2.4 box test", "1",
               "1 on each control step on which a left leg box overlaps a right one (the paper "
               "observed no collisions); 0 weight = Table 2 as published", ENV_STEP),
)
"""All reward terms: Table 2 in row order, then the environment-applied terms."""

TERM_NAMES: tuple[str, ...] = tuple(t.name for t in REWARD_TERMS if t.applied_in == REWARD_KERNEL)
"""Terms of the fused reward kernel: the column order of ``RewardComputer.terms``."""
STEP_TERM_NAMES: tuple[str, ...] = tuple(t.name for t in REWARD_TERMS if t.applied_in == ENV_STEP)
"""Terms applied by the environment step, in ``episode_stats_kernel``'s slot order."""


def logged_terms(weight_of) -> tuple[str, ...]:
    """Names of the terms a task logs: all but the ``optional`` ones of zero weight
    (``weight_of(name)`` -> w_k)."""
    return tuple(t.name for t in REWARD_TERMS if not t.optional or weight_of(t.name) != 0.0)


def _check_declaration() -> None:
    names = [t.name for t in REWARD_TERMS]
    if len(set(names)) != len(names):
        raise ValueError(f"reward term names must be unique, got {names}")
    bad = [t.name for t in REWARD_TERMS if t.applied_in not in (REWARD_KERNEL, ENV_STEP)]
    if bad:
        raise ValueError(f"reward terms {bad} have an unknown applied_in; allowed: {REWARD_KERNEL!r}, {ENV_STEP!r}")
    if names != [*TERM_NAMES, *STEP_TERM_NAMES]:
        raise ValueError("reward terms of the reward kernel must come before those of the environment step")


_check_declaration()

__all__ = ["ENV_STEP", "REWARD_KERNEL", "REWARD_TERMS", "RewardTerm", "STEP_TERM_NAMES", "TERM_NAMES", "logged_terms"]
