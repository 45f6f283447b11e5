"""The reward term declaration (rewards.terms.REWARD_TERMS) and everything derived from it: the
``w_`` fields of RewardConfig, the reward kernel's slots and weight vector, the environment-step
terms, ``env.reward_terms`` and the logged names."""

from __future__ import annotations

import dataclasses
import inspect
import subprocess
import sys

import numpy as np
import pytest
import torch

from warp_humanoid.envs.rewards import REWARD_TERMS, STEP_TERM_NAMES, TERM_NAMES, RewardConfig
from warp_humanoid.envs.rewards.terms import ENV_STEP, REWARD_KERNEL

TABLE_2 = {  # Table 2 of the paper, row order and weights w_k
    "velocity_tracking": 0.25, "power": -0.00002, "alive": 0.2, "lateral": -1.0, "vertical": -5.0,
    "orientation": -0.07, "foot_cycle": -0.07, "symmetry": -0.05, "wbc": -0.5, "action_rate": -0.004,
    "action_smoothness": -0.004,
}


def test_declaration_is_table_2_then_the_environment_terms():
    assert [(t.name, t.weight) for t in REWARD_TERMS[:11]] == list(TABLE_2.items())
    assert all(t.applied_in == REWARD_KERNEL and t.paper.startswith("Table 2") for t in REWARD_TERMS[:11])
    beyond = ("vy_tracking", "yaw_rate_tracking", "torque_limit", "stance_liftoff", "orientation_speed")
    assert [(t.name, t.weight, t.applied_in, t.optional) for t in REWARD_TERMS[11:]] == [
        *((n, 0.0, REWARD_KERNEL, True) for n in beyond), ("termination", 0.0, ENV_STEP, False),
        ("leg_overlap", 0.0, ENV_STEP, False)]
    assert TERM_NAMES == (*TABLE_2, *beyond) and STEP_TERM_NAMES == ("termination", "leg_overlap")
    assert all(t.unit and t.description and t.paper for t in REWARD_TERMS)


def test_config_weight_fields_are_the_declaration():
    weights = [f for f in dataclasses.fields(RewardConfig) if f.name.startswith("w_")]
    assert [(f.name, f.default) for f in weights] == [(f"w_{t.name}", t.weight) for t in REWARD_TERMS]
    assert [f.metadata["term"] for f in weights] == list(REWARD_TERMS)
    assert all(f.metadata["doc"] for f in weights)
    assert [f.name for f in dataclasses.fields(RewardConfig)][:len(REWARD_TERMS)] == [f.name for f in weights]
    cfg = RewardConfig(w_orientation=-0.5)
    assert cfg.weights() == tuple(-0.5 if n == "orientation" else TABLE_2.get(n, 0.0) for n in TERM_NAMES)
    assert cfg.weights(STEP_TERM_NAMES) == (0.0, 0.0) and cfg.weight("orientation") == -0.5
    assert RewardConfig.term("wbc").paper == "Table 2, Sect. 3.4.4, Eq. (12)"
    with pytest.raises(ValueError, match="unknown reward term 'foo'; known: velocity_tracking"):
        RewardConfig.term("foo")
    with pytest.raises(ValueError, match="RewardConfig.w_power must be finite"):
        RewardConfig(w_power=float("nan"))


