"""Ranking and promotion rules of the sweep (warp_humanoid/sweep/leaderboard.py, promote.py) and the
gathering of evaluation JSONs into a row's targets."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from warp_humanoid.analysis.targets import Check, GaitTargets, TerrainTargets, TerrainTest, gait_checks, terrain_checks
from warp_humanoid.envs.terrain import TEST_TERRAINS
from warp_humanoid.sweep.evaluation import eval_jobs, resolve_dts
from warp_humanoid.sweep.leaderboard import Row, gathered_checks, rank, to_markdown, write_leaderboard
from warp_humanoid.sweep.promote import decide, dropped_files, recipe_lines, warp_targets_lost


def _row(run, met: int, missed: int, ratio=0.5, task="sym6", source="sweep") -> Row:
    checks = {f"t{i}@1ms": Check(ratio, 1.0) for i in range(met)}
    checks.update({f"m{i}@1ms": Check(2.0, 1.0) for i in range(missed)})
    return Row(run, task, 0, {}, 10, 1.0, "card", "abc", "trained", checks, source)


def test_check_ratio_and_met():
    assert Check(0.05, 0.1).met and Check(0.05, 0.1).ratio == 0.5
    assert not Check(0.2, 0.1).met and Check(0.2, 0.1).ratio == 2.0
    assert Check(0.9, 0.85, ">=").met and abs(Check(0.85, 0.85, ">=").ratio - 1.0) < 1e-9
    assert not Check(0.75, 1.0, ">=").met and Check(0.75, 1.0, ">=").ratio > 1.0
    assert not Check(None, 1.0).met and Check(None, 1.0).ratio == 10.0


def test_rank_by_targets_met_then_score_then_name():
    rows = [_row("b", 3, 1, 0.5), _row("a", 3, 1, 0.5), _row("c", 4, 0, 0.9), _row("d", 3, 1, 0.1),
            _row("x", 1, 0, task="wbc6")]
    ranked = rank(rows)
    assert [r.run for r in ranked if r.task == "sym6"] == ["c", "d", "a", "b"]
    assert [r.rank for r in ranked if r.task == "sym6"] == [1, 2, 3, 4]
    assert next(r for r in ranked if r.task == "wbc6").rank == 1
    md = to_markdown(ranked)
    assert "## sym6" in md and "## wbc6" in md and "| 1 | c |" in md


def test_promotion_never_loses_a_target_the_committed_policy_meets():
    committed = _row("committed_sym6", 2, 1, 0.9, source="committed")
    committed.checks["only_committed@1ms"] = Check(0.1, 1.0)
    better = _row("s0", 4, 0, 0.2)      # more targets met, but misses the committed one's extra target
    [dec] = decide(rank([committed, better]))
    assert dec.row is None and "only_committed@1ms" in dec.reason
    better.checks["only_committed@1ms"] = Check(0.5, 1.0)
    [dec] = decide(rank([committed, better]))
    assert dec.row is better
    [dec] = decide(rank([_row("committed_sym6", 9, 0, 0.1, source="committed"), _row("s1", 2, 5)]))
    assert dec.row is None and "committed policy ranks first" in dec.reason



def test_promotion_never_loses_a_target_the_committed_policy_meets_in_mujoco_warp(tmp_path):
    """The Warp side of the rule: the candidate's MuJoCo-Warp course files against the committed
    directory's, by the course targets of the task (the steering bar: survival 100 %, 0.15 m/s)."""
    jobs = eval_jobs("legs_omni", tmp_path / "policy.onnx", tmp_path, (0.001, 0.0025), 4, 20.0)
    committed, candidate = tmp_path / "committed", tmp_path / "candidate"
    good = {"survival": 1.0, "max_mean_error": {"vx": 0.1, "vy": 0.1, "yaw_rate": 0.1}, "tilt_rms_deg": 1.0,
            "clock_agreement": [0.9, 0.9]}
    for d in (committed, candidate):
        d.mkdir()
        for name in ("course_warp.json", "course_random_warp.json"):
            (d / name).write_text(json.dumps(good))
    (candidate / "course_combined_warp.json").write_text(json.dumps({**good, "survival": 0.5}))
    assert warp_targets_lost("legs_omni", jobs, candidate, committed) == []   # no committed file: not compared
    fell = {**good, "survival": 0.875, "max_mean_error": {**good["max_mean_error"], "vx": 0.3}}
    (candidate / "course_random_warp.json").write_text(json.dumps(fell))
    assert warp_targets_lost("legs_omni", jobs, candidate, committed) == ["course_random_survival@1ms",
                                                                         "course_random_vx@1ms"]
    (committed / "course_random_warp.json").write_text(json.dumps(fell))     # the committed one missed them too
    assert warp_targets_lost("legs_omni", jobs, candidate, committed) == []

