"""Train a locomotion policy with RSL-RL PPO on the batched MuJoCo-Warp environment.

    python scripts/train.py --task wbc_varying                 # GPU: 'fast' preset
    python scripts/train.py --list-tasks
    python scripts/train.py --task sym6 --num-envs 8 --max-iterations 2 --device cpu --log-dir /tmp/run
    python scripts/train.py --task sym6 --resume logs/sym6/<stamp>        # its newest model_<it>.pt
    python scripts/train.py --task wbc_varying --init-from /tmp/wbc_init.pt   # from scripts/transplant.py
    torchrun --nproc_per_node=4 scripts/train.py --task wbc_varying --distributed   # 4 GPUs, docs/multi_gpu.md
    python scripts/train.py --task sym6 --ppo init_std=0.3 --reward w_orientation=-0.3 --env init_noise_hip=0.05

``warp-humanoid train ...`` is the same tool. ``--preset`` names a training recipe: an agent preset
and the environment overrides it trains with (the fast recipe: 2.5 ms physics, two reward weights);
``--timestep``, ``--env`` and ``--reward`` apply after it; ``--ppo``, ``--env`` and ``--reward`` take
``KEY=VALUE`` parsed against the dataclass fields' types (``warp_humanoid/cli/overrides.py``).

Checkpoints ``model_<it>.pt``, the resolved configuration ``config.json`` (``cli/run_config.py``:
agent preset, env overrides, EnvConfig, RSL-RL train config) and the wall clock by phase
``timing.json`` are written to ``logs/<task>/<timestamp>/`` (or ``--log-dir``); TensorBoard:
``tensorboard --logdir logs``. An existing ``--log-dir`` holding checkpoints or a ``config.json``
is refused unless ``--overwrite`` (or it is the directory of the ``--resume`` checkpoint).

``--resume CKPT|RUN_DIR`` continues a run (of a run directory: its newest ``model_<it>.pt``): it
keeps the actor and critic weights, their observation normalisers, the optimizer state, the
iteration count (the next iteration is the checkpoint's + 1) and, on a terrain with a curriculum,
every world's level (its episodes restart at that level), and writes the continued run to a new
directory ``logs/<task>/<timestamp>/`` unless ``--log-dir`` names one (e.g. the original run
directory). ``--init-from`` keeps only the weights.

A refused input is one line ``error: ...`` and exit status 2 (``--debug`` shows its traceback).
Each iteration prints one line (steps, steps/s, mean reward and episode length, the largest reward
terms, ETA; ``warp_humanoid/rl/train_log.py``) and the run ends with a summary (checkpoints written,
best iteration by mean reward, wall time); ``--verbose`` shows instead RSL-RL's models and its full
block per iteration, and Warp's per-module load lines.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import signal
import sys
import time
from pathlib import Path

T_START = time.monotonic()  # before any heavy import, so the phases below add up to the process's wall clock
_UNCLAIMED_START = True  # T_START not yet taken by a run's PhaseClock

from warp_humanoid.cli.errors import UserError, add_debug_option, tool_main, user_input
from warp_humanoid.cli.validate import add_output_argument
from warp_humanoid.cli.output import Progress, StepCounter, add_verbose_option, configure_warp_output
from warp_humanoid.rl.presets import PRESETS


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
    last checkpoint and where the start-up time went. ``environment_build`` splits the environment
    phase (``HumanoidVecEnv.build_timing``: step-module preload, simulation, buffers, warm-up with
    kernel compilation, reset, graph capture)."""

    def __init__(self) -> None:
        global _UNCLAIMED_START
        # the process's first run counts from T_START; another in the same process (tests) from now
        self.start = T_START if _UNCLAIMED_START else time.monotonic()
        _UNCLAIMED_START = False
        self.phases: dict[str, float] = {}
        self.environment_build: dict[str, float] = {}
        self._mark = self.start

    def elapsed(self) -> float:
        return time.monotonic() - self.start

    def lap(self, phase: str) -> None:
        now = time.monotonic()
        self.phases[phase] = self.phases.get(phase, 0.0) + now - self._mark
        self._mark = now

    def summary(self) -> str:
        total = self.elapsed()
        parts = ", ".join(f"{name} {sec:.1f} s" for name, sec in self.phases.items())
        return f"{total:.1f} s since the script started ({parts})"

    def to_dict(self) -> dict:
        return {"since_script_start_s": round(self.elapsed(), 3),
                "phases_s": {k: round(v, 3) for k, v in self.phases.items()},
                "environment_build_s": dict(self.environment_build)}


