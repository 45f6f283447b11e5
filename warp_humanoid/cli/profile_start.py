"""Which Warp modules one start of training compiles, how long each takes, which kernels each
holds, and which of those kernels the start never launches.

    python scripts/profile_start.py --task wbc_varying --json /tmp/start_profile.json
    python scripts/profile_start.py --task sym6 --num-envs 4 --steps 10 --no-ppo
    warp-humanoid profile-start --cache DIR --device cpu

Runs in an empty kernel cache (a fresh temporary directory, removed afterwards: a cold start),
or in ``--cache DIR`` (kept; run twice to see a warm start). The start is that of ``train --preset
fast``: the fast recipe's environment of ``--task`` with ``--num-envs`` worlds, ``--steps``
control steps of random actions (ended episodes reset inside the step, as in training), a reset
of every world, and one PPO iteration of the fast preset (``--no-ppo``: without it). Prints a
table (module, compile seconds, kernels, launched, never launched) and the totals; ``--json``
writes every module and load. Accounting: ``warp_humanoid/analysis/start_profile.py``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from warp_humanoid.cli.errors import add_debug_option, tool_main
from warp_humanoid.cli.validate import add_output_argument
from warp_humanoid.cli.output import add_verbose_option


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="wbc_varying")
    ap.add_argument("--num-envs", type=int, default=8, help="worlds (default 8)")
    ap.add_argument("--device", default="cpu", help="'cpu', 'cuda' or 'cuda:N' (default cpu)")
    ap.add_argument("--steps", type=int, default=30, help="control steps after the build (default 30)")
    ap.add_argument("--no-ppo", action="store_true", help="skip the PPO iteration after the steps")
    ap.add_argument("--no-prune-kernels", action="store_true",
                    help="compile every kernel of mujoco_warp's modules (EnvConfig.prune_kernels = False)")
    ap.add_argument("--cache", metavar="DIR",
                    help="Warp kernel cache to use and keep (default: a fresh temporary one, i.e. a cold start)")
    add_output_argument(ap, "--json", "file", metavar="PATH", help="write the whole profile (modules, kernels, loads) as JSON")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing --json file")
    ap.add_argument("--rows", type=int, default=0, help="print only the first ROWS modules (0: all)")
    add_verbose_option(ap)
    add_debug_option(ap)
    return ap.parse_args(argv)


@tool_main
def main(argv=None) -> int:
    args = parse_args(argv)
    from warp_humanoid.analysis.start_profile import (kernel_cache, module_profiles, profile_table,
                                                      profile_training_start, start_totals)
    from warp_humanoid.cli.output import configure_warp_output
    from warp_humanoid.cli.validate import check_at_least, check_device, check_output_file, check_task

    check_task(args.task)
    check_at_least(args.num_envs, "--num-envs")
    check_at_least(args.steps, "--steps", 0)
    check_at_least(args.rows, "--rows", 0)
    check_output_file(args.json, "--json", args.overwrite)
    tmp = None if args.cache else tempfile.TemporaryDirectory(prefix="warp_cache_")
    cache = args.cache or tmp.name
    try:
        with kernel_cache(cache):   # before Warp initialises, so that nothing loads from another cache
            configure_warp_output(args.verbose, args.device)
            device = check_device(args.device)
            run = profile_training_start(args.task, args.num_envs, device, args.steps, not args.no_ppo, cache,
                                         prune_kernels=not args.no_prune_kernels)
    finally:
        if tmp is not None:
            tmp.cleanup()
    profiles = module_profiles(run.record)
    print(f"[profile-start] {args.task}, {args.num_envs} worlds on {device}, {args.steps} steps"
          f"{'' if args.no_ppo else ' + 1 PPO iteration'}, kernel cache "
          f"{'empty' if run.cache_was_empty else 'not empty'}; phases: "
          + ", ".join(f"{k} {v:.1f} s" for k, v in run.phases_s.items()))
    print(profile_table(profiles, start_totals(run.record, profiles), args.rows or None))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(run.to_dict(), indent=1) + "\n")
        print(f"[profile-start] wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