def test_gathered_checks_read_each_jobs_json(tmp_path):
    """sym6's jobs at 1 ms and 2.5 ms: segments@<dt> is the worst segment of that step; a job that
    wrote nothing misses its targets."""
    jobs = eval_jobs("sym6", tmp_path / "p.onnx", tmp_path, resolve_dts(("0.001", "training"), 0.0025), 1, 2.0)
    assert [j.name for j in jobs] == ["gait_sym6_1ms", "gait_sym6_2.5ms"]
    metrics = {"survival": 1.0, "velocity": {"segments": [{"cmd": 1.667, "mean_vx": 1.60}]},
               "gait": {"frequency_hz": {"left": 2.0, "right": 2.05}, "clock_agreement": {"left": 0.9, "right": 0.95}},
               "pelvis": {"roll_rms_deg": 1.0, "pitch_rms_deg": 0.5, "yaw_rms_deg": 2.5}, "overlap_events": 0,
               "symmetry": {"hip_pitch": {"mean_abs_dmu": 0.01, "mean_abs_dsigma": 0.02}}}
    (tmp_path / "gait_sym6_1ms.json").write_text(json.dumps(metrics))
    checks = gathered_checks("sym6", jobs)
    assert checks["segments@1ms"].met and abs(checks["segments@1ms"].value - 0.067) < 1e-9
    assert not checks["pelvis@1ms"].met          # yaw 2.5 deg RMS: sym6 bounds roll, pitch and yaw at 2 deg
    assert checks["symmetry@1ms"].met and checks["clock_agreement@1ms"].value == 0.9
    assert not any(c.met for k, c in checks.items() if k.endswith("@2.5ms"))
    assert set(gait_checks(metrics, GaitTargets(limit_step_fraction=0.01))) >= {"limit_hits", "segment_0"}


def test_robust_and_steering_jobs_follow_the_task_targets(tmp_path):
    robust = eval_jobs("wbc_varying_robust", tmp_path / "p.onnx", tmp_path, (0.001, 0.0025), 1, 2.0)
    gait = [j for j in robust if j.kind == "gait"]
    assert {j.schedule for j in gait} == {f"wbc_varying_{x}" for x in "abcd"} and len(gait) == 8
    rob = [j for j in robust if j.kind == "robustness"]
    assert {j.schedule for j in rob} == {"wbc_varying_a", "wbc_varying_b"} and all(j.physics_dt == 0.001 for j in rob)
    steer = eval_jobs("wbc_omni", tmp_path / "p.onnx", tmp_path, (0.001,), 1, 2.0)
    assert [j.course for j in steer] == ["scripted", "combined", "random"]
    terrain = [j for j in eval_jobs("wbc_terrain", tmp_path / "p.onnx", tmp_path, (0.001, 0.0025), 1, 2.0)
               if j.kind == "terrain"]
    assert [j.terrain for j in terrain] == list(TEST_TERRAINS) and all(j.physics_dt == 0.001 for j in terrain)
    assert not [j for j in robust if j.kind == "terrain"]


def test_terrain_checks_follow_each_test(tmp_path):
    """A terrain report (evaluate --terrain's JSON) on schedule b: the slope bounds only its 4 km/h
    segment, the steps only survival, rough ground the pelvis tilt."""
    (job,) = [j for j in eval_jobs("wbc_terrain", tmp_path / "p.onnx", tmp_path, (0.001,), 1, 2.0)
              if j.terrain == "slope_up_10deg"]
    segs = [{"cmd": c, "mean_vx": v} for c, v in ((0.0, 0.3), (2 / 3.6, 0.2), (4 / 3.6, 4 / 3.6 - 0.15), (6 / 3.6, 0.5))]
    job.out.write_text(json.dumps({"survival": 1.0, "velocity": segs,
                                   "pelvis_tilt_deg": {"roll_rms_deg": 4.0, "pitch_rms_deg": 1.0}}))
    checks = gathered_checks("wbc_terrain", [job])
    assert set(checks) == {"terrain_slope_up_10deg_survival@1ms", "terrain_slope_up_10deg_speed@1ms",
                           "terrain_slope_up_10deg_loop_residual@1ms"}
    assert checks["terrain_slope_up_10deg_loop_residual@1ms"].value is None  # not measured: missed
    assert not checks["terrain_slope_up_10deg_loop_residual@1ms"].met
    assert checks["terrain_slope_up_10deg_speed@1ms"].met
    assert abs(checks["terrain_slope_up_10deg_speed@1ms"].value - 0.15) < 1e-9
    rough = TerrainTest("rough_3cm", pelvis_rms_deg=3.0)
    got = terrain_checks({"survival": 0.9, "velocity": segs, "pelvis_tilt_deg": {"roll_rms_deg": 4.0,
                                                                                  "pitch_rms_deg": 1.0}}, rough)
    assert not got["survival"].met and not got["pelvis"].met and got["pelvis"].value == 4.0
    assert terrain_checks({"survival": 0.96}, TerrainTest("steps_up_6cm", survival=0.95))["survival"].met


