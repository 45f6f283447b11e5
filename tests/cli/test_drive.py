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
