"""The locomotion environment: config, task registry, simulation core, kernels and the RSL-RL VecEnv."""

from .config import EnvConfig, timestep_overrides
from .registry import TaskSpec, make_task_config, register_task, task_names, task_spec
from .observations import CAUSES, critic_layout, policy_layout
from .sim import Simulation, SimulationOverflowError
from .vec_env import HumanoidVecEnv

__all__ = ["EnvConfig", "timestep_overrides", "TaskSpec", "make_task_config", "register_task", "task_names", "task_spec", "CAUSES",
           "critic_layout", "policy_layout", "Simulation", "SimulationOverflowError", "HumanoidVecEnv"]