def test_leaderboard_files(tmp_path):
    j, m = write_leaderboard([_row("a", 1, 1), _row("b", 2, 0)], tmp_path)
    data = json.loads(j.read_text())["rows"]
    assert [r["run"] for r in data] == ["b", "a"] and data[0]["targets_met"] == 2
    assert "MISS" in m.read_text()


def test_committed_names_are_the_ones_the_repository_reads(tmp_path):
    from warp_humanoid.sweep.promote import committed_name

    jobs = {j.name: j for j in eval_jobs("wbc_varying_robust", tmp_path / "p.onnx", tmp_path, (0.001, 0.0025), 1, 2.0)}
    assert committed_name(jobs["gait_wbc_varying_a_1ms"], "wbc_varying_robust", "mujoco") == \
        "metrics_mujoco_wbc_varying_a.json"
    assert committed_name(jobs["gait_wbc_varying_a_2.5ms"], "wbc_varying_robust", "warp") == \
        "metrics_wbc_varying_a_2.5ms.json"
    assert committed_name(jobs["robust_wbc_varying_b_kp_-30_1ms"], "wbc_varying_robust", "mujoco") == \
        "robustness_mujoco_wbc_varying_b.json"
    steer = {j.course: j for j in eval_jobs("wbc_omni", tmp_path / "p.onnx", tmp_path, (0.001,), 1, 2.0)}
    assert committed_name(steer["scripted"], "wbc_omni", "mujoco") == "course_mujoco.json"
    assert committed_name(steer["combined"], "wbc_omni", "warp") == "course_combined_warp.json"
    [sym6] = eval_jobs("sym6", tmp_path / "p.onnx", tmp_path, (0.001,), 1, 2.0)
    assert committed_name(sym6, "sym6", "mujoco") == "metrics_mujoco.json"


def test_a_terrain_judge_on_another_ground_names_it(tmp_path, monkeypatch):
    """TerrainTargets.geometry reaches evaluate (--terrain-geometry), the job's file and the committed
    file name, so an evaluation on one ground is never read as one on another; an unknown ground is
    refused."""
    import warp_humanoid.analysis.targets as targets
    from warp_humanoid.sweep.promote import committed_name

    base = targets.task_targets("wbc_terrain")
    assert base.terrain.geometry == "boxes"  # the committed judge: vertical risers, no per-prism contacts
    jobs_of = {}
    for g in (None, "boxes", "heightfield"):
        t = replace(base, terrain=replace(base.terrain, geometry=g))
        monkeypatch.setattr(targets, "task_targets", lambda task, t=t: t)
        jobs_of[g] = [j for j in eval_jobs("wbc_terrain", tmp_path / "p.onnx", tmp_path, (0.001,), 1, 2.0)
                      if j.kind == "terrain"]
    own = jobs_of[None]
    for g, jobs in jobs_of.items():
        assert [j.terrain for j in jobs] == list(TEST_TERRAINS) and all(j.geometry == g for j in jobs)
        if g is None:
            assert jobs[0].name == "terrain_slope_up_10deg_1ms" and "--terrain-geometry" not in jobs[0].argv
            assert committed_name(jobs[0], "wbc_terrain", "warp") == "terrain_slope_up_10deg_warp.json"
        else:
            assert jobs[0].argv[jobs[0].argv.index("--terrain-geometry") + 1] == g
            assert jobs[0].name == f"terrain_slope_up_10deg_{g}_1ms" and jobs[0].out.name != own[0].out.name
            assert committed_name(jobs[0], "wbc_terrain", "mujoco") == f"terrain_slope_up_10deg_{g}_mujoco.json"
    with pytest.raises(ValueError, match="TerrainTargets.geometry must be one of boxes, heightfield"):
        TerrainTargets((), geometry="sand")


