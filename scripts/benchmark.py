"""Throughput of the simulation core and of the full environment, in one run.

Thin wrapper of ``warp-humanoid benchmark`` (``warp_humanoid/cli/benchmark.py``)."""

from warp_humanoid.cli.benchmark import main

if __name__ == "__main__":
    raise SystemExit(main())
