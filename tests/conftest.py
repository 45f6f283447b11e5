"""Shared, session-scoped environments on the Warp CPU device.

The first mujoco_warp compile costs ~25 s (then Warp's kernel cache serves it) and every
control step of N worlds costs a few hundred ms on CPU, so the env tests share one env per
variant. Tests that need a known state call ``env.reset()`` first.
"""

from __future__ import annotations

import importlib

import pytest
import warp as wp

from script_module import refused_stderr

wp.config.log_level = wp.LOG_WARNING



def _import_script(name: str):
    """The tool module ``warp_humanoid.cli.<name>`` (what ``scripts/<name>.py`` runs)."""
    return importlib.import_module(f"warp_humanoid.cli.{name}")


@pytest.fixture(scope="session")
def script():
    """``script(name)``: the tool module behind ``scripts/<name>.py``, so a test calls its functions
    or its ``main(argv)`` in this process: the command line's code path without a new
    interpreter's 7-8 s of imports. tests/cli/test_train_tools.py still starts train.py,
    evaluate.py, compare.py and play.py as commands."""
    return _import_script


@pytest.fixture
def script_error(script, capsys):
    """``script_error(name, *argv)``: the tool's main, in this process, on arguments
    it must refuse: it exits with status 2 (warp_humanoid.cli.errors: a user error, or argparse's
    usage error); returns what it wrote to stderr."""

    def refuse(name: str, *argv) -> str:
        return refused_stderr(script(name).main, capsys, *argv)

    return refuse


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