def test_config_and_declaration_import_neither_warp_nor_torch():
    code = ("import sys, warp_humanoid.envs.rewards.config, warp_humanoid.envs.rewards.terms; "
            "assert 'warp' not in sys.modules and 'torch' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_kernel_slots_follow_term_names():
    from warp_humanoid.envs import step_kernels as sk
    from warp_humanoid.envs.rewards import kernels as rk

    assert [getattr(rk, f"SLOT_{n.upper()}") for n in TERM_NAMES] == list(range(len(TERM_NAMES)))
    assert rk.NUM_TERMS == len(TERM_NAMES) and rk.term_vec._length_ == len(TERM_NAMES)
    src = inspect.getsource(rk.reward_kernel.func)
    for n in TERM_NAMES:  # every declared kernel term is computed exactly once
        assert src.count(f"r[SLOT_{n.upper()}] = ") == 1, n
    assert [getattr(sk, f"STEP_SLOT_{n.upper()}") for n in STEP_TERM_NAMES] == list(range(len(STEP_TERM_NAMES)))
    w = sk.step_term_weights(RewardConfig(w_termination=-20.0, w_leg_overlap=-0.3))
    np.testing.assert_array_equal(np.array(w), np.float32([-20.0, -0.3]))


def test_each_weight_scales_its_own_column():
    """Scaling w_k by 2^(k+1) scales column k of RewardComputer.terms by exactly that factor."""
    import warp as wp

    from mujoco_warp._src.types import vec10

    from warp_humanoid.envs.rewards import RewardComputer, RewardInputs, ServoInputs

    n, m = 8, 14
    rng = np.random.default_rng(0)
    optional = {t.field_name: 0.1 for t in REWARD_TERMS if t.optional and t.applied_in == REWARD_KERNEL}
    base = RewardConfig(symmetry_activation_periods=0, **optional)
    scaled = dataclasses.replace(base, **{f"w_{k}": base.weight(k) * 2.0 ** (i + 1) for i, k in enumerate(TERM_NAMES)})
    arr = lambda *s: wp.array(rng.normal(size=s).astype(np.float32), dtype=float, device="cpu")  # noqa: E731
    inputs = RewardInputs(arr(n), arr(n), arr(n), arr(n), arr(n, 3), arr(n, m), arr(n, m), arr(n, m), arr(n, 6),
                          arr(n, 2), arr(n, 2), wp.array(np.linspace(0, 3, n, dtype=np.float32), device="cpu"),
                          arr(n, m), arr(n, m), arr(n, m), 392.4, vel=arr(n, 3), cmd=arr(n, 3))
    gain = np.zeros((1, m, 10), np.float32)
    gain[..., 0] = 100.0
    inputs.servo = ServoInputs(arr(n, m), wp.array(gain, dtype=vec10, device="cpu"),
                               wp.zeros((1, m), dtype=vec10, device="cpu"),
                               wp.array(np.tile(np.float32([-1.0, 1.0]), (1, m, 1)), dtype=wp.vec2, device="cpu"))
    out = []
    for cfg in (base, scaled):
        rc = RewardComputer(cfg, n, m, wbc=True, device="cpu")
        rc.compute(inputs)
        out.append(rc.terms.numpy())
    assert np.all((out[0] != 0.0).any(axis=0)), "every term is nonzero on this state"
    np.testing.assert_array_equal(out[1], out[0] * 2.0 ** np.arange(1, len(TERM_NAMES) + 1, dtype=np.float32))


def test_env_reward_terms_are_the_declaration_and_sum_to_the_reward(legs_env):
    env = legs_env
    env.reset()
    assert list(env.reward_terms) == [t.name for t in REWARD_TERMS]
    assert env.cfg.reward.w_termination != 0.0, "the task pays the termination term"
    qpos = env.sim.d.qpos.numpy()
    qpos[1, 1] = 1.5  # world 1 leaves the |y| < 1 m corridor: a failed episode
    env.sim.d.qpos.assign(qpos)
    _, rew, done, extras = env.step(torch.zeros(env.num_envs, env.num_actions))
    assert done.tolist()[1] == 1
    terms = {k: v.clone() for k, v in env.reward_terms.items()}
    assert terms["termination"][1] == np.float32(env.cfg.reward.w_termination)
    torch.testing.assert_close(rew, sum(terms[t.name] for t in REWARD_TERMS), rtol=1e-6, atol=1e-6)
    logged = {k for k in extras["log"] if k.startswith("Episode_Reward/")}
    expected = {t.name for t in REWARD_TERMS if not t.optional or env.cfg.reward.weight(t.name) != 0.0}
    assert {f"Episode_Reward/{name}" for name in expected} == logged
    assert expected >= {"velocity_tracking", "termination", "leg_overlap"}  # the paper's terms and ours are logged
    env.reset()
