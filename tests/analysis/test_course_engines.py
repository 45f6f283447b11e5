"""One course definition in both engines: short random and combined courses run by
``run_course_warp`` (Warp CPU, 2 worlds, the committed ``wbc_omni`` policy) and
``run_course_mujoco`` command the same draws, and the heading segment's yaw rate follows the
heading law of each recorded state in Warp as in C MuJoCo."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from warp_humanoid.analysis.course import run_course_mujoco, run_course_warp
from warp_humanoid.envs.commands import COMBINED_COURSE, course_overrides, random_courses
from warp_humanoid.envs.registry import make_task_config

ROOT = Path(__file__).resolve().parents[2]
WBC_OMNI = ROOT / "policies/wbc_omni/policy.onnx"
W = 2


def numpy_heading_law(target, psi, gain, limit):
    return np.clip(gain * (np.remainder(target - psi + np.pi, 2.0 * np.pi) - np.pi), -limit, limit)


@pytest.fixture(scope="module")
def warp_policy():
    from warp_humanoid.deploy.policy_io import policy_env

    env, act, _ = policy_env("wbc_omni", WBC_OMNI, W, 3.0, "cpu", overrides=course_overrides(COMBINED_COURSE))
    yield env, act
    env.close()


def test_random_draws_are_the_same_commands_in_both_engines(warp_policy):
    env, act = warp_policy
    course = random_courses(make_task_config("wbc_omni").commands, W, 3, seed=7, duration=0.25)
    rec_w = run_course_warp(env, act, course)
    rec_m = run_course_mujoco(WBC_OMNI, W, course=course)
    assert rec_w.command.shape == rec_m.command.shape == (30, W, 3)
    drawn = np.array([[(s.vx, s.vy, s.yaw_rate) for s in c] for c in course])        # (W, 3 draws, 3)
    seg = np.minimum((rec_m.t / 0.25 + 1e-9).astype(int), 2)                          # the draw of each sample
    np.testing.assert_array_equal(rec_m.command, drawn.transpose(1, 0, 2)[seg])
    np.testing.assert_allclose(rec_w.command, rec_m.command, atol=1e-6)               # float32 in Warp
    assert rec_w.alive.all() and rec_m.alive.all()


def test_the_heading_segment_follows_the_heading_law_in_warp(warp_policy):
    env, act = warp_policy
    course = tuple(dataclasses.replace(s, duration=0.25) for s in COMBINED_COURSE)
    rec = run_course_warp(env, act, course)
    cfg = env.cfg.commands
    i = next(k for k, s in enumerate(course) if s.heading is not None)
    inside = (rec.t >= 0.25 * i) & (rec.t < 0.25 * (i + 1) - 1e-9)
    assert inside.sum() == 10
    want = numpy_heading_law(course[i].heading, rec.heading[inside], cfg.heading_gain, cfg.max_yaw_rate)
    np.testing.assert_allclose(rec.command[inside, :, 2], want, atol=1e-5)
    assert np.all(want > 0.5)                                                          # turning left toward +90 deg
    np.testing.assert_allclose(rec.command[inside, :, :2], [[[course[i].vx, course[i].vy]] * W] * 10)
    after = (rec.t >= 0.25 * (i + 1)) & (rec.t < 0.25 * (i + 2) - 1e-9)              # held again afterwards
    np.testing.assert_allclose(rec.command[after], [[[course[i + 1].vx, course[i + 1].vy, course[i + 1].yaw_rate]]
                                                    * W] * 10, atol=1e-6)
