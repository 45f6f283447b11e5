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
import re
import signal
import subprocess
import sys
import time
from pathlib import Path



def latest_checkpoint(run_dir: Path) -> Path | None:
    """The ``model_<it>.pt`` with the highest iteration in ``run_dir`` (None if there is none)."""
    found = [(int(m.group(1)), p) for p in run_dir.glob("model_*.pt") if (m := re.fullmatch(r"model_(\d+)\.pt", p.name))]
    return max(found)[1] if found else None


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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", required=True)
    budget = ap.add_mutually_exclusive_group()
    budget.add_argument("--minutes", type=float, default=9.0, help="wall-clock budget of the training part")
    budget.add_argument("--max-iterations", type=int, help="train this many iterations instead of a time budget")
    ap.add_argument("--run-dir", help="training run directory (default: logs/<task>/reproduce)")
    ap.add_argument("--out", help="export and evaluation directory (default: policies/<task>)")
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
    args = ap.parse_args(argv)
    if args.minutes is not None and args.minutes <= 0:
        ap.error("--minutes must be > 0")

    from warp_humanoid.envs.registry import schedule_tasks, task_spec

    task_spec(args.task)  # unknown task -> clear error listing the known ones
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
        raise SystemExit(f"error: no model_*.pt in {run_dir}; train first (without --skip-train)")
    out.mkdir(parents=True, exist_ok=True)
    run = lambda tool, *a: subprocess.run([py, "-m", f"warp_humanoid.cli.{tool}", *a, *dev], check=True)  # noqa: E731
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
