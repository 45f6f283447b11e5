"""Public constructor of the environments: ``make_env(task, num_envs, device=None, **overrides)``."""

from __future__ import annotations

import re
from typing import Optional


def resolve_device(device: Optional[str]) -> str:
    """Warp device string: None -> "cuda:0" if a GPU is available, else "cpu"; "cuda" -> "cuda:0".
    Unknown strings, and CUDA without a GPU (for Warp or for torch, which must share it for
    zero-copy tensors), raise ValueError."""
    import warp as wp

    if device is None:
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if not isinstance(device, str):
        raise ValueError(f"device must be a string such as 'cpu' or 'cuda:0' (or None), got {device!r}")
    if device == "cpu":
        return device
    m = re.fullmatch(r"cuda(?::(\d+))?", device)
    if m is None:
        raise ValueError(f"unknown device {device!r}; use 'cpu', 'cuda' or 'cuda:N'")
    if not wp.is_cuda_available():
        raise ValueError(f"device {device!r} requested but Warp finds no CUDA GPU on this machine; use 'cpu'")
    index = int(m.group(1) or 0)
    count = wp.get_cuda_device_count()
    if index >= count:
        raise ValueError(f"device {device!r} requested but only {count} CUDA device(s) exist")
    import torch

    if not torch.cuda.is_available():
        raise ValueError(f"device {device!r}: Warp sees a GPU but this torch build has no CUDA support "
                         "(observations are zero-copy torch views of Warp arrays); install a CUDA torch or use 'cpu'")
    return f"cuda:{index}"


def make_env(task: str, num_envs: int, device: Optional[str] = None, **overrides):
    """Build the RSL-RL VecEnv of a registered task.

    ``task``: a name of ``warp_humanoid.envs.task_names()`` (e.g. "sym6", "sym6_noclock", "wbc6");
    ``num_envs``: number of parallel worlds (>= 1); ``device``: "cpu", "cuda", "cuda:N" or None
    (GPU if available); ``overrides``: EnvConfig fields to replace (e.g. ``clock=False``).
    """
    from warp_humanoid.envs.registry import make_task_config

    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
    if "num_envs" in overrides:
        raise ValueError("pass num_envs as the argument of make_env, not as an override")
    return build_env(make_task_config(task, num_envs=num_envs, **overrides), device)


def build_env(cfg, device: Optional[str] = None):
    """The RSL-RL VecEnv of a resolved :class:`~warp_humanoid.envs.config.EnvConfig` ``cfg`` on
    ``device`` (as ``make_env``)."""
    from warp_humanoid.envs.config import EnvConfig
    from warp_humanoid.envs.vec_env import HumanoidVecEnv

    if not isinstance(cfg, EnvConfig):
        raise TypeError(f"build_env needs an EnvConfig, got {type(cfg).__name__}")
    device = resolve_device(device)
    if cfg.parallel_compile:  # CUDA cold start: worker processes compile the env's modules first
        from warp_humanoid.envs.precompile import precompile_env_modules

        precompile_env_modules(cfg, device)
    return HumanoidVecEnv(cfg, device)


__all__ = ["make_env", "build_env", "resolve_device"]
