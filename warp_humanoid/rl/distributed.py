"""Data-parallel PPO over several processes (``torchrun``), on GPUs with NCCL or on CPU with gloo.

RSL-RL 5.5 already does the data-parallel part once ``cfg["multi_gpu"]`` is set: ``learn``
broadcasts rank 0's actor and critic (observation normalisers included) before the first
iteration, ``PPO.update`` all-reduces (averages) the gradients of every mini-batch, averages the
KL of the adaptive schedule and broadcasts rank 0's learning rate, and ``EmpiricalNormalization``
all-reduces its batch moments whenever ``torch.distributed`` is initialised; its logger writes
TensorBoard and checkpoints on global rank 0 only. What it lacks is a CPU path: its
``_configure_multi_gpu`` demands ``cuda:LOCAL_RANK`` and hard-codes NCCL. :class:`DistributedRunner`
adds gloo on CPU (for tests and CPU clusters) and otherwise defers to RSL-RL.

Each rank steps its own ``num_envs`` worlds with its own seed (:func:`rank_seed`), so the
ranks explore differently; the parameters stay identical because every rank applies the same
averaged gradient to the same parameters.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch

from warp_humanoid.rl.runner import Runner


@dataclass(frozen=True)
class RankInfo:
    """This process's place in the job, from the variables torchrun sets (all 1/0/0 without it)."""

    world_size: int
    rank: int
    local_rank: int

    @property
    def is_distributed(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        """Rank 0 alone writes the run directory (config, TensorBoard, checkpoints)."""
        return self.rank == 0


def rank_info() -> RankInfo:
    """Read ``WORLD_SIZE``/``RANK``/``LOCAL_RANK`` the way RSL-RL does."""
    return RankInfo(int(os.getenv("WORLD_SIZE", "1")), int(os.getenv("RANK", "0")), int(os.getenv("LOCAL_RANK", "0")))


def rank_device(requested: str | None, info: RankInfo) -> str:
    """The device of this rank: ``cpu`` stays ``cpu`` (gloo, every rank on the host CPU); anything
    else means one GPU per process, ``cuda:LOCAL_RANK``. An explicit ``cuda:N`` that is not the
    local rank's GPU is refused rather than silently moved (two ranks would share one GPU)."""
    if requested == "cpu":
        return "cpu"
    if requested is None and not torch.cuda.is_available():
        return "cpu"
    device = f"cuda:{info.local_rank}"
    if requested not in (None, "cuda", device):
        raise ValueError(f"with --distributed each process uses the GPU of its local rank ({device}); "
                         f"got --device {requested!r}: pass 'cuda' (or 'cpu' for the gloo path)")
    return device


def rank_seed(seed: int, info: RankInfo) -> int:
    """``seed + rank``: different initial states, noise and command samples on every rank (the
    policy's initial weights differ too, but rank 0's are broadcast before the first update)."""
    return seed + info.rank


def bind_device(device: str) -> None:
    """Make ``device`` torch's current CUDA device before anything touches CUDA, so that a rank
    does not also open a context on ``cuda:0`` (RSL-RL binds it only after the env is built)."""
    if device.startswith("cuda"):
        torch.cuda.set_device(device)


def disable_nvls() -> None:
    """Keep NVLink SHARP / multicast off (``NCCL_NVLS_ENABLE=0``): it must stay off on the lent
    machines. NCCL reads the variable when its communicator is created, so set it before that."""
    os.environ["NCCL_NVLS_ENABLE"] = "0"


def cleanup() -> None:
    """Destroy the process group, if any, so the job exits without NCCL/gloo teardown warnings."""
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        torch.distributed.destroy_process_group()


class DistributedRunner(Runner):
    """The project's :class:`~warp_humanoid.rl.runner.Runner` (atomic checkpoints) with a CPU/gloo
    branch in ``_configure_multi_gpu``. On CUDA it is RSL-RL's own code (NCCL, the
    ``cuda:LOCAL_RANK`` check, ``torch.cuda.set_device``) after :func:`disable_nvls`."""

    def _configure_multi_gpu(self) -> None:
        disable_nvls()
        if not str(self.device).startswith("cpu"):
            super()._configure_multi_gpu()
            return
        info = rank_info()
        self.gpu_world_size = info.world_size  # RSL-RL's names, read by PPO and the logger
        self.is_distributed = info.is_distributed
        self.gpu_local_rank = info.local_rank if info.is_distributed else 0
        self.gpu_global_rank = info.rank if info.is_distributed else 0
        if not info.is_distributed:
            self.cfg["multi_gpu"] = None
            return
        # the same keys RSL-RL builds; PPO reads global_rank and world_size
        self.cfg["multi_gpu"] = {"global_rank": info.rank, "local_rank": info.local_rank,
                                 "world_size": info.world_size}
        for name, value in (("Local", info.local_rank), ("Global", info.rank)):
            if not 0 <= value < info.world_size:
                raise ValueError(f"{name} rank '{value}' is not in [0, world size '{info.world_size}').")
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group(backend="gloo", rank=info.rank, world_size=info.world_size)
        elif torch.distributed.get_backend() != "gloo":
            raise ValueError(f"a '{torch.distributed.get_backend()}' process group is already initialised; "
                             "CPU tensors need gloo")


__all__ = ["RankInfo", "rank_info", "rank_device", "rank_seed", "bind_device", "disable_nvls", "cleanup",
           "DistributedRunner"]