def load_warm_start(runner, ckpt: dict, env, log_dir: Path | None) -> None:
    """Actor and critic weights of ``ckpt`` for a new run, with the inputs the source task held
    constant neutralised (warp_humanoid/rl/warm_start.py: a one-speed task's v_cmd); the columns are
    printed and recorded in ``log_dir/init_from.json``."""
    from warp_humanoid.rl.warm_start import neutralise_constant_inputs, neutralised_column_names

    fixed, changed = neutralise_constant_inputs(ckpt)
    names = neutralised_column_names(changed, env.obs_layout.policy_columns(), env.obs_layout.critic_columns())
    if log_dir is not None:
        (log_dir / "init_from.json").write_text(json.dumps({"constant_inputs_neutralised": names}, indent=2) + "\n")
        if names["actor"] or names["critic"]:
            print(f"[train] --init-from: inputs constant in the source task get variance 1 and zero weights: "
                  f"actor {names['actor']}, critic {names['critic']}")
    runner.alg.load(fixed, load_cfg={"actor": True, "critic": True}, strict=True)  # what runner.load does after reading


def parse_args(argv=None) -> argparse.Namespace:
    from warp_humanoid.cli.main import plain_text

    ap = argparse.ArgumentParser(description=plain_text(__doc__), formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", help="task name (see --list-tasks)")
    ap.add_argument("--list-tasks", action="store_true", help="list the registered tasks and exit")
    ap.add_argument("--preset", metavar="{" + ",".join(PRESETS) + "}",
                    help="training recipe of the task: agent preset and the env overrides it trains with "
                         "(warp_humanoid/rl/presets.py; a registered task may define others; default: fast on CUDA, "
                         "paper on CPU)")
    ap.add_argument("--num-envs", type=int, help="parallel worlds (default: the preset's)")
    grp = ap.add_mutually_exclusive_group()
    grp.add_argument("--max-iterations", type=int, help="learning iterations")
    grp.add_argument("--timesteps", type=int, help="environment steps (default: the preset's, 10 M)")
    ap.add_argument("--device", help="'cpu', 'cuda' or 'cuda:N' (default: CUDA if available)")
    ap.add_argument("--seed", type=int, default=0)
    add_output_argument(ap, "--log-dir", "dir", help="run directory (default: logs/<task>/<timestamp>)")
    ap.add_argument("--overwrite", action="store_true",
                    help="write into an existing --log-dir that holds checkpoints or a config.json")
    start = ap.add_mutually_exclusive_group()
    start.add_argument("--resume", metavar="CKPT|RUN_DIR",
                       help="continue a run from a checkpoint, or from the newest model_<it>.pt of a run directory: "
                            "weights, normalisers, optimizer state and iteration count are kept; the continued run "
                            "writes to a new logs/<task>/<timestamp>/ unless --log-dir")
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
                         "(fields of warp_humanoid.rl.presets.PPOPreset)")
    ap.add_argument("--env", nargs="+", default=[], metavar="KEY=VALUE",
                    help="override top-level fields of the task's EnvConfig, e.g. --env init_noise_hip=0.05 "
                         "capture_graph=false (fields of warp_humanoid.envs.config.EnvConfig; after the preset's "
                         "own env overrides and --timestep)")
    ap.add_argument("--reward", nargs="+", default=[], metavar="KEY=VALUE",
                    help="override fields of the task's reward configuration, e.g. --reward tracking=absmod "
                         "w_termination=-20 (fields of warp_humanoid.envs.rewards.RewardConfig; after the preset's own "
                         "reward overrides, e.g. the fast preset's w_orientation=-0.5 w_leg_overlap=-0.2; "
                         "recorded in config.json)")
    ap.add_argument("--parallel-compile", action="store_true",
                    help="CUDA, empty Warp kernel cache: compile the environment's Warp modules in parallel worker "
                         "processes first, instead of one after another at their first launches "
                         "(EnvConfig.parallel_compile; off by default: on an H100 with 16 cores a fresh "
                         "wbc_varying start compiled for 51.6 s with it against 39.8 s without, docs/performance.md)")
    ap.add_argument("--distributed", action="store_true",
                    help="data-parallel PPO under torchrun: one process per GPU (cuda:LOCAL_RANK, NCCL) or, with "
                         "--device cpu, per CPU process (gloo); --num-envs is per rank, seeds are seed + rank, "
                         "--timesteps counts all ranks; rank 0 writes the run directory (docs/multi_gpu.md)")
    add_verbose_option(ap, ", RSL-RL's models and its full block per iteration instead of one line")
    add_debug_option(ap)
    return ap.parse_args(argv)


