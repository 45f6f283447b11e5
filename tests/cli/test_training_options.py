"""``--physics-dt training`` and ``--integrator training`` read what the policy was trained with:
an ONNX's metadata, a checkpoint's run ``config.json``; unknown or unreadable provenance is a
one-line refusal, never a silent default."""

from __future__ import annotations

import json

import pytest

from warp_humanoid.cli.errors import UserError
from warp_humanoid.cli.validate import PolicyFile, check_integrator_option, check_physics_dt


def _checkpoint(tmp_path, env_cfg=None, raw=None):
    """A ``model_1.pt`` (contents irrelevant: only its folder's ``config.json`` is read)."""
    ckpt = tmp_path / "model_1.pt"
    ckpt.write_bytes(b"")
    if env_cfg is not None or raw is not None:
        (tmp_path / "config.json").write_text(raw if raw is not None else json.dumps({"env_cfg": env_cfg}))
    return PolicyFile(ckpt, "pt")


def test_a_checkpoint_names_its_runs_step_and_integrator(tmp_path):
    policy = _checkpoint(tmp_path, {"timestep": 0.0025, "integrator": "implicitfast"})
    assert check_physics_dt("training", policy, "sym6") == pytest.approx(0.0025)
    assert check_integrator_option("Training", policy) == "implicitfast"


def test_an_onnx_names_them_in_its_metadata(tmp_path):
    policy = PolicyFile(tmp_path / "policy.onnx", "onnx",
                        {"training_physics_dt": "0.0005", "training_integrator": "euler", "control_dt": "0.025"})
    assert check_physics_dt("training", policy, "sym6") == pytest.approx(0.0005)
    assert check_integrator_option("training", policy) == "euler"


@pytest.mark.parametrize("check", [lambda p: check_physics_dt("training", p, "sym6"),
                                   lambda p: check_integrator_option("training", p)])
def test_a_copied_checkpoint_or_a_bare_onnx_is_refused(tmp_path, check):
    for policy in (_checkpoint(tmp_path), PolicyFile(tmp_path / "policy.onnx", "onnx", {"control_dt": "0.025"})):
        with pytest.raises(UserError, match="training: the training .* is unknown"):
            check(policy)


def test_an_unreadable_run_config_is_refused_with_its_flag(tmp_path):
    policy = _checkpoint(tmp_path, raw="{not json")
    with pytest.raises(UserError, match=r"^--integrator training: .*config.json.* is not a run configuration"):
        check_integrator_option("training", policy)
    with pytest.raises(UserError, match=r"^--physics-dt training: .*config.json.* is not a run configuration"):
        check_physics_dt("training", policy, "sym6")


def test_a_runs_trained_config_is_the_task_with_its_recorded_overrides(tmp_path):
    from warp_humanoid.rl.checkpoint import run_trained_config

    ckpt = tmp_path / "model_1.pt"
    ckpt.write_bytes(b"")
    assert run_trained_config(ckpt, "wbc_omni") is None                     # no config.json: unknown
    (tmp_path / "config.json").write_text(json.dumps({"env_cfg": {}}))
    assert run_trained_config(ckpt, "wbc_omni") is None                     # it records no overrides
    overrides = {"timestep": 0.0025, "fields": {"commands.vx_range": [-1.0, 3.3]}, "reward": {}}
    (tmp_path / "config.json").write_text(json.dumps({"env_overrides": overrides}))
    cfg = run_trained_config(ckpt, "wbc_omni")
    assert cfg.commands.vx_range == (-1.0, 3.3) and cfg.timestep == 0.0025
    (tmp_path / "config.json").write_text(json.dumps({"env_overrides": {"fields": {"commands.vx_range": [3, 1]}}}))
    with pytest.raises(ValueError, match=r"config.json.*env_overrides do not apply to task 'wbc_omni'"):
        run_trained_config(ckpt, "wbc_omni")
