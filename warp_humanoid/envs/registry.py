"""Task registry: a task name maps to a declarative entry holding its environment config (a factory
of :class:`EnvConfig`) and its agent config (the training recipes ``--preset`` picks from).

The paper's scenarios live in the top-level ``tasks`` package; ``import warp_humanoid`` registers them::

    register_task("my_task", lambda: EnvConfig(...), "what it trains")
    cfg = make_task_config("sym6", num_envs=64, clock=False)
    recipe = task_recipe("sym6", "fast")   # agent preset + the env overrides it trains with
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Optional

from warp_humanoid.envs.config import EnvConfig
from warp_humanoid.envs.fields import replace_fields

if TYPE_CHECKING:
    from warp_humanoid.rl.presets import TrainingRecipe


def default_recipes() -> dict[str, "TrainingRecipe"]:
    """The shared training recipes (``warp_humanoid.rl.presets.RECIPES``: paper, fast, fast24)."""
    from warp_humanoid.rl.presets import RECIPES

    return RECIPES


@dataclass(frozen=True)
class TaskSpec:
    """One task: ``env`` builds its EnvConfig, ``agent`` returns its training recipes by preset name,
    ``targets`` is the bar its policies are judged by (``analysis.targets.TaskTargets``, held here
    as given: the environment layer does not read it; None: the default targets)."""

    name: str
    env: Callable[[], EnvConfig]
    description: str
    agent: Callable[[], dict[str, "TrainingRecipe"]] = default_recipes
    targets: Any = None

    @property
    def presets(self) -> tuple[str, ...]:
        """Names of the training recipes of this task (``--preset``)."""
        return tuple(self.agent())


_TASKS: dict[str, TaskSpec] = {}


def register_task(name: str, factory: Callable[[], EnvConfig], description: str, *,
                  agent: Optional[Callable[[], dict[str, "TrainingRecipe"]]] = None,
                  targets: Any = None, overwrite: bool = False) -> None:
    """Register ``factory`` (no arguments, returns a fresh EnvConfig) under ``name``, with the
    training recipes ``agent()`` returns (default: ``default_recipes``) and the task's ``targets``.
    Re-registering a name raises unless ``overwrite=True``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"task name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise TypeError(f"factory of task {name!r} must be callable, got {type(factory).__name__}")
    if agent is not None and not callable(agent):
        raise TypeError(f"agent of task {name!r} must be callable, got {type(agent).__name__}")
    if name in _TASKS and not overwrite:
        raise ValueError(f"task {name!r} is already registered (pass overwrite=True to replace it)")
    _TASKS[name] = TaskSpec(name, factory, str(description), agent or default_recipes, targets)


def task_names() -> tuple[str, ...]:
    """Registered task names, sorted."""
    return tuple(sorted(_TASKS))


def task_spec(name: str) -> TaskSpec:
    if name not in _TASKS:
        raise ValueError(f"unknown task {name!r}; known tasks: {', '.join(task_names())}")
    return _TASKS[name]


def task_recipe(name: str, preset: str) -> "TrainingRecipe":
    """A fresh copy of the training recipe ``preset`` of task ``name`` (agent preset + env overrides)."""
    import copy

    recipes = task_spec(name).agent()
    if preset not in recipes:
        raise ValueError(f"unknown preset {preset!r} for task {name!r}; allowed: {', '.join(recipes)}")
    return copy.deepcopy(recipes[preset])


def make_task_config(name: str, **overrides) -> EnvConfig:
    """A fresh EnvConfig of task ``name`` with fields replaced by ``overrides`` (a dotted name, passed
    as ``**{"commands.vx_range": ...}``, sets a nested field; ``fields.replace_fields``), validated
    again by ``EnvConfig.__post_init__``."""
    cfg = task_spec(name).env()
    if not isinstance(cfg, EnvConfig):
        raise TypeError(f"factory of task {name!r} returned {type(cfg).__name__}, not EnvConfig")
    return replace_fields(cfg, overrides, "EnvConfig") if overrides else cfg


def schedule_overrides(task: str | None) -> dict:
    """EnvConfig overrides that replace a task's command schedule(s) by the single schedule of
    ``task`` (None: no override) — e.g. to measure the ``wbc_varying`` policy on one profile, or a
    steering policy on the paper's schedules (its command generator is switched off, else it would
    override the schedule)."""
    if task is None:
        return {}
    return {"command_schedule": make_task_config(task).command_schedule, "alt_command_schedules": (),
            "commands": None}


def schedule_tasks(task: str) -> tuple[str, ...]:
    """The one-schedule tasks whose command schedule is one of the several that ``task`` draws
    from per episode (``wbc_varying`` -> ``wbc_varying_a``..``d``); empty for a one-schedule task.
    A policy of ``task`` is measured on each of them (``schedule_overrides``)."""
    scheds = make_task_config(task).command_schedules
    if len(scheds) == 1:
        return ()
    return tuple(n for n in task_names()
                 if len(cfg := make_task_config(n).command_schedules) == 1 and cfg[0] in scheds)


__all__ = ["schedule_overrides", "schedule_tasks", "TaskSpec", "register_task", "task_names", "task_spec",
           "task_recipe", "make_task_config", "default_recipes"]
