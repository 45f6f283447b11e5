"""Reward function of Table 2 (Sect. 3.4) as Warp kernels.

Public API: ``RewardConfig``, ``RewardInputs``, ``TERM_NAMES``, ``TRACKING_FUNCTIONS``,
``RewardComputer`` (fused per-world kernel + Algorithm 1 state), and the evaluation helpers
``foot_cycle_weights`` (Fig. 8), ``shoulder_reference`` (Eq. 12) and ``velocity_tracking_values``
(Fig. 15a).
"""

from .computer import RewardComputer
from .config import TERM_NAMES, TRACKING_FUNCTIONS, RewardConfig, RewardInputs
from .helpers import foot_cycle_weights, shoulder_reference, velocity_tracking_values

__all__ = ["RewardComputer", "RewardConfig", "RewardInputs", "TERM_NAMES", "TRACKING_FUNCTIONS",
           "foot_cycle_weights", "shoulder_reference", "velocity_tracking_values"]
