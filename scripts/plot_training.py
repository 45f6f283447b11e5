"""Plot training curves of one or more runs from their TensorBoard logs (Figs. 11, 24, 25).

Thin wrapper of ``warp-humanoid plot-training`` (``warp_humanoid/cli/plot_training.py``)."""

from warp_humanoid.cli.plot_training import main

if __name__ == "__main__":
    raise SystemExit(main())
