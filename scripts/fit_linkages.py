"""Fit the knee and ankle linkage dimensions so that our kinematics table reproduces Table 4.

Thin wrapper of ``warp-humanoid fit-linkages`` (``warp_humanoid/cli/fit_linkages.py``)."""

from warp_humanoid.cli.fit_linkages import main

if __name__ == "__main__":
    raise SystemExit(main())
