"""The locomotion environment: config, task registry, simulation core, kernels and the RSL-RL VecEnv.

The configuration and the registry import without Warp; the simulation names load on first use.
"""

from warp_humanoid.envs.config import EnvConfig, timestep_overrides
from warp_humanoid.envs.registry import TaskSpec, make_task_config, register_task, task_names, task_spec

_LAZY = {"CAUSES": "terminations", "critic_layout": "observation_layout", "policy_layout": "observation_layout",
         "Simulation": "sim", "SimulationOverflowError": "sim", "HumanoidVecEnv": "vec_env", "make_env": "make"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["EnvConfig", "timestep_overrides", "TaskSpec", "make_task_config", "register_task", "task_names",
           "task_spec", *_LAZY]
