"""The Gymnasium command interface of the steering tasks on the Warp CPU device:
``reset(options={"command": ...})``, ``set_command()`` and ``info["command"]`` (one shared
``wbc_omni`` single env), bad commands, and a paper task's refusal."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from warp_humanoid.envs.gym_env import gym_id


@pytest.fixture(scope="module")
def env():
    e = gymnasium.make(gym_id("wbc_omni"), device="cpu")
    yield e
    e.close()


def stand_action(env) -> np.ndarray:
    """Normalised action whose Eq. (7) targets hold the init keyframe."""
    w = env.unwrapped.warp_env
    key = w.sim.mjm.key("init").ctrl
    return ((2.0 * key - w.ctrl_upper - w.ctrl_lower) / (w.ctrl_upper - w.ctrl_lower)).astype(np.float32)


def command_of(env, obs: np.ndarray) -> np.ndarray:
    return obs[env.unwrapped.warp_env.policy_layout["command"]]


def test_reset_with_a_command_observes_and_reports_it(env):
    cmd = np.array([0.6, -0.2, 0.4], np.float32)
    obs, info = env.reset(seed=3, options={"command": tuple(cmd.tolist())})
    assert obs.shape == env.observation_space.shape
    np.testing.assert_array_equal(command_of(env, obs), cmd)
    assert info["command"].shape == (3,) and info["command"].dtype == np.float32
    np.testing.assert_array_equal(info["command"], cmd)
    for _ in range(3):                                        # held: the generator draws no new one
        obs, _, term, trunc, info = env.step(stand_action(env))
        assert not (term or trunc)
        np.testing.assert_array_equal(command_of(env, obs), cmd)
        np.testing.assert_array_equal(info["command"], cmd)


def test_set_command_changes_the_next_step(env):
    env.reset(seed=3, options={"command": (0.6, -0.2, 0.4)})
    env.step(stand_action(env))
    new = np.array([1.0, 0.1, -0.5], np.float32)
    env.unwrapped.set_command(new)
    obs, _, _, _, info = env.step(stand_action(env))
    np.testing.assert_array_equal(command_of(env, obs), new)
    np.testing.assert_array_equal(info["command"], new)


def test_reset_without_a_command_draws_one_in_the_ranges_and_reports_it(env):
    ranges = env.unwrapped.warp_env.cfg.commands
    lo = np.array([ranges.vx_range[0], ranges.vy_range[0], ranges.yaw_rate_range[0]])
    hi = np.array([ranges.vx_range[1], ranges.vy_range[1], ranges.yaw_rate_range[1]])
    seen = []
    for seed in range(4):
        obs, info = env.reset(seed=seed)
        np.testing.assert_array_equal(info["command"], command_of(env, obs))
        assert np.all(info["command"] >= lo - 1e-6) and np.all(info["command"] <= hi + 1e-6)
        seen.append(info["command"])
    assert len({tuple(c) for c in seen}) > 1                 # drawn per seed, not a constant
    # reset(seed=s) keys the command stream as a new env built with seed=s does
    from warp_humanoid.envs.gym_env import make_warp_env

    fresh = make_warp_env("wbc_omni", 1, "cpu", seed=2)
    try:
        np.testing.assert_array_equal(fresh.command.numpy()[0], seen[2])
    finally:
        fresh.close()


def test_a_command_outside_the_ranges_is_held_as_given(env):
    """The ranges bound the generator's draws only: a set command is neither refused nor
    clamped (a driver may ask for more than the training covered)."""
    cmd = np.array([3.5, -0.8, 1.5], np.float32)
    obs, info = env.reset(options={"command": cmd})
    np.testing.assert_array_equal(command_of(env, obs), cmd)
    np.testing.assert_array_equal(info["command"], cmd)


@pytest.mark.parametrize("bad,match", [
    ((0.5, 0.0), r"\(3,\)"),
    ((0.5, 0.0, 0.0, 0.0), r"\(3,\)"),
    ((float("nan"), 0.0, 0.0), "finite"),
    ((0.0, float("inf"), 0.0), "finite"),
])
def test_bad_commands_are_refused_with_one_line(env, bad, match):
    env.reset(seed=0)
    for call in (lambda: env.unwrapped.set_command(bad), lambda: env.reset(options={"command": bad})):
        with pytest.raises(ValueError, match=match) as e:
            call()
        msg = str(e.value)
        assert "\n" not in msg and "command" in msg


def test_the_single_env_refuses_a_batched_command(env):
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        env.unwrapped.set_command(np.zeros((1, 3)))


def test_a_paper_task_refuses_set_command():
    paper = gymnasium.make(gym_id("sym6"), device="cpu")
    try:
        obs, info = paper.reset(seed=0)
        assert "command" not in info                          # no generator: nothing to report
        for call in (lambda: paper.unwrapped.set_command((0.5, 0.0, 0.0)),
                     lambda: paper.reset(options={"command": (0.5, 0.0, 0.0)})):
            with pytest.raises(ValueError, match="command generator") as e:
                call()
            assert "\n" not in str(e.value)
        _, _, _, _, info = paper.step(np.zeros(paper.action_space.shape, np.float32))
        assert info["command"][1:].tolist() == [0.0, 0.0]     # a step reports its schedule's command
    finally:
        paper.close()


def test_reset_seed_rekeys_the_randomization_streams():
    """A robust task's ``reset(seed=s)`` draws the model parameters of a new env built with seed s,
    and another seed draws others."""
    import gymnasium

    def draws(env, seed):
        env.reset(seed=seed)
        return env.unwrapped.warp_env.randomizer.privileged.numpy().copy()

    env = gymnasium.make("WarpHumanoid/sym6_robust-v0", device="cpu")
    fresh = gymnasium.make("WarpHumanoid/sym6_robust-v0", device="cpu", seed=2)
    try:
        np.testing.assert_array_equal(draws(env, 2), draws(fresh, 2))
        assert not np.array_equal(draws(env, 3), draws(fresh, 2))
    finally:
        env.close()
        fresh.close()


def numpy_heading_law(target, psi, gain, limit):
    """clamp(gain * wrap(target - psi), +-limit), wrap to [-pi, pi) by a remainder."""
    return float(np.clip(gain * (np.remainder(target - psi + np.pi, 2.0 * np.pi) - np.pi), -limit, limit))


def heading_of(env) -> float:
    from warp_humanoid.deploy.sim2sim import heading_tilt, rotation_from_quat_wxyz

    w = env.unwrapped.warp_env
    a = w._p.pelvis_qadr
    return float(heading_tilt(rotation_from_quat_wxyz(w.sim.d.qpos.numpy()[0, a + 3:a + 7].astype(np.float64)))[2])


def test_a_target_heading_sets_the_yaw_rate_by_the_heading_law_every_step(env):
    """set_command((v_x, v_y), heading=...) and reset(options={"command", "heading"}): the yaw-rate
    command is clamp(gain * wrap(target - psi), +-max|yaw rate|) of the state observed, each step."""
    cfg = env.unwrapped.warp_env.cfg.commands
    law = lambda target: numpy_heading_law(target, heading_of(env), cfg.heading_gain, cfg.max_yaw_rate)
    obs, info = env.reset(seed=1, options={"command": (0.4, -0.1), "heading": 0.6})
    np.testing.assert_allclose(info["command"], [0.4, -0.1, law(0.6)], atol=1e-6)
    np.testing.assert_allclose(command_of(env, obs), info["command"])
    env.unwrapped.set_command((0.2, 0.0), heading=-3.0)        # beyond -pi/2: the clamp
    for _ in range(3):
        obs, _, term, trunc, info = env.step(stand_action(env))
        assert not (term or trunc)
        np.testing.assert_allclose(info["command"], [0.2, 0.0, law(-3.0)], atol=1e-6)
    assert info["command"][2] == pytest.approx(-cfg.max_yaw_rate)   # 0.5 * wrap(-3 - psi) ~ -1.5: clamped
    env.unwrapped.set_command((0.1, 0.0, 0.3))                 # a plain command ends heading mode
    _, _, _, _, info = env.step(stand_action(env))
    np.testing.assert_array_equal(info["command"], np.array([0.1, 0.0, 0.3], np.float32))


@pytest.mark.parametrize("command,heading,match", [
    ((0.5, 0.0, 0.0), 1.0, r"\(v_x, v_y\)"),
    ((0.5, 0.0), float("nan"), "heading"),
    ((0.5, 0.0), (1.0, 2.0), "heading"),
])
def test_bad_heading_commands_are_refused_with_one_line(env, command, heading, match):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match) as e:
        env.unwrapped.set_command(command, heading=heading)
    assert "\n" not in str(e.value)


def test_a_heading_without_a_command_is_refused(env):
    with pytest.raises(ValueError, match="options\\['heading'\\] needs"):
        env.reset(options={"heading": 1.0})
