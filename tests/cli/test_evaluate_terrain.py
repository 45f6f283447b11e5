"""evaluate --terrain NAME: refused names, the report's fields in both engines (the tool's main in this
process; Warp on its CPU device), and how the terrain targets judge the report's loop residual."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

import numpy as np

from warp_humanoid.analysis.metrics import Rollout
from warp_humanoid.analysis.targets import TerrainTest, judged_survival, terrain_checks
from warp_humanoid.analysis.terrain_eval import survival_at

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "policies" / "wbc_varying" / "policy.onnx"
# 2 s of schedule c (standing first) on the rough ground, one world at 2.5 ms (the sweep evaluates at 1 ms)
ROUGH = ["--task", "wbc_varying", "--policy", str(POLICY), "--schedule", "wbc_varying_c", "--terrain", "rough_3cm",
         "--num-envs", "1", "--duration", "2", "--steady-after", "0.5", "--physics-dt", "0.0025"]


def test_unknown_terrain_is_refused_in_one_line(script_error):
    err = script_error("evaluate", "--task", "wbc_varying", "--policy", POLICY, "--schedule", "wbc_varying_b",
                       "--terrain", "moon", "--engine", "mujoco")
    assert err.strip().splitlines() == ["error: --terrain: unknown terrain 'moon'; known: slope_up_10deg, "
                                        "slope_down_10deg, steps_up_6cm, steps_down_6cm, rough_3cm, flat_heightfield, "
                                        "training, training_capped"]


@pytest.mark.parametrize("engine", ["mujoco", "warp"])
def test_terrain_report_in_either_engine(script, tmp_path, engine):
    out = tmp_path / "rough.json"
    device = ["--device", "cpu"] if engine == "warp" else []
    assert script("evaluate").main([*ROUGH, "--engine", engine, *device, "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["physics_dt"] == 0.0025  # the step it ran at
    assert (r["task"], r["engine"], r["terrain"], r["geometry"]) == ("wbc_varying", engine, "rough_3cm", "heightfield")
    assert r["survival"] == 1.0 and r["velocity"][0]["cmd"] == 0.0
    assert [s["survival"] for s in r["velocity"]] == [1.0] * len(r["velocity"])   # per segment, none fell
    assert set(r["pelvis_tilt_deg"]) == {"roll_rms_deg", "roll_max_abs_deg", "pitch_rms_deg", "pitch_max_abs_deg"}
    gap = r["loop_residual_m"]
    assert 0.0 < gap["whole_rollout"] < 1e-3 and gap["survivors"] == gap["whole_rollout"]   # no world fell
    checks = terrain_checks(r, TerrainTest("rough_3cm"))
    assert set(checks) == {"survival", "loop_residual"} and checks["loop_residual"].met
    assert checks["loop_residual"].value == pytest.approx(1e3 * gap["survivors"])


def test_the_loop_residual_target_judges_the_worlds_that_survived():
    """``TerrainTest.max_loop_residual_mm`` (1 mm) on the survivors' gap, whatever the fallen worlds'
    gap; no survivor is a missed target; a report older than the key is judged on its whole rollout
    only where no world fell."""
    test = TerrainTest("steps_up_6cm", survival=0.5)

    def check(survival: float, **gap):
        return terrain_checks({"survival": survival, "loop_residual_m": gap}, test).get("loop_residual")

    fell = {"steady": 4e-3, "whole_rollout": 4e-3}           # a fall's 4 mm in the whole rollout
    assert check(0.5, **fell, survivors=0.9e-3).met and check(0.5, **fell, survivors=0.9e-3).value == pytest.approx(0.9)
    assert not check(0.5, **fell, survivors=1.2e-3).met
    assert not check(0.0, **fell, survivors=None).met and check(0.0, **fell, survivors=None).value is None
    assert check(1.0, steady=0.8e-3, whole_rollout=0.9e-3).met                 # older report, nobody fell
    assert check(0.5, steady=0.8e-3, whole_rollout=0.9e-3).value is None      # older report with a fall
    assert terrain_checks({"survival": 1.0}, TerrainTest("rough_3cm", max_loop_residual_mm=None)).keys() == {"survival"}
    for bad in (0.0, -1.0, math.nan, True, "1"):
        with pytest.raises(ValueError, match="max_loop_residual_mm must be a finite bound > 0"):
            TerrainTest("rough_3cm", max_loop_residual_mm=bad)


def _falling_rollout(fall_steps):
    """4 worlds at a 10 ms control step for 2 s; world i terminates at step ``fall_steps[i]`` (None: never)."""
    K, W = 200, 4
    alive = np.ones((K, W), bool)
    for w, k in enumerate(fall_steps):
        if k is not None:
            alive[k:, w] = False
    z = lambda *shape: np.zeros((K, W, *shape))  # noqa: E731
    return Rollout(t=0.01 * np.arange(K), vx=z(), vx_cmd=z(), pelvis_euler=z(3), motor_q=z(12), motor_tau=z(12),
                   torque_limit=np.full(12, 100.0), foot_fn=z(2), foot_pos=z(2, 3), contact=z(2).astype(bool),
                   overlap=z().astype(bool), alive=alive, robot_weight=552.5, wbc=False)


def test_survival_at_each_segment_end_counts_the_worlds_alive_before_it():
    r = _falling_rollout([None, 50, 120, 199])
    # ends at 0.5 s (step 49 is the last before it), 1.2 s (step 119), 2.0 s (step 199, the last: world 3 is out)
    assert survival_at(r, [0.5, 1.2, 2.0]) == [1.0, 0.75, 0.25]
    assert survival_at(r, [0.505]) == [0.75]   # step 50 is before 0.505 s: world 1 is out


def test_terrain_survival_is_judged_up_to_the_named_speed():
    """``TerrainTest.survival_up_to_kmh``: survival at the end of the last segment before the first one
    commanded faster (schedule b: the 4 km/h segment's end for 4 km/h); at the rollout's end without it,
    where no segment is faster, or for a report without per-segment survival."""
    segs = [{"cmd": c / 3.6, "mean_vx": c / 3.6, "survival": a} for c, a in ((0, 1.0), (2, 1.0), (4, 0.9375), (6, 0.5))]
    report = {"survival": 0.5, "velocity": segs}
    assert judged_survival(report, 4.0) == 0.9375 and judged_survival(report, None) == 0.5
    assert judged_survival(report, 2.0) == 1.0 and judged_survival(report, 6.0) == 0.5
    assert judged_survival({"survival": 0.5, "velocity": [{k: v for k, v in s.items() if k != "survival"}
                                                          for s in segs]}, 4.0) == 0.5   # older report
    assert judged_survival({"survival": 0.5, "velocity": segs[1:]}, 1.0) is None   # nothing in range: missed
    steps = TerrainTest("steps_up_6cm", survival=0.95, survival_up_to_kmh=4.0)
    assert not terrain_checks(report, steps)["survival"].met
    segs[2]["survival"] = 0.96
    assert terrain_checks(report, steps)["survival"].met and terrain_checks(report, steps)["survival"].value == 0.96
    assert not terrain_checks(report, TerrainTest("steps_up_6cm", survival=0.95))["survival"].met   # whole b
    for bad in (0.0, -4.0, math.inf, True, "4"):
        with pytest.raises(ValueError, match="survival_up_to_kmh must be a finite bound > 0"):
            TerrainTest("steps_up_6cm", survival_up_to_kmh=bad)
