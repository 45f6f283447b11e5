"""Sim-to-sim on a terrain: both engines load the same heightfield from the same config, observe and
terminate alike, and keep the loops closed (< 1 mm) walking a committed policy onto a slope and stairs."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from warp_humanoid.envs.terrain import Ground, SlopePatch, StairsPatch, TerrainConfig

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "policies" / "wbc_varying" / "policy.onnx"
# world / instance 0 on a 10 deg slope up, 1 on 6 cm steps up; 3 s at 2 km/h from standstill (the first
# step of schedules b and c) walks 1.3 m, off the 1 m platform onto both (at 6 km/h this flat-ground
# policy falls on the slope within 2 s)
TERRAIN = TerrainConfig(patches=(SlopePatch(angle_deg=(10.0, 10.0)), StairsPatch(step_height=(0.06, 0.06))),
                        patch_length=8.0, patch_width=2.0, border=1.0, resolution=0.05)
DURATION = 3.0
SCHEDULE = ((0.0, 2.0 / 3.6),)
LOOP_LIMIT = 1e-3  # [m]


def test_c_mujoco_walks_onto_slope_and_stairs_with_closed_loops():
    from warp_humanoid.deploy.sim2sim import rollout_mujoco

    r = rollout_mujoco(str(POLICY), DURATION, 2, SCHEDULE, task="wbc_varying", physics_rate=True,
                       terrain=TERRAIN, noise_hip=0.0, noise_yaw=0.0)
    assert r.alive.all()
    assert r.physics.loop_residual.max() < LOOP_LIMIT, r.physics.loop_residual.max(0)
    climb = r.foot_pos[-1, :, :, 2].mean(-1) - r.foot_pos[0, :, :, 2].mean(-1)
    assert climb.min() > 0.05, climb   # both feet higher up the slope / stairs (measured: 0.09, 0.19 m)


def test_warp_walks_onto_slope_and_stairs_with_closed_loops():
    from warp_humanoid.analysis.rollout import record_rollout
    from warp_humanoid.deploy.policy_io import policy_env

    env, act, _ = policy_env("wbc_varying", str(POLICY), 2, DURATION, "cpu",
                             overrides={"terrain": TERRAIN, "command_schedule": SCHEDULE, "alt_command_schedules": ()})
    try:
        r = record_rollout(env, act, DURATION, physics_rate=True)
        env.check_overflow()
    finally:
        env.close()
    assert r.alive.all()
    assert r.physics.loop_residual.max() < LOOP_LIMIT, r.physics.loop_residual.max(0)


def test_c_mujoco_observation_and_termination_on_terrain_match_warp():
    """The same spawned state (no reset noise) observed by both engines; in C MuJoCo, in the slope's
    valley (ground 0.62 m below z = 0), a pelvis 0.45 m below its standing height above the ground
    is no fall (1.07 m below the world-z standing height), 0.55 m below is one."""
    from warp_humanoid import make_env
    from warp_humanoid.deploy.sim2sim import (MujocoEpisode, ModelIndex, observation_from_mujoco, read_policy_metadata,
                                              reset_to_init)
    from warp_humanoid.envs.terrain_model import task_model

    env = make_env("wbc6", 2, "cpu", terrain=TERRAIN, init_noise_hip=0.0, init_noise_yaw=0.0)
    try:
        obs_w = env.reset()["policy"].numpy()
        q_w = env.sim.d.qpos.numpy()
        q_w[:, :2] += env.terrain.offset.numpy()[:, :2]   # each Warp world's frame -> the terrain's (C MuJoCo's)
    finally:
        env.close()
    meta = read_policy_metadata(ROOT / "policies" / "wbc6" / "policy.onnx")
    m = task_model("wbc", TERRAIN)
    ix = ModelIndex.from_model(m, meta)
    ground = Ground(TERRAIN)
    for w in range(2):
        d = mujoco.MjData(m)
        reset_to_init(m, d, np.random.default_rng(0), origin=ground.spawn(w, 2))
        np.testing.assert_allclose(d.qpos, q_w[w], atol=1e-6)
        obs_c = observation_from_mujoco(m, d, np.zeros(14), 0.0, float(obs_w[w, env.policy_layout["vx_cmd"]][0]),
                                        meta, ix, ground=ground, origin=ground.spawn(w, 2))
        np.testing.assert_allclose(obs_c, obs_w[w], atol=1e-5)

    ep = MujocoEpisode(ROOT / "policies" / "wbc6" / "policy.onnx", noise_hip=0.0, noise_yaw=0.0, terrain=TERRAIN)
    assert ep.termination() is None
    a = ep.index.pelvis_qadr
    ep.d.qpos[a + 2] = ep.origin[2] + ep.index.init_z - 0.45     # 0.45 m low: no fall
    assert ep.termination() is None
    ep.d.qpos[a + 2] = ep.origin[2] + ep.index.init_z - 0.55
    assert ep.origin[2] < -0.6 and ep.termination() == "fall"
