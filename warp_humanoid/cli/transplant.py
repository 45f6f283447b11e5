"""Widen a ``legs`` checkpoint (12 motors) into a warm start for a ``wbc`` task (14 motors), or
(``--to-legs``) narrow a ``wbc`` checkpoint into a warm start for a ``legs`` task, or
(``--from-task``/``--to-task``) carry a checkpoint to another task of the same model whose
observation differs (columns matched by name).

    python scripts/transplant.py --from logs/sym6/<stamp>/model_<it>.pt \\
        --legs-task sym6 --wbc-task wbc_varying --out /tmp/wbc_init.pt
    python scripts/train.py --task wbc_varying --init-from /tmp/wbc_init.pt
    python scripts/transplant.py --to-legs --from WBC6_CKPT --wbc-task wbc6 --legs-task sym6 --out /tmp/sym6_init.pt
    python scripts/transplant.py --from policies/wbc_varying_robust/checkpoint.pt \\
        --from-task wbc_varying_robust --to-task wbc_deploy --out /tmp/wbc_deploy_init.pt
    python scripts/train.py --task wbc_deploy --init-from /tmp/wbc_deploy_init.pt

The widened networks compute what the legs networks did (arm inputs enter with zero weights, arm
actions start at 0); the narrowed ones compute what the wbc networks did with the arms held at the
legs model's fixed pose; the observation transplant's compute what the source did (new columns,
e.g. the v_y and yaw-rate commands, enter with zero weights; ``vx_cmd`` becomes ``command[0]``).
See warp_humanoid/rl/transplant.py. Beyond the paper, which trains each task from scratch.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from warp_humanoid.cli.errors import UserError, add_debug_option, tool_main, user_input
from warp_humanoid.cli.validate import add_output_argument
from warp_humanoid.cli.validate import add_overwrite_option

DEFAULT_LEGS_TASK, DEFAULT_WBC_TASK = "sym6", "wbc_varying"
"""Tasks of the legs <-> wbc modes when ``--legs-task`` / ``--wbc-task`` are not given (the flags
default to None, so that the ``--from-task``/``--to-task`` mode can tell they were not given)."""


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--from", dest="src", required=True,
                    help="legs checkpoint (model_*.pt); wbc with --to-legs; a --from-task one with --from-task")
    ap.add_argument("--to-legs", action="store_true", help="narrow a wbc checkpoint to the legs task instead")
    ap.add_argument("--legs-task", default=None,
                    help=f"task the checkpoint was trained on (default: {DEFAULT_LEGS_TASK})")
    ap.add_argument("--wbc-task", default=None, help=f"wbc task to warm-start (default: {DEFAULT_WBC_TASK})")
    ap.add_argument("--from-task", default=None,
                    help="task the checkpoint was trained on, for a transplant to --to-task of the same model "
                         "variant whose observation differs (instead of --legs-task/--wbc-task/--to-legs)")
    ap.add_argument("--to-task", default=None, help="task to warm-start from the --from-task checkpoint")
    add_output_argument(ap, "--out", "file", required=True, help="output checkpoint path")
    add_overwrite_option(ap)
    add_debug_option(ap)
    return ap.parse_args(argv)


def transplant_mode(args: argparse.Namespace) -> tuple[str, str, str]:
    """(mode, source task, target task) of the command line: "observation" (``--from-task`` and
    ``--to-task``), "to_legs" or "to_wbc"; contradictory flag combinations are refused."""
    if args.from_task is None and args.to_task is None:
        legs, wbc = args.legs_task or DEFAULT_LEGS_TASK, args.wbc_task or DEFAULT_WBC_TASK
        return ("to_legs", wbc, legs) if args.to_legs else ("to_wbc", legs, wbc)
    if args.from_task is None or args.to_task is None:
        raise UserError(f"{'--from-task' if args.from_task else '--to-task'} needs "
                        f"{'--to-task' if args.from_task else '--from-task'} too; give both")
    legacy = [f for f, v in (("--to-legs", args.to_legs), ("--legs-task", args.legs_task),
                             ("--wbc-task", args.wbc_task)) if v]
    if legacy:
        raise UserError(f"--from-task/--to-task cannot be combined with {', '.join(legacy)}; use either "
                        "--from-task/--to-task (one model variant) or --legs-task/--wbc-task [--to-legs] "
                        "(legs <-> wbc)")
    return "observation", args.from_task, args.to_task


def _check_tasks(mode: str, src: str, dst: str) -> None:
    """The tasks are registered and, for an observation transplant, fit each other (before any
    checkpoint is read)."""
    from warp_humanoid.cli.validate import check_task

    flags = ("--from-task", "--to-task") if mode == "observation" else \
        ("--wbc-task", "--legs-task") if mode == "to_legs" else ("--legs-task", "--wbc-task")
    check_task(src, flags[0])
    check_task(dst, flags[1])
    if mode == "observation":
        from warp_humanoid.rl.transplant import observation_transplant_maps

        with user_input("--from-task/--to-task: "):
            observation_transplant_maps(src, dst)


def _transplant(mode: str, ckpt: dict, src: str, dst: str) -> dict:
    """The output checkpoint of ``mode`` from ``ckpt`` (trained on ``src``) for task ``dst``."""
    from warp_humanoid.rl.transplant import (legs_to_wbc_checkpoint, observation_transplant_checkpoint,
                                             wbc_to_legs_checkpoint)

    fn = {"observation": observation_transplant_checkpoint, "to_legs": wbc_to_legs_checkpoint,
          "to_wbc": legs_to_wbc_checkpoint}[mode]
    return fn(ckpt, src, dst)


@tool_main
def main(argv=None) -> int:
    args = parse_args(argv)
    from warp_humanoid.cli.validate import check_output_file, check_readable_file

    mode, src, dst = transplant_mode(args)
    _check_tasks(mode, src, dst)
    check_readable_file(args.src, "--from", "checkpoint")
    check_output_file(args.out, "--out", args.overwrite)
    from warp_humanoid.rl.checkpoint import checkpoint_dims, read_checkpoint

    with user_input("--from: "):
        out = _transplant(mode, read_checkpoint(args.src), src, dst)
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(out, path)
    obs, act = checkpoint_dims(out)
    print(f"[transplant] {args.src} ({src}) -> {path} ({dst}: {obs} observations, {act} "
          f"actions); train with: python scripts/train.py --task {dst} --init-from {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
