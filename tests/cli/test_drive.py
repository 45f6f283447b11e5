"""The keyboard driver: keys -> command changes, read from a pseudo-terminal fed with key codes."""

from __future__ import annotations

import os
import pty
import time

import numpy as np
import pytest

from warp_humanoid.cli.drive import KeyboardCommand, TerminalKeys, parse_keys
from warp_humanoid.envs.commands import CommandConfig


def test_keys_change_the_command_and_stay_in_range():
    k = KeyboardCommand.for_config(CommandConfig())
    for key in ("up", "up", "w", "left", "q", "q"):
        assert k.press(key)
    np.testing.assert_allclose(k.command, [0.3, 0.2, 0.1])
    for _ in range(10):
        k.press("e")
    assert k.command[1] == pytest.approx(-0.5)       # clamped to v_y's range
    assert not k.press("x")
    k.press(" ")
    np.testing.assert_array_equal(k.command, 0.0)


def test_key_codes_through_a_pty():
    master, slave = pty.openpty()
    try:
        with TerminalKeys(slave) as term:
            os.write(master, b"\x1b[A\x1b[Aw\x1b[Dd\x1b[Cq")
            deadline, keys = time.time() + 2.0, []
            while len(keys) < 7 and time.time() < deadline:
                keys += term.read()
                time.sleep(0.01)
        assert keys == ["up", "up", "w", "left", "d", "right", "q"]
        k = KeyboardCommand.for_config(CommandConfig())
        for key in keys:
            k.press(key)
        np.testing.assert_allclose(k.command, [0.3, 0.1, -0.1])
        assert TerminalKeys(slave).read() == []         # non-blocking when nothing was typed
    finally:
        os.close(master)
        os.close(slave)


def test_parse_keys_splits_escapes_and_characters():
    assert parse_keys("a\x1b[Bs ") == ["a", "down", "s", " "]


def test_heading_mode_holds_the_current_heading_and_left_right_turn_the_target():
    import math

    from warp_humanoid.cli.drive import HEADING_KEY, HEADING_STEP

    cfg = CommandConfig()
    k = KeyboardCommand.for_config(cfg)
    k.press("w")
    k.press("a")                                        # a yaw rate, until heading mode
    np.testing.assert_allclose(k.target(0.0), [0.1, 0.0, 0.1])
    assert k.press(HEADING_KEY, psi=3.0)
    assert k.heading == pytest.approx(3.0)
    np.testing.assert_allclose(k.target(3.0), [0.1, 0.0, 0.0])    # on target: no turn
    for _ in range(2):
        k.press("left", psi=3.0)                        # +30 deg: wraps past +pi
    assert k.heading == pytest.approx(3.0 + 2 * HEADING_STEP - 2 * math.pi)
    assert k.command[2] == pytest.approx(0.1)           # the yaw-rate key state is untouched
    want = np.clip(cfg.heading_gain * (np.remainder(k.heading - 2.0 + math.pi, 2 * math.pi) - math.pi), -1.0, 1.0)
    np.testing.assert_allclose(k.target(2.0), [0.1, 0.0, want])
    assert k.target(0.5)[2] == pytest.approx(1.0)       # wrap(-2.76 - 0.5) = +3.02 rad: clamped to the range
    k.press(HEADING_KEY)
    assert k.heading is None
    np.testing.assert_allclose(k.target(1.0), [0.1, 0.0, 0.1])
    k.press(HEADING_KEY, psi=0.5)
    k.press(" ")                                        # stand leaves heading mode too
    assert k.heading is None
    np.testing.assert_array_equal(k.target(0.0), 0.0)
