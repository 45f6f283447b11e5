"""Draw the four velocity tracking functions against v_x for one command (the paper's Fig. 15a).

Thin wrapper of ``warp-humanoid plot-tracking-functions`` (``warp_humanoid/cli/plot_tracking_functions.py``)."""

from warp_humanoid.cli.plot_tracking_functions import main

if __name__ == "__main__":
    raise SystemExit(main())
