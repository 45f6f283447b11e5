"""The paper's training scenarios (Sect. 5), one task each, registered by name.

A task fixes only the model variant, the velocity command schedule, the velocity tracking
function, the clock observation and reward overrides; everything else is the shared
:class:`warp_humanoid.envs.config.EnvConfig`, and its agent is trained with the shared recipes of
``warp_humanoid.rl.presets`` (``--preset paper|fast|fast24``). 0 km/h means stepping in place, negative means
walking backwards. Episodes last 20 s; the time-varying schedules of Sect. 5.5 / Fig. 21 use
segments of a few seconds:

* ``wbc_varying_a``: 6 / 8 / 10 km/h, segments start at 0, 7, 14 s
* ``wbc_varying_b``: 0 / 2 / 4 / 6 km/h, every 5 s
* ``wbc_varying_c``: 0 / 2 / 4 / 2 / 0 km/h, every 4 s
* ``wbc_varying_d``: 0 / -2 / -4 / -2 / 0 km/h, every 4 s
* ``wbc_varying`` (beyond the paper): one policy; each episode draws one of the schedules a-d
* ``wbc_omni``, ``legs_omni`` (beyond the paper, Sect. 6): steerable; each world draws (v_x, v_y,
  yaw rate) commands on the device and resamples them during the episode (``envs/commands.py``)
* ``wbc_varying_robust``, ``sym6_robust`` (beyond the paper, Sect. 6): the nominal task plus domain
  randomization, noise, latency and pushes, with a policy observing only IMU and encoders
* ``wbc_deploy`` (beyond the paper, Sect. 6): ``wbc_omni`` composed with the robust, motor-limit
  and 1 ms capabilities (``scenarios.Capability``): the policy to deploy

A task beyond the paper is a row plus capabilities (``STEERING``, ``ROBUST``, ``LIMITS``,
``MODEL_STEP``), each one definition of the fields, reward weights and recipe changes it adds.
"""

from __future__ import annotations

from .scenarios import (DEPLOY_SCENARIOS, LIMITS, LIMITS_SCENARIOS, MODEL_STEP, ROBUST, ROBUST_SCENARIOS, SCENARIOS,
                        STEERING, STEERING_SCENARIOS, TERMINATION_REWARD, Capability, Scenario, compose, register_all)

__all__ = ["SCENARIOS", "STEERING_SCENARIOS", "ROBUST_SCENARIOS", "LIMITS_SCENARIOS", "DEPLOY_SCENARIOS",
           "TERMINATION_REWARD", "Capability", "Scenario", "STEERING", "ROBUST", "LIMITS", "MODEL_STEP", "compose",
           "register_all"]

# ``import tasks`` before ``import warp_humanoid``: the registration that importing warp_humanoid runs
# found this package still loading and left it here (idempotent otherwise)
register_all()
from warp_humanoid.envs.gym_registration import register_gymnasium_envs  # noqa: E402

register_gymnasium_envs()
