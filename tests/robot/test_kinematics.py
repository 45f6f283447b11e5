"""Closed-form linkage kinematics (Sect. 2.3) against independent references: finite differences,
its own inverse, the Warp twin, the mirror image, and the paper's Table 4."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from warp_humanoid.robot.kinematics import LegKinematics, kinematics_table
from warp_humanoid.robot.kinematics_warp import inverse_warp
from warp_humanoid.robot.spec import default_spec, table4

ROOT = Path(__file__).resolve().parents[2]


def random_joints(n: int, seed: int = 0, side: str = "r") -> np.ndarray:
    s, rng = default_spec(), np.random.default_rng(seed)
    lims = [s.joint_limits(side, j) for j in ("knee_pitch", "ankle_pitch", "ankle_roll")]
    return np.stack([rng.uniform(l.lower, l.upper, n) for l in lims], -1)


@pytest.fixture(scope="module", params=["r", "l"])
def leg(request) -> LegKinematics:
    return LegKinematics(side=request.param)


def test_forward_inverts_inverse(leg):
    j = random_joints(2000, side=leg.side)
    assert np.abs(leg.forward(leg.inverse(j)) - j).max() < 1e-6


def test_jacobian_matches_finite_differences(leg):
    j, eps = random_joints(500, seed=1, side=leg.side), 1e-6
    fd = np.stack([(leg.inverse(j + eps * e) - leg.inverse(j - eps * e)) / (2 * eps) for e in np.eye(3)], -1)
    J = leg.jacobian(j)
    assert np.abs(J - fd).max() < 1e-6
    # a well-conditioned transmission over the whole joint box: no dead point inside the limits
    assert np.abs(np.linalg.det(J[:, 1:, 1:])).min() > 0.5 and J[:, 0, 0].min() > 0.5


def test_warp_ik_equals_numpy(leg):
    j = random_joints(300, seed=2, side=leg.side)
    assert np.abs(inverse_warp(leg, j) - leg.inverse(j)).max() < 2e-5  # float32 kernel


def test_zero_pose_is_zero_motor_angle(leg):
    assert np.abs(leg.inverse(np.zeros(3))).max() < 1e-12


def test_mirror_symmetry_of_linkages():
    right, left = LegKinematics(side="r"), LegKinematics(side="l")
    j = random_joints(500, seed=3)
    mirrored = j * np.array([1.0, 1.0, -1.0])  # ankle roll flips sign, pitch angles do not
    assert np.abs(left.inverse(mirrored) - right.inverse(j)).max() < 1e-12


def test_forward_rejects_unreachable_motor_angles():
    with pytest.raises(ValueError, match="outside the reachable range"):
        LegKinematics().forward(np.array([0.0, 3.0, -3.0]))


def test_bad_side_is_rejected():
    with pytest.raises(ValueError, match="'l' or 'r'"):
        LegKinematics(side="x")


def test_table4_reproduced_within_0p02_rad():
    ours, paper = kinematics_table(), table4()
    for name, row in paper.items():
        for key, value in row.items():
            assert abs(ours[name][key] - value) <= 0.02, (name, key, ours[name][key], value)


def test_kinematics_table_script_json():
    out = subprocess.run([sys.executable, str(ROOT / "scripts/kinematics_table.py"), "--json"],
                         check=True, capture_output=True, text=True).stdout
    table = json.loads(out)
    assert set(table) == {"knee_pitch", "knee_motor", "ankle_pitch", "ankle_roll", "ankle_upper_motor", "ankle_lower_motor"}
    for name, row in table4().items():
        assert all(abs(table[name][k] - row[k]) <= 0.02 for k in ("initial", "lower", "upper"))


def test_committed_fit_is_reproducible():
    r = subprocess.run([sys.executable, str(ROOT / "scripts/fit_linkages.py"), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_only_the_differentiated_kernel_module_compiles_adjoints():
    """The simulation's kernel modules skip adjoint code (half their compile time, docs/performance.md);
    kinematics_warp keeps it because fit_linkages.py differentiates it with wp.Tape."""
    import importlib

    import warp as wp

    forward_only = ("warp_humanoid.robot.geometry", "warp_humanoid.envs.step_kernels", "warp_humanoid.envs.observations",
                    "warp_humanoid.envs.sim", "warp_humanoid.envs.resets", "warp_humanoid.envs.rewards.kernels")
    for name in forward_only:
        importlib.import_module(name)
        assert wp.get_module(name).options["enable_backward"] is False, name
    assert wp.get_module("warp_humanoid.robot.kinematics_warp").options["enable_backward"] is True
