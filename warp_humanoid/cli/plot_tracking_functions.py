"""Draw the four velocity tracking functions against v_x for one command (the paper's Fig. 15a).

    python scripts/plot_tracking_functions.py --cmd-kmh 10 --out docs/figures/fig15a_tracking_functions.png

The curves come from the reward kernel's own function (``warp_humanoid.envs.rewards.funcs.velocity_tracking``)
on the Warp CPU device, so the figure shows what training optimises.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from warp_humanoid.cli.errors import add_debug_option, tool_main
from warp_humanoid.cli.validate import add_output_argument
from warp_humanoid.cli.output import add_verbose_option, configure_warp_output
from warp_humanoid.cli.validate import add_overwrite_option



@tool_main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cmd-kmh", type=float, default=10.0, help="forward command [km/h] (> 0)")
    ap.add_argument("--vx-max", type=float, help="right end of the v_x axis [m/s] (default 1.25 x command)")
    add_output_argument(ap, "--out", "file", required=True, help="output PNG")
    add_overwrite_option(ap)
    add_verbose_option(ap)
    add_debug_option(ap)
    args = ap.parse_args(argv)
    from warp_humanoid.cli.validate import check_output_file

    check_output_file(args.out, "--out", args.overwrite)
    import warp as wp

    configure_warp_output(args.verbose, "cpu")  # it plots on the Warp CPU device

    from warp_humanoid.analysis.plots import plot_tracking_functions

    try:
        with wp.ScopedDevice("cpu"):
            print(plot_tracking_functions(args.cmd_kmh / 3.6, args.out, args.vx_max))
    except ValueError as e:  # the function checks the command and the axis; report them as CLI errors
        ap.error(f"--cmd-kmh {args.cmd_kmh} km/h, --vx-max {args.vx_max}: {e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
