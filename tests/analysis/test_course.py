"""The scripted steering course: its nine segments and 30 s (the values of the steering issue),
its command schedule, and ``course_metrics`` on a hand-made record whose per-segment, per-axis
errors are known by construction (no simulator)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from warp_humanoid.analysis.course import CourseRecord, course_metrics, course_targets
from warp_humanoid.deploy.sim2sim import command3_at
from warp_humanoid.envs.commands import COMMAND_AXES, COURSE, COURSE_DURATION, course_schedule

EXPECTED = (  # name, v_x [m/s], v_y [m/s], yaw rate [rad/s], duration [s]
    ("stand", 0.0, 0.0, 0.0, 3.0),
    ("forward", 1.0, 0.0, 0.0, 4.0),
    ("turn in place", 0.0, 0.0, 0.8, 3.0),
    ("side-step left", 0.0, 0.3, 0.0, 3.0),
    ("curve", 1.5, 0.0, 0.5, 4.0),
    ("backward", -0.5, 0.0, 0.0, 3.0),
    ("side-step right", 0.0, -0.3, 0.0, 3.0),
    ("forward fast", 2.5, 0.0, 0.0, 4.0),
    ("stand", 0.0, 0.0, 0.0, 3.0),
)
DT = 0.025      # control period [s]
SETTLE = 1.0    # course_metrics' default settle time [s]
W = 3           # worlds; world 2 dies during the "curve" segment


def test_course_has_the_issues_nine_segments_and_30_s():
    assert len(COURSE) == 9
    assert [(s.name, s.vx, s.vy, s.yaw_rate, s.duration) for s in COURSE] == list(EXPECTED)
    assert COURSE_DURATION == 30.0
    assert COMMAND_AXES == ("vx", "vy", "yaw_rate")


def test_course_schedule_starts_each_segment_where_the_previous_ends():
    sched = course_schedule()
    starts = np.cumsum([0.0] + [e[4] for e in EXPECTED[:-1]])
    assert [s[0] for s in sched] == pytest.approx(starts.tolist())
    assert [tuple(s[1:]) for s in sched] == [e[1:4] for e in EXPECTED]
    # the piecewise-constant lookup the C MuJoCo course uses
    for (t0, *cmd), e in zip(sched, EXPECTED):
        np.testing.assert_array_equal(command3_at(sched, t0 + 0.5 * e[4]), cmd)


def hand_made_record():
    """A record whose |velocity - command| is ERR[segment, axis] on every sample the metrics use
    (after the first SETTLE s of a segment, live worlds), 10 inside the settle windows and 50 on
    the samples of a dead world: the metrics must exclude both."""
    steps = [int(round(e[4] / DT)) for e in EXPECTED]
    K = sum(steps)
    k = np.arange(1, K + 1)
    t = k * DT
    ends = np.cumsum(steps)                                   # last step index (1-based) of each segment
    seg = np.searchsorted(ends, k)                            # segment of sample k: ends[s-1] < k <= ends[s]
    first = np.r_[0, ends[:-1]]                               # step index where each segment starts
    in_settle = (k - first[seg]) < int(round(SETTLE / DT))    # strictly inside (start, start + SETTLE)
    rng = np.random.default_rng(0)
    err = rng.uniform(0.01, 0.3, (len(EXPECTED), 3))          # the known per-segment, per-axis errors
    command = np.array([EXPECTED[s][1:4] for s in seg])[:, None, :].repeat(W, 1)
    sign = rng.choice([-1.0, 1.0], (K, W, 3))
    e = np.where(in_settle[:, None, None], 10.0, err[seg][:, None, :])
    velocity = command + sign * e
    alive = np.ones((K, W), bool)
    death = ends[3] + 40                                      # world 2 dies 1 s into "curve" (segment 4)
    alive[death:, 2] = False
    velocity[death:, 2] += 50.0
    tilt = np.zeros((K, W, 2))
    tilt[..., 0], tilt[..., 1] = math.radians(1.0), math.radians(-2.0)   # 1 deg roll, -2 deg pitch
    tilt[death:, 2] = math.radians(40.0)                      # what the dead world did is not counted
    phase = (t / 0.5) % 1.0
    contact = np.stack([phase >= 0.5, phase < 0.5], -1)[:, None, :].repeat(W, 1)   # on the Fig. 8 clock
    return CourseRecord(t, command, velocity, tilt, contact, alive), err, death


def test_course_metrics_per_axis_per_segment_error_against_numpy():
    rec, err, death = hand_made_record()
    m = course_metrics(rec, period=0.5, settle_s=SETTLE)
    assert m["duration_s"] == 30.0 and m["num_worlds"] == W
    assert m["survival"] == pytest.approx(2 / 3)
    assert [r["name"] for r in m["segments"]] == [e[0] for e in EXPECTED]
    starts = np.cumsum([0.0] + [e[4] for e in EXPECTED[:-1]])
    for i, (row, e) in enumerate(zip(m["segments"], EXPECTED)):
        assert row["command"] == list(e[1:4]) and row["duration"] == e[4]
        assert row["start"] == pytest.approx(starts[i])
        for a, axis in enumerate(COMMAND_AXES):
            np.testing.assert_allclose(row[f"mean_error_{axis}"], err[i, a], rtol=1e-12, err_msg=f"{e[0]} {axis}")
    for a, axis in enumerate(COMMAND_AXES):
        assert m["max_mean_error"][axis] == pytest.approx(err[:, a].max())
    # tilt RMS over live samples: sqrt((1^2 + 2^2) / 2) deg
    assert m["tilt_rms_deg"] == pytest.approx(math.sqrt(2.5))
    # contacts on the clock: every live sample agrees; one touchdown per foot per 0.5 s
    assert m["clock_agreement"] == pytest.approx([1.0, 1.0])
    assert m["gait_frequency_hz"] == pytest.approx([2.0, 2.0], abs=0.05)
    ok = course_targets(m)
    assert not ok["survival"] and not ok["all"]
    assert ok["tilt"] and ok["clock_agreement"]
    assert ok["vx"] == (err[:, 0].max() <= 0.15) and ok["yaw_rate"] == (err[:, 2].max() <= 0.2)


def test_course_metrics_with_all_worlds_dead_in_a_segment_report_none():
    rec, _, _ = hand_made_record()
    rec.alive[:] = False
    rec.alive[:40] = True                                     # all live for the first second only
    m = course_metrics(rec, settle_s=SETTLE)
    assert all(r[f"mean_error_{a}"] is None for r in m["segments"] for a in COMMAND_AXES)
    assert m["survival"] == 0.0
