"""A freshly trained (one PPO iteration of 2 worlds x 4 steps) and exported ``wbc_deploy``
policy, for the tests of its metadata, the deployment example and the report
(tests/deploy/test_deploy_metadata.py, tests/analysis/test_report.py): the train / play --export
path of the command line, in this process."""

from __future__ import annotations

import importlib
from pathlib import Path


TRAINED_VX_RANGE = (-1.1, 3.0)
"""The v_x command range [m/s] the test policy trains with: wider than the task's (-1.1, 2.8)."""
TRAINED_STEP = 0.0025
"""The physics step [s] it trains at, with ``implicitfast``: the fast recipe's, as the committed
``wbc_deploy`` trained, so that its report covers a training step other than 1 ms."""


def export_wbc_deploy(root: Path) -> Path:
    """Train ``wbc_deploy`` for one iteration on the CPU under ``root`` at ``TRAINED_STEP`` with
    ``implicitfast`` and its v_x command range widened to ``TRAINED_VX_RANGE`` (``--env
    commands.vx_range``) and export it; returns the ``policy.onnx`` path."""
    train = importlib.import_module("warp_humanoid.cli.train")
    play = importlib.import_module("warp_humanoid.cli.play")
    run, out = root / "run", root / "export"
    assert train.main(["--task", "wbc_deploy", "--num-envs", "2", "--max-iterations", "1", "--device", "cpu",
                       "--log-dir", str(run), "--ppo", "num_steps_per_env=4", "--ppo", "num_mini_batches=1",
                       "--timestep", str(TRAINED_STEP), "--env", "integrator=implicitfast",
                       "commands.vx_range=" + ",".join(map(str, TRAINED_VX_RANGE))]) == 0
    assert play.main(["--task", "wbc_deploy", "--checkpoint", str(run / "model_0.pt"), "--num-envs", "1",
                      "--duration", "0.05", "--schedule", "wbc_varying_a", "--device", "cpu", "--export", str(out)]) == 0
    return out / "policy.onnx"
