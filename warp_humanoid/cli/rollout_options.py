"""The command-line options of a policy rollout, shared by ``play``, ``evaluate`` (and, for the
closing options, ``compare``).

Each option (task, policy, world count, duration, command schedule, device) is defined here once,
with its check (``check_rollout_arguments``); the tools differ only in the policy flag's name and
in the defaults of ``--num-envs`` and ``--duration``.
"""

from __future__ import annotations

import argparse

from warp_humanoid.cli.errors import add_debug_option
from warp_humanoid.cli.output import add_verbose_option
from warp_humanoid.cli.validate import (add_overwrite_option, check_at_least, check_device, check_positive,
                                        check_schedule, check_task)


def add_rollout_arguments(ap: argparse.ArgumentParser, policy_flag: str, policy_help: str, num_envs: int,
                          duration: float) -> None:
    """Add ``--task``, the policy (``policy_flag``, required), ``--num-envs`` (default ``num_envs``),
    ``--duration`` [simulated s] (default ``duration``), ``--schedule`` and ``--device`` to ``ap``."""
    ap.add_argument("--task", required=True)
    ap.add_argument(policy_flag, required=True, help=policy_help)
    ap.add_argument("--num-envs", type=int, default=num_envs)
    ap.add_argument("--duration", type=float, default=duration, help="simulated seconds")
    ap.add_argument("--schedule", metavar="TASK", help="use TASK's command schedule instead (e.g. evaluate the "
                    "wbc_varying policy on wbc_varying_d's schedule)")
    ap.add_argument("--device", default=None, help="'cpu' or 'cuda[:N]' (default: CUDA if available)")


def check_rollout_arguments(args: argparse.Namespace, warp_device: bool) -> None:
    """Check the task, schedule, world count and duration of ``add_rollout_arguments``, and the
    device where the rollout runs on Warp (``warp_device``; C MuJoCo ignores it); UserError otherwise.
    The policy is checked by the tool, which knows what it may be."""
    check_task(args.task)
    check_schedule(args.schedule)
    check_at_least(args.num_envs, "--num-envs")
    check_positive(args.duration, "--duration")
    if warp_device and args.device is not None:
        check_device(args.device)


def parse_rollout_command_line(ap: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """Add the options a rollout tool ends with (``--overwrite``, ``--verbose``, ``--debug``) and
    parse ``argv``; Warp is not imported (the tool checks its input first, then calls
    ``configure_warp_output(args.verbose)``)."""
    add_overwrite_option(ap)
    add_verbose_option(ap)
    add_debug_option(ap)
    return ap.parse_args(argv)


__all__ = ["add_rollout_arguments", "check_rollout_arguments", "parse_rollout_command_line"]
