"""legs -> wbc checkpoint transplant: the widened actor and critic compute what the legs ones did.

CPU only, no environment: the networks are RSL-RL MLPModels built from the project's train
config, and the observations are embedded with the env's layouts block by block (independently
of the name mapping under test).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from warp_humanoid.envs.observations import critic_layout, policy_layout
from warp_humanoid.envs.registry import make_task_config
from warp_humanoid.robot.names import motor_names
from warp_humanoid.rl.checkpoint import read_checkpoint
from warp_humanoid.rl.presets import get_preset
from warp_humanoid.rl.runner import train_config
from warp_humanoid.rl.transplant import column_map, legs_to_wbc_checkpoint, wbc_to_legs_checkpoint

ROOT = Path(__file__).resolve().parents[2]
CKPT = ROOT / "tests/data/sym6_model_966.pt"
WBC_CKPT = ROOT / "policies/wbc_varying/checkpoint.pt"
LEGS, WBC = motor_names("legs"), motor_names("wbc")
N = 256


def _model(n_obs: int, n_out: int, role: str) -> MLPModel:
    cfg = {k: v for k, v in train_config(get_preset("paper"))[role].items() if k != "class_name"}
    obs = TensorDict({"x": torch.zeros(1, n_obs)}, batch_size=[1])
    return MLPModel(obs, {role: ["x"]}, role, n_out, **cfg).eval()


def _loaded(sd: dict, n_out: int, role: str) -> MLPModel:
    m = _model(sd["mlp.0.weight"].shape[1], n_out, role)
    m.load_state_dict(sd, strict=True)
    return m


def _run(m: MLPModel, x: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return m(TensorDict({"x": x}, batch_size=[x.shape[0]]))


def _embed_policy(x: torch.Tensor, clock_legs: bool, clock_wbc: bool, fill: float | None = None) -> torch.Tensor:
    """A wbc policy observation holding legs observation ``x`` in its leg entries (the leg motors
    are the first 12 of the wbc order) and ``fill`` everywhere else (default: random values, far
    from 0)."""
    assert WBC[: len(LEGS)] == LEGS
    src, dst = policy_layout(len(LEGS), clock_legs), policy_layout(len(WBC), clock_wbc)
    out = 5.0 * torch.randn(x.shape[0], dst["vx_cmd"].stop) if fill is None else \
        torch.full((x.shape[0], dst["vx_cmd"].stop), fill)
    for name, s in src.items():
        t = dst[name]
        out[:, t.start:t.start + s.stop - s.start] = x[:, s]
    return out


def _embed_critic(x: torch.Tensor, clock: bool, fill: float | None = None) -> torch.Tensor:
    src, dst = critic_layout(len(LEGS), clock), critic_layout(len(WBC), clock)
    parts = [_embed_policy(x[:, src["policy"]], clock, clock, fill)]
    parts += [x[:, src[name]] for name in dst if name != "policy"]
    return torch.cat(parts, dim=1)


@pytest.fixture(scope="module")
def legs_ckpt() -> dict:
    return read_checkpoint(str(CKPT))


@pytest.fixture(scope="module")
def wbc_ckpt(legs_ckpt) -> dict:
    return legs_to_wbc_checkpoint(legs_ckpt, "sym6", "wbc_varying")


def _legs_obs(sd: dict) -> torch.Tensor:
    """Random observations on the scale the checkpoint's normaliser saw."""
    torch.manual_seed(0)
    mean, std = sd["obs_normalizer._mean"], sd["obs_normalizer._std"]
    return mean + 2.0 * std * torch.randn(N, mean.shape[1])


def test_actor_legs_unchanged_and_arms_zero(legs_ckpt, wbc_ckpt):
    legs = _loaded(legs_ckpt["actor_state_dict"], len(LEGS), "actor")
    wbc = _loaded(wbc_ckpt["actor_state_dict"], len(WBC), "actor")
    x = _legs_obs(legs_ckpt["actor_state_dict"])
    ref = _run(legs, x)
    out = _run(wbc, _embed_policy(x, True, True))
    legs_rows = [WBC.index(m) for m in LEGS]
    arm_rows = [i for i, m in enumerate(WBC) if m not in LEGS]
    assert ref.abs().max() > 0.1  # a trained policy, not a degenerate one
    torch.testing.assert_close(out[:, legs_rows], ref, atol=1e-5, rtol=1e-5)
    assert len(arm_rows) == 2 and out[:, arm_rows].abs().max() == 0.0
    # and independent of the arm observations
    out2 = _run(wbc, _embed_policy(x, True, True))
    torch.testing.assert_close(out2, out, atol=1e-5, rtol=1e-5)


