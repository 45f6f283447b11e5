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


def test_a_solver_iteration_cap_of_two_binds_on_randomized_worlds_and_keeps_the_loops_closed():
    """``EnvConfig.solver_iterations=2`` on the robust task walking its committed policy (16 randomized
    worlds, 1 s): some world needs more than 2 Newton iterations without the cap (the last physics step
    of each control step, ``solver_niter``), none runs more with it, and every world keeps walking
    with its loops closed to < 1 mm at every physics step."""
    from pathlib import Path

    import pytest

    from warp_humanoid.deploy.policy_io import load_policy
    from warp_humanoid.envs.make import make_env

    ckpt = Path(__file__).resolve().parents[2] / "policies" / "wbc_varying_robust" / "checkpoint.pt"
    most = {}
    for cap in (None, 2):
        env = make_env("wbc_varying_robust", 16, "cpu", seed=3, solver_iterations=cap)
        try:
            assert env.sim.m.opt.iterations == (20 if cap is None else 2)
            act, _ = load_policy(ckpt, env, "wbc_varying_robust")
            env.set_substep_recording(True)
            obs, iters, gap = env.reset(), [], 0.0
            for _ in range(40):
                with torch.inference_mode():
                    obs, _, done, _ = env.step(act(obs["policy"]))
                assert not done.any()
                iters.append(env.sim.d.solver_niter.numpy().max())
                gap = max(gap, float(env.substep_recorder.loop_residual.numpy().max()))
            most[cap] = max(iters)
            assert gap < 1e-3
        finally:
            env.close()
    assert most[None] > 2 and most[2] == 2
    with pytest.raises(ValueError, match=r"^EnvConfig.solver_iterations must be None or an int in 1..100, got 0$"):
        make_task_config("wbc_varying_robust", solver_iterations=0)