def list_tasks() -> None:
    """The registered tasks, one a line, their descriptions aligned after the longest name."""
    from warp_humanoid.envs.registry import task_names, task_spec

    names = list(task_names())
    width = max(map(len, names))
    for name in names:
        print(f"{name:{width}s}  {task_spec(name).description}")


def check_before_imports(args: argparse.Namespace) -> None:
    """What needs neither torch nor Warp, checked before their seconds of imports: the task, the
    device's name, the counts and the checkpoint paths (``validate`` checks the rest)."""
    from warp_humanoid.cli.validate import check_at_least, check_device_name, check_task, resolve_checkpoint

    if not args.task:
        raise UserError("--task is required; name a registered task (see --list-tasks)")
    check_task(args.task)
    check_device_name(args.device)
    for flag, value in (("--num-envs", args.num_envs), ("--max-iterations", args.max_iterations),
                        ("--timesteps", args.timesteps)):
        check_at_least(value, flag)
    for flag in ("resume", "init_from"):
        if getattr(args, flag) is not None:
            setattr(args, flag, str(resolve_checkpoint(getattr(args, flag), "--" + flag.replace("_", "-"))))


def check_checkpoint_options(args: argparse.Namespace) -> None:
    """``--action-std-scale`` needs a checkpoint and a factor > 0 (ValueError otherwise)."""
    from warp_humanoid.rl.runner import check_action_std_scale

    if args.action_std_scale is None:
        return
    if not (args.resume or args.init_from):
        raise ValueError("--action-std-scale needs --resume or --init-from (a fresh run sets its std "
                         "with --ppo init_std=...)")
    try:
        check_action_std_scale(args.action_std_scale)
    except ValueError as e:
        raise ValueError(f"--action-std-scale: {e}") from None


def log_directory(run, log_dir: str | None) -> Path:
    """``--log-dir``, else ``logs/<task>/<timestamp>``."""
    stamp = dt.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    return Path(log_dir or Path("logs") / run.task / stamp)


def write_config(run, log_dir: Path) -> None:
    log_dir.mkdir(parents=True, exist_ok=True)
    (log_dir / "config.json").write_text(json.dumps(run.to_dict(), indent=2, default=str) + "\n")


def build_runner(run, env, ckpt: dict | None, args: argparse.Namespace, log_dir: Path, is_main: bool):
    """The RSL-RL runner of ``run`` on ``env``, continued from ``--resume`` or warm-started from
    ``--init-from``, with ``--action-std-scale`` applied."""
    from warp_humanoid.rl.distributed import DistributedRunner
    import numpy as np

    from warp_humanoid.rl.runner import CURRICULUM_KEY, Runner, scale_action_std

    runner = (DistributedRunner if args.distributed else Runner)(env, run.train_cfg, log_dir=str(log_dir),
                                                                  device=run.device, verbose=args.verbose)
    logger = getattr(runner, "logger", None)
    if logger is not None:  # rsl_rl stores the git diff of these; an installed package has none to store
        logger.git_status_repos = [p for p in logger.git_status_repos if in_git_work_tree(p)]
    if args.resume:
        infos = runner.load(args.resume, map_location=run.device) or {}
        runner.current_learning_iteration += 1  # continue at the next iteration
        levels = infos.get(CURRICULUM_KEY)
        curriculum = env.curriculum_state() is not None
        if levels is not None and curriculum:  # the curriculum goes on where it was
            env.resume_curriculum(np.asarray(levels))
        if is_main:
            note = "" if levels is None else (f"; terrain levels restored (mean {np.mean(levels):.2f})" if curriculum
                                              else "; its terrain levels unused (this run's terrain has no curriculum)")
            print(f"[train] --resume: loaded {args.resume} (iteration {runner.current_learning_iteration - 1}, "
                  f"{runner.logger.tot_timesteps:,} steps); continuing at iteration "
                  f"{runner.current_learning_iteration}{note}")
    elif args.init_from:  # weights only: the optimizer and the iteration count start afresh
        load_warm_start(runner, ckpt, env, log_dir if is_main else None)
    if args.action_std_scale is not None:
        std = scale_action_std(runner.alg.actor, args.action_std_scale)
        if is_main:
            print(f"[train] action std x {args.action_std_scale}: now {', '.join(f'{v:.3f}' for v in std.tolist())}")
    return runner


