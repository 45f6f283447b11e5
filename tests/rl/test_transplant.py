"""Checkpoint transplants: legs -> wbc (the widened actor and critic compute what the legs ones did),
wbc -> legs, and between two observations of one model (wbc_varying_robust -> wbc_deploy).

CPU only, no environment: the networks are RSL-RL MLPModels built from the project's train
config, and the observations are embedded with the env's layouts block by block (independently
of the name mapping under test), or, between observations, by the layouts' column names with the
test's own statement of the renamed column.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from warp_humanoid.envs.observation_layout import observation_layout
from warp_humanoid.envs.observations import critic_layout, policy_layout
from warp_humanoid.envs.registry import make_task_config
from warp_humanoid.robot.names import motor_names
from warp_humanoid.rl.checkpoint import read_checkpoint
from warp_humanoid.rl.presets import get_preset
from warp_humanoid.rl.runner import train_config
from warp_humanoid.rl.transplant import (aliased, column_map, legs_to_wbc_checkpoint, observation_transplant_checkpoint,
                                         wbc_to_legs_checkpoint)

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


# ---- one model, two observations: wbc_varying_robust (sensor: vx_cmd) -> wbc_deploy (sensor_omni: command) --------

ROBUST_CKPT = ROOT / "policies/wbc_varying_robust/checkpoint.pt"
RENAMED = {"vx_cmd[0]": "command[0]"}
"""The test's own statement of the one renamed column (the library's is ``COLUMN_ALIASES``)."""


def _columns(task: str) -> tuple[list[str], list[str]]:
    """(policy, critic) column names of ``task``, from its layout."""
    cfg = make_task_config(task)
    lay = observation_layout(motor_names(cfg.variant), bool(cfg.clock), cfg.observation)
    return lay.policy_columns(), lay.critic_columns()


def _by_name(x: torch.Tensor, src: list[str], dst: list[str], renamed: dict[str, str] = RENAMED) -> torch.Tensor:
    """Target observations holding source observations ``x`` in the same-named columns (``renamed``
    where the target lacks the name) and random values far from 0 in the target's other columns."""
    out = 5.0 * torch.randn(x.shape[0], len(dst))
    for i, name in enumerate(src):
        out[:, dst.index(name if name in dst else renamed.get(name, name))] = x[:, i]
    return out


def _double(m: MLPModel) -> MLPModel:
    """``m`` in float64: the comparisons are then exact to round-off far below 1e-6."""
    return m.double()


@pytest.fixture(scope="module")
def robust_ckpt() -> dict:
    return read_checkpoint(str(ROBUST_CKPT))


@pytest.fixture(scope="module")
def deploy_ckpt(robust_ckpt) -> dict:
    return observation_transplant_checkpoint(robust_ckpt, "wbc_varying_robust", "wbc_deploy")


def test_the_tasks_differ_as_the_transplant_assumes():
    (rp, rc), (dp, dc) = _columns("wbc_varying_robust"), _columns("wbc_deploy")
    assert (len(rp), len(rc), len(dp), len(dc)) == (51, 85, 53, 87)
    assert "vx_cmd[0]" in rp and "vx_cmd[0]" not in dp and dp[-3:] == ["command[0]", "command[1]", "command[2]"]
    assert make_task_config("wbc_varying_robust").variant == make_task_config("wbc_deploy").variant == "wbc"


@pytest.mark.parametrize("role, n_out", [("actor", len(WBC)), ("critic", 1)])
def test_observation_transplant_computes_what_the_source_did(robust_ckpt, deploy_ckpt, role, n_out):
    """Source observations placed by name into the target's columns, anything in the new ones: the
    same actions / values (normaliser included). The v_x command matters: placed in ``command[1]``
    instead, the outputs change."""
    key = f"{role}_state_dict"
    src = _double(_loaded(robust_ckpt[key], n_out, role))
    dst = _double(_loaded(deploy_ckpt[key], n_out, role))
    (rp, rc), (dp, dc) = _columns("wbc_varying_robust"), _columns("wbc_deploy")
    old, new = (rp, dp) if role == "actor" else (rc, dc)
    torch.manual_seed(2)
    x = _legs_obs(robust_ckpt[key]).double()
    ref = _run(src, x)
    assert ref.abs().max() > 0.1
    for _ in range(2):  # two draws of the new columns
        torch.testing.assert_close(_run(dst, _by_name(x, old, new).double()), ref, atol=1e-6, rtol=1e-6)
    moved = _run(dst, _by_name(x, old, new, {"vx_cmd[0]": "command[1]"}).double())
    assert (moved - ref).abs().max() > 1e-3


