"""The observation layout, declared once (warp_humanoid.envs.observation_layout): concrete sizes
and column names, the mirror map against a hand-written one, and that the Warp env, sim-to-sim,
the ONNX metadata and the warm-start column names all read the same layout."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from warp_humanoid.envs.observation_layout import (ENTRIES, OBSERVATIONS, PER_MOTOR, ObsEntry, Mirror, critic_layout,
                                                   observation_layout, policy_layout)
from warp_humanoid.robot.names import PASSIVE_JOINTS, SIDES, motor_names

CASES = [("legs", True, 50), ("wbc", True, 56), ("legs", False, 48), ("wbc", False, 54)]


@pytest.mark.parametrize("variant,clock,n", CASES)
def test_sizes_and_columns(variant, clock, n):
    motors = motor_names(variant)
    lay = observation_layout(motors, clock)
    assert lay.num_policy == n and lay.num_critic == n + 16
    cols = lay.policy_columns()
    assert len(cols) == n and len(set(cols)) == n
    assert cols[:11] == ["y[0]", "dz[0]", "euler[0]", "euler[1]", "euler[2]", "lin_vel[0]", "lin_vel[1]",
                         "lin_vel[2]", "ang_vel[0]", "ang_vel[1]", "ang_vel[2]"]
    M = len(motors)
    assert cols[11:11 + 3 * M] == [f"{e}/{m}" for e in ("motor_q", "motor_qd", "prev_actions") for m in motors]
    assert cols[11 + 3 * M:] == (["clock[0]", "clock[1]"] if clock else []) + ["vx_cmd[0]"]
    crit = lay.critic_columns()
    assert crit[:n] == cols
    assert crit[n:] == (["foot_force[0]", "foot_force[1]"] + [f"foot_vel[{i}]" for i in range(6)]
                        + ["foot_height[0]", "foot_height[1]"]
                        + [f"passive_q/{s}_{j}" for s in SIDES for j in PASSIVE_JOINTS])
    # the thin helpers give the same slices
    assert policy_layout(M, clock) == lay.policy_slices()
    assert critic_layout(M, clock) == lay.critic_slices()
    assert lay.metadata() == [[b.name, b.start, b.stop] for b in lay.policy]


def test_same_arguments_same_object():
    assert observation_layout(list(motor_names("wbc")), True) is observation_layout(motor_names("wbc"), True)


def _reference_mirror(motors, clock, joint_sign):
    """The mirror map written out by hand, block by block (Table 1 order, then the privileged
    state), independently of the layout's declarations."""
    def tw(n):
        s, rest = n.split("_", 1)
        return ("r" if s == "l" else "l") + "_" + rest
    M = len(motors)
    m_perm = [motors.index(tw(m)) for m in motors]
    m_sign = [joint_sign[m] for m in motors]
    perm = list(range(11))  # y, dz, euler (3), lin_vel (3), ang_vel (3) keep their columns
    sign = [-1.0, 1.0] + [-1.0, 1.0, -1.0] + [1.0, -1.0, 1.0] + [-1.0, 1.0, -1.0]
    k = 11
    for _ in range(3):
        perm += [k + i for i in m_perm]
        sign += m_sign
        k += M
    if clock:
        perm += [k, k + 1]
        sign += [-1.0, -1.0]
        k += 2
    perm.append(k)
    sign.append(1.0)
    k += 1
    pol = (list(perm), list(sign))
    perm += [k + 1, k, k + 5, k + 6, k + 7, k + 2, k + 3, k + 4, k + 9, k + 8]
    sign += [1.0, 1.0, 1.0, -1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0]
    passive = [f"{s}_{j}" for s in SIDES for j in PASSIVE_JOINTS]
    perm += [k + 10 + passive.index(tw(j)) for j in passive]
    sign += [joint_sign[j] for j in passive]
    return pol, (perm, sign)