def in_git_work_tree(path: str) -> bool:
    """True if ``path`` lies inside a git work tree (a parent holds ``.git``)."""
    return any((p / ".git").exists() for p in Path(path).absolute().parents)


def check_log_dir(args: argparse.Namespace, log_dir: Path) -> None:
    """The run directory is creatable and does not hold another run's files, unless ``--overwrite``
    or it is the directory of the ``--resume`` checkpoint (continuing in place)."""
    from warp_humanoid.cli.validate import check_output_dir

    resumes_here = args.resume is not None and Path(args.resume).absolute().parent == log_dir.absolute()
    check_output_dir(log_dir, "--log-dir", args.overwrite or resumes_here, writes=("model_*.pt", "config.json"))


def validate(args: argparse.Namespace, device: str, rank) -> tuple:
    """Everything checked before the (slow) environment build, after ``check_before_imports``: the
    device, the run configuration, the checkpoint and the run directory. Returns (run, ckpt, log_dir)."""
    from warp_humanoid.cli.run_config import resolve_run_config
    from warp_humanoid.cli.validate import check_device, config_dims
    from warp_humanoid.rl.checkpoint import check_checkpoint_matches, read_checkpoint

    if args.device is not None and not args.distributed:
        check_device(args.device)
    with user_input():
        run = resolve_run_config(args, device, rank.world_size, rank.rank)
        check_checkpoint_options(args)
    ckpt_path = args.resume or args.init_from
    ckpt = None
    if ckpt_path:
        flag = "--resume" if args.resume else "--init-from"
        with user_input(f"{flag}: "):
            ckpt = read_checkpoint(ckpt_path)
        with user_input(f"{flag}: ", f"; give a checkpoint of task {args.task!r}"):
            check_checkpoint_matches(ckpt, ckpt_path, *config_dims(run.env_cfg), args.task)
    log_dir = log_directory(run, args.log_dir)
    if rank.is_main:
        check_log_dir(args, log_dir)
    return run, ckpt, log_dir


class FirstCollection:
    """Progress of the first collection of a training (compilation and first steps), which on the
    CPU takes from seconds to minutes before the first iteration's line."""

    def __init__(self, env, steps: int) -> None:
        self.progress = Progress("[train]", f"first collection ({steps} steps)")
        self.counter = StepCounter(env, steps, "steps", on_total=self.done)
        self.progress.detail = self.counter.detail
        self.progress.__enter__()
        self._open = True

    def done(self, interrupted: bool = False) -> None:
        """End the progress lines: with "done in ..." or, ``interrupted``, silently."""
        if self._open:
            self._open = False
            self.counter.remove()
            self.progress.__exit__(KeyboardInterrupt if interrupted else None, None, None)


def describe(run, log_dir: Path) -> str:
    ranks = f" x {run.world_size} ranks" if run.world_size > 1 else ""
    steps = run.train_cfg["num_steps_per_env"]
    return (f"[train] task {run.task} on {run.device}: {run.num_envs} worlds{ranks} x {steps} steps, "
            f"{run.iterations} iterations ({run.iterations * run.num_envs * run.world_size * steps:,} "
            f"env steps), PPO update '{run.preset.ppo_update}' -> {log_dir}")


def learn(runner, run, log_dir: Path, clock: PhaseClock, is_main: bool, first: "FirstCollection | None" = None,
          warm_start: bool = False) -> int:
    """Train for ``run.iterations``; SIGINT/SIGTERM save a final checkpoint and say what it holds.
    Returns the exit status."""
    from warp_humanoid.rl.distributed import cleanup

    install_stop_signals()
    clock.lap("runner")
    status = 0
    start = runner.current_learning_iteration
    try:
        runner.learn(num_learning_iterations=run.iterations, init_at_random_ep_len=True)
        clock.lap("training")
    except KeyboardInterrupt as e:
        clock.lap("training")
        if first is not None:
            first.done(interrupted=True)
        if is_main:
            path = log_dir / f"model_{runner.current_learning_iteration}.pt"
            runner.save(str(path))
            clock.lap("final save")
            print(f"\n[train] interrupted ({e}): saved {path}{interrupted_note(runner, start, warm_start)}")
        status = 128 + getattr(e, "signum", signal.SIGINT)
    finally:
        cleanup()
    return status


