"""Reward function of Table 2 (Sect. 3.4) as Warp kernels.

Light (no Warp): the term declaration ``REWARD_TERMS`` (``RewardTerm``; ``TERM_NAMES`` of the
reward kernel, ``STEP_TERM_NAMES`` of the environment step), ``RewardConfig`` whose ``w_<name>``
fields derive from it, ``TRACKING_FUNCTIONS``. On first use (Warp):
``RewardComputer``, ``RewardInputs`` and ``ServoInputs`` (fused per-world kernel + Algorithm 1 state), and the
evaluation helpers ``foot_cycle_weights`` (Fig. 8), ``shoulder_reference`` (Eq. 12) and
``velocity_tracking_values`` (Fig. 15a).
"""

from warp_humanoid.envs.rewards.config import TRACKING_FUNCTIONS, RewardConfig
from warp_humanoid.envs.rewards.terms import REWARD_TERMS, STEP_TERM_NAMES, TERM_NAMES, RewardTerm

_LAZY = {"RewardComputer": "computer", "RewardInputs": "computer", "ServoInputs": "computer",
         "foot_cycle_weights": "helpers",
         "shoulder_reference": "helpers", "velocity_tracking_values": "helpers"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["REWARD_TERMS", "RewardConfig", "RewardTerm", "STEP_TERM_NAMES", "TERM_NAMES", "TRACKING_FUNCTIONS", *_LAZY]
