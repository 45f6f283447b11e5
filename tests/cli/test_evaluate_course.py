"""``evaluate --course combined|random`` end to end in C MuJoCo, in this process: the committed
``wbc_omni`` policy, 1 world (the combined course's 33 s, one random draw of 4 s)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from warp_humanoid.envs.commands import COMBINED_COURSE, random_course_commands
from warp_humanoid.envs.registry import make_task_config

ROOT = Path(__file__).resolve().parents[2]
WBC_OMNI = ROOT / "policies/wbc_omni/policy.onnx"


def test_the_combined_course_in_c_mujoco_writes_its_json(script, tmp_path, capsys):
    out = tmp_path / "combined.json"
    assert script("evaluate").main(["--task", "wbc_omni", "--policy", str(WBC_OMNI), "--course", "combined",
                                    "--engine", "mujoco", "--num-envs", "1", "--out", str(out)]) == 0
    m = json.loads(out.read_text())
    assert (m["course"], m["engine"], m["task"], m["num_worlds"], m["duration_s"]) == \
        ("combined", "mujoco", "wbc_omni", 1, 33.0)
    assert [r["name"] for r in m["segments"]] == [s.name for s in COMBINED_COURSE]
    assert m["survival"] == 1.0 and m["falls"] == 0                  # the committed policy walks it
    heading = [r for r in m["segments"] if "heading" in r]
    assert len(heading) == 1 and heading[0]["heading_error_end_rad"] < 0.5
    assert set(m["targets"]) >= {"survival", "vx", "vy", "yaw_rate", "tilt", "clock_agreement", "all"}
    assert "heading left 90 deg" in capsys.readouterr().out


def test_the_top_speed_course_runs_a_schedule_policy_through_its_v_x_command_in_c_mujoco(script, tmp_path):
    from warp_humanoid.envs.commands import TOP_SPEED_COURSE

    out = tmp_path / "top.json"
    assert script("evaluate").main(["--task", "sym6", "--policy", str(ROOT / "policies/sym6/policy.onnx"), "--course",
                                    "top_speed", "--engine", "mujoco", "--num-envs", "1", "--out", str(out)]) == 0
    m = json.loads(out.read_text())
    assert (m["course"], m["task"], m["duration_s"]) == ("top_speed", "sym6", 25.0)
    rows = {r["name"]: r for r in m["segments"]}
    assert list(rows) == [s.name for s in TOP_SPEED_COURSE] and "by_commanded_vx" not in m
    assert rows["6 km/h"]["falls"] == 0 and abs(rows["6 km/h"]["mean_vx"] - 1.667) < 0.15   # its trained speed


def test_random_draws_in_c_mujoco_report_each_draw_and_the_worst(script, tmp_path):
    out = tmp_path / "random.json"
    assert script("evaluate").main(["--task", "wbc_omni", "--policy", str(WBC_OMNI), "--course", "random",
                                    "--draws", "1", "--seed", "3", "--engine", "mujoco", "--num-envs", "1",
                                    "--out", str(out)]) == 0
    m = json.loads(out.read_text())
    assert m["course"] == "random" and m["random"] == {"draws": 1, "seed": 3, "segment_s": 4.0}
    (row,) = m["segments"]
    want = random_course_commands(make_task_config("wbc_omni").commands, 1, 1, seed=3)[0, 0]
    np.testing.assert_array_equal(row["command"], want)
    assert row["world"] == 0 and row["name"] == "w0 draw 0"
    assert m["max_mean_error"] == {a: row[f"mean_error_{a}"] for a in ("vx", "vy", "yaw_rate")}


def test_a_course_runs_with_the_integrator_asked_for(script, tmp_path):
    """``--integrator`` reaches the course's C MuJoCo model and its JSON (the sweep judges a run
    trained with implicitfast at its training step with it); Euler stays the default."""
    import mujoco

    from warp_humanoid.deploy.sim2sim import MujocoEpisode

    assert MujocoEpisode(str(WBC_OMNI), integrator="implicitfast").m.opt.integrator == \
        mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert MujocoEpisode(str(WBC_OMNI)).m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    out = tmp_path / "random.json"
    argv = ["--task", "wbc_omni", "--policy", str(WBC_OMNI), "--course", "random", "--draws", "1", "--engine",
            "mujoco", "--num-envs", "1", "--duration", "1", "--out", str(out), "--overwrite"]
    assert script("evaluate").main(argv + ["--integrator", "implicitfast"]) == 0
    assert json.loads(out.read_text())["integrator"] == "implicitfast"
    assert script("evaluate").main(argv) == 0
    assert json.loads(out.read_text())["integrator"] == "euler"
