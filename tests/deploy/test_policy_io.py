"""What an evaluation runs on: a robust task's policy on the nominal model, as in C MuJoCo."""

from __future__ import annotations

import warp_humanoid  # noqa: F401  (registers the tasks)
from warp_humanoid.deploy.policy_io import nominal_overrides
from warp_humanoid.envs.randomization import NO_RANDOMIZATION, RandomizationConfig
from warp_humanoid.envs.registry import make_task_config


def test_a_robust_task_is_evaluated_on_its_nominal_model_with_its_own_observation():
    trained = make_task_config("wbc_varying_robust")
    evaluated = make_task_config("wbc_varying_robust", **nominal_overrides("wbc_varying_robust"))
    assert trained.randomization != RandomizationConfig.of(NO_RANDOMIZATION)
    assert evaluated.randomization == RandomizationConfig.of(NO_RANDOMIZATION)
    assert evaluated.observation == trained.observation == "sensor"
    assert nominal_overrides("sym6") == {} and nominal_overrides("wbc_omni") == {}