def test_actor_std_and_normaliser(legs_ckpt, wbc_ckpt):
    old, new = legs_ckpt["actor_state_dict"], wbc_ckpt["actor_state_dict"]
    std = old["distribution.std_param"]
    torch.testing.assert_close(new["distribution.std_param"][: len(LEGS)], std)
    torch.testing.assert_close(new["distribution.std_param"][len(LEGS):], std.mean().expand(2))
    dst = policy_layout(len(WBC), True)
    arm = [dst[b].start + WBC.index(m) for b in ("motor_q", "motor_qd", "prev_actions")
           for m in WBC if m not in LEGS]
    assert torch.all(new["obs_normalizer._mean"][0, arm] == 0) and torch.all(new["obs_normalizer._var"][0, arm] == 1)
    assert torch.all(new["obs_normalizer._std"][0, arm] == 1)
    assert new["obs_normalizer.count"] == old["obs_normalizer.count"]


def test_critic_value_unchanged(legs_ckpt, wbc_ckpt):
    legs = _loaded(legs_ckpt["critic_state_dict"], 1, "critic")
    wbc = _loaded(wbc_ckpt["critic_state_dict"], 1, "critic")
    x = _legs_obs(legs_ckpt["critic_state_dict"])
    torch.testing.assert_close(_run(wbc, _embed_critic(x, True)), _run(legs, x), atol=1e-4, rtol=1e-5)


def test_checkpoint_keys_and_fresh_optimizer(legs_ckpt, wbc_ckpt):
    """Iteration 0, and an optimizer state that RSL-RL's Adam (actor then critic parameters, as PPO
    builds it) loads: empty moments, the source's hyperparameters."""
    assert wbc_ckpt["iter"] == 0 and wbc_ckpt["infos"]["transplant"]["source_iter"] == 966
    actor = _loaded(wbc_ckpt["actor_state_dict"], len(WBC), "actor")
    critic = _loaded(wbc_ckpt["critic_state_dict"], 1, "critic")
    opt = torch.optim.Adam(itertools.chain(actor.parameters(), critic.parameters()), lr=1.0)
    opt.load_state_dict(wbc_ckpt["optimizer_state_dict"])
    assert opt.state_dict()["state"] == {}
    assert opt.param_groups[0]["lr"] == legs_ckpt["optimizer_state_dict"]["param_groups"][0]["lr"]


def test_no_clock_legs_to_clock_wbc():
    """A legs policy without clock inputs: the wbc clock columns are new (zero weights)."""
    torch.manual_seed(1)
    n_pol, n_crit = (policy_layout(len(LEGS), False)["vx_cmd"].stop,
                     critic_layout(len(LEGS), False)["passive_q"].stop)
    actor, critic = _model(n_pol, len(LEGS), "actor"), _model(n_crit, 1, "critic")
    for m in (actor, critic):  # non-trivial normaliser statistics
        m.obs_normalizer._mean.normal_()
        m.obs_normalizer._std.uniform_(0.5, 2.0)
    ck = {"actor_state_dict": actor.state_dict(), "critic_state_dict": critic.state_dict(), "iter": 3}
    out = legs_to_wbc_checkpoint(ck, "sym6_noclock", "wbc6")
    wbc = _loaded(out["actor_state_dict"], len(WBC), "actor")
    x = torch.randn(N, n_pol)
    torch.testing.assert_close(_run(wbc, _embed_policy(x, False, True))[:, : len(LEGS)], _run(actor, x),
                               atol=1e-5, rtol=1e-5)


def test_wrong_dims_raise(legs_ckpt, wbc_ckpt):
    with pytest.raises(ValueError, match="policy observations"):
        legs_to_wbc_checkpoint(wbc_ckpt, "sym6", "wbc_varying")  # already wbc-sized
    with pytest.raises(ValueError, match="policy observations"):
        legs_to_wbc_checkpoint(legs_ckpt, "sym6_noclock", "wbc6")  # clock checkpoint, no-clock task
    bad = {**legs_ckpt, "critic_state_dict": {**legs_ckpt["critic_state_dict"],
                                              "mlp.0.weight": legs_ckpt["critic_state_dict"]["mlp.0.weight"][:, :-1]}}
    with pytest.raises(ValueError, match="critic"):
        legs_to_wbc_checkpoint(bad, "sym6", "wbc_varying")


