"""Run several policies and draw them in one figure, as the paper's comparison figures do.

    # Fig. 15b: the four velocity tracking functions at 10 km/h
    python scripts/compare.py --figure velocity --out fig15b.png \\
        --run exp2=sym10_exp2:policies/sym10_exp2/policy.onnx --run exp05=sym10_exp05:policies/sym10_exp05/policy.onnx \\
        --run min=sym10_min:policies/sym10_min/policy.onnx --run absmod=sym10:policies/sym10/policy.onnx
    # Fig. 17: torques at 6 vs 10 km/h;  Fig. 19: yaw with vs without whole-body coordination
    python scripts/compare.py --figure torques --out fig17.png --run "6 km/h=sym6:..." --run "10 km/h=sym10:..."
    python scripts/compare.py --figure yaw --out fig19.png --run "legs=sym10:..." --run "wbc=wbc10:..."
    # Fig. 23: forwards vs backwards with one policy, on two schedules (@SCHEDULE)
    python scripts/compare.py --figure pitch --out fig23.png \\
        --run forward=wbc_varying:policies/wbc_varying/policy.onnx@wbc_varying_a \\
        --run backward=wbc_varying:policies/wbc_varying/policy.onnx@wbc_varying_d

``--run LABEL=TASK:POLICY[@SCHEDULE]``: POLICY is a ``model_*.pt`` checkpoint or an exported
``.onnx``; each run is simulated deterministically in its own batch of worlds (MuJoCo-Warp).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from warp_humanoid.cli.errors import UserError, tool_main, user_input
from warp_humanoid.cli.validate import add_output_argument
from warp_humanoid.cli.output import Progress, configure_warp_output
from warp_humanoid.cli.rollout_options import parse_rollout_command_line



def parse_run(text: str) -> tuple[str, str, str, str | None]:
    """'LABEL=TASK:POLICY[@SCHEDULE]' -> (label, task, policy, schedule)."""
    label, sep, rest = text.partition("=")
    task, sep2, policy = rest.partition(":")
    if not (sep and sep2 and label and task and policy):
        raise ValueError(f"--run {text!r} must look like LABEL=TASK:POLICY or LABEL=TASK:POLICY@SCHEDULE")
    schedule = None
    if "@" in policy:
        policy, schedule = policy.rsplit("@", 1)
    return label, task, policy, schedule


@tool_main
def main(argv=None) -> int:
    from warp_humanoid.analysis.compare_plots import FIGURES

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", action="append", required=True, metavar="LABEL=TASK:POLICY[@SCHEDULE]")
    ap.add_argument("--figure", choices=sorted(FIGURES), required=True)
    add_output_argument(ap, "--out", "file", required=True, help="output PNG")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("--num-envs", type=int, default=2, help="worlds per run (the longest-lived is drawn)")
    ap.add_argument("--device", default=None)
    ap.add_argument("--title", default="")
    args = parse_rollout_command_line(ap, argv)
    try:
        runs = [parse_run(r) for r in args.run]
    except ValueError as e:
        ap.error(str(e))
    if len({r[0] for r in runs}) != len(runs):
        ap.error("every --run needs its own LABEL")
    from warp_humanoid.cli.validate import (check_at_least, check_device, check_output_file, check_policy,
                                            check_positive, check_schedule, check_task)

    check_at_least(args.num_envs, "--num-envs")
    check_positive(args.duration, "--duration")
    if args.device is not None:
        check_device(args.device)
    for label, task, policy, schedule in runs:
        check_task(task, f"--run {label}: task")
        check_schedule(schedule, f"--run {label}: schedule")
        check_policy(policy, task, f"--run {label}: policy")
    check_output_file(args.out, "--out", args.overwrite)
    configure_warp_output(args.verbose, args.device)

    from warp_humanoid.deploy.policy_io import policy_env
    from warp_humanoid.analysis.rollout import record_rollout

    rollouts = {}
    for label, task, policy, schedule in runs:
        with Progress("[compare]", f"{label}: {args.duration:g} s of {task}"):
            env, act, _ = policy_env(task, policy, args.num_envs, args.duration, args.device, schedule)
            rollouts[label] = record_rollout(env, act, args.duration)
        print(f"[compare] {label}: {task} {policy}" + (f" on {schedule}" if schedule else ""))
    print(f"[compare] wrote {FIGURES[args.figure](rollouts, args.out, title=args.title)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
