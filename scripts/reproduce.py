"""Train (or continue training) one task within a wall-clock budget, then export and evaluate it.

Thin wrapper of ``warp-humanoid reproduce`` (``warp_humanoid/cli/reproduce.py``)."""

from warp_humanoid.cli.reproduce import main

if __name__ == "__main__":
    raise SystemExit(main())
