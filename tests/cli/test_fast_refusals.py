"""Refusals come before the slow imports: train, evaluate and play check what needs neither torch
nor Warp first (a fresh interpreter shows which modules a refusal imported); a misspelled task gets
"did you mean"; evaluate names every problem of its measurement choice in one refusal."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SYM6_ONNX = str(ROOT / "policies/sym6/policy.onnx")
WBC_VARYING_ONNX = str(ROOT / "policies/wbc_varying/policy.onnx")

PROBE = """
import sys
from warp_humanoid.cli.main import main
try:
    status = main(sys.argv[1:])
except SystemExit as e:
    status = e.code
print("status", status, "imported", [m for m in ("torch", "warp", "mujoco_warp", "rsl_rl") if m in sys.modules])
"""


@pytest.mark.parametrize("argv", [
    ["train", "--task", "sym7"],
    ["train", "--task", "sym6", "--device", "cpu", "--num-envs", "0"],
    ["train", "--task", "sym6", "--device", "tpu"],
    ["train", "--task", "sym6", "--device", "cpu", "--resume", "no/such/run"],
    ["evaluate", "--task", "sym7", "--policy", SYM6_ONNX],
    ["evaluate", "--task", "sym6", "--policy", SYM6_ONNX, "--device", "cpu", "--num-envs", "0"],
    ["play", "--task", "sym6", "--checkpoint", SYM6_ONNX, "--device", "cpu", "--duration", "0"],
], ids=lambda a: " ".join(a[:1] + a[-2:]))
def test_a_refusal_imports_neither_torch_nor_warp(argv):
    probe = [sys.executable, "-c", PROBE, *argv]
    r = subprocess.run(probe, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.stderr.startswith("error: ") and r.stdout.strip().endswith("status 2 imported []"), r.stdout + r.stderr


@pytest.mark.parametrize("tool, argv", [
    ("train", ["--task", "sym7"]),
    ("evaluate", ["--task", "sym7", "--policy", SYM6_ONNX]),
    ("play", ["--task", "sym7", "--checkpoint", SYM6_ONNX]),
])
def test_a_misspelled_task_gets_did_you_mean(tool, argv, script_error):
    err = script_error(tool, *argv)
    assert "--task 'sym7' is not a registered task; did you mean 'sym6'" in err, err


def test_list_tasks_aligns_the_descriptions_after_the_longest_name(script, capsys):
    assert script("train").main(["--list-tasks"]) == 0
    lines = capsys.readouterr().out.splitlines()
    starts = {len(line) - len(line.split(None, 1)[1]) for line in lines}
    assert len(starts) == 1, lines


def test_a_bad_perturbation_and_a_missing_schedule_are_reported_together(script_error):
    err = script_error("evaluate", "--task", "wbc_varying", "--policy", WBC_VARYING_ONNX, "--perturb", "bogus")
    assert err.count("\n") == 1, err
    assert "--perturb 'bogus' is not a test perturbation; known: nominal," in err
    assert "pass --schedule, one of wbc_varying_a" in err


def test_a_c_mujoco_evaluation_imports_neither_torch_nor_mujoco_warp(tmp_path):
    """An ONNX policy in C MuJoCo needs onnxruntime, MuJoCo and Warp (the gait metrics' kernels),
    not torch, RSL-RL or mujoco_warp: a sweep starts one such process per evaluation."""
    out = tmp_path / "gait.json"
    argv = ["evaluate", "--task", "sym6", "--policy", SYM6_ONNX, "--engine", "mujoco", "--num-envs", "1",
            "--duration", "0.2", "--out", str(out)]
    r = subprocess.run([sys.executable, "-c", PROBE, *argv], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.stdout.strip().endswith("status 0 imported ['warp']"), r.stdout + r.stderr
    assert out.is_file()
