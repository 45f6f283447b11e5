"""``wbc_deploy`` is ``wbc_omni`` composed with the robust, motor-limit and implicit-damping
capabilities, and its sensor-only policy observes the 3-axis command the generator draws."""

from __future__ import annotations

import numpy as np
import torch

import tasks
from warp_humanoid.envs.commands import CommandConfig
from warp_humanoid.envs.observation_layout import OBSERVATIONS, SENSOR_ONLY, observation_layout
from warp_humanoid.envs.randomization import RandomizationConfig
from warp_humanoid.envs.registry import make_task_config, task_recipe, task_spec
from warp_humanoid.robot.names import motor_names


def test_wbc_deploy_is_the_composition_of_its_capabilities():
    deploy, omni = make_task_config("wbc_deploy"), make_task_config("wbc_omni")
    assert (deploy.variant, deploy.observation, deploy.geometry) == ("wbc", "sensor_omni", "heading")
    assert deploy.commands == CommandConfig() == omni.commands          # the full ranges, with standing
    assert deploy.commands.standing_fraction > 0
    assert deploy.randomization == RandomizationConfig()
    assert deploy.command_schedule == omni.command_schedule             # the course: evaluations' default
    for key, w in {**tasks.scenarios.STEERING_REWARD, **tasks.scenarios.LIMITS_REWARD}.items():
        assert getattr(deploy.reward, key) == w
    assert deploy.reward.tracking == omni.reward.tracking == "absmod"
    assert deploy.timestep is None                                      # the model's 1 ms


def test_wbc_deploy_integrates_the_damping_implicitly_where_its_recipe_is_coarser_than_1_ms():
    assert set(task_spec("wbc_deploy").presets) == set(task_spec("wbc_omni").presets)
    for preset in task_spec("wbc_deploy").presets:
        ours, omni = task_recipe("wbc_deploy", preset).env, task_recipe("wbc_omni", preset).env
        assert ours.timestep == omni.timestep
        coarse = ours.timestep is not None and ours.timestep > 0.001
        assert ours.fields.get("integrator") == ("implicitfast" if coarse else omni.fields.get("integrator"))
    fast, omni_fast = task_recipe("wbc_deploy", "fast"), task_recipe("wbc_omni", "fast")
    assert fast.env.timestep == 0.0025 and fast.env.fields["integrator"] == "implicitfast"
    assert "integrator" not in omni_fast.env.fields
    assert (fast.agent, fast.env.reward) == (omni_fast.agent, omni_fast.env.reward)


def test_the_robust_capability_keeps_the_command_entry_of_the_observation():
    assert set(SENSOR_ONLY) == set(OBSERVATIONS)
    for obs, sensor in SENSOR_ONLY.items():
        assert {"vx_cmd", "command"} & set(OBSERVATIONS[obs]) == {"vx_cmd", "command"} & set(OBSERVATIONS[sensor])
        assert not {"y", "dz", "euler", "lin_vel", "lin_vel_heading"} & set(OBSERVATIONS[sensor])
    assert make_task_config("wbc_varying_robust").observation == "sensor"
    layout = observation_layout(motor_names("wbc"), True, "sensor_omni")
    assert [b.name for b in layout.policy] == ["gravity", "ang_vel", "motor_q", "motor_qd", "prev_actions", "clock",
                                               "command"]
    assert "true_lin_vel" in layout.critic_slices() and "randomization" in layout.critic_slices()


def test_the_deploy_env_observes_the_drawn_command_without_noise():
    from warp_humanoid.envs.make import make_env

    env = make_env("wbc_deploy", 2, "cpu")
    obs = env.reset()
    cols = env.policy_layout["command"]
    for _ in range(2):
        obs, _, _, _ = env.step(torch.zeros(2, env.num_actions))
        np.testing.assert_allclose(obs["policy"][:, cols].cpu().numpy(), env.command.cpu().numpy(), atol=1e-6)
    assert env.sim.timestep == 0.001 and env.cfg.decimation == 25
    env.close()
