"""Print the kinematics table (our version of the paper's Table 4).

Initial values and limits of the right knee and ankle joint angles and of the motor (crank)
angles that our closed-form IK (Eqs. 1-6) gives for our joint limits and initial pose. All angles
are nominal, relative to the all-zero configuration, in radians. The motor limits are the θ^L, θ^H
of the action scaling, Eq. (7).

    python scripts/kinematics_table.py [--json] [--side r|l] [--compare]
"""

from __future__ import annotations

import argparse
import json

from warp_humanoid.cli.errors import add_debug_option, tool_main

from warp_humanoid.robot.kinematics import kinematics_table
from warp_humanoid.robot.spec import table4

LABELS = {"knee_pitch": "Δβ knee pitch", "knee_motor": "Δα knee crank", "ankle_pitch": "Δθ ankle pitch",
          "ankle_roll": "Δφ ankle roll", "ankle_upper_motor": "Δα upper crank", "ankle_lower_motor": "Δα' lower crank"}


@tool_main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print JSON: {name: {initial, lower, upper}}")
    ap.add_argument("--side", choices=("r", "l"), default="r", help="leg (the paper tabulates the right one)")
    ap.add_argument("--compare", action="store_true", help="also print the paper's Table 4 and the differences")
    add_debug_option(ap)
    args = ap.parse_args(argv)
    table = kinematics_table(side=args.side)
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    paper = table4()
    print(f"{'':18s}{'initial':>10s}{'lower':>10s}{'upper':>10s}" + ("   max |ours - paper|" if args.compare else ""))
    for name, row in table.items():
        line = f"{LABELS[name]:18s}" + "".join(f"{row[k]:10.4f}" for k in ("initial", "lower", "upper"))
        if args.compare and args.side == "r":
            line += f"   {max(abs(row[k] - paper[name][k]) for k in row):.4f}"
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