def test_the_command_column_lands_at_command_0(robust_ckpt, deploy_ckpt):
    """``vx_cmd[0]``'s weights and statistics are ``command[0]``'s; v_y and yaw rate start at zero
    weight and the raw scale; the last layers, the std and the sample count are the source's."""
    (rp, rc), (dp, dc) = _columns("wbc_varying_robust"), _columns("wbc_deploy")
    for key, old, new in (("actor_state_dict", rp, dp), ("critic_state_dict", rc, dc)):
        a, b = robust_ckpt[key], deploy_ckpt[key]
        v, c0 = old.index("vx_cmd[0]"), new.index("command[0]")
        rest = [new.index("command[1]"), new.index("command[2]")]
        torch.testing.assert_close(b["mlp.0.weight"][:, c0], a["mlp.0.weight"][:, v], rtol=0, atol=0)
        assert torch.all(b["mlp.0.weight"][:, rest] == 0)
        for stat, fill in (("_mean", 0.0), ("_var", 1.0), ("_std", 1.0)):
            assert b[f"obs_normalizer.{stat}"][0, c0] == a[f"obs_normalizer.{stat}"][0, v]
            assert torch.all(b[f"obs_normalizer.{stat}"][0, rest] == fill)
        assert b["obs_normalizer.count"] == a["obs_normalizer.count"]
        for k in ("mlp.0.bias", "mlp.2.weight", "mlp.4.weight", "mlp.4.bias"):
            torch.testing.assert_close(b[k], a[k], rtol=0, atol=0)
    torch.testing.assert_close(deploy_ckpt["actor_state_dict"]["distribution.std_param"],
                               robust_ckpt["actor_state_dict"]["distribution.std_param"], rtol=0, atol=0)
    assert deploy_ckpt["iter"] == 0 and deploy_ckpt["infos"]["transplant"] == {
        "from_task": "wbc_varying_robust", "to_task": "wbc_deploy", "source_iter": robust_ckpt["iter"]}
    assert robust_ckpt["actor_state_dict"]["mlp.0.weight"].shape[1] == 51  # the source is untouched


def test_observation_transplant_refusals(robust_ckpt, deploy_ckpt, legs_ckpt, wide_ckpt):
    with pytest.raises(ValueError, match="model variant 'legs' and 'wbc_deploy' of 'wbc'"):
        observation_transplant_checkpoint(legs_ckpt, "sym6", "wbc_deploy")
    lost = r"lacks 3 column\(s\) of the source: command\[0\], command\[1\], command\[2\]"
    with pytest.raises(ValueError, match=lost):
        observation_transplant_checkpoint(deploy_ckpt, "wbc_deploy", "wbc_varying_robust")  # v_y, yaw rate lost
    with pytest.raises(ValueError, match=r"'wbc_varying' -> 'wbc_deploy'.*lin_vel\[0\]"):
        observation_transplant_checkpoint(wide_ckpt, "wbc_varying", "wbc_deploy")  # paper: world state lost
    with pytest.raises(ValueError, match="51 policy observations"):
        observation_transplant_checkpoint(robust_ckpt, "wbc_deploy", "wbc_deploy")  # not a wbc_deploy checkpoint
    with pytest.raises(ValueError, match="56 policy observations"):
        observation_transplant_checkpoint(wide_ckpt, "wbc_varying_robust", "wbc_deploy")
    critic = robust_ckpt["critic_state_dict"]
    bad = {**robust_ckpt, "critic_state_dict": {**critic, "mlp.0.weight": critic["mlp.0.weight"][:, :-1]}}
    with pytest.raises(ValueError, match="84 critic"):
        observation_transplant_checkpoint(bad, "wbc_varying_robust", "wbc_deploy")
    with pytest.raises(ValueError, match="unknown task"):
        observation_transplant_checkpoint(robust_ckpt, "wbc_varying_robust", "no_such_task")


