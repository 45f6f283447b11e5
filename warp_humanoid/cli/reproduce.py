"""Train (or continue training) one task within a wall-clock budget, then export and evaluate it.

    python scripts/reproduce.py --task sym6 --minutes 9                  # logs/sym6/reproduce -> policies/sym6
    python scripts/reproduce.py --task sym6 --minutes 9                  # again: continues from the last checkpoint
    python scripts/reproduce.py --task wbc_varying --minutes 9 --timestep 0.0025

One command per step of the reproduction (docs/results.md), made for GPU machines with a time limit
per command: ``scripts/train.py`` runs until the budget is spent and is then interrupted (it saves
the last completed iteration); if the run directory already holds checkpoints, training resumes
from the newest. The newest checkpoint is then exported (``play.py --export``: ONNX + TorchScript,
parity-checked) and evaluated (``evaluate.py``: metrics JSON with the task's targets, figures) at
the paper's 1 ms physics step; a task that draws a schedule per episode (``wbc_varying``) on each
of them (``wbc_varying_a``..``d``).
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import time
from pathlib import Path

from warp_humanoid.cli.errors import UserError, add_debug_option, tool_main
from warp_humanoid.cli.validate import add_output_argument
from warp_humanoid.cli.validate import newest_checkpoint



latest_checkpoint = newest_checkpoint


def train_for(cmd: list[str], seconds: float | None) -> int:
    """Run the training command; after ``seconds`` send it SIGINT (it saves and exits) and wait."""
    proc = subprocess.Popen(cmd)
    try:
        return proc.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        return proc.wait()
    except KeyboardInterrupt:
        proc.send_signal(signal.SIGINT)
        proc.wait()
        raise


@tool_main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", required=True)
    budget = ap.add_mutually_exclusive_group()
    budget.add_argument("--minutes", type=float, default=9.0, help="wall-clock budget of the training part")
    budget.add_argument("--max-iterations", type=int, help="train this many iterations instead of a time budget")
    add_output_argument(ap, "--run-dir", "dir", help="training run directory (default: logs/<task>/reproduce)")
    add_output_argument(ap, "--out", "dir", help="export and evaluation directory (default: policies/<task>)")
    ap.add_argument("--device", help="training/evaluation device (default: CUDA if available)")
    ap.add_argument("--num-envs", type=int, help="training worlds (default: the preset's)")
    ap.add_argument("--timestep", type=float, help="training physics timestep [s] (train.py --timestep)")
    ap.add_argument("--ppo", nargs="+", default=[], metavar="KEY=VALUE", help="preset overrides (train.py --ppo)")
    ap.add_argument("--reward", nargs="+", default=[], metavar="KEY=VALUE",
                    help="reward overrides for training (train.py --reward); evaluation reports the task's metrics")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-envs", type=int, default=16)
    ap.add_argument("--eval-duration", type=float, default=20.0, help="simulated seconds of each evaluation")
    ap.add_argument("--skip-train", action="store_true", help="only export and evaluate the newest checkpoint")
    add_debug_option(ap)
    args = ap.parse_args(argv)
    if args.minutes is not None and args.minutes <= 0:
        ap.error("--minutes must be > 0")

    from warp_humanoid.cli.validate import check_at_least, check_device, check_output_dir, check_positive, check_task
    from warp_humanoid.envs.registry import schedule_tasks

    check_task(args.task)
    for flag, value in (("--num-envs", args.num_envs), ("--eval-envs", args.eval_envs),
                        ("--max-iterations", args.max_iterations)):
        check_at_least(value, flag)
    check_positive(args.eval_duration, "--eval-duration")
    if args.device is not None:
        check_device(args.device)
    check_output_dir(args.run_dir, "--run-dir", overwrite=True)
    check_output_dir(args.out, "--out", overwrite=True)  # reproduce replaces its own export and evaluation
    run_dir = Path(args.run_dir or Path("logs") / args.task / "reproduce")
    out = Path(args.out or Path("policies") / args.task)
    py = sys.executable
    dev = ["--device", args.device] if args.device else []

    if not args.skip_train:
        cmd = [py, "-m", "warp_humanoid.cli.train", "--task", args.task, "--log-dir", str(run_dir), "--seed", str(args.seed), *dev]
        if args.max_iterations:
            cmd += ["--max-iterations", str(args.max_iterations)]
        else:
            cmd += ["--timesteps", str(10**12)]  # the time budget ends the run
        if args.num_envs:
            cmd += ["--num-envs", str(args.num_envs)]
        if args.timestep:
            cmd += ["--timestep", str(args.timestep)]
        if args.ppo:
            cmd += ["--ppo", *args.ppo]
        if args.reward:
            cmd += ["--reward", *args.reward]
        resume = latest_checkpoint(run_dir)
        if resume is not None:
            cmd += ["--resume", str(resume)]
            print(f"[reproduce] continuing from {resume}")
        t0 = time.time()
        rc = train_for(cmd, None if args.max_iterations else 60.0 * args.minutes)
        print(f"[reproduce] training ended (exit {rc}) after {time.time() - t0:.0f} s")
        if rc not in (0, 130):
            return rc

    ckpt = latest_checkpoint(run_dir)
    if ckpt is None:
        raise UserError(f"--run-dir {str(run_dir)!r} holds no model_*.pt; train first (without --skip-train)")
    out.mkdir(parents=True, exist_ok=True)
    run = lambda tool, *a: subprocess.run([py, "-m", f"warp_humanoid.cli.{tool}", *a, *dev, "--overwrite"],  # noqa: E731
                                          check=True)
    run("play", "--task", args.task, "--checkpoint", str(ckpt), "--num-envs", "2", "--duration", "2",
        "--export", str(out))
    onnx = str(out / "policy.onnx")
    common = ["--num-envs", str(args.eval_envs), "--duration", str(args.eval_duration)]
    schedules = schedule_tasks(args.task)  # a task drawing a schedule per episode is measured on each
    if not schedules:
        run("evaluate", "--task", args.task, "--policy", onnx, "--out", str(out / "metrics.json"),
            "--plots", str(out), *common)
    else:
        for sched in schedules:
            run("evaluate", "--task", args.task, "--policy", onnx, "--schedule", sched,
                "--out", str(out / f"metrics_{sched}.json"), "--plots", str(out / sched), *common)
    (out / "checkpoint.txt").write_text(f"{ckpt}\n")
    print(f"[reproduce] {args.task}: exported and evaluated {ckpt} -> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
