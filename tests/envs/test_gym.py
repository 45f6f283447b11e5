"""Gymnasium interface on the Warp CPU device: registration, check_env on the single env, the
vector env's spaces, same-step autoreset with final observations (forced termination and time
limit), partial resets, seeding (also of in-step auto-resets) and rgb_array rendering."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import warp as wp
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

from warp_humanoid.envs import task_names
from warp_humanoid.envs.gym_env import (WarpHumanoidEnv, WarpHumanoidVectorEnv, gym_id, make_warp_env,
                                   register_gymnasium_envs)

ROOT = Path(__file__).resolve().parents[2]
N = 3
EPISODE_S = 0.25  # 10 control steps: the time limit is reachable in a test


@pytest.fixture(scope="module")
def vec():
    envs = gymnasium.make_vec(gym_id("sym6"), num_envs=N, device="cpu", episode_length_s=EPISODE_S)
    yield envs
    envs.close()


def key_actions(envs) -> np.ndarray:
    """Normalised actions whose Eq. (7) targets hold the init keyframe (the robot stands)."""
    e = envs.unwrapped.warp_env
    key = e.sim.mjm.key("init").ctrl
    a = (2.0 * key - e.ctrl_upper - e.ctrl_lower) / (e.ctrl_upper - e.ctrl_lower)
    return np.tile(a.astype(np.float32), (envs.num_envs, 1))


def test_every_task_registered():
    register_gymnasium_envs()  # again: tasks registered after the first import (tests do that) get ids too
    for task in task_names():
        spec = gymnasium.spec(gym_id(task))
        assert spec.kwargs["task"] == task and spec.vector_entry_point is not None


@pytest.mark.filterwarnings("ignore:.*(infinity|too low|too high)")
def test_check_env_single():
    env = gymnasium.make(gym_id("sym6"), device="cpu")
    assert isinstance(env.unwrapped, WarpHumanoidEnv)
    # render modes are checked by test_render (it needs an OpenGL backend)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert obs.shape == (50,) and obs.dtype == np.float32 and info == {}
    env.close()


def test_vector_spaces(vec):
    u = vec.unwrapped
    assert isinstance(u, WarpHumanoidVectorEnv) and vec.num_envs == N
    assert u.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert u.single_observation_space.shape == (50,) and u.observation_space.shape == (N, 50)
    assert u.single_action_space.shape == (12,) and u.action_space.shape == (N, 12)
    assert u.single_action_space.dtype == np.float32 and u.observation_space.dtype == np.float32
    np.testing.assert_array_equal(u.single_action_space.low, -1.0)
    np.testing.assert_array_equal(u.single_action_space.high, 1.0)
    obs, info = vec.reset(seed=0)
    assert obs.dtype == np.float32 and obs in vec.observation_space and info == {}
    obs, rew, term, trunc, info = vec.step(vec.action_space.sample())
    assert obs.shape == (N, 50) and rew.shape == (N,) and term.dtype == bool and trunc.dtype == bool
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((N, 11), np.float32))
    with pytest.raises(ValueError, match="seed"):
        vec.reset(seed=-1)
    with pytest.raises(ValueError, match="one int"):
        vec.reset(seed=[1, 2, 3])


def test_wbc_spaces():
    envs = gymnasium.make_vec(gym_id("wbc6"), num_envs=1, device="cpu")
    assert envs.single_observation_space.shape == (56,) and envs.single_action_space.shape == (14,)
    envs.close()


def test_autoreset_on_termination(vec):
    u = vec.unwrapped
    lay = u.warp_env.policy_layout
    vec.reset(seed=0)
    for _ in range(3):
        vec.step(key_actions(vec))
    before, *_ = vec.step(key_actions(vec))
    wp.to_torch(u.warp_env.sim.d.qpos)[1, 1] = 1.5      # world 1: pelvis y beyond the 1 m limit
    obs, rew, term, trunc, info = vec.step(key_actions(vec))
    np.testing.assert_array_equal(term, [False, True, False])
    np.testing.assert_array_equal(trunc, False)
    np.testing.assert_array_equal(info["_final_obs"], [False, True, False])
    assert info["final_obs"][0] is None and info["final_obs"][2] is None
    final = info["final_obs"][1]
    assert final.shape == (50,) and final.dtype == np.float32
    assert final[lay["y"]][0] > 1.0                     # the old episode's last observation
    assert abs(obs[1, lay["y"]][0]) < 1e-6              # the new episode's first observation
    np.testing.assert_array_equal(obs[1, lay["prev_actions"]], 0.0)
    np.testing.assert_allclose(obs[1, lay["clock"]], [1.0, 0.0])
    assert not np.allclose(obs[0, lay["clock"]], [1.0, 0.0])  # the others go on
    assert info["final_info"]["lateral"][1] and not info["final_info"]["time_out"][1]
    np.testing.assert_array_equal(info["_final_info"], [False, True, False])


def test_truncation_on_time_limit(vec):
    lay = vec.unwrapped.warp_env.policy_layout
    vec.reset(seed=0)
    steps = int(round(EPISODE_S / vec.unwrapped.warp_env.control_dt))
    for _ in range(steps - 1):
        obs, rew, term, trunc, info = vec.step(key_actions(vec))
        assert not term.any() and not trunc.any() and "final_obs" not in info
    last = obs
    obs, rew, term, trunc, info = vec.step(key_actions(vec))
    np.testing.assert_array_equal(trunc, True)
    np.testing.assert_array_equal(term, False)
    assert info["_final_obs"].all() and info["final_info"]["time_out"].all()
    final = np.stack(info["final_obs"])
    t_final = steps * vec.unwrapped.warp_env.control_dt
    np.testing.assert_allclose(final[:, lay["clock"]][:, 1], np.sin(2 * np.pi * t_final / 0.5), atol=1e-5)
    assert np.abs(final - last).max() > 0  # one step further than the previous observation
    np.testing.assert_allclose(obs[:, lay["clock"]], [[1.0, 0.0]] * N)


def test_partial_reset(vec):
    lay = vec.unwrapped.warp_env.policy_layout
    vec.reset(seed=0)
    vec.step(key_actions(vec))
    obs, _ = vec.reset(options={"reset_mask": np.array([True, False, False])})
    np.testing.assert_allclose(obs[0, lay["clock"]], [1.0, 0.0])
    assert not np.allclose(obs[1, lay["clock"]], [1.0, 0.0])
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.ones(N + 1, dtype=bool)})


def test_seeding(vec):
    a, _ = vec.reset(seed=5)
    b, _ = vec.reset(seed=6)
    c, _ = vec.reset(seed=5)
    np.testing.assert_array_equal(a, c)
    assert np.abs(a - b).max() > 1e-4                    # hip and heading noise (0.02 rad) differ
    d, _ = vec.reset()                                   # unseeded: continues the RNG stream
    assert np.abs(d - c).max() > 1e-4
    # reset(seed=s) reproduces a new env built with EnvConfig.seed = s
    fresh = make_warp_env("sym6", N, "cpu", episode_length_s=EPISODE_S, seed=5)
    np.testing.assert_array_equal(fresh.get_observations()["policy"].numpy(), a)
    fresh.close()


def test_seed_reaches_in_step_autoresets(vec):
    """The auto-reset after the time limit draws from the new seed (re-captured graph)."""
    steps = int(round(EPISODE_S / vec.unwrapped.warp_env.control_dt))

    def first_obs_of_second_episode(seed):
        vec.reset(seed=seed)
        for _ in range(steps):
            obs, _, _, trunc, _ = vec.step(key_actions(vec))
        assert trunc.all()
        return obs

    x, y, z = (first_obs_of_second_episode(s) for s in (7, 8, 7))
    np.testing.assert_array_equal(x, z)
    assert np.abs(x - y).max() > 1e-4


def _render_script() -> str:
    return textwrap.dedent(f"""
        import sys, gymnasium, numpy as np
        sys.path.insert(0, {str(ROOT)!r})
        from gymnasium.utils.env_checker import check_env
        from warp_humanoid.envs.gym_env import gym_id
        env = gymnasium.make(gym_id("sym6"), device="cpu", render_mode="rgb_array", render_width=160, render_height=120)
        env.reset(seed=0)
        f = env.render()
        assert f.shape == (120, 160, 3) and f.dtype == np.uint8 and f.max() > 0, (f.shape, f.dtype)
        check_env(env.unwrapped)   # includes the render checks
        v = gymnasium.make_vec(gym_id("sym6"), num_envs=2, device="cpu", render_mode="rgb_array",
                               render_worlds="all", render_width=64, render_height=48)
        v.reset(seed=0)
        frames = v.render()
        assert len(frames) == 2 and frames[1].shape == (48, 64, 3)
        print("RENDER_OK")
    """)


def test_render():
    """rgb_array rendering through mujoco.Renderer (EGL, headless) in a subprocess, where
    MUJOCO_GL can still be chosen; skipped if no OpenGL backend works on this machine."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    r = subprocess.run([sys.executable, "-c", _render_script()], env=env, capture_output=True, text=True,
                       timeout=300, cwd=ROOT)
    if "RENDER_OK" not in r.stdout:
        if "OpenGL" in r.stderr or "GLContext" in r.stderr or "EGL" in r.stderr:
            pytest.skip(f"no OpenGL backend for MuJoCo (MUJOCO_GL={env['MUJOCO_GL']}): {r.stderr.strip()[-300:]}")
        pytest.fail(f"render subprocess failed:\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}")


def test_render_without_mode_returns_none(vec):
    with pytest.warns(UserWarning, match="render_mode"):
        assert vec.render() is None
