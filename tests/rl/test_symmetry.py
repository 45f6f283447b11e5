"""Mirror symmetry maps (warp_humanoid.rl.symmetry) against the simulator: the observation of a
mirrored state, half a clock period later, is the mirrored observation."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import warp as wp
from tensordict import TensorDict

from warp_humanoid.robot.names import MIRROR_SIGN, motor_names
from warp_humanoid.rl.symmetry import augment, mirror_maps, twin


@pytest.mark.parametrize("variant", ["legs", "wbc"])
@pytest.mark.parametrize("clock", [True, False])
def test_maps_are_involutions(variant, clock):
    maps = mirror_maps(variant, clock)
    rng = np.random.default_rng(0)
    for name in ("action", "policy", "critic", "qpos", "qvel"):
        m = getattr(maps, name)
        assert sorted(m.perm.tolist()) == list(range(len(m.perm))), name
        x = rng.normal(size=(3, len(m.perm)))
        np.testing.assert_array_equal(m.apply(m.apply(x)), x)
        assert not np.array_equal(m.apply(x), x), f"{name}: the mirror changes nothing"


def test_motor_signs_from_axes_agree_with_the_symmetry_reward():
    """The signs read from the joint axes are the ones the Sect. 3.4.3 symmetry reward uses."""
    names = motor_names("wbc")
    maps = mirror_maps("wbc", True)
    for i, n in enumerate(names):
        assert names[maps.action.perm[i]] == twin(n)
        assert maps.action.sign[i] == MIRROR_SIGN[n.split("_", 1)[1]], n


def test_axis_sign_that_contradicts_the_reward_table_is_refused():
    """A motor whose MJCF axis mirrors with the other sign than names.MIRROR_SIGN states."""
    from warp_humanoid.rl.symmetry import _check_reward_signs
    motors = list(motor_names("legs"))
    signs = [MIRROR_SIGN[n.split("_", 1)[1]] for n in motors]
    _check_reward_signs(motors, signs)
    signs[motors.index("r_hip_roll")] *= -1.0
    with pytest.raises(ValueError, match="r_hip_roll.*MIRROR_SIGN"):
        _check_reward_signs(motors, signs)


def test_twin_rejects_unsided_names():
    with pytest.raises(ValueError, match="no side prefix"):
        twin("pelvis")


@pytest.mark.parametrize("env_fixture", ["wbc_env", "legs_env"])
def test_observation_of_mirrored_state_is_mirrored_observation(env_fixture, request):
    """World 1 gets world 0's state mirrored (pelvis, every hinge of the loops, previous
    actions, PD targets, the solver's warm start) and an episode clock T/2 later; ``observe_state`` (mjw.forward, contact forces,
    the observation kernel) must then give the mirror of world 0's observation."""
    env = request.getfixturevalue(env_fixture)
    env.reset()
    gen = torch.Generator().manual_seed(3)
    for _ in range(6):
        env.step(0.3 * torch.randn(env.num_envs, env.num_actions, generator=gen))
    maps = mirror_maps(env.cfg.variant, env.cfg.clock)
    d = env.sim.d
    half = round(0.5 * env.cfg.reward.period / env.control_dt)
    assert abs(half * env.control_dt - 0.5 * env.cfg.reward.period) < 1e-9
    with wp.ScopedDevice("cpu"):
        qpos, qvel = d.qpos.numpy(), d.qvel.numpy()
        qpos[1], qvel[1] = maps.qpos.apply(qpos[0]), maps.qvel.apply(qvel[0])
        d.qpos.assign(qpos)
        d.qvel.assign(qvel)
        ctrl = d.ctrl.numpy()  # PD targets (motor angles), in motor order like the actions
        ctrl[1] = maps.action.apply(ctrl[0])
        d.ctrl.assign(ctrl)
        warm = d.qacc_warmstart.numpy()  # the solver's start: mirrored too, so both solves match
        warm[1] = maps.qvel.apply(warm[0])
        d.qacc_warmstart.assign(warm)
        steps = env._ep_steps.numpy()
        steps[1] = steps[0] + half
        env._ep_steps.assign(steps)
        act = env._act.numpy()
        act[1] = maps.action.apply(act[0])
        env._act.assign(act)
    obs = env.observe_state()
    pol, crit = obs["policy"].numpy(), obs["critic"].numpy()
    lay = env.policy_layout
    assert np.all(np.abs(pol[0, lay["clock"]]) > 0) and np.abs(pol[0, lay["y"]]).max() > 0
    np.testing.assert_allclose(pol[1], maps.policy.apply(pol[0]), atol=2e-5)
    np.testing.assert_allclose(crit[1], maps.critic.apply(crit[0]), atol=2e-3)  # solver forces / G
    # at least one foot carries load, so the force columns were compared on something
    assert crit[0, env.critic_layout["foot_force"]].max() > 0.05


def test_augment_appends_the_mirrored_batch(wbc_env):
    env = wbc_env
    obs = env.get_observations()
    actions = torch.randn(env.num_envs, env.num_actions)
    maps = mirror_maps(env.cfg.variant, env.cfg.clock)
    aug_obs, aug_act = augment(env, obs=obs, actions=actions)
    assert isinstance(aug_obs, TensorDict) and aug_obs.batch_size[0] == 2 * env.num_envs
    torch.testing.assert_close(aug_obs["policy"][: env.num_envs], obs["policy"])
    torch.testing.assert_close(aug_obs["critic"][env.num_envs:], maps.critic.apply(obs["critic"]))
    torch.testing.assert_close(aug_act[env.num_envs:], maps.action.apply(actions))
    assert augment(env, obs=None, actions=actions)[0] is None
    assert augment(env, obs=obs, actions=None)[1] is None


def test_ppo_with_symmetry_augmentation_trains_on_the_doubled_batch(wbc_env):
    """``--ppo symmetry=true``: RSL-RL resolves our function from the config string, every
    mini-batch doubles, and one update runs and logs the mirror loss."""
    import dataclasses

    from warp_humanoid.rl.presets import get_preset
    from warp_humanoid.rl.runner import Runner, train_config

    preset = dataclasses.replace(get_preset("fast"), num_steps_per_env=4, num_mini_batches=2, symmetry=True)
    cfg = train_config(preset, wbc_env.num_envs)
    assert cfg["algorithm"]["symmetry_cfg"]["data_augmentation_func"] == "warp_humanoid.rl.symmetry:augment"
    assert "symmetry_cfg" in train_config(get_preset("fast"), 4096)["algorithm"]  # on in the fast preset
    assert "symmetry_cfg" not in train_config(get_preset("fast24"), 4096)["algorithm"]
    wbc_env.reset()
    runner = Runner(wbc_env, cfg, log_dir=None, device="cpu")
    seen = []
    func = runner.alg.symmetry.data_augmentation_func
    runner.alg.symmetry.data_augmentation_func = lambda **kw: seen.append(kw["obs"] is not None) or func(**kw)
    before = [p.detach().clone() for p in runner.alg.actor.parameters()]
    runner.learn(1)
    assert func is augment and seen and all(seen[::2])
    assert any(not torch.equal(a, b) for a, b in zip(before, runner.alg.actor.parameters()))
