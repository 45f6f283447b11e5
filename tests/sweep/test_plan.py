"""Sweep plans (warp_humanoid/sweep/plan.py) and the sweep tool's refusals, before anything starts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from warp_humanoid.sweep.plan import RunSpec, SweepPlan, expand, parse_grid, parse_seeds


def test_seeds():
    assert parse_seeds("0-3") == (0, 1, 2, 3)
    assert parse_seeds("0,2,5") == (0, 2, 5)
    assert parse_seeds("0-1,7") == (0, 1, 7)
    for bad in ("3-1", "a", "-1", "0,0", "1-"):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)


def test_grid_keys_and_values():
    assert parse_grid(["reward.w_torque_limit=-0.3,-1", "timestep=0.001"]) == (
        ("reward.w_torque_limit", ("-0.3", "-1")), ("timestep", ("0.001",)))
    for bad, what in (("foo=1", "a key is"), ("reward=1", "a key is"), ("reward.w_power", "expected KEY="),
                      ("reward.w_power=1,1", "distinct"), ("timestep.x=1", "a key is")):
        with pytest.raises(ValueError, match=what):
            parse_grid([bad])
    with pytest.raises(ValueError, match="given twice"):
        parse_grid(["env.seed=1", "env.seed=2"])


def test_a_tuple_value_goes_in_brackets_and_a_nested_env_key_reaches_train_as_a_dotted_env_override():
    grid = parse_grid(["env.commands.vx_range=[-1.1,2.8],[-1.1, 3.3]", "env.commands.fast_fraction=0,0.3"])
    assert grid == (("env.commands.vx_range", ("-1.1,2.8", "-1.1, 3.3")), ("env.commands.fast_fraction", ("0", "0.3")))
    runs = expand(SweepPlan(("wbc_deploy",), (0,), 1000, grid))
    assert len(runs) == 4
    r = next(r for r in runs if dict(r.overrides) == {"env.commands.vx_range": "-1.1, 3.3",
                                                      "env.commands.fast_fraction": "0.3"})
    assert r.name == "wbc_deploy_s0_vx_range-1.1__3.3_fast_fraction0.3"
    argv = r.train_argv("D")
    assert argv[argv.index("--env") + 1:] == ["commands.vx_range=-1.1, 3.3", "commands.fast_fraction=0.3"]
    for bad, what in (("env.commands.vx_range=[0,1", "without its ']'"), ("env.commands.vx_range=0,1]", r"without its '\['"),
                      ("env.commands.vx_range=[[0,1]]", "do not nest"), ("env.commands.vx_range=[0,1]x", "whole value")):
        with pytest.raises(ValueError, match=what):
            parse_grid([bad])


def test_expand_names_every_combination_and_maps_keys_to_train_flags():
    plan = SweepPlan(("sym6", "wbc6"), (0, 1), 1000, parse_grid(["reward.w_power=-1,-2", "timestep=0.0025"]))
    runs = expand(plan)
    assert len(runs) == 2 * 2 * 2 and len({r.name for r in runs}) == 8
    r = next(r for r in runs if r.task == "wbc6" and r.seed == 1 and dict(r.overrides)["reward.w_power"] == "-2")
    assert r.name == "wbc6_s1_w_power-2_timestep0.0025"
    argv = r.train_argv("D")
    assert argv[:8] == ["--task", "wbc6", "--seed", "1", "--timesteps", "1000", "--log-dir", "D"]
    assert argv[argv.index("--timestep") + 1] == "0.0025"
    assert argv[argv.index("--reward") + 1] == "w_power=-2"
    assert RunSpec.from_dict(r.to_dict()) == r


@pytest.mark.parametrize("argv, message", [
    (["--task", "sym7"], "not a registered task"),
    (["--task", "sym6", "--seeds", "2-0"], "runs backwards"),
    (["--task", "sym6", "--grid", "reward.w_nope=1,2", "--device", "cpu"], "'w_nope' is not a reward field"),
    (["--task", "sym6", "--grid", "env.init_noise_hip=abc", "--device", "cpu"], "is not a float"),
    (["--task", "sym6", "--grid", "timestep=0.003", "--device", "cpu"], "must divide the control period"),
    (["--task", "sym6", "--eval-dts", "0.003"], "must divide the control period"),
    (["--task", "sym6", "--concurrent", "0"], "--concurrent"),
    (["--task", "sym6", "--timesteps", "0"], "trains nothing"),
    (["--task", "sym6", "wbc6", "--baseline", "x.pt"], "name its task"),
    (["--task", "sym6", "--stage", "train", "--promote"], "needs the evaluation"),
    (["--task", "sym6", "--eval-kinds", "gait,speed"], "unknown kind 'speed'"),
    (["--task", "sym6", "--eval-kinds", "gait", "--promote"], "drop --eval-kinds"),
])
def test_refusals_are_one_line_before_anything_starts(script_error, tmp_path, argv, message):
    out = tmp_path / "sweep"
    err = script_error("sweep", *argv, "--out", out)
    assert message in err and err.count("\n") == 1, err
    assert not out.exists()


def test_resume_refusals(script_error, tmp_path):
    err = script_error("sweep", "--resume", tmp_path)
    assert "holds no sweep.json" in err and err.count("\n") == 1
    (tmp_path / "sweep.json").write_text("{}")
    err = script_error("sweep", "--resume", tmp_path, "--task", "sym6")
    assert "drop --task" in err


def test_resume_refuses_to_train_a_gpu_sweep_on_the_cpu(script_error, tmp_path, monkeypatch):
    """A sweep brought back from a GPU host with runs its deadline stopped: ``--resume`` on a host
    without CUDA refuses in one line (they would train on the CPU); ``--stage eval`` passes."""
    from warp_humanoid.cli import sweep
    from warp_humanoid.sweep.training import RunState

    monkeypatch.setattr(sweep, "export_device", lambda device: "cpu")
    runs = [{"name": "sym6_s0", "task": "sym6", "seed": 0, "timesteps": 1000, "overrides": {}, "device": None}]
    desc = {"plan": {"tasks": ["sym6"]}, "runs": runs, "baselines": [], "eval_dts": ["0.001"], "card": "NVIDIA H200"}
    (tmp_path / "sweep.json").write_text(json.dumps(desc))
    RunState("stopped", 100).save(tmp_path / "runs" / "sym6_s0")
    err = script_error("sweep", "--resume", tmp_path, "--promote")
    assert "1 run(s) trained on NVIDIA H200 did not finish" in err and "--stage eval" in err, err
    assert err.count("\n") == 1
    assert sweep.validate(sweep.parse_args(["--resume", str(tmp_path), "--stage", "eval"]))["runs"] == runs
    RunState("failed", 100).save(tmp_path / "runs" / "sym6_s0")    # a failed run is started again too
    assert "did not finish" in script_error("sweep", "--resume", tmp_path)
    RunState("trained", 100).save(tmp_path / "runs" / "sym6_s0")   # nothing left to train: no refusal
    assert sweep.validate(sweep.parse_args(["--resume", str(tmp_path)]))["card"] == "NVIDIA H200"


def test_resume_adds_baselines_once(tmp_path):
    """``--resume DIR --baseline P`` adds P as a row to beat (checked as at a start), once."""
    from warp_humanoid.cli.sweep import parse_args, validate

    (tmp_path / "sweep.json").write_text(json.dumps({"plan": {"tasks": ["sym6"]}, "runs": [], "baselines": [],
                                                     "eval_dts": ["0.001"]}))
    policy = str(Path(__file__).resolve().parents[2] / "policies" / "sym6" / "policy.onnx")
    desc = validate(parse_args(["--resume", str(tmp_path), "--baseline", policy]))
    assert desc["baselines"] == [["sym6", policy]]
    (tmp_path / "sweep.json").write_text(json.dumps(desc))
    assert validate(parse_args(["--resume", str(tmp_path), "--baseline", policy]))["baselines"] == [["sym6", policy]]


def test_a_finetune_stage_keeps_each_parents_task_seed_and_overrides_and_adds_the_grid():
    from warp_humanoid.sweep.plan import finetune_runs

    parents = expand(SweepPlan(("sym10_limits",), (0, 1), 1000, parse_grid(["env.integrator=euler",
                                                                            "reward.w_power=-1,-2"])))
    ckpts = {p.name: f"/s/runs/{p.name}/model_9.pt" for p in parents}
    runs = finetune_runs(parents, ckpts, parse_grid(["timestep=0.001", "env.integrator=implicitfast"]), 500)
    assert len(runs) == len(parents) == 4
    for parent, run in zip(parents, runs):
        assert (run.task, run.seed, run.timesteps, run.init_from) == (parent.task, parent.seed, 500, ckpts[parent.name])
        assert run.name == f"{parent.name}_ft_timestep0.001_integratorimplicitfast"
        o = dict(run.overrides)   # the parent's reward stays, the stage's integrator replaces the parent's
        assert o == {"reward.w_power": dict(parent.overrides)["reward.w_power"], "timestep": "0.001",
                     "env.integrator": "implicitfast"}
        argv = run.train_argv("D")
        assert argv[argv.index("--init-from") + 1] == ckpts[parent.name] and "integrator=implicitfast" in argv
    assert len(finetune_runs(parents[:1], ckpts, (), 500)) == 1   # no grid: one plain continuation per parent


def test_init_from_gives_each_task_its_own_checkpoint(script_error, tmp_path):
    """``--init-from TASK=CKPT ...``: each task's runs warm-start from its checkpoint, a task named
    in none from scratch; one bare CKPT starts every task; bad combinations are refused in one line."""
    from warp_humanoid.cli.sweep import parse_args, validate

    root = Path(__file__).resolve().parents[2] / "policies"
    sym6, wbc6 = str(root / "sym6" / "checkpoint.pt"), str(root / "wbc6" / "checkpoint.pt")

    def runs(*argv):
        desc = validate(parse_args(["--task", "sym6", "wbc6", "--seeds", "0-1", "--device", "cpu", "--timesteps",
                                    "1000", "--out", str(tmp_path / "s"), *argv]))
        return {(d["task"], d["seed"]): d["init_from"] for d in desc["runs"]}

    assert runs("--init-from", f"sym6={sym6}", f"wbc6={wbc6}") == {
        ("sym6", 0): sym6, ("sym6", 1): sym6, ("wbc6", 0): wbc6, ("wbc6", 1): wbc6}
    assert runs("--init-from", f"wbc6={wbc6}") == {("sym6", 0): None, ("sym6", 1): None,
                                                   ("wbc6", 0): wbc6, ("wbc6", 1): wbc6}
    assert set(runs("--init-from", sym6).values()) == {sym6}
    out = tmp_path / "refused"
    for argv, message in ((["--init-from", sym6, wbc6], "name its task"),
                          (["--init-from", f"sym6={sym6}", f"sym6={wbc6}"], "names a task twice"),
                          (["--init-from", f"wbc10={wbc6}"], "'wbc10' is not a --task of this sweep"),
                          (["--init-from", f"wbc6={tmp_path / 'missing.pt'}"], "--init-from")):
        err = script_error("sweep", "--task", "sym6", "wbc6", "--device", "cpu", "--out", out, *argv)
        assert message in err and err.count("\n") == 1, err
        assert not out.exists()


def _parent_sweep(root: Path, with_checkpoint: bool) -> RunSpec:
    import shutil

    parent = RunSpec("sym6_s3_w_power-2", "sym6", 3, 1000, (("reward.w_power", "-2"),))
    root.mkdir()
    (root / "sweep.json").write_text(json.dumps({"plan": {"tasks": ["sym6"]}, "runs": [parent.to_dict()],
                                                 "baselines": [], "eval_dts": ["0.001"]}))
    run = root / "runs" / parent.name
    run.mkdir(parents=True)
    if with_checkpoint:
        shutil.copy(Path(__file__).resolve().parents[2] / "policies/sym6/checkpoint.pt", run / "model_7.pt")
    return parent


def test_from_sweep_plans_one_warm_started_run_per_parent(tmp_path):
    from warp_humanoid.cli.sweep import parse_args, validate

    parent = _parent_sweep(tmp_path / "parent", with_checkpoint=True)
    desc = validate(parse_args(["--from-sweep", str(tmp_path / "parent"), "--grid", "timestep=0.0025",
                                "--timesteps", "2000", "--device", "cpu", "--out", str(tmp_path / "stage")]))
    (run,) = [RunSpec.from_dict(d) for d in desc["runs"]]
    assert run.name == "sym6_s3_w_power-2_ft_timestep0.0025" and (run.task, run.seed) == ("sym6", 3)
    assert run.init_from == str(tmp_path / "parent" / "runs" / parent.name / "model_7.pt")
    assert dict(run.overrides) == {"reward.w_power": "-2", "timestep": "0.0025"}
    assert desc["plan"]["from_sweep"] == str((tmp_path / "parent").resolve()) and desc["plan"]["seeds"] == [3]


def test_from_sweep_refusals(script_error, tmp_path):
    _parent_sweep(tmp_path / "parent", with_checkpoint=False)
    out = tmp_path / "stage"
    err = script_error("sweep", "--from-sweep", tmp_path / "parent", "--out", out)
    assert "no checkpoint yet for sym6_s3_w_power-2" in err and err.count("\n") == 1, err
    err = script_error("sweep", "--from-sweep", tmp_path / "parent", "--task", "sym6", "--seeds", "0", "--out", out)
    assert "drop --task, --seeds" in err, err
    err = script_error("sweep", "--from-sweep", tmp_path / "nowhere", "--out", out)
    assert "holds no sweep.json" in err, err
    assert not out.exists()
