"""Train a locomotion policy with RSL-RL PPO on the batched MuJoCo-Warp environment.

    python scripts/train.py --task wbc_varying                 # GPU: 'fast' preset
    python scripts/train.py --list-tasks
    python scripts/train.py --task sym6 --num-envs 8 --max-iterations 2 --device cpu --log-dir /tmp/run
    python scripts/train.py --task sym6 --resume logs/sym6/<stamp>/model_100.pt
    python scripts/train.py --task wbc_varying --init-from /tmp/wbc_init.pt   # from scripts/transplant.py
    torchrun --nproc_per_node=4 scripts/train.py --task wbc_varying --distributed   # 4 GPUs, docs/multi_gpu.md

TensorBoard: ``tensorboard --logdir logs``. Checkpoints ``model_<it>.pt``, the resolved
configuration ``config.json`` and the wall clock by phase ``timing.json`` are written to
``logs/<task>/<timestamp>/`` (or ``--log-dir``).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import json
import signal
import sys
import time
from pathlib import Path

T_START = time.monotonic()  # before torch's import, so the phases below add up to the process's wall clock

import torch

T_TORCH = time.monotonic()  # torch's import is its own phase, to see its share of a GPU machine's slow start
from warp_humanoid.rl.training import PRESETS


class StopSignal(KeyboardInterrupt):
    """Raised by SIGINT or SIGTERM; ``signum`` gives the exit status 128 + signum (130 / 143)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def install_stop_signals() -> None:
    """SIGINT (Ctrl-C) and SIGTERM (``timeout``, ``kill``, job schedulers) stop training with a
    final checkpoint. SIGINT is installed explicitly: a background job of a non-interactive shell
    (``nohup ... &``, ``timeout -s INT ... &`` in a script) starts with SIGINT ignored, and Python
    then never raises KeyboardInterrupt, so the run would go on and save nothing."""
    def stop(signum, frame):
        raise StopSignal(signum)
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)


class PhaseClock:
    """Wall-clock seconds of the run's phases (torch's import, the other imports, set-up,
    environment, runner, training, final save), counted from ``T_START``; printed at the end and
    written to ``timing.json`` of the run, so every run reports the time from process start to its
    last checkpoint (the performance issue's measure) and where the start-up time went (kernel
    compilation shows up in 'environment'; the 14-17 s that the seventeenth session's H200 runs
    spent before it fall into the first three phases)."""

    def __init__(self) -> None:
        self.phases: dict[str, float] = {"import torch": T_TORCH - T_START}
        self._mark = T_TORCH

    def lap(self, phase: str) -> None:
        now = time.monotonic()
        self.phases[phase] = self.phases.get(phase, 0.0) + now - self._mark
        self._mark = now

    def summary(self) -> str:
        total = time.monotonic() - T_START
        parts = ", ".join(f"{name} {sec:.1f} s" for name, sec in self.phases.items())
        return f"{total:.1f} s since the script started ({parts})"

    def to_dict(self) -> dict:
        return {"since_script_start_s": round(time.monotonic() - T_START, 3),
                "phases_s": {k: round(v, 3) for k, v in self.phases.items()}}


