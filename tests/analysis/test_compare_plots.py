"""Comparison figures (Figs. 15b, 17, 19, 23) and the joint angles they recover by forward kinematics."""

import numpy as np
import pytest

from warp_humanoid.analysis.compare_plots import FIGURES, joint_pitch_angles
from warp_humanoid.robot.kinematics import LegKinematics
from warp_humanoid.analysis.metrics import Rollout


def rollout_with_left_leg_joints(joints: np.ndarray, vx: float = 1.0) -> Rollout:
    """One world whose left knee/ankle motor angles are the IK of ``joints`` (K, 3)."""
    K = len(joints)
    q = np.zeros((K, 1, 12))
    q[:, 0, 2] = -0.4 + 0.1 * np.sin(np.arange(K) / 5)       # hip pitch (a motor itself)
    q[:, 0, 3:6] = LegKinematics(side="l").inverse(joints)
    q[:, 0, 9:12] = LegKinematics(side="r").inverse(joints)
    t = 0.025 * np.arange(K)
    return Rollout(t=t, vx=np.full((K, 1), vx), vx_cmd=np.full((K, 1), 1.0), pelvis_euler=np.zeros((K, 1, 3)),
                   motor_q=q, motor_tau=np.sin(t)[:, None, None] * np.ones((K, 1, 12)),
                   torque_limit=np.full(12, 100.0), foot_fn=np.zeros((K, 1, 2)), foot_pos=np.zeros((K, 1, 2, 3)),
                   contact=np.zeros((K, 1, 2), bool), overlap=np.zeros((K, 1), bool), alive=np.ones((K, 1), bool),
                   robot_weight=552.5, wbc=False)


def test_joint_pitch_angles_invert_the_motor_angles():
    k = np.arange(60)
    joints = np.stack([0.87 + 0.3 * np.sin(k / 7), -0.44 + 0.2 * np.sin(k / 9), 0.05 * np.sin(k / 4)], -1)
    r = rollout_with_left_leg_joints(joints)
    out = joint_pitch_angles(r, 0, "l")
    np.testing.assert_allclose(out["knee_pitch"], joints[:, 0], atol=1e-9)
    np.testing.assert_allclose(out["ankle_pitch"], joints[:, 1], atol=1e-9)
    np.testing.assert_array_equal(out["hip_pitch"], r.motor_q[:, 0, 2])
    r.motor_q[5, 0, 3:6] = [50.0, 50.0, 50.0]  # no linkage reaches this: NaN, not an exception
    r.motor_q[6, 0, 4] = np.nan
    out = joint_pitch_angles(r, 0, "l")
    assert np.isnan(out["knee_pitch"][[5, 6]]).all() and np.isfinite(out["knee_pitch"][7:]).all()


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_every_comparison_figure_draws_two_runs(name, tmp_path):
    joints = np.tile([0.87, -0.44, 0.0], (80, 1))
    runs = {"a": rollout_with_left_leg_joints(joints, 1.0), "b": rollout_with_left_leg_joints(joints, 1.5)}
    out = FIGURES[name](runs, tmp_path / f"{name}.png")
    assert out.read_bytes()[:4] == b"\x89PNG" and out.stat().st_size > 5000


def test_compare_script_parses_runs(script):
    cmp = script("compare")
    assert cmp.parse_run("fwd=wbc_varying:p/policy.onnx@wbc_varying_a") == ("fwd", "wbc_varying", "p/policy.onnx",
                                                                            "wbc_varying_a")
    assert cmp.parse_run("6 km/h=sym6:m.pt") == ("6 km/h", "sym6", "m.pt", None)
    for bad in ("sym6:m.pt", "a=sym6", "a=:m.pt"):
        with pytest.raises(ValueError, match="LABEL=TASK:POLICY"):
            cmp.parse_run(bad)


def test_fig15a_script(tmp_path, script, script_error):
    ptf = script("plot_tracking_functions")
    assert ptf.main(["--cmd-kmh", "6", "--out", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "f.png").stat().st_size > 1000
    assert "positive forward command" in script_error("plot_tracking_functions", "--cmd-kmh", "-4",
                                                      "--out", tmp_path / "g.png")
    assert "vx_max must be positive" in script_error("plot_tracking_functions", "--cmd-kmh", "10", "--vx-max",
                                                     "-1", "--out", tmp_path / "h.png")
