"""Widen a ``legs`` checkpoint (12 motors) into a warm start for a ``wbc`` task (14 motors), or

Thin wrapper of ``warp-humanoid transplant`` (``warp_humanoid/cli/transplant.py``)."""

from warp_humanoid.cli.transplant import main

if __name__ == "__main__":
    raise SystemExit(main())
