"""PPO training configuration (RSL-RL 5.5) and a runner with atomic checkpoints.

Three presets, all with the paper's networks (two hidden layers of 256 ReLU units, actor and
critic, Sect. 4):

* ``paper``: Table 3 mapped onto RSL-RL — 32 envs, 256 steps per env per update, mini-batch 256
  (so 32 mini-batches), gamma 0.95, fixed learning rate 3e-5, entropy 0.001, clip 0.2, 5 epochs,
  max grad norm 2, 10 M timesteps. Stable-Baselines3 defaults fill what Table 3 leaves open
  (GAE lambda 0.95, value coefficient 0.5, initial action std 1).
* ``fast``: thousands of GPU worlds with very short rollouts, the paper's discount and an adaptive
  learning rate: 4096 worlds x 6 steps, gamma 0.95, desired KL 0.02, mirror-symmetry augmentation,
  physics at 2.5 ms, and two reward changes beyond Table 2 (orientation weight -0.5, leg-overlap
  penalty -0.2). The recipe that learns ``wbc_varying`` from scratch in 10 M steps
  (docs/performance.md: three seeds walk, 107-131 s each on one H200, twelfth session; with the
  reward changes three seeds meet every sym6-style target, 147-152 s, fourteenth session).
* ``fast24``: the earlier ``fast`` preset (until the twelfth session), the usual GPU recipe of
  legged_gym, Isaac Lab and mjlab: 4096 worlds x 24 steps, gamma 0.99, desired KL 0.01, 1 ms
  physics. In 10 M steps its policies learn to stand, not to walk (docs/results.md); kept so
  that the earlier runs' commands (``--preset fast`` there) can be rerun as ``--preset fast24``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from dataclasses import dataclass

from rsl_rl.runners import OnPolicyRunner

from warp_humanoid.rl.ppo import PPO_UPDATES, cuda_graph_unsupported
from warp_humanoid.rl.symmetry import AUGMENT_FUNC

@dataclass
class PPOPreset:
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
    reward: tuple[str, ...] = ()
    """Reward overrides of this recipe (``KEY=VALUE``, fields of ``RewardConfig``), applied before
    ``scripts/train.py --reward`` (which wins on the same key); () = the task's Table 2 reward."""
    ppo_update: str = "rsl_rl"
    """Which class runs the PPO update (``warp_humanoid.rl.ppo``; the same update in all three):
    ``rsl_rl`` (RSL-RL's ``PPO``), ``sync_free`` (no host waits inside the mini-batch loop),
    ``cuda_graph`` (each mini-batch step one CUDA-graph replay; one CUDA device only) or ``auto``
    (``cuda_graph`` where it can run, else ``rsl_rl``; ``resolve_ppo_update``). Measured on one
    H200 (docs/performance.md, sixteenth session): a fast-preset update took 27 ms with
    ``cuda_graph`` against 192 ms (``rsl_rl``) and 172 ms (``sync_free``)."""
    physics_dt: float | None = None
    """Physics timestep [s] for training (``scripts/train.py --timestep`` overrides it); None keeps
    the model's 1 ms. Decimation follows, so the control period stays 25 ms."""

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
over within a few steps. A choice, not yet tuned by measurement."""

FAST = dataclasses.replace(FAST24, num_steps_per_env=6, gamma=0.95, desired_kl=0.02, symmetry=True,
                           physics_dt=0.0025, save_interval=100, ppo_update="auto",
                           reward=("w_orientation=-0.5", "w_leg_overlap=-0.2"))
"""Measured on one NVIDIA H200, 10 M steps of ``wbc_varying`` from scratch with absmod tracking,
evaluated deterministically at 1 ms (docs/performance.md and docs/results.md, twelfth session): with
6 steps per iteration (407 PPO iterations instead of 102) and the paper's gamma 0.95 (Table 3)
instead of 0.99, three seeds walk; two of them keep every one of the 17 segments of schedules a-d
within 0.15 m/s, the third 16. Gamma 0.95 alone (24 steps, one seed) tracked schedule b too but with
84 % clock agreement; 6 steps alone (gamma 0.99) reached 1.37 m/s of 1.67. 2.5 ms physics keeps the
loops closed (docs/performance.md, "Larger physics timesteps"). Desired KL 0.02 was part of every
run, symmetry augmentation of all but one (seed 0 without it walked too, less evenly).

