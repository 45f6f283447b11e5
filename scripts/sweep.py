#!/usr/bin/env python
"""Thin wrapper: ``python scripts/sweep.py`` == ``warp-humanoid sweep`` (warp_humanoid/cli/sweep.py)."""
from warp_humanoid.cli.sweep import main

if __name__ == "__main__":
    raise SystemExit(main())
