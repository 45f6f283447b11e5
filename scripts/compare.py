"""Run several policies and draw them in one figure, as the paper's comparison figures do.

Thin wrapper of ``warp-humanoid compare`` (``warp_humanoid/cli/compare.py``)."""

from warp_humanoid.cli.compare import main

if __name__ == "__main__":
    raise SystemExit(main())
