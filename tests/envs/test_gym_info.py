"""What a Gymnasium user sees: ``gymnasium.make`` as quiet as the tools (a fresh interpreter: Warp
prints its lines once per process), the step info (reward terms, command, gait phase) and the
spec's episode limit."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import warp_humanoid  # noqa: F401  (registers the ids)
from warp_humanoid.envs.gym_registration import gym_id

ROOT = Path(__file__).resolve().parents[2]


def test_gym_make_prints_nothing_of_warp(tmp_path):
    code = ("import gymnasium, warp_humanoid\n"
            "env = gymnasium.make('WarpHumanoid/sym6-v0', device='cpu')\n"
            "env.reset(seed=0)\n"
            "env.step(env.action_space.sample())\n"
            "print('stepped')\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "stepped\n" and r.stderr == "", (r.stdout, r.stderr)


def test_the_spec_holds_the_tasks_episode_limit():
    assert gymnasium.spec(gym_id("sym6")).max_episode_steps == 800  # 20 s / 25 ms
    assert gymnasium.spec(gym_id("wbc_omni")).max_episode_steps == 800


@pytest.fixture(scope="module")
def env():
    e = gymnasium.make(gym_id("sym6"), device="cpu")
    yield e
    e.close()


def test_the_env_truncates_where_the_spec_says(env):
    assert env.unwrapped.warp_env.max_episode_length == env.spec.max_episode_steps


def test_every_step_reports_reward_terms_command_and_gait_phase(env):
    _, info = env.reset(seed=0)
    w = env.unwrapped.warp_env
    for k in range(1, 4):
        obs, reward, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
        assert not (term or trunc)
        assert set(info) >= {"command", "gait_phase", "reward_terms"}
        assert info["command"].shape == (3,) and info["command"][1:].tolist() == [0.0, 0.0]
        assert sum(info["reward_terms"].values()) == pytest.approx(reward, abs=1e-5)
        assert "velocity_tracking" in info["reward_terms"]
        assert info["gait_phase"] == pytest.approx((k * w.control_dt / w.cfg.reward.period) % 1.0, abs=1e-5)
        lay = w.policy_layout["clock"]  # the clock observation: cos, sin of 2 pi x phase
        angle = np.arctan2(obs[lay][1], obs[lay][0]) / (2 * np.pi) % 1.0
        assert angle == pytest.approx(info["gait_phase"], abs=1e-4)


def test_make_vec_passes_the_episode_limit_and_reports_arrays():
    envs = gymnasium.make_vec(gym_id("sym6"), num_envs=2, device="cpu", max_episode_steps=40)
    try:
        assert envs.unwrapped.warp_env.max_episode_length == 40
        envs.reset(seed=0)
        _, reward, _, _, info = envs.step(np.zeros(envs.action_space.shape, np.float32))
        assert info["command"].shape == (2, 3) and info["gait_phase"].shape == (2,)
        np.testing.assert_allclose(sum(info["reward_terms"].values()), reward, atol=1e-5)
    finally:
        envs.close()
