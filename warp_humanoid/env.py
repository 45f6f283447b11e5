"""Compatibility shim: the environment lives in :mod:`warp_humanoid.envs` (one module per job)."""

from .envs import EnvConfig, HumanoidVecEnv, register_task, task_names  # noqa: F401
from .make import make_env  # noqa: F401
