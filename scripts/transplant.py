"""Warm start from another task's checkpoint: legs -> wbc, wbc -> legs (``--to-legs``), or between two
observations of one model (``--from-task``/``--to-task``).

Thin wrapper of ``warp-humanoid transplant`` (``warp_humanoid/cli/transplant.py``)."""

from warp_humanoid.cli.transplant import main

if __name__ == "__main__":
    raise SystemExit(main())
