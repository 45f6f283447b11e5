"""evaluate --terrain NAME: refused names, and the C MuJoCo report's fields (the tool's main in this process)."""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "policies" / "wbc_varying" / "policy.onnx"


def test_unknown_terrain_is_refused_in_one_line(script_error):
    err = script_error("evaluate", "--task", "wbc_varying", "--policy", POLICY, "--schedule", "wbc_varying_b",
                       "--terrain", "moon", "--engine", "mujoco")
    assert err.strip().splitlines() == ["error: --terrain: unknown terrain 'moon'; known: slope_up_10deg, "
                                        "slope_down_10deg, steps_up_6cm, steps_down_6cm, rough_3cm, flat_heightfield, "
                                        "training"]


def test_terrain_report_in_c_mujoco(script, tmp_path):
    out = tmp_path / "rough.json"
    assert script("evaluate").main(["--task", "wbc_varying", "--policy", str(POLICY), "--schedule", "wbc_varying_c",
                                    "--terrain", "rough_3cm", "--engine", "mujoco", "--num-envs", "1",
                                    "--duration", "2", "--steady-after", "0.5", "--physics-dt", "0.0025",
                                    "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["physics_dt"] == 0.0025  # the step it ran at (the sweep evaluates terrain at 1 ms)
    assert (r["task"], r["engine"], r["terrain"]) == ("wbc_varying", "mujoco", "rough_3cm")
    assert r["survival"] == 1.0 and r["velocity"][0]["cmd"] == 0.0
    assert set(r["pelvis_tilt_deg"]) == {"roll_rms_deg", "roll_max_abs_deg", "pitch_rms_deg", "pitch_max_abs_deg"}
    assert 0.0 < r["loop_residual_m"]["whole_rollout"] < 1e-3
