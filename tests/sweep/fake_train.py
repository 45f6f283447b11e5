"""A stand-in for ``warp_humanoid.cli.train`` with its contract as ``sweep/training.py`` uses it,
and no simulation: ``--timesteps`` / ``--max-iterations``, ``--resume CKPT``, ``--log-dir``;
``config.json`` (iterations, worlds, steps per iteration) at the start; one iteration every
``FAKE_ITERATION_S`` seconds, a ``model_<it>.pt`` every iteration; SIGINT saves and exits 130.
With ``FAKE_CACHE`` set, a start that finds no such file first "compiles" for ``FAKE_COMPILE_S``
seconds and then writes it, as a cold Warp kernel cache does."""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import time
from pathlib import Path

NUM_ENVS, STEPS = 4, 6


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timesteps", type=int)
    ap.add_argument("--max-iterations", type=int)
    ap.add_argument("--resume")
    ap.add_argument("--log-dir")
    ap.add_argument("--overwrite", action="store_true")
    args, _ = ap.parse_known_args()
    d = Path(args.log_dir)
    d.mkdir(parents=True, exist_ok=True)
    iters = args.max_iterations or max(1, args.timesteps // (NUM_ENVS * STEPS))
    start = 0
    if args.resume:
        start = int(re.fullmatch(r"model_(\d+)\.pt", Path(args.resume).name).group(1)) + 1
    (d / "config.json").write_text(json.dumps({"task": args.task, "iterations": iters, "num_envs": NUM_ENVS,
                                               "world_size": 1, "train_cfg": {"num_steps_per_env": STEPS},
                                               "env_cfg": {"timestep": None}}))
    it = start
    cache = os.environ.get("FAKE_CACHE")  # a stand-in kernel cache: the first start "compiles"
    if cache and not Path(cache).exists():
        time.sleep(float(os.environ.get("FAKE_COMPILE_S", "0")))
        Path(cache).write_text("compiled")

    def stop(signum, frame):
        (d / f"model_{it}.pt").write_text("stopped")
        sys.exit(130)

    signal.signal(signal.SIGINT, stop)
    print(f"[fake] resume={args.resume} from iteration {start} for {iters}", flush=True)
    for it in range(start, start + iters):
        time.sleep(float(os.environ.get("FAKE_ITERATION_S", "0.2")))
        print(f"Learning iteration {it}/{start + iters}", flush=True)
        (d / f"model_{it}.pt").write_text("done")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
