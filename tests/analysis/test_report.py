"""``evaluate --report DIR`` builds the sign-off page of a wbc_deploy policy on the CPU (1 world,
1 s per item, one perturbation), and its pieces decide what they should."""

from __future__ import annotations

import json

import pytest

from deploy_policy import export_wbc_deploy
from warp_humanoid.analysis.report import (EVALUATION_STEP, ReportConfig, course_checks, course_prefix,
                                           report_steps, robustness_checks)
from warp_humanoid.envs.commands import COURSE


def test_the_report_runs_at_1_ms_and_at_a_different_training_step():
    assert report_steps(None) == report_steps(0.001) == (EVALUATION_STEP,)
    assert report_steps(0.0025) == (0.001, 0.0025)


def test_a_short_report_cuts_the_course():
    cut = course_prefix(5.0)
    assert [s.name for s in cut] == [s.name for s in COURSE[:2]] and sum(s.duration for s in cut) == 5.0
    assert course_prefix(None) == COURSE


def test_checks_fail_on_a_miss_and_say_nothing_without_samples():
    course = {"survival": 1.0, "tilt_rms_deg": 1.0, "segments": [
        {"mean_error_vx": 0.1, "mean_error_vy": 0.3, "mean_error_yaw_rate": 0.1},
        {"mean_error_vx": None, "mean_error_vy": None, "mean_error_yaw_rate": None}]}
    assert course_checks(course) == {"survival": True, "tracking": False, "pelvis": True}
    course["segments"] = course["segments"][1:]
    assert course_checks(course)["tracking"] is None
    assert robustness_checks({"survival": 0.5, "segment_abs_error": [0.1, 0.25]}) == {"survival": False,
                                                                                      "segments": False}
    assert robustness_checks({"survival": 1.0, "segment_abs_error": [None]})["segments"] is None


def test_report_config_refuses_what_it_cannot_run():
    with pytest.raises(ValueError, match="unknown perturbation"):
        ReportConfig("wbc_deploy", "p.onnx", perturbations=("wind",))
    with pytest.raises(ValueError, match="exported .onnx"):
        ReportConfig("wbc_deploy", "model_0.pt")


@pytest.fixture(scope="module")
def onnx_path(tmp_path_factory):
    return export_wbc_deploy(tmp_path_factory.mktemp("wbc_deploy"))


def test_evaluate_report_writes_the_page_its_figures_and_jsons(onnx_path, tmp_path, script, script_error):
    out = tmp_path / "report"
    args = ["--task", "wbc_deploy", "--policy", str(onnx_path), "--report", str(out), "--num-envs", "1",
            "--duration", "1", "--steady-after", "0", "--perturb", "friction_0.3", "--device", "cpu"]
    assert "drop --physics-dt" in script_error("evaluate", *args, "--physics-dt", "0.001")
    assert "drop --engine mujoco" in script_error("evaluate", *args, "--engine", "mujoco")
    assert not out.exists()
    assert script("evaluate").main(args) == 0
    page = (out / "report.md").read_text()
    for engine in ("warp", "mujoco"):
        assert f"## {engine}, physics step 1 ms" in page
        for kind in ("velocity", "torque_limits", "contacts"):
            assert f"({engine}_1ms_{kind}.png)" in page and (out / f"{engine}_1ms_{kind}.png").stat().st_size > 0
        schedules = json.loads((out / f"{engine}_1ms_schedules.json").read_text())
        assert list(schedules) == ["wbc_varying_a", "wbc_varying_b", "wbc_varying_c", "wbc_varying_d"]
        assert schedules["wbc_varying_a"]["physics_rate"]["physics_dt"] == 0.001
        for m in schedules.values():
            fracs = m["limit_step_fraction_per_segment"]
            assert len(fracs) == len(m["velocity"]["segments"]) and all(0.0 <= f <= 1.0 for f in fracs)
        course = json.loads((out / f"{engine}_1ms_course.json").read_text())
        assert course["duration_s"] == 1.0 and course["engine"] == engine
        robust = json.loads((out / f"{engine}_1ms_robustness.json").read_text())
        assert list(robust["rows"]) == ["friction_0.3"] and robust["schedule"] == "wbc_varying_b"
    assert "| wbc_varying_d |" in page and "| friction_0.3 |" in page and "training step 1 ms" in page
    assert "already holds" in script_error("evaluate", *args)
