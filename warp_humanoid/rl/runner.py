"""RSL-RL 5.5 training: the flat train config of a PPO preset, the choice of the PPO update class,
an on-policy runner with atomic checkpoints and compact console output, and scaling of a trained
actor's action noise."""

from __future__ import annotations

import contextlib
import copy
import io
import math
import os

from rsl_rl.runners import OnPolicyRunner

from warp_humanoid.rl.ppo import PPO_UPDATES, cuda_graph_unsupported
from warp_humanoid.rl.presets import PPOPreset
from warp_humanoid.rl.symmetry import AUGMENT_FUNC
from warp_humanoid.rl.train_log import TrainLogger


def resolve_ppo_update(name: str, device: str, multi_gpu: bool = False) -> str:
    """The update class to use on ``device``: ``auto`` becomes ``cuda_graph`` on one CUDA device
    (GraphedPPO, whose update is about 7x faster there) and ``rsl_rl`` elsewhere (CPU,
    data-parallel ranks); other names stay, but ``cuda_graph`` where it cannot run is refused
    (ValueError saying why), so ``scripts/train.py`` can ask before its slow env build."""
    if name not in PPO_UPDATES and name != "auto":
        raise ValueError(f"ppo_update {name!r} is not one of: {', '.join((*PPO_UPDATES, 'auto'))}")
    problem = cuda_graph_unsupported(device, multi_gpu) if name in ("auto", "cuda_graph") else None
    if name == "auto":
        return "rsl_rl" if problem else "cuda_graph"
    if problem:
        raise ValueError(problem)
    return name


def train_config(preset: PPOPreset, num_envs: int | None = None, device: str = "cpu", multi_gpu: bool = False) -> dict:
    """The flat RSL-RL 5.5 train config (see NOTES.md: ``obs_groups`` with ``actor``/``critic``,
    ``MLPModel`` actor and critic, ``GaussianDistribution``; observation normalisation by RSL-RL).
    ``device`` and ``multi_gpu`` resolve ``ppo_update="auto"`` (``resolve_ppo_update``)."""
    n = num_envs or preset.num_envs
    update = resolve_ppo_update(preset.ppo_update, device, multi_gpu)
    if (n * preset.num_steps_per_env) % preset.num_mini_batches:
        raise ValueError(f"num_envs x num_steps_per_env = {n * preset.num_steps_per_env} is not divisible by "
                         f"num_mini_batches = {preset.num_mini_batches}")
    algorithm = {
        "class_name": PPO_UPDATES[update], "num_learning_epochs": preset.num_learning_epochs,
        "num_mini_batches": preset.num_mini_batches, "clip_param": preset.clip_param, "gamma": preset.gamma,
        "lam": preset.lam, "value_loss_coef": preset.value_loss_coef, "entropy_coef": preset.entropy_coef,
        "learning_rate": preset.learning_rate, "max_grad_norm": preset.max_grad_norm,
        "schedule": preset.schedule, "desired_kl": preset.desired_kl, "use_clipped_value_loss": True,
    }
    if preset.symmetry:
        algorithm["symmetry_cfg"] = {"data_augmentation_func": AUGMENT_FUNC, "use_data_augmentation": True,
                                     "use_mirror_loss": False, "mirror_loss_coeff": 0.0}
    model = {"class_name": "MLPModel", "hidden_dims": list(preset.hidden_dims), "activation": preset.activation,
             "obs_normalization": True}
    return {
        "num_steps_per_env": preset.num_steps_per_env,
        "save_interval": preset.save_interval,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "logger": "tensorboard",
        "algorithm": algorithm,
        "actor": {**model, "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": preset.init_std}},
        "critic": copy.deepcopy(model),
    }


TOTAL_STEPS_KEY = "total_steps"
"""Key of a checkpoint's ``infos``: environment steps of the run (all ranks) up to that checkpoint."""
CURRICULUM_KEY = "terrain_levels"
"""Key of a checkpoint's ``infos``: the terrain level of every world (this rank's) at that
checkpoint, on a terrain with a curriculum (``HumanoidVecEnv.curriculum_state``)."""


