"""Print the kinematics table (our version of the paper's Table 4).

Thin wrapper of ``warp-humanoid kinematics-table`` (``warp_humanoid/cli/kinematics_table.py``)."""

from warp_humanoid.cli.kinematics_table import main

if __name__ == "__main__":
    raise SystemExit(main())
