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


def test_a_dotted_name_sets_one_field_of_a_nested_configuration_from_the_command_line_to_the_env():
    """``--env commands.vx_range=0,2`` parses against CommandConfig's field types, changes that field
    only, survives a JSON round trip of the run config, and a later whole ``commands`` wins."""
    import json

    from warp_humanoid.cli.overrides import parse_overrides
    from warp_humanoid.envs.commands import CommandConfig
    from warp_humanoid.envs.config import EnvConfig

    fields = parse_overrides(EnvConfig, ["commands.vx_range=0,2", "commands.fast_fraction=0.3",
                                         "commands.fast_vx=1.5", "integrator=implicitfast"], "--env", "env")
    assert fields["commands.vx_range"] == (0.0, 2.0) and fields["commands.fast_fraction"] == 0.3
    task = make_task_config("wbc_omni")
    for o in (EnvOverrides(fields=fields), EnvOverrides(**json.loads(json.dumps(EnvOverrides(fields=fields).to_dict())))):
        cfg = o.apply(task)
        assert cfg.commands == CommandConfig(vx_range=(0.0, 2.0), fast_fraction=0.3, fast_vx=1.5)
        assert cfg.integrator == "implicitfast" and cfg.reward == task.reward
    assert make_task_config("wbc_omni", **{"commands.vx_range": (0.0, 2.0)}).commands.vx_range == (0.0, 2.0)
    whole = EnvOverrides(fields={"commands": CommandConfig(standing_fraction=0.5)})
    assert EnvOverrides(fields=fields).merged(whole).apply(task).commands == CommandConfig(standing_fraction=0.5)
    with pytest.raises(ValueError, match=r"^--env commands.fst=1: 'fst' is not an env.commands field; known: "):
        parse_overrides(EnvConfig, ["commands.fst=1"], "--env", "env")
    with pytest.raises(ValueError, match=r"^--env integrator.x=1: 'integrator' is a str, not a group of fields$"):
        parse_overrides(EnvConfig, ["integrator.x=1"], "--env", "env")
    with pytest.raises(ValueError, match=r"^env.commands is None here, so commands.vx_range cannot be set"):
        EnvOverrides(fields={"commands.vx_range": (0.0, 1.0)}).apply(make_task_config("sym6"))
    with pytest.raises(ValueError, match=r"^'comands' is not an env field"):
        EnvOverrides(fields={"comands.vx_range": (0.0, 1.0)})
    with pytest.raises(ValueError, match=r"fast_vx 2.2 must lie in vx_range"):
        EnvOverrides(fields={"commands.vx_range": (0.0, 2.0), "commands.fast_fraction": 0.3}).apply(task)
