"""Reward configuration (Table 2 weights, gait clock parameters) and per-step inputs.

All quantities are SI (m, s, rad, N, N m). Frames follow Sect. 2.1 of the paper: world x forward,
y to the robot's left, z up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

TERM_NAMES: tuple[str, ...] = (
    "velocity_tracking", "power", "alive", "lateral", "vertical", "orientation",
    "foot_cycle", "symmetry", "wbc", "action_rate", "action_smoothness",
)
"""Column order of ``RewardComputer.terms`` (Table 2 row order)."""

TRACKING_FUNCTIONS: tuple[str, ...] = ("exp2", "exp05", "min", "absmod")
"""Velocity tracking functions of Sect. 3.4.1 / 5.3, in kernel-code order (index = code)."""


@dataclass
class RewardConfig:
    """Weights w_k and parameters of the reward r = sum_k w_k r_k (Sect. 3.4, Table 2).

    Weights are applied inside the kernel, so ``RewardComputer.terms`` holds w_k r_k.
    Decisions the paper leaves open are marked *choice*.
    """

    # --- Table 2 weights ---
    w_velocity_tracking: float = 0.25
    w_power: float = -0.00002
    w_alive: float = 0.2
    w_lateral: float = -1.0
    w_vertical: float = -5.0
    w_orientation: float = -0.07
    w_foot_cycle: float = -0.07
    w_symmetry: float = -0.05
    w_wbc: float = -0.5
    w_action_rate: float = -0.004
    w_action_smoothness: float = -0.004
    # --- beyond Table 2 ---
    w_termination: float = 0.0
    """Reward of the step on which an episode fails (any Sect. 3.5 termination; not a time-out,
    not a non-finite reset). Not in the paper (0 = Table 2 as published). Applied by the
    environment, which knows the terminations; exposed as ``env.reward_terms["termination"]``."""
    w_leg_overlap: float = 0.0
    """Reward of each control step on which a left leg box overlaps a right one (the OBB test of
    Sect. 2.4; the paper observed no collisions and has no such term, so 0 = Table 2). Applied by
    the environment, which runs the test; exposed as ``env.reward_terms["leg_overlap"]``."""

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

    wbc_ramp_periods: float = 3.0
    """Eq. (12): the shoulder reference amplitude ramps in over min(t / (3T), 1)."""

    input_clip: float = 1.0e6
    """*choice*: every input is clamped to [-input_clip, input_clip] before use. No physical
    quantity of this robot reaches 1e6 in SI units, so normal rewards are unchanged, and float32
    intermediates stay < ~1e14, so any finite input gives finite rewards (rsl-rl aborts on NaN)."""

    def __post_init__(self) -> None:
        if self.tracking not in TRACKING_FUNCTIONS:
            raise ValueError(f"unknown tracking function {self.tracking!r}; allowed: "
                             + ", ".join(repr(s) for s in TRACKING_FUNCTIONS))
        for name in ("period", "control_dt", "ratio_min_command", "input_clip"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"RewardConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if not 0.0 < self.ramp_width <= 0.5:
            raise ValueError(f"RewardConfig.ramp_width is a fraction of the period in (0, 0.5], "
                             f"got {self.ramp_width!r}")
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

    def weights(self) -> tuple[float, ...]:
        """Weights in TERM_NAMES order."""
        return tuple(float(getattr(self, f"w_{n}")) for n in TERM_NAMES)