def test_wrong_tasks_raise(legs_ckpt):
    with pytest.raises(ValueError, match="variant 'wbc'"):
        legs_to_wbc_checkpoint(legs_ckpt, "wbc6", "wbc_varying")
    with pytest.raises(ValueError, match="variant 'legs'"):
        legs_to_wbc_checkpoint(legs_ckpt, "sym6", "sym10")
    with pytest.raises(ValueError, match="unknown task"):
        legs_to_wbc_checkpoint(legs_ckpt, "sym6", "no_such_task")


def test_column_map_refuses_to_drop_inputs():
    assert column_map(["a", "b"], ["b", "c", "a"]) == [1, None, 0]
    with pytest.raises(ValueError, match="lacks"):
        column_map(["a", "clock[0]"], ["a"])


def test_tasks_used_have_the_expected_variants():
    assert (make_task_config("sym6").variant, make_task_config("wbc_varying").variant) == ("legs", "wbc")


# ---- wbc -> legs: the narrowed networks compute what the wbc ones do with the arms at rest --------

@pytest.fixture(scope="module")
def wide_ckpt() -> dict:
    return read_checkpoint(str(WBC_CKPT))


@pytest.fixture(scope="module")
def narrow_ckpt(wide_ckpt) -> dict:
    return wbc_to_legs_checkpoint(wide_ckpt, "wbc_varying", "sym6")


def test_narrowed_actor_matches_wbc_actor_with_arms_at_rest(wide_ckpt, narrow_ckpt):
    """Arm angle, velocity and previous action 0 (the legs model's fixed arms): the wbc actor's leg
    outputs, computed by the network itself, equal the narrowed actor's. With the arm entries
    anywhere else they differ, so the folded bias is what makes them agree."""
    wbc = _loaded(wide_ckpt["actor_state_dict"], len(WBC), "actor")
    legs = _loaded(narrow_ckpt["actor_state_dict"], len(LEGS), "actor")
    x = _legs_obs(narrow_ckpt["actor_state_dict"])
    ref = _run(wbc, _embed_policy(x, True, True, fill=0.0))[:, : len(LEGS)]
    out = _run(legs, x)
    assert ref.abs().max() > 0.1
    torch.testing.assert_close(out, ref, atol=1e-4, rtol=1e-5)
    other = _run(wbc, _embed_policy(x, True, True, fill=0.5))[:, : len(LEGS)]
    assert (other - out).abs().max() > 1e-2
    torch.testing.assert_close(narrow_ckpt["actor_state_dict"]["distribution.std_param"],
                               wide_ckpt["actor_state_dict"]["distribution.std_param"][: len(LEGS)])


def test_narrowed_critic_matches_wbc_critic_with_arms_at_rest(wide_ckpt, narrow_ckpt):
    wbc = _loaded(wide_ckpt["critic_state_dict"], 1, "critic")
    legs = _loaded(narrow_ckpt["critic_state_dict"], 1, "critic")
    x = _legs_obs(narrow_ckpt["critic_state_dict"])
    torch.testing.assert_close(_run(legs, x), _run(wbc, _embed_critic(x, True, fill=0.0)), atol=1e-3, rtol=1e-5)
    assert narrow_ckpt["iter"] == 0 and narrow_ckpt["infos"]["transplant"]["source_iter"] == wide_ckpt["iter"]


def test_widen_then_narrow_gives_back_the_legs_checkpoint(legs_ckpt, wbc_ckpt):
    """The widened arm columns have zero weights, so folding them back adds nothing."""
    back = wbc_to_legs_checkpoint(wbc_ckpt, "wbc_varying", "sym6")
    for part in ("actor_state_dict", "critic_state_dict"):
        assert back[part].keys() == legs_ckpt[part].keys()
        for k, v in legs_ckpt[part].items():
            torch.testing.assert_close(back[part][k], v, atol=1e-6, rtol=1e-6)


def test_narrowing_refuses_wrong_inputs(legs_ckpt, wide_ckpt):
    with pytest.raises(ValueError, match="policy observations"):
        wbc_to_legs_checkpoint(legs_ckpt, "wbc_varying", "sym6")  # a legs checkpoint
    with pytest.raises(ValueError, match="expected a 'wbc' task"):
        wbc_to_legs_checkpoint(wide_ckpt, "sym6", "sym6")
    with pytest.raises(ValueError, match=r"clock\[0\], clock\[1\]"):
        wbc_to_legs_checkpoint(wide_ckpt, "wbc_varying", "sym6_noclock")  # only arm inputs may go
