"""A two-run sweep with a tiny budget, end to end on the CPU: train, export, C MuJoCo evaluation at
two physics steps, leaderboard, promotion into a temporary folder, and a resume that redoes nothing,
also after the sweep directory moved."""

from __future__ import annotations

import json
import shutil
import time


def test_two_run_sweep_end_to_end(script, tmp_path, capsys):
    out, dest = tmp_path / "sweep", tmp_path / "policies"
    argv = ["--task", "sym6", "--seeds", "0-1", "--timesteps", "100", "--num-envs", "4", "--device", "cpu",
            "--concurrent", "2", "--eval-envs", "1", "--eval-duration", "1", "--eval-dts", "0.001,0.0025",
            "--eval-workers", "2", "--out", str(out), "--promote", "--promote-dir", str(dest)]
    assert script("sweep").main(argv) == 0
    printed = capsys.readouterr().out
    board = json.loads((out / "leaderboard.json").read_text())["rows"]
    assert [r["rank"] for r in board] == [1, 2] and {r["run"] for r in board} == {"sym6_s0", "sym6_s1"}
    for r in board:
        assert r["status"] == "trained" and r["steps"] > 0 and r["commit"] and r["card"].startswith("CPU")
        assert {"segments@1ms", "segments@2.5ms", "survival@1ms", "survival@2.5ms"} <= set(r["targets"])
    for run in ("sym6_s0", "sym6_s1"):
        d = out / "runs" / run
        assert (d / "export" / "policy.onnx").is_file() and (d / "export" / "policy.pt").is_file()
        assert json.loads((d / "eval" / "gait_sym6_2.5ms.json").read_text())["physics_dt"] == 0.0025
        assert json.loads((d / "eval" / "gait_sym6_1ms.json").read_text())["physics_dt"] == 0.001
    assert "## sym6" in (out / "leaderboard.md").read_text()
    best = board[0]["run"]
    promoted = dest / "sym6"
    for name in ("policy.onnx", "policy.pt", "checkpoint.pt", "config.json", "README.md",
                 "metrics_mujoco.json", "metrics_mujoco_2.5ms.json", "metrics.json"):
        assert (promoted / name).is_file(), name
    for name in ("metrics_mujoco.json", "metrics.json"):  # they describe the committed copy, not the run's
        assert json.loads((promoted / name).read_text())["policy"] == (promoted / "policy.onnx").as_posix()
    readme = (promoted / "README.md").read_text()
    assert best in readme and "python scripts/train.py --task sym6" in readme and f"| 1 | {best} |" in readme
    assert f"promoted {best}" in printed and "[sweep] sym6" in printed

    t0 = time.monotonic()   # resume: every run trained, every evaluation written: nothing is redone
    assert script("sweep").main(["--resume", str(out), "--eval-workers", "2"]) == 0
    assert "evaluated" not in capsys.readouterr().out and time.monotonic() - t0 < 60
    assert json.loads((out / "leaderboard.json").read_text())["rows"] == board
    _stages_on_a_finished_sweep(script, out, capsys)
    moved = tmp_path / "moved"   # a sweep trained on a GPU host and evaluated here
    shutil.move(out, moved)
    assert script("sweep").main(["--resume", str(moved), "--stage", "eval", "--eval-workers", "2"]) == 0
    assert "evaluated" not in capsys.readouterr().out
    assert (moved / "runs" / "sym6_s0" / "eval" / "gait_sym6_1ms.json").is_file()


def _stages_on_a_finished_sweep(script, out, capsys):
    """``--stage train`` evaluates nothing (a missing evaluation stays missing), nor does an
    ``--eval-kinds`` pass without its kind (its targets show as missed); ``--stage eval`` runs it
    again without starting a training process."""
    run = out / "runs" / "sym6_s1"
    (run / "eval" / "gait_sym6_1ms.json").unlink()
    mtime = max(p.stat().st_mtime for p in run.glob("model_*.pt"))
    assert script("sweep").main(["--resume", str(out), "--stage", "train", "--eval-workers", "2"]) == 0
    assert not (run / "eval" / "gait_sym6_1ms.json").exists()
    capsys.readouterr()
    assert script("sweep").main(["--resume", str(out), "--stage", "eval", "--eval-kinds", "course,robustness"]) == 0
    assert "evaluated" not in capsys.readouterr().out and not (run / "eval" / "gait_sym6_1ms.json").exists()
    row = next(r for r in json.loads((out / "leaderboard.json").read_text())["rows"] if r["run"] == "sym6_s1")
    assert row["targets"]["segments@1ms"]["value"] is None and not row["targets"]["segments@1ms"]["met"]
    assert row["targets"]["survival@2.5ms"]["value"] is not None   # the job written before is still read
    assert script("sweep").main(["--resume", str(out), "--stage", "eval", "--eval-workers", "2"]) == 0
    printed = capsys.readouterr().out
    assert "start sym6_s1" not in printed and "evaluated sym6_s1 gait_sym6_1ms" in printed
    assert max(p.stat().st_mtime for p in run.glob("model_*.pt")) == mtime
    assert (run / "eval" / "gait_sym6_1ms.json").is_file()



def test_a_baseline_without_a_recorded_training_step_says_so(script, tmp_path, capsys):
    """The committed ``sym6`` ONNX predates ``training_physics_dt``: 'training' is judged at 1 ms and the
    log says so, rather than passing the 1 ms row off as the training step's."""
    out = tmp_path / "sweep"
    argv = ["--task", "sym6", "--baseline", "policies/sym6/policy.onnx", "--timesteps", "0", "--eval-envs", "1",
            "--eval-duration", "1", "--eval-dts", "0.001,training", "--eval-kinds", "gait", "--out", str(out)]
    assert script("sweep").main(argv) == 0
    assert "its training step is not recorded" in capsys.readouterr().out
    (row,) = json.loads((out / "leaderboard.json").read_text())["rows"]
    assert sorted(p.name for p in (out / "runs" / row["run"] / "eval").glob("*.json")) == ["gait_sym6_1ms.json"]
