"""The resolved configuration of one training run (what ``train`` writes to ``config.json``).

``resolve_run_config`` turns the parsed command line into the task's EnvConfig with every override
applied, the agent preset with ``--ppo`` applied and its PPO update class chosen for the device,
and the RSL-RL train config, all before the (slow) environment build, so bad input fails early.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from typing import Any, Optional

from warp_humanoid.cli.overrides import apply_overrides, parse_overrides
from warp_humanoid.envs.config import EnvConfig, EnvOverrides, timestep_overrides
from warp_humanoid.envs.fields import replace_fields
from warp_humanoid.envs.registry import make_task_config, task_recipe
from warp_humanoid.rl.presets import PPOPreset
from warp_humanoid.rl.runner import resolve_ppo_update, train_config

ENV_FIELDS_SET_ELSEWHERE = {
    "num_envs": "set it with --num-envs", "seed": "set it with --seed",
    "reward": "set reward fields with --reward KEY=VALUE",
}
"""EnvConfig fields that ``--env`` refuses because a flag of their own sets them."""


@dataclass
class RunConfig:
    """Everything a training run is built from; ``to_dict`` is its ``config.json``."""

    task: str
    device: str
    seed: int
    """The ``--seed`` given; rank r of a data-parallel job seeds its environment and torch with seed + r."""
    rank_seed: int
    num_envs: int
    """Worlds of this process (per rank)."""
    iterations: int
    world_size: int
    preset_name: str
    preset: PPOPreset
    """The agent preset after ``--ppo``, with ``ppo_update`` resolved for ``device``."""
    env_overrides: EnvOverrides
    """The recipe's environment overrides followed by the command line's."""
    env_cfg: EnvConfig
    train_cfg: dict
    resume: Optional[str] = None
    init_from: Optional[str] = None

    def to_dict(self) -> dict[str, Any]:
        return {"task": self.task, "device": self.device, "seed": self.seed, "num_envs": self.num_envs,
                "iterations": self.iterations, "world_size": self.world_size, "preset_name": self.preset_name,
                "preset": dataclasses.asdict(self.preset), "env_overrides": self.env_overrides.to_dict(),
                "train_cfg": self.train_cfg, "env_cfg": self.env_cfg.to_dict(),
                "resume": self.resume, "init_from": self.init_from}


def default_preset(device: str) -> str:
    """``fast`` on a CUDA device, ``paper`` on the CPU."""
    return "fast" if device.startswith("cuda") else "paper"


def resolve_agent(base: PPOPreset, items: list[str], device: str, multi_gpu: bool) -> PPOPreset:
    """``base`` with ``--ppo`` items applied and ``ppo_update`` resolved (``auto`` -> a class name;
    ``cuda_graph`` where it cannot run is refused)."""
    preset = apply_overrides(base, items, "--ppo", "ppo")
    try:
        return dataclasses.replace(preset, ppo_update=resolve_ppo_update(preset.ppo_update, device, multi_gpu))
    except ValueError as e:
        raise ValueError(f"--ppo {e}") from None


def command_line_env_overrides(args: argparse.Namespace, task_cfg: EnvConfig) -> EnvOverrides:
    """The environment overrides of ``--timestep``, ``--env``, ``--parallel-compile`` and
    ``--reward``, each checked against ``task_cfg`` so that an error names its flag."""
    if args.timestep is not None:
        try:
            timestep_overrides(args.timestep)
        except ValueError as e:
            raise ValueError(f"--timestep {e}") from None
    fields = parse_overrides(EnvConfig, args.env, "--env", "env", ENV_FIELDS_SET_ELSEWHERE)
    if args.parallel_compile:
        fields["parallel_compile"] = True
    reward = parse_overrides(type(task_cfg.reward), args.reward, "--reward", "reward")
    for flag, target, values in (("--env", task_cfg, fields), ("--reward", task_cfg.reward, reward)):
        try:
            replace_fields(target, values, flag.lstrip("-"))
        except ValueError as e:
            raise ValueError(f"{flag}: {e}") from None
    return EnvOverrides(timestep=args.timestep, fields=fields, reward=reward)


def resolve_run_config(args: argparse.Namespace, device: str, world_size: int = 1, rank: int = 0) -> RunConfig:
    """The run configuration of parsed ``train`` arguments on ``device`` (rank ``rank`` of
    ``world_size`` data-parallel processes). Raises ValueError with a one-line message."""
    preset_name = args.preset or default_preset(device)
    recipe = task_recipe(args.task, preset_name)  # unknown task or preset -> the allowed names
    preset = resolve_agent(recipe.agent, args.ppo, device, args.distributed)
    if args.num_envs is not None and args.num_envs < 1:
        raise ValueError(f"--num-envs must be >= 1, got {args.num_envs}")
    num_envs = args.num_envs or preset.num_envs
    seed = args.seed + rank
    task_cfg = make_task_config(args.task, num_envs=num_envs, seed=seed)
    overrides = recipe.env.merged(command_line_env_overrides(args, task_cfg))
    env_cfg = overrides.apply(task_cfg)
    cfg = train_config(preset, num_envs, device, args.distributed)
    iterations = args.max_iterations or preset.iterations(num_envs * world_size, args.timesteps)
    return RunConfig(task=args.task, device=device, seed=args.seed, rank_seed=seed, num_envs=num_envs,
                     iterations=iterations, world_size=world_size, preset_name=preset_name, preset=preset,
                     env_overrides=overrides, env_cfg=env_cfg, train_cfg=cfg, resume=args.resume,
                     init_from=args.init_from)


__all__ = ["RunConfig", "ENV_FIELDS_SET_ELSEWHERE", "default_preset", "resolve_agent", "command_line_env_overrides",
           "resolve_run_config"]
