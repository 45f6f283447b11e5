"""The combined and random courses (``envs/commands.py``) without a simulator: ranges, draws,
the heading law against NumPy, per-world metrics on a hand-made record; and one short combined
course and one random draw in C MuJoCo with the committed ``wbc_omni`` policy (1 world)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from warp_humanoid.analysis.course import CourseRecord, course_metrics, run_course_mujoco
from warp_humanoid.envs.commands import (COMBINED_COURSE, COMMAND_AXES, COURSE, CommandConfig, CourseSegment,
                                         course_command, course_duration, course_schedule, heading_yaw_rate,
                                         random_course_commands, random_courses, world_courses)
from warp_humanoid.envs.registry import make_task_config

ROOT = Path(__file__).resolve().parents[2]
WBC_OMNI = ROOT / "policies/wbc_omni/policy.onnx"
STEERING_TASKS = ("wbc_omni", "legs_omni")


def numpy_heading_law(target, psi, gain, limit):
    """clamp(gain * wrap(target - psi), +-limit), wrap to [-pi, pi) by a remainder (not floor)."""
    e = np.remainder(np.asarray(target, float) - np.asarray(psi, float) + np.pi, 2.0 * np.pi) - np.pi
    return np.clip(gain * e, -limit, limit)


def ranges(cfg: CommandConfig) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([cfg.vx_range[0], cfg.vy_range[0], cfg.yaw_rate_range[0]]),
            np.array([cfg.vx_range[1], cfg.vy_range[1], cfg.yaw_rate_range[1]]))


@pytest.mark.parametrize("task", STEERING_TASKS)
def test_every_combined_segment_lies_in_the_tasks_command_ranges(task):
    cfg = make_task_config(task).commands
    lo, hi = ranges(cfg)
    for s in COMBINED_COURSE:
        c = np.array([s.vx, s.vy, s.yaw_rate])
        assert np.all(c >= lo) and np.all(c <= hi), s
        if s.heading is not None:                      # its yaw rate is the law's, clamped to the range
            assert -math.pi <= s.heading < math.pi


def test_the_combined_course_combines_the_axes_and_has_a_heading_segment():
    segs = {s.name: s for s in COMBINED_COURSE}
    assert course_duration(COMBINED_COURSE) == 33.0
    assert sum(s.heading is not None for s in COMBINED_COURSE) == 1
    moving = lambda s: [abs(v) > 0 for v in (s.vx, s.vy, s.yaw_rate)]
    assert moving(segs["forward turning"]) == [True, False, True] and segs["forward turning"].vx > 0
    assert moving(segs["side-step turning"]) == [False, True, True]
    assert moving(segs["diagonal"]) == [True, True, False]
    assert moving(segs["backward turning"]) == [True, False, True] and segs["backward turning"].vx < 0
    assert (segs["curve 2 m/s"].vx, abs(segs["curve 2 m/s"].yaw_rate) > 0) == (2.0, True)
    assert (segs["forward 2.5 m/s"].vx, segs["forward 2.5 m/s"].vy, segs["forward 2.5 m/s"].yaw_rate) == (2.5, 0, 0)
    with pytest.raises(ValueError, match="target heading"):
        course_schedule(COMBINED_COURSE)               # a schedule cannot hold a heading
    assert course_schedule(COURSE)[1] == (3.0, 1.0, 0.0, 0.0)   # the scripted course still can


def test_a_heading_segment_with_a_yaw_rate_or_a_bad_value_is_refused():
    with pytest.raises(ValueError, match="yaw_rate must be 0"):
        CourseSegment("x", 1.0, 0.0, 0.3, 4.0, heading=1.0)
    for bad in (dict(duration=0.0), dict(heading=float("nan")), dict(vx=float("inf"))):
        with pytest.raises(ValueError, match="course segment 'x'"):
            CourseSegment(**{"name": "x", "vx": 0.0, "vy": 0.0, "yaw_rate": 0.0, "duration": 1.0, **bad})


def test_the_heading_law_matches_numpy_over_wraps_and_the_clamp():
    rng = np.random.default_rng(0)
    target = rng.uniform(-math.pi, math.pi, 500)
    psi = rng.uniform(-3 * math.pi, 3 * math.pi, 500)
    for gain, limit in ((0.5, 1.0), (2.0, 0.7)):
        np.testing.assert_allclose(heading_yaw_rate(target, psi, gain, limit),
                                   numpy_heading_law(target, psi, gain, limit), atol=1e-12)
    assert heading_yaw_rate(0.5 * math.pi, 0.0, 0.5, 1.0) == pytest.approx(0.25 * math.pi)
    assert heading_yaw_rate(3.0, -3.0, 0.5, 1.0) == pytest.approx(0.5 * (6.0 - 2 * math.pi))  # the short way round
    cfg = CommandConfig()
    seg = next(s for s in COMBINED_COURSE if s.heading is not None)
    start = sum(s.duration for s in COMBINED_COURSE[:COMBINED_COURSE.index(seg)])
    for psi0 in (0.0, 2.5, -2.9):
        c = course_command(COMBINED_COURSE, start + 0.1, psi0, cfg)
        assert c[:2] == (seg.vx, seg.vy)
        assert c[2] == pytest.approx(numpy_heading_law(seg.heading, psi0, cfg.heading_gain, cfg.max_yaw_rate))
    with pytest.raises(ValueError, match="CommandConfig"):
        course_command(COMBINED_COURSE, start + 0.1, 0.0, None)


def test_random_draws_are_seeded_reproducible_in_range_and_per_world_stable():
    cfg = make_task_config("wbc_omni").commands
    a = random_course_commands(cfg, 16, 5, seed=3)
    assert a.shape == (16, 5, 3)
    np.testing.assert_array_equal(a, random_course_commands(cfg, 16, 5, seed=3))
    np.testing.assert_array_equal(a[:8], random_course_commands(cfg, 8, 5, seed=3))   # 8 C MuJoCo worlds = Warp's first 8
    assert not np.array_equal(a, random_course_commands(cfg, 16, 5, seed=4))
    lo, hi = ranges(cfg)
    assert np.all(a >= lo) and np.all(a <= hi)
    assert len({tuple(r) for r in a.reshape(-1, 3)}) == 80
    courses = random_courses(cfg, 16, 5, seed=3)
    assert len(courses) == 16 and all(len(c) == 5 and course_duration(c) == 20.0 for c in courses)
    np.testing.assert_array_equal([[(s.vx, s.vy, s.yaw_rate) for s in c] for c in courses], a)
    assert courses[2][1].name == "w2 draw 1"
    with pytest.raises(ValueError, match="draws"):
        random_course_commands(cfg, 4, 0)


def test_world_courses_share_one_course_or_check_per_world_timing():
    assert world_courses(COURSE, 3) == (COURSE,) * 3
    per = random_courses(CommandConfig(), 2, 2)
    assert world_courses(per, 2) == per
    with pytest.raises(ValueError, match="2 per-world courses for 3"):
        world_courses(per, 3)
    odd = (per[0], tuple(dataclasses.replace(s, duration=1.0) for s in per[1]))
    with pytest.raises(ValueError, match="same segment durations"):
        world_courses(odd, 2)


def test_per_world_metrics_are_one_row_per_world_and_draw_with_falls():
    dt, W = 0.025, 2
    courses = random_courses(CommandConfig(), W, 2, seed=0, duration=2.0)
    K = int(round(4.0 / dt))
    t = np.arange(1, K + 1) * dt
    command = np.array([[[*((s.vx, s.vy, s.yaw_rate) for s in c)][0 if tk <= 2.0 + 1e-9 else 1] for c in courses]
                        for tk in t])
    err = np.array([[[0.1, 0.2, 0.3], [0.05, 0.06, 0.07]], [[0.4, 0.01, 0.02], [9.0, 9.0, 9.0]]])  # (world, draw, axis)
    seg = (t > 2.0 + 1e-9).astype(int)
    velocity = command + err.transpose(1, 0, 2)[seg]
    alive = np.ones((K, W), bool)
    alive[int(2.5 / dt):, 1] = False                  # world 1 falls in its draw 1 (before the settle window ends)
    velocity[int(2.5 / dt):, 1] = 99.0
    rec = CourseRecord(t, command, velocity, np.zeros((K, W, 2)), np.zeros((K, W, 2), bool), alive)
    m = course_metrics(rec, course=courses)
    rows = {(r["world"], r["name"]): r for r in m["segments"]}
    assert len(rows) == 4 and m["falls"] == 1 and m["survival"] == 0.5
    for w in range(W):
        for d in range(2):
            r = rows[(w, f"w{w} draw {d}")]
            assert r["command"] == [courses[w][d].vx, courses[w][d].vy, courses[w][d].yaw_rate]
            assert r["falls"] == int((w, d) == (1, 1))
            for i, axis in enumerate(COMMAND_AXES):
                if (w, d) == (1, 1):
                    assert r[f"mean_error_{axis}"] is None       # dead before its settle window
                else:
                    assert r[f"mean_error_{axis}"] == pytest.approx(err[w, d, i])
    assert m["max_mean_error"] == pytest.approx({"vx": 0.4, "vy": 0.2, "yaw_rate": 0.3})


def test_evaluate_runs_every_fixed_course_and_the_top_speed_one_goes_past_the_range():
    from warp_humanoid.cli.evaluate import COURSES
    from warp_humanoid.envs.commands import FIXED_COURSES, TOP_SPEED_COURSE

    assert COURSES == (*FIXED_COURSES, "random")
    vx = [s.vx for s in TOP_SPEED_COURSE]
    assert vx == sorted(vx) and vx[0] == 0.0 and 10.0 / 3.6 == pytest.approx(vx[3], abs=1e-3)
    assert vx[-1] > CommandConfig().vx_range[1] >= vx[3]                  # past the range it trained on
    assert all(s.vy == s.yaw_rate == 0.0 and s.heading is None for s in TOP_SPEED_COURSE)


def test_errors_by_commanded_vx_group_the_measured_draws_into_bands():
    from warp_humanoid.analysis.course import VX_BAND_EDGES, errors_by_commanded_vx

    def row(vx_cmd, vx, ey, falls=0):
        return {"command": [vx_cmd, 0.0, 0.0], "mean_vx": vx, "mean_error_vx": abs(vx - vx_cmd), "mean_error_vy": ey,
                "mean_error_yaw_rate": 0.0, "falls": falls}

    dead = {"command": [2.5, 0.0, 0.0], "mean_vx": None, "mean_error_vx": None, "mean_error_vy": None,
            "mean_error_yaw_rate": None, "falls": 1}
    rows = [row(-0.5, -0.4, 0.1), row(0.0, 0.05, 0.2), row(2.2, 1.9, 0.0), row(2.8, 2.2, 0.3, falls=1), dead]
    bands = {tuple(b["band"]): b for b in errors_by_commanded_vx(rows)}
    assert VX_BAND_EDGES[-1] == CommandConfig.fast_vx == 2.2
    assert list(bands) == [(None, 0.0), (0.0, 1.0), (2.2, None)]          # empty bands left out; 0 and 2.2 go up
    top = bands[(2.2, None)]
    assert (top["draws"], top["falls"]) == (2, 1)                          # the dead draw is not measured
    assert top["mean_vx_minus_command"] == pytest.approx(-0.45)
    assert (top["mean_error_vx"], top["worst_error_vx"]) == pytest.approx((0.45, 0.6))
    assert top["worst_error_vy"] == pytest.approx(0.3)
    assert bands[(None, 0.0)]["mean_vx_minus_command"] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="must increase"):
        errors_by_commanded_vx(rows, edges=(1.0, 0.5))


def short(course, seconds: float):
    """``course`` with every segment ``seconds`` long (a quick run)."""
    return tuple(dataclasses.replace(s, duration=seconds) for s in course)


def test_a_short_combined_course_in_c_mujoco_with_the_committed_policy():
    course = short(COMBINED_COURSE, 1.5)
    rec = run_course_mujoco(WBC_OMNI, 1, course=course)
    assert rec.alive.all()
    m = course_metrics(rec, course=course, settle_s=0.5)
    assert [r["name"] for r in m["segments"]] == [s.name for s in COMBINED_COURSE]
    assert m["survival"] == 1.0 and m["falls"] == 0
    assert all(r[f"mean_error_{a}"] is not None for r in m["segments"] for a in COMMAND_AXES)
    # the heading segment's command: the law of the heading of each recorded state, the others held
    cfg = make_task_config("wbc_omni").commands
    i = next(k for k, s in enumerate(course) if s.heading is not None)
    inside = (rec.t >= 1.5 * i) & (rec.t < 1.5 * (i + 1) - 1e-9)   # the samples commanded by segment i
    np.testing.assert_allclose(rec.command[inside, 0, 2],
                               numpy_heading_law(course[i].heading, rec.heading[inside, 0], cfg.heading_gain,
                                                 cfg.max_yaw_rate), atol=1e-12)
    assert rec.command[inside, 0, 2][0] > 0.5                   # turning left toward +90 deg
    j = i + 1
    later = (rec.t >= 1.5 * j) & (rec.t < 1.5 * (j + 1) - 1e-9)
    np.testing.assert_array_equal(rec.command[later, 0], [[course[j].vx, course[j].vy, course[j].yaw_rate]] * later.sum())
    assert m["segments"][i]["heading_error_end_rad"] is not None
