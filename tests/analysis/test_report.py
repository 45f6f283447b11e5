"""``evaluate --report DIR`` builds the sign-off page of a wbc_deploy policy on the CPU (1 world,
1 s per item, one perturbation, at 1 ms and at its 2.5 ms training step), and its pieces decide
what they should."""

from __future__ import annotations

import json

import pytest

from deploy_policy import TRAINED_STEP, export_wbc_deploy
from warp_humanoid.analysis.report import EVALUATION_STEP, ReportConfig, course_prefix, report_steps, verdict
from warp_humanoid.analysis.targets import Check, task_targets
from warp_humanoid.envs.commands import COURSE, random_courses
from warp_humanoid.envs.registry import make_task_config


def test_the_report_runs_at_1_ms_and_at_a_different_training_step():
    assert report_steps(None) == report_steps(0.001) == (EVALUATION_STEP,)
    assert report_steps(0.0025) == (0.001, 0.0025)


def test_a_short_report_cuts_the_course():
    cut = course_prefix(5.0)
    assert [s.name for s in cut] == [s.name for s in COURSE[:2]] and sum(s.duration for s in cut) == 5.0
    assert course_prefix(None) == COURSE
    per_world = course_prefix(6.0, random_courses(make_task_config("wbc_deploy").commands, 2, 3))
    assert [[s.duration for s in c] for c in per_world] == [[4.0, 2.0], [4.0, 2.0]]


def test_a_missed_check_names_its_value_and_bound():
    checks = {"survival": Check(1.0, 1.0, ">=").to_dict(), "segment_0": Check(0.3, 0.15).to_dict(),
              "pelvis": Check(None, 2.5).to_dict()}
    assert verdict(checks) == "**FAIL**: segment_0 0.300 (<= 0.15), pelvis - (<= 2.5)"
    assert verdict({"survival": Check(1.0, 1.0, ">=").to_dict()}) == "pass"


def test_wbc_deploy_is_judged_by_the_deployment_bar():
    t = task_targets("wbc_deploy")
    assert (t.gait.segment_tol, t.gait.pelvis_rms_deg, t.gait.limit_step_fraction) == (0.15, 2.5, 0.01)
    assert (t.course.velocity_tol, t.course.yaw_rate_tol) == (0.15, 0.2)
    assert (t.robustness.segment_tol, t.robustness.schedules) == (0.2, ("wbc_varying_b",))
    assert t.gait.schedules == ("wbc_varying_a", "wbc_varying_b", "wbc_varying_c", "wbc_varying_d")


def test_a_sweep_judges_wbc_deploy_on_the_schedules_courses_and_perturbations():
    from pathlib import Path

    from warp_humanoid.sweep.evaluation import eval_jobs

    jobs = eval_jobs("wbc_deploy", Path("p.onnx"), Path("eval"), (0.001,), 16, 20.0)
    assert [j.schedule for j in jobs if j.kind == "gait"] == list(task_targets("wbc_deploy").gait.schedules)
    assert [j.course for j in jobs if j.kind == "course"] == ["scripted", "combined", "random"]
    assert {j.schedule for j in jobs if j.kind == "robustness"} == {"wbc_varying_b"}
    assert not [j for j in eval_jobs("wbc_omni", Path("p.onnx"), Path("eval"), (0.001,), 16, 20.0) if j.kind == "gait"]


def test_report_config_refuses_what_it_cannot_run():
    with pytest.raises(ValueError, match="unknown perturbation"):
        ReportConfig("wbc_deploy", "p.onnx", perturbations=("wind",))
    with pytest.raises(ValueError, match="exported .onnx"):
        ReportConfig("wbc_deploy", "model_0.pt")


def test_items_at_the_training_step_step_with_the_training_integrator(monkeypatch):
    """As the sweep judges a policy: 1 ms items step the model's Euler, items at the training step
    the policy's training integrator, in both engines and for every kind of item."""
    import warp_humanoid.analysis.course as course
    import warp_humanoid.analysis.report as report
    import warp_humanoid.analysis.robustness as robustness
    import warp_humanoid.deploy.sim2sim as sim2sim

    cfg = ReportConfig("wbc_deploy", "p.onnx", physics_dts=(0.001, 0.0025), training_integrator="implicitfast")
    assert (cfg.integrator_at(0.001), cfg.integrator_at(0.0025)) == (None, "implicitfast")
    assert ReportConfig("wbc_deploy", "p.onnx").integrator_at(0.0025) is None
    with pytest.raises(ValueError, match="not an integrator"):
        ReportConfig("wbc_deploy", "p.onnx", training_integrator="rk5")
    seen = []

    class Stop(Exception):
        pass

    def capture(kind):
        def fn(*args, **kwargs):
            seen.append((kind, kwargs.get("integrator", args[-1] if kind == "robust" else None)))
            raise Stop
        return fn
    monkeypatch.setattr(sim2sim, "rollout_mujoco", capture("schedule"))
    monkeypatch.setattr(course, "run_course_mujoco", capture("course"))
    monkeypatch.setattr(robustness, "run_mujoco", capture("robust"))
    for dt in (0.001, 0.0025):
        for run in (lambda: report.run_schedule(cfg, "mujoco", "wbc_varying_a", dt),
                    lambda: report.run_course(cfg, "mujoco", dt, "scripted"),
                    lambda: report.run_robustness(cfg, "mujoco", dt, print)):
            with pytest.raises(Stop):
                run()
    assert seen == [("schedule", None), ("course", None), ("robust", None),
                    ("schedule", "implicitfast"), ("course", "implicitfast"), ("robust", "implicitfast")]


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
        for dt, label in ((0.001, "1 ms"), (TRAINED_STEP, "2.5 ms (implicitfast)")):
            tag = f"{engine}_{dt * 1e3:g}ms"
            assert f"## {engine}, physics step {label}\n" in page
            for kind in ("velocity", "torque_limits", "contacts"):
                assert f"({tag}_{kind}.png)" in page and (out / f"{tag}_{kind}.png").stat().st_size > 0
            schedules = json.loads((out / f"{tag}_schedules.json").read_text())
            assert list(schedules) == ["wbc_varying_a", "wbc_varying_b", "wbc_varying_c", "wbc_varying_d"]
            assert schedules["wbc_varying_a"]["physics_rate"]["physics_dt"] == dt
            for m in schedules.values():
                fracs = m["limit_step_fraction_per_segment"]
                assert len(fracs) == len(m["velocity"]["segments"]) and all(0.0 <= f <= 1.0 for f in fracs)
            courses = json.loads((out / f"{tag}_courses.json").read_text())
            assert list(courses) == ["scripted", "combined", "random"]
            assert all(c["duration_s"] == 1.0 and c["engine"] == engine for c in courses.values())
            assert courses["scripted"]["max_mean_error"]["vx"] is None   # 1 s: no sample after the 1 s settling
            assert courses["scripted"]["target_checks"]["vx"]["met"] is False
            robust = json.loads((out / f"{tag}_robustness.json").read_text())
            assert list(robust["rows"]) == ["friction_0.3"] and robust["schedule"] == "wbc_varying_b"
            assert set(robust["rows"]["friction_0.3"]["targets"]) == {"survival", "segments"}
    assert "| wbc_varying_d |" in page and "| friction_0.3 |" in page and "| random |" in page
    assert "training step 2.5 ms" in page and "segment_0" in page   # a 1 s rollout has no steady samples: missed
    assert "items at 1 ms step the model's Euler" in page
    assert "already holds" in script_error("evaluate", *args)