class Runner(OnPolicyRunner):
    """OnPolicyRunner whose checkpoints are written atomically (temp file + rename), so a crash or
    Ctrl-C never leaves a truncated ``model_*.pt``; whose console output is
    :class:`~warp_humanoid.rl.train_log.TrainLogger`'s (one line per iteration unless ``verbose``;
    RSL-RL's model printout only when ``verbose``); which records the checkpoints it wrote
    (``saved``) and keeps the total step count and the terrain levels across ``--resume`` (in the
    checkpoint's ``infos``; ``train`` restores the levels)."""

    def __init__(self, env, train_cfg: dict, log_dir: str | None = None, device: str = "cpu",
                 verbose: bool = False) -> None:
        quiet = contextlib.nullcontext() if verbose else contextlib.redirect_stdout(io.StringIO())
        with quiet:  # RSL-RL prints the actor and critic models (25 lines) and the observation groups
            super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        self.logger = TrainLogger(log_dir=log_dir, cfg=self.cfg, env_cfg=self.env.cfg, num_envs=self.env.num_envs,
                                  is_distributed=self.is_distributed, gpu_world_size=self.gpu_world_size,
                                  gpu_global_rank=self.gpu_global_rank, device=self.device, verbose=verbose)
        self.saved: list[str] = []

    @property
    def collection_size(self) -> int:
        """Environment steps of one iteration, all ranks."""
        return self.cfg["num_steps_per_env"] * self.env.num_envs * self.gpu_world_size

    def save(self, path: str, infos: dict | None = None) -> None:
        infos = {**(infos or {}), TOTAL_STEPS_KEY: self.logger.tot_timesteps}
        levels = getattr(self.env, "curriculum_state", lambda: None)()
        if levels is not None:
            infos[CURRICULUM_KEY] = levels.tolist()
        tmp = f"{path}.tmp"
        super().save(tmp, infos)
        os.replace(tmp, path)
        if path not in self.saved:
            self.saved.append(path)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True,
             map_location: str | None = None) -> dict | None:
        """RSL-RL's load; the logger's step count continues from the checkpoint's (from its
        ``infos``, or for an older checkpoint its iterations times this run's collection size)."""
        infos = super().load(path, load_cfg, strict, map_location)
        steps = (infos or {}).get(TOTAL_STEPS_KEY)
        self.logger.tot_timesteps = int(steps) if steps is not None else \
            (self.current_learning_iteration + 1) * self.collection_size
        return infos


def check_action_std_scale(scale: float) -> None:
    """Refuse an action-std factor that is not a finite number > 0 (it would zero, flip or blow
    up the exploration noise)."""
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0.0):
        raise ValueError(f"action std scale must be a finite number > 0, got {scale!r}")


def scale_action_std(actor, scale: float) -> "torch.Tensor":
    """Multiply the learned action standard deviation of an RSL-RL actor (``GaussianDistribution``,
    scalar or log parameterisation) by ``scale``, in place; returns the new std per action.

    Why: a policy trained with exploration noise learns to track its command *with* that noise, so
    its mean action (deterministic evaluation, deployment) can walk faster than trained (measured in
    docs/results.md: 1.80 m/s deterministic against 1.68 m/s with noise). Lowering
    the std for a last stage of training lets the mean adapt to the smaller noise."""
    import torch

    check_action_std_scale(scale)
    dist = getattr(actor, "distribution", None)
    with torch.no_grad():
        if hasattr(dist, "std_param"):
            dist.std_param.mul_(scale)
            return dist.std_param.detach().clone()
        if hasattr(dist, "log_std_param"):
            dist.log_std_param.add_(math.log(scale))
            return dist.log_std_param.detach().exp()
    raise ValueError(f"actor {type(actor).__name__} has no Gaussian action distribution with a learned std "
                     "(std_param or log_std_param)")


__all__ = ["resolve_ppo_update", "train_config", "TOTAL_STEPS_KEY", "Runner", "check_action_std_scale", "scale_action_std"]
