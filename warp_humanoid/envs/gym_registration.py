"""Gymnasium ids of the registered tasks, ``WarpHumanoid/<task>-v0`` (imports no Warp or torch)."""

from __future__ import annotations

import gymnasium

NAMESPACE = "WarpHumanoid"
VERSION = 0
MAX_SEED = 2**31 - 1
"""The Warp RNG key is an int32."""


def gym_id(task: str) -> str:
    return f"{NAMESPACE}/{task}-v{VERSION}"


def register_gymnasium_envs() -> tuple[str, ...]:
    """Register ``WarpHumanoid/<task>-v0`` for every task of the registry (idempotent: ids that
    exist are kept). Call it again after ``register_task`` to expose new tasks. Cheap: the
    environment classes are imported by ``gymnasium.make`` only. ``max_episode_steps`` is the
    task's episode limit in control steps."""
    from warp_humanoid.envs.registry import task_names

    ids = []
    for task in task_names():
        env_id = gym_id(task)
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="warp_humanoid.envs.gym_env:WarpHumanoidEnv",
                               vector_entry_point="warp_humanoid.envs.gym_env:WarpHumanoidVectorEnv",
                               kwargs={"task": task}, nondeterministic=False,
                               max_episode_steps=task_episode_steps(task))
        ids.append(env_id)
    return tuple(ids)


def task_episode_steps(task: str) -> int:
    """A task's episode limit in control steps, from its configuration alone (no env build)."""
    from warp_humanoid.envs.registry import make_task_config

    cfg = make_task_config(task)
    return cfg.max_episode_length(cfg.reward.control_dt / cfg.decimation)