def interrupted_note(runner, start: int, warm_start: bool = False) -> str:
    """What a checkpoint saved on interruption holds when no iteration of this run finished: the
    policy it started from (``start`` > 0: a --resume checkpoint's; ``warm_start``: --init-from's)."""
    if runner.logger.records:
        return ""
    held = ("the --resume checkpoint's policy, unchanged" if start > 0 else
            "the --init-from weights, unchanged" if warm_start else "the untrained policy")
    return f" ({held}: interrupted before the first iteration ended)"


def summary(runner, log_dir: Path, clock: PhaseClock, status: int = 0) -> str:
    """The end of a run (``status`` != 0: stopped by a signal): its checkpoints, its best iteration
    by mean reward, its wall time."""
    names = [Path(p).name for p in runner.saved]
    ckpts = (f"{len(names)} checkpoint{'s' if len(names) != 1 else ''} in {log_dir}: "
             + (", ".join(names) if len(names) <= 6 else f"{', '.join(names[:3])}, ..., {', '.join(names[-2:])}")
             if names else "no checkpoint")
    best = runner.logger.best()
    best_text = (f"best mean reward {best.mean_reward:.3g} at iteration {best.iteration}" if best is not None
                 else "no episode ended, so no mean reward")
    return (f"[train] {'finished' if status == 0 else 'stopped'}: {runner.logger.tot_timesteps:,} steps; {ckpts}; "
            f"{best_text}; "
            f"wall time {clock.elapsed():.1f} s")


def write_timing(clock: PhaseClock, log_dir: Path) -> None:
    print(f"[train] wall clock: {clock.summary()}")
    (log_dir / "timing.json").write_text(json.dumps(clock.to_dict(), indent=2) + "\n")


@tool_main
def main(argv=None) -> int:
    clock = PhaseClock()
    args = parse_args(argv)
    if args.list_tasks:
        list_tasks()
        return 0
    check_before_imports(args)
    print("[train] importing PyTorch, Warp and MuJoCo-Warp ...", flush=True)  # they take seconds: say so first
    import torch
    clock.lap("import torch")  # with argument parsing and the first checks (ms): its own phase
    from warp_humanoid.envs.make import build_env
    from warp_humanoid.rl.distributed import RankInfo, bind_device, rank_device, rank_info
    clock.lap("imports")

    rank = rank_info() if args.distributed else RankInfo(1, 0, 0)
    device = (rank_device(args.device, rank) if args.distributed
              else args.device or ("cuda:0" if torch.cuda.is_available() else "cpu"))
    configure_warp_output(args.verbose, args.device)
    if args.distributed:
        bind_device(device)
    run, ckpt, log_dir = validate(args, device, rank)

    torch.manual_seed(run.rank_seed)
    clock.lap("set-up")
    import warp_humanoid.envs.vec_env  # noqa: F401  (Warp, mujoco_warp: their import is its own phase)
    clock.lap("import simulation")
    with Progress("[train]", f"building the environment ({run.num_envs} worlds on {device})"):
        env = build_env(run.env_cfg, device)
        env.get_observations()
    clock.lap("environment")
    clock.environment_build = env.build_timing
    if rank.is_main:
        write_config(run, log_dir)
    runner = build_runner(run, env, ckpt, args, log_dir, rank.is_main)
    if rank.is_main:
        print(describe(run, log_dir))
    first = FirstCollection(env, run.train_cfg["num_steps_per_env"]) if rank.is_main else None
    try:
        status = learn(runner, run, log_dir, clock, rank.is_main, first, warm_start=bool(args.init_from))
    finally:
        if first is not None:
            first.done()
    if rank.is_main:
        write_timing(clock, log_dir)
        print(summary(runner, log_dir, clock, status))
    return status


if __name__ == "__main__":
    raise SystemExit(main())
