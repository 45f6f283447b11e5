"""Reading RSL-RL checkpoints (``model_*.pt``) and checking that one fits a task."""

from __future__ import annotations

import os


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


__all__ = ["read_checkpoint", "checkpoint_dims", "check_checkpoint_matches"]
