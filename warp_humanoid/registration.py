"""Registration of the built-in task table and its Gymnasium ids (called by ``import warp_humanoid``)."""

from __future__ import annotations


def register_builtin_tasks() -> tuple[str, ...]:
    """Register the tasks of the top-level ``tasks`` package and a Gymnasium id
    ``WarpHumanoid/<task>-v0`` for each; idempotent. Returns the Gymnasium ids."""
    import tasks

    if not hasattr(tasks, "register_all"):
        if getattr(getattr(tasks, "__spec__", None), "_initializing", False):
            return ()  # ``import tasks`` came first and is importing warp_humanoid: tasks/__init__ registers once loaded
        where = getattr(tasks, "__file__", None) or list(getattr(tasks, "__path__", []))
        raise ImportError(f"the module 'tasks' found at {where} is not warp_humanoid's task table (a folder named "
                          "'tasks' on sys.path shadows it); install the project with `pip install -e .`")
    tasks.register_all()
    from warp_humanoid.envs.gym_registration import register_gymnasium_envs

    return register_gymnasium_envs()
