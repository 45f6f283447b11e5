"""Plot training curves of one or more runs from their TensorBoard logs (Figs. 11, 24, 25).

    python scripts/plot_training.py --run clock=logs/sym6/<stamp_a> --run clock=logs/sym6/<stamp_b> \\
        --run no-clock=logs/sym6_noclock/<stamp_c> --out /tmp/fig11.png
    python scripts/plot_training.py --run logs/sym6/<stamp_a> --list-tags

``LABEL=DIR`` groups runs: runs with the same label (seeds) are drawn as mean and min-max band.
``DIR,DIR2`` is one run in segments, DIR2 resumed from DIR's last checkpoint (``train.py --resume``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from warp_humanoid.cli.errors import UserError, add_debug_option, tool_main, user_input
from warp_humanoid.cli.validate import add_output_argument
from warp_humanoid.cli.validate import add_overwrite_option


DEFAULT_TAGS = ("Train/mean_reward", "Train/mean_episode_length", "Episode_Reward/velocity_tracking")


@tool_main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", action="append", required=True, metavar="[LABEL=]DIR[,DIR2...]",
                    help="run directory (repeatable); DIR,DIR2: one run resumed in a second directory")
    ap.add_argument("--tag", action="append", help=f"scalar tag (repeatable; default: {', '.join(DEFAULT_TAGS)})")
    add_output_argument(ap, "--out", "file", help="output PNG")
    ap.add_argument("--title", default="")
    ap.add_argument("--smooth", type=int, default=1, help="moving-average window in iterations")
    ap.add_argument("--list-tags", action="store_true", help="print the scalar tags of the first run and exit")
    add_overwrite_option(ap)
    add_debug_option(ap)
    args = ap.parse_args(argv)
    from warp_humanoid.analysis.training_curves import load_curve, plot_curves, read_scalars

    runs = []
    for item in args.run:
        label, sep, path = item.partition("=")
        label, path = (label, path) if sep else (Path(item.split(",")[0]).name, item)
        runs.append((label, path.split(",")))
        for d in path.split(","):
            if not Path(d).is_dir():
                raise UserError(f"--run {item!r}: {d!r} is not a directory; give a run directory of train "
                                "(logs/<task>/<stamp>)")
    if args.list_tags:
        print("\n".join(sorted(read_scalars(runs[0][1][0]))))
        return 0
    if not args.out:
        ap.error("--out is required (or --list-tags)")
    from warp_humanoid.cli.validate import check_output_file

    check_output_file(args.out, "--out", args.overwrite)
    curves = [load_curve(path, tag, label) for label, path in runs for tag in (args.tag or DEFAULT_TAGS)]
    print(plot_curves(curves, args.out, args.title, args.smooth))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