@pytest.mark.parametrize("variant,clock,n", CASES)
def test_mirror_matches_hand_written_map_and_is_an_involution(variant, clock, n):
    motors = list(motor_names(variant))
    rng = np.random.default_rng(0)
    passive = [f"{s}_{j}" for s in SIDES for j in PASSIVE_JOINTS]
    base = {m.split("_", 1)[1]: float(rng.choice([-1.0, 1.0])) for m in motors + passive}
    joint_sign = {j: base[j.split("_", 1)[1]] for j in motors + passive}  # twins share their sign
    lay = observation_layout(motors, clock)
    ref_pol, ref_crit = _reference_mirror(motors, clock, joint_sign)
    for group, ref in (("policy", ref_pol), ("critic", ref_crit)):
        perm, sign = lay.mirror(group, joint_sign)
        assert perm == ref[0] and sign == ref[1], group
        perm, sign = np.asarray(perm), np.asarray(sign)
        assert sorted(perm.tolist()) == list(range(len(perm)))
        x = rng.normal(size=(4, len(perm)))
        once = x[:, perm] * sign
        np.testing.assert_array_equal(once[:, perm] * sign, x)


def test_mirror_needs_every_joint_sign():
    lay = observation_layout(motor_names("legs"), True)
    with pytest.raises(ValueError, match="no mirror sign"):
        lay.mirror("policy", {})
    with pytest.raises(ValueError, match="unknown observation group"):
        lay.mirror("actor", {})


def test_declaration_errors():
    with pytest.raises(ValueError, match="size"):
        ObsEntry("x", 0, "m", "world", "-", Mirror("sign", (1.0,)), "policy")
    with pytest.raises(ValueError, match="mirror signs"):
        ObsEntry("x", 2, "m", "world", "-", Mirror("sign", (1.0,)), "policy")
    with pytest.raises(ValueError, match="unknown mirror kind"):
        Mirror("flip", (1.0,))
    with pytest.raises(ValueError, match="unknown group"):
        ObsEntry("x", 1, "m", "world", "-", Mirror("sign", (1.0,)), "actor")
    with pytest.raises(ValueError, match="unique"):
        observation_layout(["l_a", "l_a"], True)
    assert {e.name for e in ENTRIES if e.size == PER_MOTOR} == {"motor_q", "motor_qd", "prev_actions"}


def test_env_sim2sim_metadata_and_columns_read_one_layout(legs_env):
    """The Warp env, sim-to-sim (from the ONNX metadata), the metadata's ``obs_layout`` and the
    warm-start column names all come from the same layout object."""
    from warp_humanoid.deploy import sim2sim as s2
    from warp_humanoid.deploy.export import deployment_metadata
    from warp_humanoid.envs import observations as ob
    from warp_humanoid.rl.transplant import observation_columns

    env = legs_env
    meta = deployment_metadata("sym6", env.cfg.variant, env.control_dt, env.cfg.reward.period, env.cfg.clock)
    lay = s2.layout_of(s2.check_metadata(meta))
    assert lay is env.obs_layout
    assert [e[0] for e in meta["obs_layout"]] == list(OBSERVATIONS["paper"])
    assert meta["obs_layout"] == lay.metadata() and meta["num_obs"] == env.num_obs == lay.num_policy
    assert env.num_critic_obs == lay.num_critic
    assert observation_columns(env.motor_names, env.cfg.clock) == (lay.policy_columns(), lay.critic_columns())
    p = ob.obs_params(lay, env.cfg.termination)  # the kernel's offsets are the layout's
    for b in lay.policy + lay.critic:
        assert getattr(p, "o_" + b.name) == b.start, b.name
    assert (p.n_policy, p.n_critic) == (lay.num_policy, lay.num_critic)


def test_committed_policy_metadata_is_accepted():
    """The ONNX files under policies/ carry the layout as it was exported; it still matches."""
    from pathlib import Path

    from warp_humanoid.deploy.export import read_onnx_metadata
    from warp_humanoid.deploy.sim2sim import check_metadata, layout_of

    root = Path(__file__).resolve().parents[2] / "policies"
    files = sorted(root.glob("*/policy.onnx"))
    assert files
    for f in files:
        meta = check_metadata(read_onnx_metadata(f))
        assert meta["obs_layout"] == layout_of(meta).metadata(), f


def test_layout_module_is_light():
    code = ("import sys, warp_humanoid.envs.observation_layout, warp_humanoid.envs.terminations; "
            "print(sorted(m for m in ('warp', 'torch') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr
