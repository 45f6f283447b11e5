"""Training curves read back from TensorBoard event files as scripts/train.py writes them."""

import json

import numpy as np
import pytest

from warp_humanoid.analysis.training_curves import load_curve, plot_curves, read_scalars, smooth


def _fake_run(path, num_envs, steps_per_env, values, first_iteration=0):
    from torch.utils.tensorboard import SummaryWriter

    path.mkdir(parents=True)
    (path / "config.json").write_text(json.dumps({"num_envs": num_envs, "world_size": 1,
                                                  "train_cfg": {"num_steps_per_env": steps_per_env}}))
    w = SummaryWriter(log_dir=str(path))
    for it, v in enumerate(values, start=first_iteration):
        w.add_scalar("Train/mean_reward", v, it)
    w.close()
    return path


def test_curves_are_read_back_on_an_environment_step_axis(tmp_path):
    run = _fake_run(tmp_path / "a", num_envs=64, steps_per_env=24, values=[1.0, 2.0, 4.0])
    c = load_curve(run, "Train/mean_reward", "clock")
    np.testing.assert_array_equal(c.steps, [0, 64 * 24, 2 * 64 * 24])
    np.testing.assert_allclose(c.values, [1.0, 2.0, 4.0])
    assert "Train/mean_reward" in read_scalars(run)
    with pytest.raises(KeyError, match="has no scalar"):
        load_curve(run, "Train/nope")
    with pytest.raises(FileNotFoundError, match="no TensorBoard event files"):
        read_scalars(tmp_path)


def test_a_resumed_run_joins_its_segments(tmp_path):
    a = _fake_run(tmp_path / "a", 8, 4, [1.0, 2.0])
    b = _fake_run(tmp_path / "b", 8, 4, [5.0, 6.0, 7.0], first_iteration=2)  # train.py --resume a/model_1.pt
    c = load_curve([a, b], "Train/mean_reward", "absmod")
    np.testing.assert_array_equal(c.steps, np.arange(5) * 32)
    np.testing.assert_allclose(c.values, [1.0, 2.0, 5.0, 6.0, 7.0])
    with pytest.raises(ValueError, match="in the order they ran"):
        load_curve([b, a], "Train/mean_reward")
    gpu = _fake_run(tmp_path / "c", 64, 4, [8.0, 9.0], first_iteration=5)  # a faster stage, resumed from b
    c = load_curve([a, b, gpu], "Train/mean_reward")
    np.testing.assert_array_equal(c.steps, [0, 32, 64, 96, 128, 128 + 256, 128 + 512])
    np.testing.assert_allclose(c.values, [1.0, 2.0, 5.0, 6.0, 7.0, 8.0, 9.0])


def test_smoothing_is_a_trailing_mean():
    np.testing.assert_allclose(smooth(np.array([0.0, 2.0, 4.0, 6.0]), 2), [0.0, 1.0, 3.0, 5.0])
    np.testing.assert_allclose(smooth(np.array([3.0, 1.0]), 1), [3.0, 1.0])
    with pytest.raises(ValueError):
        smooth(np.array([1.0]), 0)


def test_seed_groups_plot_to_a_png(tmp_path):
    runs = [_fake_run(tmp_path / f"s{i}", 8, 4, list(np.arange(5) * (i + 1))) for i in range(2)]
    curves = [load_curve(r, "Train/mean_reward", "clock") for r in runs]
    out = plot_curves(curves, tmp_path / "fig.png", window=2)
    assert out.stat().st_size > 1000 and out.read_bytes()[:4] == b"\x89PNG"
