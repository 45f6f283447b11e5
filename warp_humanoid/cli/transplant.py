"""Widen a ``legs`` checkpoint (12 motors) into a warm start for a ``wbc`` task (14 motors), or
(``--to-legs``) narrow a ``wbc`` checkpoint into a warm start for a ``legs`` task.

    python scripts/transplant.py --from logs/sym6/<stamp>/model_<it>.pt \\
        --legs-task sym6 --wbc-task wbc_varying --out /tmp/wbc_init.pt
    python scripts/train.py --task wbc_varying --init-from /tmp/wbc_init.pt
    python scripts/transplant.py --to-legs --from WBC6_CKPT --wbc-task wbc6 --legs-task sym6 --out /tmp/sym6_init.pt

The widened networks compute what the legs networks did (arm inputs enter with zero weights, arm
actions start at 0); the narrowed ones compute what the wbc networks did with the arms held at the
legs model's fixed pose. See warp_humanoid/rl/transplant.py. Beyond the paper, which trains each task
from scratch.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from warp_humanoid.cli.errors import UserError, add_debug_option, tool_main, user_input
from warp_humanoid.cli.validate import add_output_argument
from warp_humanoid.cli.validate import add_overwrite_option



def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--from", dest="src", required=True, help="legs checkpoint (model_*.pt); wbc with --to-legs")
    ap.add_argument("--to-legs", action="store_true", help="narrow a wbc checkpoint to the legs task instead")
    ap.add_argument("--legs-task", default="sym6", help="task the checkpoint was trained on (default: sym6)")
    ap.add_argument("--wbc-task", default="wbc_varying", help="wbc task to warm-start (default: wbc_varying)")
    add_output_argument(ap, "--out", "file", required=True, help="output checkpoint path")
    add_overwrite_option(ap)
    add_debug_option(ap)
    return ap.parse_args(argv)


@tool_main
def main(argv=None) -> int:
    args = parse_args(argv)
    from warp_humanoid.cli.validate import check_output_file, check_readable_file, check_task

    check_task(args.legs_task, "--legs-task")
    check_task(args.wbc_task, "--wbc-task")
    check_readable_file(args.src, "--from", "checkpoint")
    check_output_file(args.out, "--out", args.overwrite)
    from warp_humanoid.rl.checkpoint import checkpoint_dims, read_checkpoint
    from warp_humanoid.rl.transplant import legs_to_wbc_checkpoint, wbc_to_legs_checkpoint

    with user_input("--from: "):
        if args.to_legs:
            out = wbc_to_legs_checkpoint(read_checkpoint(args.src), args.wbc_task, args.legs_task)
        else:
            out = legs_to_wbc_checkpoint(read_checkpoint(args.src), args.legs_task, args.wbc_task)
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(out, path)
    obs, act = checkpoint_dims(out)
    src, dst = (args.wbc_task, args.legs_task) if args.to_legs else (args.legs_task, args.wbc_task)
    print(f"[transplant] {args.src} ({src}) -> {path} ({dst}: {obs} observations, {act} "
          f"actions); train with: python scripts/train.py --task {dst} --init-from {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
