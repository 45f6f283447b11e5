"""Train a locomotion policy with RSL-RL PPO on the batched MuJoCo-Warp environment.

Thin wrapper of ``warp-humanoid train`` (``warp_humanoid/cli/train.py``)."""

from warp_humanoid.cli.train import main

if __name__ == "__main__":
    raise SystemExit(main())
