"""The one check of field names: every caller refuses an unknown field with the same one-line message."""

from __future__ import annotations

import pytest

from warp_humanoid.envs.config import EnvOverrides
from warp_humanoid.envs.fields import refuse_unknown_fields
from warp_humanoid.envs.randomization import RandomizationConfig
from warp_humanoid.envs.registry import make_task_config


def test_one_unknown_name_is_named_with_the_sorted_known_fields():
    refuse_unknown_fields(("b", "a"), ["a"], "thing")  # known: nothing raised
    with pytest.raises(ValueError, match=r"^--x c=1: 'c' is not a thing field; known: a, b$"):
        refuse_unknown_fields(("b", "a"), ["c"], "thing", prefix="--x c=1: ")
    with pytest.raises(ValueError, match=r"^'d', 'e' are not env fields; known: a$"):
        refuse_unknown_fields(["a"], ["e", "a", "d"], "env")


def test_every_caller_uses_the_same_message():
    with pytest.raises(ValueError, match=r"^'clok' is not an EnvConfig field; known: .*\bclock\b"):
        make_task_config("sym6", clok=False)
    with pytest.raises(ValueError, match=r"^'w_foo' is not a reward field; known: apex_gain, "):
        EnvOverrides(reward={"w_foo": 1.0})
    with pytest.raises(ValueError, match=r"^'frction', 'x' are not randomization fields; known: allow_long_latency, "):
        RandomizationConfig.of({"frction": (1.0, 1.0), "x": 0})
