"""The sweep's training scheduler (warp_humanoid/sweep/training.py) against a stand-in trainer
with train's contract (tests/sweep/fake_train.py): concurrency, the deadline, resume."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest

from warp_humanoid.sweep import training
from warp_humanoid.sweep.plan import RunSpec
from warp_humanoid.sweep.training import RunState, newest_checkpoint, train_runs

FAKE = "fake_train"


@pytest.fixture
def fake(monkeypatch):
    """Run the stand-in trainer from this folder; short margins so a deadline test takes seconds."""
    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).parent) + ":" + str(Path(__file__).parents[2]))
    monkeypatch.setattr(training, "STOP_MARGIN_S", 1.0)
    monkeypatch.setattr(training, "MIN_START_S", 0.5)
    monkeypatch.setattr(training, "PROGRESS_S", 0.5)


def _runs(n: int, timesteps: int) -> list[RunSpec]:
    return [RunSpec(f"r{i}", "sym6", i, timesteps) for i in range(n)]


def test_runs_finish_and_are_not_retrained(tmp_path, fake):
    runs = _runs(3, 3 * 24)   # 3 iterations of 4 worlds x 6 steps
    dirs = {r.name: tmp_path / r.name for r in runs}
    lines = []
    states = train_runs(runs, dirs, 2, None, lines.append, sys.executable, module=FAKE)
    assert {s.status for s in states.values()} == {"trained"}
    assert all(newest_checkpoint(d).name == "model_2.pt" for d in dirs.values())
    assert RunState.load(dirs["r0"]).target_iterations == 3
    starts = [ln for ln in lines if ln.startswith("[sweep] start")]
    assert len(starts) == 3
    again = train_runs(runs, dirs, 2, None, lines.append, sys.executable, module=FAKE)   # nothing left to do
    assert all(len(s.starts) == 1 for s in again.values())


def test_deadline_stops_every_run_with_a_checkpoint_and_resume_finishes(tmp_path, fake, monkeypatch):
    monkeypatch.setenv("FAKE_ITERATION_S", "0.5")
    runs = _runs(2, 200 * 24)   # 200 iterations: 100 s, far past the deadline
    dirs = {r.name: tmp_path / r.name for r in runs}
    t0 = time.monotonic()
    states = train_runs(runs, dirs, 2, t0 + 6.0, print, sys.executable, module=FAKE)
    assert time.monotonic() - t0 < 6.0 + training.KILL_AFTER_S
    assert {s.status for s in states.values()} == {"stopped"}
    assert all(s.starts[0]["exit"] == 130 for s in states.values())
    done = {n: training.checkpoint_iteration(newest_checkpoint(d)) for n, d in dirs.items()}
    assert all(0 < k < 200 for k in done.values()), done
    # resume: the missing iterations only, from the newest checkpoint
    monkeypatch.setenv("FAKE_ITERATION_S", "0.0")
    states = train_runs(runs, dirs, 2, None, print, sys.executable, module=FAKE)
    for name, s in states.items():
        assert s.status == "trained" and s.target_iterations == 200
        argv = s.starts[-1]["argv"]
        assert argv[argv.index("--resume") + 1].endswith(f"model_{done[name]}.pt")
        assert int(argv[argv.index("--max-iterations") + 1]) == 200 - (done[name] + 1)
        assert newest_checkpoint(dirs[name]).name == "model_199.pt"


def test_runs_wait_for_a_slot_and_share_the_time_left(tmp_path, fake, monkeypatch):
    """Three runs on one slot before a deadline: each gets a third of the time, in turn."""
    monkeypatch.setenv("FAKE_ITERATION_S", "0.3")
    runs = _runs(3, 1000 * 24)
    dirs = {r.name: tmp_path / r.name for r in runs}
    lines = []
    t0 = time.monotonic()
    states = train_runs(runs, dirs, 1, t0 + 10.0, lines.append, sys.executable, module=FAKE)
    assert [s.status for s in states.values()] == ["stopped"] * 3
    walls = [s.starts[0]["wall_s"] for s in states.values()]
    assert max(walls) < 6.0 and sum(walls) < 10.0 + 3, walls
    assert any("stops within" in ln for ln in lines)


def test_runs_of_one_environment_wait_for_its_first_compilation(tmp_path, fake, monkeypatch):
    """Three runs of one key, three slots, a cold cache: the first compiles (2 s), the other two
    start once it has logged an iteration and find the cache; a run of another key does not wait."""
    monkeypatch.setenv("FAKE_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("FAKE_COMPILE_S", "2.0")
    monkeypatch.setenv("FAKE_ITERATION_S", "0.05")
    runs = _runs(3, 3 * 24) + [RunSpec("other", "sym6", 0, 3 * 24, (("env.integrator", "implicitfast"),))]
    assert len({training.compile_key(r) for r in runs}) == 2
    dirs = {r.name: tmp_path / r.name for r in runs}
    lines = []
    states = train_runs(runs, dirs, 3, None, lines.append, sys.executable, module=FAKE)
    assert {s.status for s in states.values()} == {"trained"}
    starts = [ln.split()[2] for ln in lines if ln.startswith("[sweep] start")]
    assert starts[:2] == ["r0", "other"] and sorted(starts[2:]) == ["r1", "r2"]
    assert states["r0"].starts[0]["wall_s"] >= 2.0
    assert all(states[n].starts[0]["wall_s"] < 2.0 for n in ("r1", "r2"))