def test_aliases_apply_only_where_the_target_lacks_the_name():
    assert aliased(["a", "vx_cmd[0]"], ["command[0]", "a"]) == ["a", "command[0]"]
    assert aliased(["vx_cmd[0]"], ["vx_cmd[0]", "command[0]"]) == ["vx_cmd[0]"]
    with pytest.raises(ValueError, match=r"command\[0\] twice"):
        aliased(["vx_cmd[0]", "command[0]"], ["command[0]"])


def test_same_observation_is_the_identity(robust_ckpt):
    out = observation_transplant_checkpoint(robust_ckpt, "wbc_varying_robust", "wbc_terrain")
    for part in ("actor_state_dict", "critic_state_dict"):
        for k, v in robust_ckpt[part].items():
            torch.testing.assert_close(out[part][k], v, rtol=0, atol=0)


def test_legs_to_wbc_reads_each_tasks_observation():
    """``legs_omni`` -> ``wbc_omni`` (omni observation: as many policy columns as paper's, in other
    places): the columns are matched in the tasks' own layouts, so the outputs agree."""
    torch.manual_seed(3)
    (lp, lc), (wp_, wc) = _columns("legs_omni"), _columns("wbc_omni")
    actor, critic = _model(len(lp), len(LEGS), "actor"), _model(len(lc), 1, "critic")
    for m in (actor, critic):
        m.obs_normalizer._mean.normal_()
        m.obs_normalizer._std.uniform_(0.5, 2.0)
    ck = {"actor_state_dict": actor.state_dict(), "critic_state_dict": critic.state_dict(), "iter": 1}
    out = legs_to_wbc_checkpoint(ck, "legs_omni", "wbc_omni")
    x, xc = torch.randn(N, len(lp)), torch.randn(N, len(lc))
    wbc = _double(_loaded(out["actor_state_dict"], len(WBC), "actor"))
    torch.testing.assert_close(_run(wbc, _by_name(x, lp, wp_).double())[:, : len(LEGS)],
                               _run(_double(actor), x.double()), atol=1e-6, rtol=1e-6)
    wbc_c = _double(_loaded(out["critic_state_dict"], 1, "critic"))
    torch.testing.assert_close(_run(wbc_c, _by_name(xc, lc, wc).double()), _run(_double(critic), xc.double()),
                               atol=1e-6, rtol=1e-6)


def test_cli_observation_mode_writes_the_library_checkpoint(script, robust_ckpt, deploy_ckpt, tmp_path, capsys):
    out = tmp_path / "sub" / "deploy_init.pt"
    assert script("transplant").main(["--from", str(ROBUST_CKPT), "--from-task", "wbc_varying_robust",
                                      "--to-task", "wbc_deploy", "--out", str(out)]) == 0
    assert "--task wbc_deploy --init-from" in capsys.readouterr().out
    saved = read_checkpoint(str(out))
    for part in ("actor_state_dict", "critic_state_dict"):
        for k, v in deploy_ckpt[part].items():
            torch.testing.assert_close(saved[part][k], v, rtol=0, atol=0)


def test_blind_terrain_policy_warm_starts_the_height_scan_task(robust_ckpt):
    """``wbc_terrain`` -> ``wbc_terrain_scan``: the 16 height-scan columns enter with zero weights, so
    the actor computes the blind policy's actions whatever the scan reads."""
    (bp, _), (sp, _) = _columns("wbc_terrain"), _columns("wbc_terrain_scan")
    out = observation_transplant_checkpoint(robust_ckpt, "wbc_terrain", "wbc_terrain_scan")
    scan = [i for i, c in enumerate(sp) if c.startswith("height_scan[")]
    assert len(scan) == 16 and torch.all(out["actor_state_dict"]["mlp.0.weight"][:, scan] == 0)
    src = _double(_loaded(robust_ckpt["actor_state_dict"], len(WBC), "actor"))
    dst = _double(_loaded(out["actor_state_dict"], len(WBC), "actor"))
    torch.manual_seed(5)
    x = _legs_obs(robust_ckpt["actor_state_dict"]).double()
    torch.testing.assert_close(_run(dst, _by_name(x, bp, sp).double()), _run(src, x), atol=1e-6, rtol=1e-6)
