"""Which Warp modules one start of training compiles, how long each takes, and which of their
kernels it never launches.

Thin wrapper of ``warp-humanoid profile-start`` (``warp_humanoid/cli/profile_start.py``)."""

from warp_humanoid.cli.profile_start import main

if __name__ == "__main__":
    raise SystemExit(main())
