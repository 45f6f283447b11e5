"""Shared, session-scoped environments on the Warp CPU device.

The first mujoco_warp compile costs ~25 s (then Warp's kernel cache serves it) and every
control step of N worlds costs a few hundred ms on CPU, so the env tests share one env per
variant. Tests that need a known state call ``env.reset()`` first.
"""

from __future__ import annotations

import pytest
import warp as wp

wp.config.log_level = wp.LOG_WARNING


@pytest.fixture(scope="session")
def legs_env():
    from warp_humanoid import make_env

    env = make_env("sym6", 4, "cpu")
    yield env
    env.close()


@pytest.fixture(scope="session")
def wbc_env():
    from warp_humanoid import make_env

    env = make_env("wbc6", 2, "cpu")
    yield env
    env.close()
