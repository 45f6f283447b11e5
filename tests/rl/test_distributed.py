"""Data-parallel PPO on CPU: two gloo ranks launched by torchrun (``python -m torch.distributed.run``).

The ranks must end in lockstep (bitwise-identical actor, critic, normalisers and Adam state) while
stepping different worlds (seed + rank), and only rank 0 may write logs or checkpoints. This file
is also the per-rank worker: ``python -m torch.distributed.run ... tests/rl/test_distributed.py --worker OUT PPO``
(or ``SyncFreePPO``).
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]
NUM_ENVS = 4  # per rank
DIST_VARS = ("WORLD_SIZE", "RANK", "LOCAL_RANK", "LOCAL_WORLD_SIZE", "MASTER_ADDR", "MASTER_PORT",
             "GROUP_RANK", "ROLE_RANK", "TORCHELASTIC_RUN_ID")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _torchrun(args: list[str], nproc: int = 2, timeout: float = 150) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in DIST_VARS}
    env.update(PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")])), OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "torch.distributed.run", f"--nproc_per_node={nproc}", "--master_addr=127.0.0.1",
           f"--master_port={_free_port()}", *args]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        log = "\n".join(line for line in (proc.stdout + proc.stderr).splitlines() if not line.startswith("Module "))
        pytest.fail(f"torchrun failed (rc {proc.returncode}):\n{log[-6000:]}")
    return proc


def _worker(out: Path, sync_free: bool) -> None:
    """One rank: a tiny PPO run driven directly (8 steps per env, 2 iterations; with ``sync_free``
    the update is SyncFreePPO's), then a dump of everything that must agree across ranks and of
    the observations that must not."""
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    torch.set_num_threads(1)
    import tasks  # noqa: F401
    from warp_humanoid import make_env
    from warp_humanoid.rl.distributed import DistributedRunner, cleanup, rank_device, rank_info, rank_seed
    from warp_humanoid.rl.presets import get_preset
    from warp_humanoid.rl.runner import train_config

    info = rank_info()
    device = rank_device("cpu", info)
    seed = rank_seed(0, info)
    torch.manual_seed(seed)
    env = make_env("sym6", NUM_ENVS, device, seed=seed)
    preset = get_preset("fast")
    preset.num_steps_per_env, preset.save_interval = 8, 1
    preset.ppo_update = "sync_free" if sync_free else "rsl_rl"
    cfg = train_config(preset, NUM_ENVS)
    runner = DistributedRunner(env, cfg, log_dir=str(out / f"log_rank{info.rank}"), device=device)
    init_actor = {k: v.clone() for k, v in runner.alg.save()["actor_state_dict"].items()}
    runner.learn(num_learning_iterations=2, init_at_random_ep_len=True)
    state = runner.alg.save()
    torch.save({"actor": state["actor_state_dict"], "critic": state["critic_state_dict"],
                "optimizer": state["optimizer_state_dict"], "init_actor": init_actor,
                "obs": env.get_observations()["policy"].clone(), "multi_gpu": cfg["multi_gpu"],
                "backend": torch.distributed.get_backend(), "iteration": runner.current_learning_iteration,
                "algorithm": type(runner.alg).__name__, "learning_rate": runner.alg.learning_rate},
               out / f"state_rank{info.rank}.pt")
    env.close()
    cleanup()


def _assert_same(a, b, where: str = "") -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), f"ranks differ at {where}"
    else:
        assert a == b, where


@pytest.mark.parametrize("algorithm", ["PPO", "SyncFreePPO"])
def test_two_gloo_ranks_stay_in_sync(tmp_path, algorithm):
    _torchrun([str(Path(__file__).resolve()), "--worker", str(tmp_path), algorithm])
    r0, r1 = (torch.load(tmp_path / f"state_rank{r}.pt", weights_only=False) for r in (0, 1))
    assert r0["backend"] == r1["backend"] == "gloo"
    assert r0["algorithm"] == r1["algorithm"] == algorithm
    assert r0["learning_rate"] == r1["learning_rate"]  # one adaptive learning rate for all ranks
    assert r0["multi_gpu"] == {"global_rank": 0, "local_rank": 0, "world_size": 2}
    assert r1["multi_gpu"] == {"global_rank": 1, "local_rank": 1, "world_size": 2}
    assert r0["iteration"] == r1["iteration"] == 1
    # the ranks started from different weights (seed + rank) and stepped different worlds ...
    assert any(not torch.equal(r0["init_actor"][k], r1["init_actor"][k]) for k in r0["init_actor"])
    assert not torch.allclose(r0["obs"], r1["obs"])
    # ... yet end identical: broadcast at start, averaged gradients, all-reduced normaliser moments
    for part in ("actor", "critic", "optimizer"):
        _assert_same(r0[part], r1[part], part)
    assert any(not torch.equal(r0["actor"][k], r0["init_actor"][k]) for k in r0["actor"]), "no update happened"
    counts = [v for k, v in r0["actor"].items() if "normalizer" in k and k.endswith("count")]
    assert counts and int(counts[0]) == 2 * 2 * NUM_ENVS * 8  # 2 updates x 2 ranks x rollout: both ranks counted
    # only rank 0 logs and checkpoints (RSL-RL's Logger disables rank != 0)
    assert sorted(p.name for p in (tmp_path / "log_rank0").glob("model_*.pt")) == ["model_0.pt", "model_1.pt"]
    assert list((tmp_path / "log_rank0").glob("events.out.tfevents.*"))
    assert not (tmp_path / "log_rank1").exists()


def test_train_script_distributed_and_resume(tmp_path):
    """``train.py --distributed`` end to end on two CPU ranks, then ``--resume`` from its checkpoint."""
    common = [str(ROOT / "scripts" / "train.py"), "--task", "sym6", "--num-envs", str(NUM_ENVS), "--device", "cpu",
              "--preset", "fast", "--distributed"]
    run = tmp_path / "run"
    _torchrun([*common, "--max-iterations", "2", "--log-dir", str(run), "--reward", "w_leg_overlap=-0.3"])
    assert sorted(p.name for p in run.glob("model_*.pt")) == ["model_0.pt", "model_1.pt"]
    assert len(list(run.glob("events.out.tfevents.*"))) == 1  # one writer: rank 0's
    assert '"world_size": 2' in (run / "config.json").read_text()
    cfg = json.loads((run / "config.json").read_text())  # the fast preset trains at 2.5 ms, decimation 10
    assert (cfg["env_cfg"]["timestep"], cfg["env_cfg"]["decimation"], cfg["preset"]["symmetry"]) == (0.0025, 10, True)
    reward = cfg["env_cfg"]["reward"]  # the fast preset's reward recipe reached the environment; --reward wins
    assert (reward["w_orientation"], reward["w_leg_overlap"]) == (-0.5, -0.3)

    resumed = tmp_path / "resumed"
    _torchrun([*common, "--max-iterations", "1", "--log-dir", str(resumed), "--resume", str(run / "model_1.pt")])
    assert sorted(p.name for p in resumed.glob("model_*.pt")) == ["model_2.pt"]
    before, after = (torch.load(p, weights_only=False) for p in (run / "model_1.pt", resumed / "model_2.pt"))
    assert after["iter"] == 2
    assert before["actor_state_dict"].keys() == after["actor_state_dict"].keys()


def test_rank_helpers(monkeypatch):
    from warp_humanoid.rl.distributed import RankInfo, rank_device, rank_info, rank_seed

    for var in DIST_VARS:
        monkeypatch.delenv(var, raising=False)
    assert rank_info() == RankInfo(1, 0, 0) and not rank_info().is_distributed
    monkeypatch.setenv("WORLD_SIZE", "4")
    monkeypatch.setenv("RANK", "3")
    monkeypatch.setenv("LOCAL_RANK", "1")
    info = rank_info()
    assert info == RankInfo(4, 3, 1) and info.is_distributed and not info.is_main
    assert rank_seed(10, info) == 13
    assert rank_device("cpu", info) == "cpu"
    assert rank_device("cuda", info) == "cuda:1" and rank_device("cuda:1", info) == "cuda:1"
    with pytest.raises(ValueError, match="local rank"):
        rank_device("cuda:0", info)


def test_cuda_branch_keeps_rsl_rl_checks(monkeypatch):
    """On a CUDA device the override is RSL-RL's own code (NCCL and the ``cuda:LOCAL_RANK`` check),
    with NVLink multicast switched off first; the device check fires before any process group."""
    from warp_humanoid.rl.distributed import DistributedRunner

    monkeypatch.setenv("WORLD_SIZE", "2")
    monkeypatch.setenv("RANK", "0")
    monkeypatch.setenv("LOCAL_RANK", "0")
    monkeypatch.setenv("NCCL_NVLS_ENABLE", "1")
    runner = DistributedRunner.__new__(DistributedRunner)
    runner.cfg, runner.device = {}, "cuda:1"
    with pytest.raises(ValueError, match="does not match expected device"):
        runner._configure_multi_gpu()
    assert os.environ["NCCL_NVLS_ENABLE"] == "0"
    assert runner.cfg["multi_gpu"] == {"global_rank": 0, "local_rank": 0, "world_size": 2}
    assert not torch.distributed.is_initialized()

    monkeypatch.setenv("WORLD_SIZE", "1")
    runner.device = "cpu"
    runner._configure_multi_gpu()
    assert runner.cfg["multi_gpu"] is None and not runner.is_distributed


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--worker" and sys.argv[3] in ("PPO", "SyncFreePPO"):
        _worker(Path(sys.argv[2]), sync_free=sys.argv[3] == "SyncFreePPO")
    else:
        raise SystemExit("usage: torchrun --nproc_per_node=2 tests/rl/test_distributed.py --worker OUT_DIR PPO|SyncFreePPO")
