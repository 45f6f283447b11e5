"""PPO agent presets and the named training recipes (``--preset``) built from them.

A preset (:class:`PPOPreset`) holds agent settings only; a recipe (:class:`TrainingRecipe`) pairs
one with the environment changes it was tuned with (:class:`~warp_humanoid.envs.config.EnvOverrides`).
All three use the paper's networks (two hidden layers of 256 ReLU units, actor and critic, Sect. 4):

* ``paper``: Table 3 mapped onto RSL-RL: 32 envs, 256 steps per env per update, mini-batch 256
  (so 32 mini-batches), gamma 0.95, fixed learning rate 3e-5, entropy 0.001, clip 0.2, 5 epochs,
  max grad norm 2, 10 M timesteps. Stable-Baselines3 defaults fill what Table 3 leaves open
  (GAE lambda 0.95, value coefficient 0.5, initial action std 1). The task's environment as is.
* ``fast``: thousands of GPU worlds with very short rollouts, the paper's discount and an adaptive
  learning rate: 4096 worlds x 6 steps, gamma 0.95, desired KL 0.02, mirror-symmetry augmentation;
  its environment runs the physics at 2.5 ms and changes two rewards beyond Table 2 (orientation
  weight -0.5, leg-overlap penalty -0.2). It learns ``wbc_varying`` from scratch in 10 M steps.
* ``fast24``: the usual GPU recipe of legged_gym, Isaac Lab and mjlab: 4096 worlds x 24 steps,
  gamma 0.99, desired KL 0.01, 1 ms physics. In 10 M steps its policies learn to stand, not to
  walk (docs/results.md).

This module is light (no torch): the task registry and ``scripts/train.py --help`` read it.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field

from warp_humanoid.envs.config import EnvOverrides

SCHEDULES = ("fixed", "adaptive")
"""RSL-RL's learning-rate schedules: constant, or adapted to keep the KL divergence near ``desired_kl``."""


