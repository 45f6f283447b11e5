"""The robust tasks ask nothing of the policy that its sensor-only observation cannot tell it:
no world-position corridor, no yaw limit (the yaw-free "heading" geometry)."""

from __future__ import annotations

import torch

import warp_humanoid  # noqa: F401  (registers the tasks)
from warp_humanoid.envs.registry import make_task_config


def test_robust_tasks_keep_their_commands_and_drop_what_the_sensor_policy_cannot_observe():
    for name in ("wbc_varying_robust", "sym6_robust"):
        robust, nominal = make_task_config(name), make_task_config(name.removesuffix("_robust"))
        assert (robust.observation, robust.geometry, nominal.geometry) == ("sensor", "heading", "paper")
        assert robust.command_schedules == nominal.command_schedules
        assert robust.reward.w_vy_tracking == robust.reward.w_yaw_rate_tracking == 0.25  # toward the zero command


def test_a_robust_world_off_the_corridor_or_turned_around_keeps_walking():
    from warp_humanoid.envs.make import make_env

    env = make_env("sym6_robust", 3, "cpu")
    env.reset()
    qpos = env.sim.d.qpos.numpy()
    qpos[1, 1] = 1.5                        # 1.5 m off the paper's |y| <= 1 m corridor
    qpos[2, 3:7] = (0.0, 0.0, 0.0, 1.0)     # turned 180 deg about z: the paper's yaw limit is 45 deg
    env.sim.d.qpos.assign(qpos)
    _, _, dones, _ = env.step(torch.zeros(3, env.num_actions))
    assert dones.tolist() == [0, 0, 0]
    env.close()
