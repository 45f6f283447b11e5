"""The physics step of an evaluation (``evaluate --physics-dt``) and of training (the ONNX
metadata's ``training_physics_dt``): a bad step is refused in one line before any work; C MuJoCo
at 2.5 ms runs 10 substeps per 25 ms control step, step for step as a hand-written MuJoCo loop;
the Warp env, the course and the robustness rows run at the step asked for; an export names the
step its run trained at, and ``--physics-dt training`` evaluates there."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from warp_humanoid.deploy import sim2sim as s2
from warp_humanoid.robot.mjcf import load_model

ROOT = Path(__file__).resolve().parents[2]
SYM6_ONNX = ROOT / "policies/sym6/policy.onnx"
SYM6_CKPT = ROOT / "tests/data/sym6_model_966.pt"


def test_a_bad_physics_step_is_refused_in_one_line(script_error):
    for dt, says in (("0.003", "must divide the control period 0.025 s"), ("0", "must divide"),
                     ("0.025", "(0, 0.01]"), ("1ms", "neither a physics step in seconds"),
                     ("training", "metadata names no training_physics_dt")):
        for engine in ("warp", "mujoco"):
            err = script_error("evaluate", "--task", "sym6", "--policy", SYM6_ONNX, "--engine", engine,
                               "--physics-dt", dt, "--device", "cpu")
            assert err.startswith(f"error: --physics-dt") and says in err and err.count("\n") == 1, err
    err = script_error("play", "--task", "sym6", "--checkpoint", SYM6_CKPT, "--training-physics-dt", "0.0025")
    assert "give --export DIR too" in err and err.count("\n") == 1


def test_c_mujoco_at_2_5_ms_runs_10_substeps_as_a_plain_mujoco_loop():
    """rollout_mujoco at physics_dt 2.5 ms against the same control law written out: the model at
    2.5 ms, 10 mj_step per control step with ctrl held; the substep record has 10 columns."""
    pol = s2.OnnxRuntimePolicy(SYM6_ONNX)
    meta = pol.metadata
    frames: list = []
    r = s2.rollout_mujoco(pol, 0.25, 1, seed=3, qpos_frames=frames, physics_rate=True, physics_dt=0.0025)
    assert r.physics.physics_dt == 0.0025 and r.physics.substeps == 10 and r.num_steps == 10

    m = load_model(meta["variant"])
    assert m.opt.timestep == pytest.approx(0.001)   # the model's own step: the override is the rollout's
    m.opt.timestep = 0.0025
    d = mujoco.MjData(m)
    s2.reset_to_init(m, d, np.random.default_rng(3), 0.02, 0.02)
    ix = s2.ModelIndex.from_model(m, meta)
    prev = np.zeros(int(meta["num_actions"]))
    for k in range(10):
        obs = s2.observation_from_mujoco(m, d, prev, k * 0.025, 6.0 / 3.6, meta, ix)
        prev, d.ctrl[ix.actuator_ids] = s2.actions_to_targets(pol(obs[None])[0], meta)
        for _ in range(10):
            mujoco.mj_step(m, d)
        np.testing.assert_array_equal(frames[k], d.qpos, err_msg=f"control step {k}")
    assert d.time == pytest.approx(0.25)

    eleven = load_model(meta["variant"])
    eleven.opt.timestep = 0.003
    with pytest.raises(ValueError, match="must divide the control period"):
        s2.check_model_matches(eleven, meta)


def test_evaluate_in_c_mujoco_at_2_5_ms_writes_the_step(tmp_path):
    """The command line the sweep runs as a subprocess: the JSON's top level names the step."""
    out = tmp_path / "m.json"
    r = subprocess.run([sys.executable, str(ROOT / "scripts/evaluate.py"), "--task", "sym6", "--policy", str(SYM6_ONNX),
                        "--engine", "mujoco", "--physics-dt", "0.0025", "--num-envs", "1", "--duration", "0.5",
                        "--steady-after", "0", "--out", str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    m = json.loads(out.read_text())
    assert m["physics_dt"] == 0.0025 and m["engine"] == "mujoco"
    assert m["physics_rate"]["physics_dt"] == 0.0025 and m["physics_rate"]["substeps_per_control_step"] == 10


def test_warp_evaluate_at_2_5_ms(script, tmp_path):
    out = tmp_path / "w.json"
    assert script("evaluate").main(["--task", "sym6", "--policy", str(SYM6_ONNX), "--physics-dt", "0.0025",
                                    "--num-envs", "1", "--duration", "0.5", "--steady-after", "0", "--device", "cpu",
                                    "--out", str(out)]) == 0
    m = json.loads(out.read_text())
    assert m["physics_dt"] == 0.0025 and m["engine"] == "warp"
    assert m["physics_rate"]["substeps_per_control_step"] == 10 and m["duration_s"] == pytest.approx(0.5)


def test_course_and_robustness_rows_run_at_the_step_asked_for():
    from warp_humanoid.analysis.course import run_course_mujoco
    from warp_humanoid.analysis.robustness import MujocoPerturbation, get_perturbation, robustness_table
    from warp_humanoid.envs.commands import CourseSegment

    rec = run_course_mujoco(ROOT / "policies/wbc_omni/policy.onnx", 1, course=(CourseSegment("walk", 0.5, 0, 0, 0.25),),
                            physics_dt=0.0005)
    assert rec.physics_dt == 0.0005 and rec.t.shape == (10,)
    table = robustness_table("sym6", str(SYM6_ONNX), ["latency_30ms"], "mujoco", 1, 0.5, None, log=lambda _: None,
                             physics_dt=0.0025)
    assert table["physics_dt"] == 0.0025 and set(table["rows"]) == {"latency_30ms"}
    pol = s2.OnnxRuntimePolicy(SYM6_ONNX)
    at_1ms = MujocoPerturbation(get_perturbation("latency_30ms").randomization(), pol.metadata)
    with pytest.raises(ValueError, match="same physics_dt"):    # its latency would count 1 ms substeps
        s2.rollout_mujoco(pol, 0.1, perturb=at_1ms, physics_dt=0.0025)


def test_export_names_the_training_step_and_evaluate_runs_there(script, script_error, tmp_path):
    """play --export reads the step from the run's config.json (the fast recipe's 2.5 ms here);
    ``--physics-dt training`` evaluates the export there; a copied checkpoint's step is unknown
    unless --training-physics-dt names it, which must agree with a config.json."""
    from warp_humanoid.deploy.export import read_onnx_metadata
    from warp_humanoid.rl.checkpoint import run_integrator, run_physics_dt

    run = tmp_path / "run"
    run.mkdir()
    ckpt = run / "model_966.pt"
    shutil.copy(SYM6_CKPT, ckpt)
    assert run_physics_dt(ckpt) is None and run_integrator(ckpt) is None
    (run / "config.json").write_text(json.dumps({"env_cfg": {"timestep": None, "decimation": 25}}))
    assert run_physics_dt(ckpt) == 0.001                 # None: the model's step
    assert run_integrator(ckpt) == "euler"               # written before the field: the model's Euler
    (run / "config.json").write_text(json.dumps({"env_cfg": {"timestep": 0.0025, "decimation": 10,
                                                             "integrator": "implicitfast"}}))
    assert run_physics_dt(ckpt) == 0.0025 and run_integrator(ckpt) == "implicitfast"

    err = script_error("play", "--task", "sym6", "--checkpoint", ckpt, "--export", tmp_path / "x",
                       "--training-physics-dt", "0.001")
    assert "disagrees with the run's config.json" in err and not (tmp_path / "x").exists()
    assert script("play").main(["--task", "sym6", "--checkpoint", str(ckpt), "--num-envs", "1", "--duration", "0.25",
                                "--device", "cpu", "--export", str(tmp_path / "exp")]) == 0
    meta = read_onnx_metadata(tmp_path / "exp/policy.onnx")
    assert meta["training_physics_dt"] == 0.0025 and meta["physics_dt"] == 0.001
    assert meta["training_integrator"] == "implicitfast"

    out = tmp_path / "m.json"
    assert script("evaluate").main(["--task", "sym6", "--policy", str(tmp_path / "exp/policy.onnx"), "--engine",
                                    "mujoco", "--physics-dt", "training", "--num-envs", "1", "--duration", "0.25",
                                    "--steady-after", "0", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["physics_dt"] == 0.0025
    assert json.loads(out.read_text())["integrator"] == "euler"     # the judge's default, whatever it trained with
    assert script("evaluate").main(["--task", "sym6", "--policy", str(tmp_path / "exp/policy.onnx"), "--engine",
                                    "mujoco", "--physics-dt", "training", "--integrator", "training", "--num-envs",
                                    "1", "--duration", "0.25", "--steady-after", "0", "--out", str(out),
                                    "--overwrite"]) == 0
    assert json.loads(out.read_text())["integrator"] == "implicitfast"