Its reward overrides (fourteenth session, one H200): with Table 2's orientation weight -0.07 those
policies swayed the pelvis 2.8-5.1 deg RMS (roll) and two of three let the leg boxes overlap; with
orientation -0.5 and an overlap penalty of -0.2 per step, three seeds of the same 10 M steps meet
every sym6-style target on schedule b (pelvis roll 0.5-0.7 deg RMS, no overlap, clock 97-99 %).

``ppo_update="auto"`` (seventeenth session, one H200): on one CUDA device the update is a CUDA-graph
replay. The same 10 M steps took 85-89 s warm against 137-152 s with RSL-RL's update. Two of three
seeds met every sym6-style target on schedule b (the third missed clock agreement, 83 / 84 %
against 85 %). With RSL-RL's update three of four did (the fourth had 13 leg-overlap events)."""


_PRESETS_BY_NAME = {"paper": PAPER, "fast": FAST, "fast24": FAST24}
PRESETS = tuple(_PRESETS_BY_NAME)


def get_preset(name: str) -> PPOPreset:
    if name not in _PRESETS_BY_NAME:
        raise ValueError(f"unknown preset {name!r}; allowed: {', '.join(PRESETS)}")
    return copy.deepcopy(_PRESETS_BY_NAME[name])


def override_fields(obj, items: list[str]):
    """A copy of dataclass ``obj`` with fields replaced from ``KEY=VALUE`` strings, each value
    parsed as the type of the field's current value (tuples: comma-separated ints)."""
    names = {f.name for f in dataclasses.fields(obj)}
    changes = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or key not in names:
            raise ValueError(f"override {item!r} must be KEY=VALUE with KEY one of: {', '.join(sorted(names))}")
        current = getattr(obj, key)
        if key == "reward":
            raise ValueError(f"override {item!r}: set reward fields with --reward KEY=VALUE, not through the preset")
        try:
            if isinstance(current, tuple):
                value = tuple(int(v) for v in text.split(","))
            elif current is None:  # an optional number (physics_dt): None means "the model's default"
                value = float(text)
            elif isinstance(current, bool):
                if text.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(text)
                value = text.lower() in ("true", "1")
            else:
                value = type(current)(text)
        except ValueError as e:
            kind = "float" if current is None else type(current).__name__
            raise ValueError(f"override {item!r}: {text!r} is not a valid {kind}") from e
        changes[key] = value
    return dataclasses.replace(obj, **changes)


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


class Runner(OnPolicyRunner):
    """OnPolicyRunner whose checkpoints are written atomically (temp file + rename), so a crash or
    Ctrl-C never leaves a truncated ``model_*.pt``."""

    def save(self, path: str, infos: dict | None = None) -> None:
        tmp = f"{path}.tmp"
        super().save(tmp, infos)
        os.replace(tmp, path)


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
    docs/results.md, eleventh session: 1.80 m/s deterministic against 1.68 m/s with noise). Lowering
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


__all__ = ["PPOPreset", "PAPER", "FAST", "FAST24", "PRESETS", "get_preset", "override_fields", "train_config", "Runner",
           "check_action_std_scale", "scale_action_std"]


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
    obs, act = checkpoint_dims(ckpt)
    if (obs, act) != (num_obs, num_actions):
        raise ValueError(f"checkpoint {path!r} was trained with {obs} observations and {act} actions, but task "
                         f"{task!r} has {num_obs} and {num_actions}: it belongs to another task")
