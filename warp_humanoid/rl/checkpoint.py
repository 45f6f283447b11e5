"""Reading RSL-RL checkpoints (``model_*.pt``) and checking that one fits a task."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional


def read_checkpoint(path: str) -> dict:
    """Load an RSL-RL checkpoint with a clear error for a missing, corrupt or foreign file."""
    import torch

    if not os.path.isfile(path):
        raise FileNotFoundError(f"checkpoint {path!r} does not exist")
    try:
        ckpt = torch.load(path, weights_only=False, map_location="cpu")
    except Exception as e:  # torch raises several types for truncated / non-torch files
        raise ValueError(f"checkpoint {path!r} could not be read ({type(e).__name__}: {e}); is it a complete "
                         "model_*.pt written by scripts/train.py?") from e
    if not isinstance(ckpt, dict) or "actor_state_dict" not in ckpt:
        raise ValueError(f"checkpoint {path!r} is not an RSL-RL checkpoint (no 'actor_state_dict')")
    return ckpt


def checkpoint_dims(ckpt: dict) -> tuple[int, int]:
    """(observation size, action size) of the actor stored in a checkpoint."""
    sd = ckpt["actor_state_dict"]
    weights = [k for k in sd if k.endswith("weight") and sd[k].ndim == 2]
    return int(sd[weights[0]].shape[1]), int(sd[weights[-1]].shape[0])


def check_checkpoint_matches(ckpt: dict, path: str, num_obs: int, num_actions: int, task: str) -> None:
    """Refuse a checkpoint whose actor sizes differ from the task's (ValueError naming both)."""
    obs, act = checkpoint_dims(ckpt)
    if (obs, act) != (num_obs, num_actions):
        raise ValueError(f"checkpoint {path!r} was trained with {obs} observations and {act} actions, but task "
                         f"{task!r} has {num_obs} and {num_actions}: it belongs to another task")


RUN_CONFIG = "config.json"
"""The resolved run configuration ``train`` writes next to its checkpoints (``cli/run_config.py``)."""


def _run_env_cfg(checkpoint: str | os.PathLike) -> Optional[dict]:
    """``env_cfg`` of the ``config.json`` next to ``checkpoint``; None without that file."""
    path = Path(checkpoint).parent / RUN_CONFIG
    if not path.is_file():
        return None
    try:
        env_cfg = json.loads(path.read_text())["env_cfg"]
    except (ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{str(path)!r} is not a run configuration of train ({type(e).__name__}: {e})") from None
    if not isinstance(env_cfg, dict):
        raise ValueError(f"{str(path)!r} is not a run configuration of train (env_cfg is not an object)")
    return env_cfg


def run_physics_dt(checkpoint: str | os.PathLike) -> Optional[float]:
    """The physics step [s] the run that wrote ``checkpoint`` trained at: its ``config.json``'s
    ``env_cfg.timestep``, or the model's step (``robot_spec.timestep``, 1 ms) where that is None;
    None without a ``config.json`` next to the checkpoint (a copied file: the step is unknown).
    A warm-started or resumed run names the step of its own stage (e.g. a 1 ms fine-tune)."""
    env_cfg = _run_env_cfg(checkpoint)
    if env_cfg is None:
        return None
    if env_cfg.get("timestep") is not None:
        return float(env_cfg["timestep"])
    from warp_humanoid.robot.spec import default_spec

    return float(default_spec().timestep)


def run_integrator(checkpoint: str | os.PathLike) -> Optional[str]:
    """The physics integrator (``envs/integrator.py``) the run that wrote ``checkpoint`` trained
    with: its ``config.json``'s ``env_cfg.integrator``, "euler" for a run configuration written
    before the field existed (those runs stepped the model's Euler); None without a ``config.json``."""
    env_cfg = _run_env_cfg(checkpoint)
    if env_cfg is None:
        return None
    from warp_humanoid.envs.integrator import DEFAULT_INTEGRATOR

    return str(env_cfg.get("integrator", DEFAULT_INTEGRATOR))


def run_trained_config(checkpoint: str | os.PathLike, task: str):
    """The EnvConfig that the run that wrote ``checkpoint`` trained ``task`` with: the task's
    configuration with the run's ``env_overrides`` from its ``config.json`` (the recipe's and the
    command line's: e.g. a wider ``commands.vx_range``); None without that file or for a run
    configuration that records no overrides (ValueError for one that is not ``train``'s)."""
    path = Path(checkpoint).parent / RUN_CONFIG
    if not path.is_file():
        return None
    try:
        overrides = json.loads(path.read_text()).get("env_overrides")
    except (ValueError, AttributeError) as e:
        raise ValueError(f"{str(path)!r} is not a run configuration of train ({type(e).__name__}: {e})") from None
    if overrides is None:
        return None
    from warp_humanoid.envs.config import EnvOverrides
    from warp_humanoid.envs.registry import make_task_config

    try:
        return EnvOverrides(**overrides).apply(make_task_config(task))
    except (TypeError, ValueError) as e:
        raise ValueError(f"{str(path)!r}: its env_overrides do not apply to task {task!r} ({e})") from None


TRAINED_WITH = {"training_physics_dt": run_physics_dt, "training_integrator": run_integrator}
"""The exported ONNX metadata key (``deploy/export.py``) of what a run trained with -> the reader of
the same fact from the run ``config.json`` next to a checkpoint."""


__all__ = ["read_checkpoint", "checkpoint_dims", "check_checkpoint_matches", "RUN_CONFIG", "run_physics_dt",
           "run_integrator", "run_trained_config", "TRAINED_WITH"]
