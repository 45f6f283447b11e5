"""Measure a policy with the paper's gait metrics and write them as JSON (and figures).

Thin wrapper of ``warp-humanoid evaluate`` (``warp_humanoid/cli/evaluate.py``)."""

from warp_humanoid.cli.evaluate import main

if __name__ == "__main__":
    raise SystemExit(main())