@dataclass
class PPOPreset:
    """RSL-RL PPO hyperparameters and network shape of one agent (Table 3 names where it has them)."""

    num_envs: int
    num_steps_per_env: int
    num_mini_batches: int
    gamma: float
    lam: float
    learning_rate: float
    schedule: str
    desired_kl: float
    entropy_coef: float
    value_loss_coef: float
    clip_param: float
    num_learning_epochs: int
    max_grad_norm: float
    init_std: float
    timesteps: int
    symmetry: bool = False
    """Beyond the paper: append the left-right mirror image of every sample to each PPO
    mini-batch (RSL-RL's symmetry data augmentation, ``warp_humanoid.rl.symmetry``)."""
    hidden_dims: tuple[int, ...] = (256, 256)
    activation: str = "relu"
    save_interval: int = 50
    ppo_update: str = "rsl_rl"
    """Which class runs the PPO update (``warp_humanoid.rl.ppo``; the same update in all three):
    ``rsl_rl`` (RSL-RL's ``PPO``), ``sync_free`` (no host waits inside the mini-batch loop),
    ``cuda_graph`` (each mini-batch step one CUDA-graph replay; one CUDA device only) or ``auto``
    (``cuda_graph`` where it can run, else ``rsl_rl``; ``warp_humanoid.rl.runner.resolve_ppo_update``).
    A fast-preset update takes 27 ms with ``cuda_graph`` against 192 ms (``rsl_rl``) and 172 ms
    (``sync_free``) on one H200 (docs/performance.md)."""

    def __post_init__(self) -> None:
        for name in ("num_envs", "num_steps_per_env", "num_mini_batches", "num_learning_epochs", "timesteps",
                     "save_interval"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"PPOPreset.{name} must be an int >= 1, got {v!r}")
        for name, lo, hi in (("gamma", 0.0, 1.0), ("lam", 0.0, 1.0)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and lo < v <= hi):
                raise ValueError(f"PPOPreset.{name} must be in ({lo}, {hi}], got {v!r}")
        for name in ("learning_rate", "desired_kl", "clip_param", "max_grad_norm", "init_std"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"PPOPreset.{name} must be a finite number > 0, got {v!r}")
        for name in ("entropy_coef", "value_loss_coef"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"PPOPreset.{name} must be a finite number >= 0, got {v!r}")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"PPOPreset.schedule must be one of {', '.join(SCHEDULES)}, got {self.schedule!r}")
        if not self.hidden_dims or any(isinstance(d, bool) or not isinstance(d, int) or d < 1
                                       for d in self.hidden_dims):
            raise ValueError(f"PPOPreset.hidden_dims must be one or more ints >= 1, got {self.hidden_dims!r}")

    def iterations(self, num_envs: int, timesteps: int | None = None) -> int:
        """Learning iterations needed for ``timesteps`` environment steps with ``num_envs`` worlds."""
        steps = self.timesteps if timesteps is None else timesteps
        return max(1, -(-steps // (num_envs * self.num_steps_per_env)))


PAPER = PPOPreset(num_envs=32, num_steps_per_env=256, num_mini_batches=32, gamma=0.95, lam=0.95,
                  learning_rate=3e-5, schedule="fixed", desired_kl=0.01, entropy_coef=0.001, value_loss_coef=0.5,
                  clip_param=0.2, num_learning_epochs=5, max_grad_norm=2.0, init_std=1.0, timesteps=10_000_000,
                  save_interval=100)
FAST24 = PPOPreset(num_envs=4096, num_steps_per_env=24, num_mini_batches=4, gamma=0.99, lam=0.95,
                   learning_rate=1e-3, schedule="adaptive", desired_kl=0.01, entropy_coef=0.005, value_loss_coef=1.0,
                   clip_param=0.2, num_learning_epochs=5, max_grad_norm=1.0, init_std=0.5, timesteps=10_000_000,
                   save_interval=25)
"""``init_std`` 0.5, not 1: a normalised action spans a motor's whole range (Eq. 7), so a unit
standard deviation is noise of half the range (about 1.2 rad on hip pitch), which throws the robot
over within a few steps. A choice, not tuned by measurement."""

FAST = dataclasses.replace(FAST24, num_steps_per_env=6, gamma=0.95, desired_kl=0.02, symmetry=True,
                           save_interval=100, ppo_update="auto")
"""6 steps per iteration and the paper's gamma 0.95 instead of 24 and 0.99: with them (and
``FAST_ENV``) three seeds of 10 M steps of ``wbc_varying`` from scratch walk, and two of three keep
every segment of schedules a-d within 0.15 m/s (one H200, docs/results.md). ``ppo_update="auto"``
makes those 10 M steps take 85-89 s instead of 137-152 s on one H200 (docs/performance.md)."""

FAST_ENV = EnvOverrides(timestep=0.0025, reward={"w_orientation": -0.5, "w_leg_overlap": -0.2})
"""The environment of the ``fast`` recipe: 2.5 ms physics keeps the loops closed at 2.5x fewer
substeps (docs/performance.md), and an orientation weight of -0.5 (Table 2: -0.07) with a leg-overlap
penalty of -0.2 per step cuts the pelvis roll of 10 M-step ``wbc_varying`` policies from 2.8-5.1 to
0.5-0.7 deg RMS with no overlap (three seeds, one H200, docs/results.md). At 2.5 ms the explicit
Euler damping of the ankle servos rings (kd dt / I about 1.9, stable below 2; docs/performance.md),
and policies trained only here can learn that and fall at 1 ms: evaluate at 1 ms
(``evaluate --physics-dt``) and fine-tune there (``train --init-from CKPT --timestep 0.001``)."""


@dataclass(frozen=True)
class TrainingRecipe:
    """A named way to train a task: the agent (PPO) preset and the environment overrides it needs."""

    agent: PPOPreset
    env: EnvOverrides = field(default_factory=EnvOverrides)


RECIPES: dict[str, TrainingRecipe] = {
    "paper": TrainingRecipe(PAPER),
    "fast": TrainingRecipe(FAST, FAST_ENV),
    "fast24": TrainingRecipe(FAST24),
}
PRESETS = tuple(RECIPES)


def get_recipe(name: str) -> TrainingRecipe:
    """A fresh copy of recipe ``name`` (one of ``PRESETS``); ValueError for another name."""
    if name not in RECIPES:
        raise ValueError(f"unknown preset {name!r}; allowed: {', '.join(PRESETS)}")
    return copy.deepcopy(RECIPES[name])


def get_preset(name: str) -> PPOPreset:
    """A fresh copy of the agent preset of recipe ``name``."""
    return get_recipe(name).agent


__all__ = ["PPOPreset", "PAPER", "FAST", "FAST24", "FAST_ENV", "TrainingRecipe", "RECIPES", "PRESETS",
           "get_recipe", "get_preset"]
