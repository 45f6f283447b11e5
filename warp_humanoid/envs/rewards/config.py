"""Reward configuration (Table 2 weights, gait clock parameters) and per-step inputs.

All quantities are SI (m, s, rad, N, N m). Frames follow Sect. 2.1 of the paper: world x forward,
y to the robot's left, z up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, make_dataclass

from warp_humanoid.envs.rewards.terms import REWARD_TERMS, TERM_NAMES, RewardTerm

TRACKING_FUNCTIONS: tuple[str, ...] = ("exp2", "exp05", "min", "absmod")
"""Velocity tracking functions of Sect. 3.4.1 / 5.3, in kernel-code order (index = code)."""


def _weight_field(term: RewardTerm):
    doc = f"{term.description} [unweighted r_k in {term.unit}; {term.paper}]"
    return term.field_name, float, field(default=term.weight, metadata={"term": term, "doc": doc})


RewardWeights = make_dataclass("RewardWeights", [_weight_field(t) for t in REWARD_TERMS],
                               namespace={"__module__": __name__})
RewardWeights.__doc__ = """Weights w_k of the reward r = sum_k w_k r_k: one float field ``w_<name>`` per entry of
``terms.REWARD_TERMS``, defaulting to its weight. Each field's metadata holds its ``RewardTerm``
(``"term"``) and a one-line description (``"doc"``)."""


@dataclass
class RewardConfig(RewardWeights):
    """Weights w_k and parameters of the reward r = sum_k w_k r_k (Sect. 3.4, Table 2).

    The ``w_<name>`` weight fields come from ``terms.REWARD_TERMS`` (see :meth:`term`); the
    Table 2 weights are applied inside the reward kernel, so ``RewardComputer.terms`` holds
    w_k r_k; ``w_termination`` and ``w_leg_overlap`` (0: Table 2 as published) are applied by the
    environment. Decisions the paper leaves open are marked *choice*.
    """

    tracking: str = "exp2"
    """Velocity tracking function: "exp2" exp(-2e^2) (Table 2), "exp05" exp(-0.5e^2),
    "min" min(v_x/v_cmd, 1), "absmod" 1 - |v_x/v_cmd - 1| (Sect. 3.4.1), e = v_x - v_cmd."""
    ratio_min_command: float = 0.1
    """*choice* [m/s]: for |v_cmd| < this the ratio functions ("min", "absmod") are undefined
    or explosive (stepping in place, v_cmd = 0); they fall back to exp(-2e^2), which is bounded
    in (0, 1] and, like the ratios, equals 1 at perfect tracking."""

    period: float = 0.5
    """Gait period T [s] (2 Hz, Sect. 3.4.2)."""
    control_dt: float = 0.025
    """Sampling time T_s [s]; the alive bonus value r_alive = T_s (Sect. 3.4.1)."""

    ramp_width: float = 0.1
    """*choice*: width of each linear stance<->swing transition of Fig. 8, as a FRACTION OF THE
    PERIOD (0.1 -> 0.05 s = 2 control steps), centred on the switch instants; in (0, 0.5]
    (0.5 turns the weights into a triangle wave). The swing share (w_swing > 0.5) stays 50 %."""
    apex_height: float = 0.1
    """*choice* z_apex [m]: desired sole height in swing for the height penalty
    40 (z_apex - z_foot)^2 (Sect. 3.4.2); the paper gives no value."""
    apex_gain: float = 40.0
    """Coefficient of the swing height penalty (40 in the paper; 0 disables it)."""
    apex_speed_threshold: float = 6.0 / 3.6
    """Height penalty active only while |v_cmd| < this [m/s] (6 km/h, Sect. 3.4.2)."""

    symmetry_activation_periods: int = 3
    """Gait symmetry statistics are zero while the sample counter c < this * n (Algorithm 1)."""
    symmetry_gain: float = 20.0
    """Coefficient inside 1 - exp(-20 d^2) of the gait symmetry penalty (Table 2)."""
    symmetry_max_vy: float = 0.1
    """*choice* [m/s]: the gait symmetry penalty applies only while |v_y^cmd| <= this: a side-step
    is asymmetric by nature (the paper's commands have v_y^cmd = 0, so it always applies there)."""
    symmetry_max_yaw_rate: float = 0.1
    """*choice* [rad/s]: likewise for |yaw rate command| (the inner and outer legs of a turn differ)."""

    wbc_ramp_periods: float = 3.0
    """Eq. (12): the shoulder reference amplitude ramps in over min(t / (3T), 1)."""

    torque_limit_fraction: float = 0.9
    """*choice* f in (0, 1]: the ``torque_limit`` term penalises the unclamped PD torque beyond
    this fraction of the motor's torque limit (1: only the part that the clamp removes)."""
    liftoff_min_stance_weight: float = 1.0
    """*choice* in (0, 1]: the ``stance_liftoff`` term counts a foot without contact only while
    its Fig. 8 stance weight is >= this (1: full stance, outside the stance<->swing ramps, so the
    aerial phase around the switches is not penalised)."""

    input_clip: float = 1.0e6
    """*choice*: every input is clamped to [-input_clip, input_clip] before use. No physical
    quantity of this robot reaches 1e6 in SI units, so normal rewards are unchanged, and float32
    intermediates stay < ~1e14, so any finite input gives finite rewards (rsl-rl aborts on NaN)."""

    def __post_init__(self) -> None:
        if self.tracking not in TRACKING_FUNCTIONS:
            raise ValueError(f"unknown tracking function {self.tracking!r}; allowed: "
                             + ", ".join(repr(s) for s in TRACKING_FUNCTIONS))
        for name in ("period", "control_dt", "ratio_min_command", "input_clip", "symmetry_max_vy",
                     "symmetry_max_yaw_rate"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"RewardConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if not 0.0 < self.ramp_width <= 0.5:
            raise ValueError(f"RewardConfig.ramp_width is a fraction of the period in (0, 0.5], "
                             f"got {self.ramp_width!r}")
        for name in ("torque_limit_fraction", "liftoff_min_stance_weight"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"RewardConfig.{name} must be in (0, 1], got {getattr(self, name)!r}")
        if self.symmetry_activation_periods < 0 or self.wbc_ramp_periods < 0:
            raise ValueError("activation/ramp periods must be >= 0")
        if self.window_size < 1:
            raise ValueError(f"period/control_dt = {self.period / self.control_dt} gives an "
                             "empty symmetry window")
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"RewardConfig.{f.name} must be finite, got {v!r}")

    @property
    def window_size(self) -> int:
        """n = round(T / T_s) samples per gait period (Algorithm 1, line 1); 20 by default."""
        return int(round(self.period / self.control_dt))

    @property
    def tracking_code(self) -> int:
        return TRACKING_FUNCTIONS.index(self.tracking)

    @staticmethod
    def term(name: str) -> RewardTerm:
        """The declaration of reward term ``name`` (weight default, paper reference, unit, meaning)."""
        for t in REWARD_TERMS:
            if t.name == name:
                return t
        raise ValueError(f"unknown reward term {name!r}; known: {', '.join(t.name for t in REWARD_TERMS)}")

    def weight(self, name: str) -> float:
        """w_k of reward term ``name``."""
        return float(getattr(self, self.term(name).field_name))

    def weights(self, names: tuple[str, ...] = TERM_NAMES) -> tuple[float, ...]:
        """Weights of the terms ``names``, by default the reward kernel's (TERM_NAMES order)."""
        return tuple(self.weight(n) for n in names)