def test_running_targets_need_an_aerial_phase_and_no_stance_touchdown():
    t = GaitTargets(aerial_phase=True, no_stance_touchdown=True)
    walk = {"gait": {"aerial_fraction": 0.006},
            "physics_rate": {"contact": {"stance_touchdowns": {"left": 0, "right": 0}}}}
    run = {"gait": {"aerial_fraction": 0.12},
           "physics_rate": {"contact": {"stance_touchdowns": {"left": 0, "right": 2}}}}
    cw, cr = gait_checks(walk, t), gait_checks(run, t)
    assert not cw["aerial_phase"].met and cw["no_stance_touchdown"].met
    assert cr["aerial_phase"].met and not cr["no_stance_touchdown"].met and cr["no_stance_touchdown"].value == 2


def test_a_steering_task_exports_with_a_schedule_of_its_variant():
    """play runs the 30 s course for a task with a command generator and refuses --duration there,
    so the export's check rollout follows a one-schedule task of the same variant."""
    from warp_humanoid.envs.registry import make_task_config
    from warp_humanoid.sweep.evaluation import export_argv, export_schedule

    assert export_schedule("sym6") is None
    for task in ("wbc_omni", "legs_omni"):
        sched = export_schedule(task)
        cfg = make_task_config(sched)
        assert cfg.commands is None and cfg.variant == make_task_config(task).variant
        argv = export_argv(task, "c.pt", "out", "cpu")
        assert argv[argv.index("--schedule") + 1] == sched


def test_training_step_jobs_run_with_the_training_integrator(tmp_path):
    """A run trained at 2.5 ms with implicitfast is judged at 2.5 ms with implicitfast, at 1 ms with the model's Euler."""
    jobs = {j.name: j for j in eval_jobs("sym10_limits", tmp_path / "p.onnx", tmp_path, (0.001, 0.0025), 1, 2.0,
                                         (0.0025, "implicitfast"))}
    assert jobs["gait_sym10_limits_2.5ms"].argv[-2:] == ("--integrator", "implicitfast")
    assert "--integrator" not in jobs["gait_sym10_limits_1ms"].argv
    euler = eval_jobs("sym10_limits", tmp_path / "p.onnx", tmp_path, (0.0025,), 1, 2.0, (0.0025, "euler"))
    assert "--integrator" not in euler[0].argv


def test_a_steering_run_drives_its_training_step_courses_with_the_training_integrator(tmp_path):
    jobs = {j.name: j for j in eval_jobs("wbc_omni", tmp_path / "p.onnx", tmp_path, (0.001, 0.0025), 1, 2.0,
                                         (0.0025, "implicitfast"))}
    for course in ("scripted", "combined", "random"):
        assert jobs[f"course_{course}_2.5ms"].argv[-2:] == ("--integrator", "implicitfast")
        assert "--integrator" not in jobs[f"course_{course}_1ms"].argv


def test_a_promoted_recipe_names_no_path_of_the_machine_that_trained_it(tmp_path):
    run = tmp_path / "gpu_host" / "runs" / "sym6_s0"
    run.mkdir(parents=True)
    argv = ["--task", "sym6", "--seed", "0", "--log-dir", str(run), "--init-from", "/scratch/ck/start_30M.pt"]
    starts = [{"argv": argv, "exit": 130, "wall_s": 400.2},
              {"argv": argv[:6] + ["--resume", str(run / "model_600.pt")], "exit": 0, "wall_s": 99.0}]
    (run / "sweep_run.json").write_text(json.dumps({"status": "trained", "starts": starts}))
    first, second = recipe_lines(run)
    assert first == ("python scripts/train.py --task sym6 --seed 0 --log-dir <run dir> --init-from start_30M.pt"
                     "   # exit 130, 400 s")
    assert second.startswith("python scripts/train.py --task sym6 --seed 0 --log-dir <run dir> --resume "
                             "<run dir>/model_600.pt   #")
    assert str(tmp_path) not in first + second and "/scratch" not in first


def test_a_promotion_names_the_committed_files_it_does_not_replace(tmp_path):
    old, new = tmp_path / "old", tmp_path / "new"
    for d, names in ((old, ("policy.onnx", "course_top_speed_mujoco.json", "report/page.md", "metrics_a.json")),
                     (new, ("policy.onnx", "metrics_a.json", "README.md"))):
        for n in names:
            (d / n).parent.mkdir(parents=True, exist_ok=True)
            (d / n).write_text("x")
    assert dropped_files(old, new) == ["course_top_speed_mujoco.json", "report/page.md"]
    assert dropped_files(tmp_path / "none", new) == []     # a task promoted for the first time
