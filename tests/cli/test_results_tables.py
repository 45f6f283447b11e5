"""How evaluate prints a course or robustness result: a table with units, the command next to the
measurement and the target met or missed per segment, one number format, the JSON only in --out,
progress during the rollouts. Tables of committed results, and evaluate's main in this process."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from warp_humanoid.cli.results_table import course_lines, robustness_lines

ROOT = Path(__file__).resolve().parents[2]
LONG_FLOAT = re.compile(r"\d\.\d{4,}")
"""A number printed with more than 3 decimals (the raw floats of a JSON dump)."""


def plain_numbers(lines: list[str]) -> None:
    text = "\n".join(lines)
    assert not LONG_FLOAT.search(text), text
    assert "[" not in text.replace("[course]", "").replace("[robustness]", "").replace("[m/s]", "") \
        .replace("[rad/s]", ""), text  # no Python lists


def test_the_course_table_has_units_commands_measurements_and_verdicts():
    m = json.loads((ROOT / "policies/wbc_omni/course_mujoco.json").read_text())
    lines = course_lines(m)
    plain_numbers(lines)
    assert "v_x, v_y [m/s] (heading frame), yaw rate [rad/s]" in lines[0]
    assert lines[1].split()[1:] == ["segment", "command", "measured", "(mean)", "mean", "|error|", "target"]
    fast = next(line for line in lines if "forward fast" in line)
    assert "+2.50 +0.00 +0.00" in fast and fast.endswith("MISSED")
    assert next(line for line in lines if " curve " in line).endswith("met")
    left, right = m["gait_frequency_hz"]
    assert "survival 100 % (>= 100 %: met)" in lines[-2] and f"gait {left:.2f} / {right:.2f} Hz" in lines[-2]
    assert lines[-1] == "[course] targets missed: vx"


def test_the_robustness_table_has_units_and_verdicts():
    t = json.loads((ROOT / "policies/wbc_varying/robustness_warp.json").read_text())
    lines = robustness_lines(t)
    plain_numbers(lines)
    assert "survival" in lines[1] and "deg" in lines[2] and "m/s (m/s)" in lines[2]
    push = next(line for line in lines if "push_lateral_0.8" in line)
    assert " 50 % " in push and "2/4" in push and push.endswith("MISSED")
    assert next(line for line in lines if "] nominal " in line).endswith("met")
    assert lines[-1] == "[robustness] targets missed under: kp_-30, push_lateral_0.8"


def test_evaluate_perturb_prints_a_table_and_writes_json_only_to_out(script, capsys, tmp_path):
    out = tmp_path / "new" / "robustness.json"
    assert script("evaluate").main(["--task", "sym6", "--policy", str(ROOT / "policies/sym6/policy.onnx"),
                                    "--perturb", "nominal", "--num-envs", "2", "--duration", "4", "--device", "cpu",
                                    "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "[evaluate] perturbation nominal (1/1): 4 s x 2 worlds ..." in text
    assert "[robustness] sym6, Warp" in text and "[robustness] nominal " in text
    assert "{" not in text and not LONG_FLOAT.search(text), text
    assert json.loads(out.read_text())["rows"]["nominal"]["num_worlds"] == 2


def test_evaluate_course_prints_the_table_with_measurements(script, capsys, tmp_path, monkeypatch):
    """The C MuJoCo course replaced by a record of a robot 0.05 m/s fast on every axis (the rollout
    itself is tested elsewhere): what evaluate prints of it."""
    import warp_humanoid.analysis.course as course
    from warp_humanoid.envs.commands import COURSE

    dt = 0.025

    def fake_course(policy, num_worlds=16, seed=0, course=COURSE, physics_dt=None, integrator=None):
        cmd = np.concatenate([np.tile([s.vx, s.vy, s.yaw_rate], (int(round(s.duration / dt)), 1)) for s in course])
        k = len(cmd)
        t = np.arange(1, k + 1) * dt
        left = (t % 0.5) >= 0.25
        return course_mod.CourseRecord(t, cmd[:, None], cmd[:, None] + 0.05, np.zeros((k, 1, 2)),
                                       np.stack([left, ~left], -1)[:, None], np.ones((k, 1), bool), 0.001)

    course_mod = course
    monkeypatch.setattr(course, "run_course_mujoco", fake_course)
    assert script("evaluate").main(["--task", "wbc_omni", "--policy", str(ROOT / "policies/wbc_omni/policy.onnx"),
                                    "--engine", "mujoco", "--num-envs", "1"]) == 0
    text = capsys.readouterr().out
    assert "[evaluate] C MuJoCo scripted course of 30 s x 1 instances ..." in text
    fwd = next(line for line in text.splitlines() if "] forward " in line)
    assert "+1.00 +0.00 +0.00  +1.05 +0.05 +0.05   0.05  0.05  0.05     met" in fwd, text
    assert "[course] all targets met" in text or "[course] targets missed:" in text
    assert "{" not in text and not LONG_FLOAT.search(text), text