def load_warm_start(runner, ckpt: dict, env, log_dir: Path | None) -> None:
    """Actor and critic weights of ``ckpt`` for a new run, with the inputs the source task held
    constant neutralised (warp_humanoid/rl/warm_start.py: a one-speed task's v_cmd); the columns are
    printed and recorded in ``log_dir/init_from.json``."""
    from warp_humanoid.rl.transplant import observation_columns
    from warp_humanoid.rl.warm_start import neutralise_constant_inputs

    fixed, changed = neutralise_constant_inputs(ckpt)
    pol, crit = observation_columns(env.motor_names, env.cfg.clock)
    names = {"actor": [pol[i] for i in changed["actor"]], "critic": [crit[i] for i in changed["critic"]]}
    if log_dir is not None:
        (log_dir / "init_from.json").write_text(json.dumps({"constant_inputs_neutralised": names}, indent=2) + "\n")
        if names["actor"] or names["critic"]:
            print(f"[train] --init-from: inputs constant in the source task get variance 1 and zero weights: "
                  f"actor {names['actor']}, critic {names['critic']}")
    runner.alg.load(fixed, load_cfg={"actor": True, "critic": True}, strict=True)  # what runner.load does after reading


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", help="task name (see --list-tasks)")
    ap.add_argument("--list-tasks", action="store_true", help="list the registered tasks and exit")
    ap.add_argument("--preset", choices=PRESETS,
                    help="training preset (warp_humanoid/rl/training.py; default: fast on CUDA, paper on CPU)")
    ap.add_argument("--num-envs", type=int, help="parallel worlds (default: the preset's)")
    grp = ap.add_mutually_exclusive_group()
    grp.add_argument("--max-iterations", type=int, help="learning iterations")
    grp.add_argument("--timesteps", type=int, help="environment steps (default: the preset's, 10 M)")
    ap.add_argument("--device", help="'cpu', 'cuda' or 'cuda:N' (default: CUDA if available)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--log-dir", help="run directory (default: logs/<task>/<timestamp>)")
    start = ap.add_mutually_exclusive_group()
    start.add_argument("--resume", help="checkpoint to continue from (iteration count and optimizer state)")
    start.add_argument("--init-from", metavar="CKPT",
                       help="checkpoint whose actor and critic weights (normalisers included) start a new run: "
                            "fresh optimizer, iteration 0 (e.g. a legs policy widened by scripts/transplant.py)")
    ap.add_argument("--action-std-scale", type=float, metavar="S",
                    help="with --resume or --init-from: multiply the checkpoint's learned action std by S (> 0) "
                         "before training on, e.g. 0.5 for a last stage with less exploration noise")
    ap.add_argument("--timestep", type=float,
                    help="physics timestep [s] for training (decimation = 25 ms / timestep, so T_s stays 25 ms); "
                         "default: the preset's (fast: 2.5 ms; paper, fast24: the model's 1 ms). "
                         "docs/performance.md: 2.5 ms keeps the loops closed")
    ap.add_argument("--ppo", nargs="+", default=[], metavar="KEY=VALUE",
                    help="override fields of the preset, e.g. --ppo init_std=0.25 num_mini_batches=8 "
                         "(fields of warp_humanoid.rl.training.PPOPreset)")
    ap.add_argument("--reward", nargs="+", default=[], metavar="KEY=VALUE",
                    help="override fields of the task's reward configuration, e.g. --reward tracking=absmod "
                         "w_termination=-20 (fields of warp_humanoid.envs.rewards.RewardConfig; after the preset's own "
                         "reward overrides, e.g. the fast preset's w_orientation=-0.5 w_leg_overlap=-0.2; "
                         "recorded in config.json)")
    ap.add_argument("--parallel-compile", action="store_true",
                    help="CUDA, empty Warp kernel cache: compile the environment's Warp modules in parallel worker "
                         "processes first, instead of one after another at their first launches "
                         "(EnvConfig.parallel_compile; not yet measured on a GPU)")
    ap.add_argument("--distributed", action="store_true",
                    help="data-parallel PPO under torchrun: one process per GPU (cuda:LOCAL_RANK, NCCL) or, with "
                         "--device cpu, per CPU process (gloo); --num-envs is per rank, seeds are seed + rank, "
                         "--timesteps counts all ranks; rank 0 writes the run directory (docs/multi_gpu.md)")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    clock = PhaseClock()
    from warp_humanoid import make_env
    from warp_humanoid.envs.registry import task_names, task_spec
    from warp_humanoid.rl.distributed import (DistributedRunner, RankInfo, bind_device, cleanup, rank_device,
                                           rank_info, rank_seed)
    from warp_humanoid.rl.training import (Runner, check_action_std_scale, check_checkpoint_matches, get_preset,
                                        override_fields, read_checkpoint, resolve_ppo_update, scale_action_std,
                                        train_config)
    clock.lap("imports")

    if args.list_tasks:
        for name in task_names():
            print(f"{name:16s} {task_spec(name).description}")
        return 0
    if not args.task:
        print("error: --task is required (see --list-tasks)", file=sys.stderr)
        return 2
    task_spec(args.task)  # unknown task -> clear error listing the known ones
    rank = rank_info() if args.distributed else RankInfo(1, 0, 0)
    device = (rank_device(args.device, rank) if args.distributed
              else args.device or ("cuda:0" if torch.cuda.is_available() else "cpu"))
    seed = rank_seed(args.seed, rank)
    if args.distributed:
        bind_device(device)
    try:
        preset = override_fields(get_preset(args.preset or ("fast" if device.startswith("cuda") else "paper")), args.ppo)
    except ValueError as e:
        raise SystemExit(f"error: --ppo {e}")
    try:  # before the (slow) env build: "auto" picks the update class, "cuda_graph" off one GPU is refused
        preset = dataclasses.replace(preset, ppo_update=resolve_ppo_update(preset.ppo_update, device,
                                                                           args.distributed))
    except ValueError as e:
        raise SystemExit(f"error: --ppo {e}")
    num_envs = args.num_envs or preset.num_envs
    if num_envs < 1:
        raise SystemExit(f"error: --num-envs must be >= 1, got {num_envs}")
    ckpt_path = args.resume or args.init_from
    if args.action_std_scale is not None and not ckpt_path:
        raise SystemExit("error: --action-std-scale needs --resume or --init-from (a fresh run sets its std "
                         "with --ppo init_std=...)")
    if args.action_std_scale is not None:
        try:
            check_action_std_scale(args.action_std_scale)  # before the (slow) env build
        except ValueError as e:
            raise SystemExit(f"error: --action-std-scale: {e}")
    ckpt = read_checkpoint(ckpt_path) if ckpt_path else None

    torch.manual_seed(seed)
    env_overrides = {}
    timestep = args.timestep if args.timestep is not None else preset.physics_dt
    if timestep is not None:
        from warp_humanoid.envs import timestep_overrides

        try:
            env_overrides = timestep_overrides(timestep)
        except ValueError as e:
            raise SystemExit(f"error: --timestep {e}")
    reward_items = [*preset.reward, *args.reward]  # the preset's recipe first, so --reward wins
    if reward_items:
        from warp_humanoid.envs.registry import make_task_config

        try:
            env_overrides["reward"] = override_fields(make_task_config(args.task).reward, reward_items)
        except ValueError as e:
            raise SystemExit(f"error: --reward {e}")
    clock.lap("set-up")
    if args.parallel_compile:
        env_overrides["parallel_compile"] = True
    env = make_env(args.task, num_envs=num_envs, device=device, seed=seed, **env_overrides)
    obs = env.get_observations()
    clock.lap("environment")
    if ckpt is not None:
        check_checkpoint_matches(ckpt, ckpt_path, obs["policy"].shape[1], env.num_actions, args.task)
    cfg = train_config(preset, num_envs, device, args.distributed)
    iterations = args.max_iterations or preset.iterations(num_envs * rank.world_size, args.timesteps)

    stamp = dt.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    log_dir = Path(args.log_dir or Path("logs") / args.task / stamp)
    if rank.is_main:
        log_dir.mkdir(parents=True, exist_ok=True)
        resolved = {"task": args.task, "device": device, "seed": args.seed, "num_envs": num_envs,
                    "iterations": iterations, "world_size": rank.world_size,
                    "preset": dataclasses.asdict(preset), "train_cfg": cfg, "env_cfg": env.cfg.to_dict(),
                    "resume": args.resume, "init_from": args.init_from}
        (log_dir / "config.json").write_text(json.dumps(resolved, indent=2, default=str) + "\n")

    runner = (DistributedRunner if args.distributed else Runner)(env, cfg, log_dir=str(log_dir), device=device)
    if args.resume:
        runner.load(args.resume, map_location=device)
        runner.current_learning_iteration += 1  # continue at the next iteration
    elif args.init_from:  # weights only: the optimizer and the iteration count start afresh
        load_warm_start(runner, ckpt, env, log_dir if rank.is_main else None)
    if args.action_std_scale is not None:
        std = scale_action_std(runner.alg.actor, args.action_std_scale)
        if rank.is_main:
            print(f"[train] action std x {args.action_std_scale}: now {', '.join(f'{v:.3f}' for v in std.tolist())}")
    if rank.is_main:
        ranks = f" x {rank.world_size} ranks" if rank.is_distributed else ""
        print(f"[train] task {args.task} on {device}: {num_envs} worlds{ranks} x {cfg['num_steps_per_env']} steps, "
              f"{iterations} iterations ({iterations * num_envs * rank.world_size * cfg['num_steps_per_env']:,} "
              f"env steps), PPO update '{preset.ppo_update}' -> {log_dir}")
    install_stop_signals()
    clock.lap("runner")
    status = 0
    try:
        runner.learn(num_learning_iterations=iterations, init_at_random_ep_len=True)
        clock.lap("training")
    except KeyboardInterrupt as e:
        clock.lap("training")
        if rank.is_main:
            path = log_dir / f"model_{runner.current_learning_iteration}.pt"
            runner.save(str(path))
            clock.lap("final save")
            print(f"\n[train] interrupted ({e}): saved {path}")
        status = 128 + getattr(e, "signum", signal.SIGINT)
    finally:
        cleanup()
    if rank.is_main:
        print(f"[train] wall clock: {clock.summary()}")
        (log_dir / "timing.json").write_text(json.dumps(clock.to_dict(), indent=2) + "\n")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
