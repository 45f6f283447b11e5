"""What a larger physics timestep does to the closed loops and the dynamics (performance issue).

Thin wrapper of ``warp-humanoid timestep-study`` (``warp_humanoid/cli/timestep_study.py``)."""

from warp_humanoid.cli.timestep_study import main

if __name__ == "__main__":
    raise SystemExit(main())
