"""Warm start across tasks: inputs the source task held constant get the raw scale and zero
weights, and the networks still compute what they computed on the source task."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from warp_humanoid.robot.names import motor_names
from warp_humanoid.rl.checkpoint import read_checkpoint
from warp_humanoid.rl.presets import get_preset
from warp_humanoid.rl.runner import train_config
from warp_humanoid.rl.transplant import observation_columns
from warp_humanoid.rl.warm_start import constant_columns, neutralise_constant_inputs

ROOT = Path(__file__).resolve().parents[2]
WBC6 = ROOT / "tests/data/wbc6_model_275.pt"


def _net(sd: dict, n_out: int, role: str) -> MLPModel:
    cfg = {k: v for k, v in train_config(get_preset("paper"))[role].items() if k != "class_name"}
    n_obs = sd["mlp.0.weight"].shape[1]
    m = MLPModel(TensorDict({"x": torch.zeros(1, n_obs)}, batch_size=[1]), {role: ["x"]}, role, n_out, **cfg)
    m.load_state_dict(sd, strict=True)
    return m.eval()


def _run(m: MLPModel, x: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return m(TensorDict({"x": x}, batch_size=[x.shape[0]]))


@pytest.fixture(scope="module")
def wbc6():
    return read_checkpoint(WBC6)


def test_committed_one_speed_checkpoint_has_constant_command(wbc6):
    """The real case: wbc6 (6 km/h only) saw v_cmd as a constant, in actor and critic."""
    pol, crit = observation_columns(motor_names("wbc"), True)
    assert [pol[i] for i in constant_columns(wbc6["actor_state_dict"])] == ["vx_cmd[0]"]
    assert [crit[i] for i in constant_columns(wbc6["critic_state_dict"])] == ["vx_cmd[0]"]


def test_neutralised_networks_compute_the_same_on_the_source_task(wbc6):
    fixed, changed = neutralise_constant_inputs(wbc6)
    a0, a1 = _net(wbc6["actor_state_dict"], 14, "actor"), _net(fixed["actor_state_dict"], 14, "actor")
    c0, c1 = _net(wbc6["critic_state_dict"], 1, "critic"), _net(fixed["critic_state_dict"], 1, "critic")
    (col,), (ccol,) = changed["actor"], changed["critic"]
    mean = wbc6["actor_state_dict"]["obs_normalizer._mean"][0, col]
    x = torch.randn(64, a0.mlp[0].in_features) * 2.0
    x[:, col] = mean  # the source task's command
    xc = torch.randn(64, c0.mlp[0].in_features) * 2.0
    xc[:, ccol] = wbc6["critic_state_dict"]["obs_normalizer._mean"][0, ccol]
    assert torch.allclose(_run(a0, x), _run(a1, x), atol=1e-5)
    assert torch.allclose(_run(c0, xc), _run(c1, xc), atol=1e-4)
    # a different command: the original network sees (x - mean) / 0.01 and changes a lot; the
    # neutralised one ignores it until training gives the column weights
    y = x.clone()
    y[:, col] = -1.0
    assert torch.allclose(_run(a1, y), _run(a1, x), atol=1e-6)
    assert (_run(a0, y) - _run(a0, x)).abs().max() > 0.1
    sd = fixed["actor_state_dict"]
    assert sd["obs_normalizer._var"][0, col] == 1.0 and sd["obs_normalizer._std"][0, col] == 1.0
    assert sd["obs_normalizer._mean"][0, col] == mean and sd["obs_normalizer.count"] == wbc6["actor_state_dict"]["obs_normalizer.count"]
    others = [i for i in range(x.shape[1]) if i != col]
    assert torch.equal(sd["mlp.0.weight"][:, others], wbc6["actor_state_dict"]["mlp.0.weight"][:, others])
    assert torch.equal(sd["obs_normalizer._std"][0, others], wbc6["actor_state_dict"]["obs_normalizer._std"][0, others])
    # the source checkpoint is untouched
    assert wbc6["actor_state_dict"]["obs_normalizer._std"][0, col] < 1e-3


def test_varying_inputs_and_networks_without_normaliser_are_left_alone(wbc6):
    sd = {k: v.clone() for k, v in wbc6["actor_state_dict"].items()}
    sd["obs_normalizer._std"][:] = 0.5
    assert constant_columns(sd) == []
    no_norm = {k: v for k, v in sd.items() if not k.startswith("obs_normalizer.")}
    assert constant_columns(no_norm) == []
    ck, changed = neutralise_constant_inputs({"actor_state_dict": no_norm, "critic_state_dict": no_norm})
    assert changed == {"actor": [], "critic": []}
    assert torch.equal(ck["actor_state_dict"]["mlp.0.weight"], no_norm["mlp.0.weight"])


def test_bad_input_is_refused(wbc6):
    with pytest.raises(ValueError, match="min_std must be > 0"):
        neutralise_constant_inputs(wbc6, min_std=0.0)
    with pytest.raises(ValueError, match="no 'critic_state_dict'"):
        neutralise_constant_inputs({"actor_state_dict": wbc6["actor_state_dict"]})


def test_a_sensor_only_checkpoint_names_its_columns_in_its_own_layout():
    """A robust checkpoint whose critic saw a randomization input as constant (made so here, in the
    committed robust policy's critic normaliser): the column is named in the sensor-only layout,
    which the paper layout (72 critic columns) lacks."""
    from warp_humanoid.envs import make_task_config
    from warp_humanoid.envs.observation_layout import observation_layout
    from warp_humanoid.rl.warm_start import NORM_PREFIX, neutralised_column_names

    cfg = make_task_config("wbc_varying_robust")
    lay = observation_layout(motor_names("wbc"), cfg.clock, cfg.observation)
    col = max(i for i, n in enumerate(lay.critic_columns()) if n.startswith("randomization["))
    ckpt = read_checkpoint(ROOT / "policies/wbc_varying_robust/checkpoint.pt")
    critic = dict(ckpt["critic_state_dict"])
    assert critic[NORM_PREFIX + "_std"].numel() == len(lay.critic_columns())
    for buf in ("_std", "_var"):
        critic[NORM_PREFIX + buf] = critic[NORM_PREFIX + buf].clone()
        critic[NORM_PREFIX + buf][..., col] = 0.0
    _, changed = neutralise_constant_inputs({**ckpt, "critic_state_dict": critic})
    names = neutralised_column_names(changed, lay.policy_columns(), lay.critic_columns())
    assert lay.critic_columns()[col] in names["critic"]
    assert all(n.startswith("randomization[") for n in names["critic"])
    paper = observation_layout(motor_names("wbc"), cfg.clock)
    with pytest.raises(ValueError, match="lie outside the task's"):
        neutralised_column_names(changed, paper.policy_columns(), paper.critic_columns())
