"""Run a trained policy deterministically, print a gait summary, export, record a video.

Thin wrapper of ``warp-humanoid play`` (``warp_humanoid/cli/play.py``)."""

from warp_humanoid.cli.play import main

if __name__ == "__main__":
    raise SystemExit(main())
