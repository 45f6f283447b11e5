"""Sim-to-sim on a terrain: both engines load the same ground from the same config, observe and
terminate alike, and keep the loops closed (< 1 mm) walking a committed policy up and down a slope
and stairs, on the heightfield and on boxes."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from warp_humanoid.envs.terrain import GEOMETRIES, FlatPatch, Ground, SlopePatch, StairsPatch, TerrainConfig

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "policies" / "wbc_varying" / "policy.onnx"
# world / instance 0 on a 10 deg slope up, 1 on 6 cm steps up (the observation test's two)
TERRAIN = TerrainConfig(patches=(SlopePatch(angle_deg=(10.0, 10.0)), StairsPatch(step_height=(0.06, 0.06))),
                        patch_length=8.0, patch_width=2.0, border=1.0, resolution=0.05)
# the walks: worlds 0-3 on the slope up, the steps up, the slope down, the steps down. 3 s at 2 km/h from
# standstill (the first step of schedules b and c) walks 1.3 m, off the platform (1 m; 1.4 m on the
# stairs) onto each (at 6 km/h this flat-ground policy falls on the slope up within 2 s)
WALK = dataclasses.replace(TERRAIN, patches=(*TERRAIN.patches, SlopePatch(angle_deg=(10.0, 10.0), up=False),
                                             StairsPatch(step_height=(0.06, 0.06), up=False)))
BOX_RISER_UP = 0.04
"""[m] Steps up of the boxes walk. This blind flat-ground policy trips on a 6 cm vertical riser (1.6 s in)
and stumbles up; its heel strikes (1.4 kN, 2.5 body weights) take the gap to 0.96 mm (C MuJoCo) before
it falls at 3.5 s, which measures the stumble, not the linkage. Up 4 cm risers it walks: 0.80 mm."""


def walk_terrain(geometry: str) -> TerrainConfig:
    """The walks' four patches built as ``geometry`` (on boxes the steps up are ``BOX_RISER_UP`` high)."""
    patches = list(WALK.patches)
    if geometry == "boxes":
        patches[1] = StairsPatch(step_height=(BOX_RISER_UP, BOX_RISER_UP))
    return dataclasses.replace(WALK, patches=tuple(patches), geometry=geometry)
DURATION = 3.0
SCHEDULE = ((0.0, 2.0 / 3.6),)
LOOP_LIMIT = 1e-3  # [m]


def _check_walk(r) -> None:
    """Every world alive and its loops closed, higher up the slope and stairs up, lower down the others.
    The largest gap is 0.78-0.81 mm on the slopes and down the steps, 0.86-0.88 mm up the heightfield's
    steps, 0.80 mm up 4 cm box risers (0.78 mm stepping in place on flat ground: the soft ``connect``
    equalities under load; C MuJoCo, 2-core CPU, 2026-12-25)."""
    assert r.alive.all()
    gap = r.physics.loop_residual.max(0)
    assert gap.max() < LOOP_LIMIT, gap
    climb = r.foot_pos[-1, :, :, 2].mean(-1) - r.foot_pos[0, :, :, 2].mean(-1)   # both feet, end - start
    assert climb[:2].min() > 0.05 and climb[2:].max() < -0.05, climb


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_c_mujoco_walks_up_and_down_slope_and_stairs_with_closed_loops(geometry):
    from warp_humanoid.deploy.sim2sim import rollout_mujoco

    _check_walk(rollout_mujoco(str(POLICY), DURATION, 4, SCHEDULE, task="wbc_varying", physics_rate=True,
                               terrain=walk_terrain(geometry), noise_hip=0.0, noise_yaw=0.0))


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_warp_walks_up_and_down_slope_and_stairs_with_closed_loops(geometry):
    from warp_humanoid.analysis.rollout import record_rollout
    from warp_humanoid.deploy.policy_io import policy_env

    env, act, _ = policy_env("wbc_varying", str(POLICY), 4, DURATION, "cpu",
                             overrides={"terrain": walk_terrain(geometry),
                                        "command_schedule": SCHEDULE, "alt_command_schedules": ()})
    try:
        r = record_rollout(env, act, DURATION, physics_rate=True)
        env.check_overflow()
    finally:
        env.close()
    _check_walk(r)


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


def test_c_mujoco_holds_the_command_to_the_speed_cap_of_the_patch_under_the_pelvis():
    """Instances spawned on a capped column run the schedule's speed held to their row's cap, as the
    Warp env's worlds do (``tests/envs/test_terrain_env.py``); the rollout records the held command."""
    from warp_humanoid.deploy.sim2sim import MujocoEpisode, rollout_mujoco

    capped = TerrainConfig(patches=(FlatPatch(), FlatPatch(max_speed=(1.0, 0.5))), num_rows=2, patch_length=2.0,
                           patch_width=2.0, border=1.0, resolution=0.1)
    r = rollout_mujoco(str(POLICY), 0.1, 4, ((0.0, 1.5),), task="wbc_varying", terrain=capped,
                       noise_hip=0.0, noise_yaw=0.0)
    np.testing.assert_allclose(r.vx_cmd, np.broadcast_to([1.5, 1.5, 1.0, 0.5], r.vx_cmd.shape))
    seen = []
    ep = MujocoEpisode(str(POLICY), terrain=capped)         # instance 0 of 1: row 0, column 0 (free)
    col = {name: start for name, start, _ in ep.meta["obs_layout"]}["vx_cmd"]
    real = ep.policy
    ep.policy = lambda obs: seen.append(float(obs[0, col])) or real(obs)
    ep.d.qpos[ep.index.pelvis_qadr] += 2.0                   # onto row 0 of the capped column: 1 m/s
    ep.step([1.5, 0.0, 0.0])
    assert seen == [pytest.approx(1.0)]


def test_a_terrain_task_is_evaluated_on_the_flat_plane_unless_a_terrain_is_named(monkeypatch):
    """Without a terrain, both engines evaluate ``wbc_terrain`` (whose own ground is the training
    grid, a heightfield) on the flat plane: its gait, course and robustness targets are flat-ground
    targets; a named terrain is used as given."""
    from warp_humanoid.deploy import sim2sim
    from warp_humanoid.deploy.policy_io import policy_env

    robust = ROOT / "policies" / "wbc_varying_robust" / "policy.onnx"
    grounds = []
    real = sim2sim.policy_model
    monkeypatch.setattr(sim2sim, "policy_model",
                        lambda meta, dt=None, terrain=None, integrator=None:
                        grounds.append(terrain) or real(meta, dt, terrain, integrator))
    for terrain in ((), (TERRAIN,)):
        sim2sim.rollout_mujoco(str(robust), 0.05, 1, task="wbc_terrain", noise_hip=0.0, noise_yaw=0.0,
                               **({"terrain": terrain[0]} if terrain else {}))
    assert sim2sim.task_ground("wbc_terrain").cfg is not None   # the task's own ground: its grid
    assert grounds == [None, TERRAIN]
    env, _, _ = policy_env("wbc_terrain", str(robust), 1, 0.05, "cpu")
    try:
        assert env.cfg.terrain is None and env.cfg.randomization is not None
    finally:
        env.close()


def test_play_runs_on_the_plane_unless_given_a_terrain(script, monkeypatch):
    """``play`` builds its Warp env on the flat plane (the evaluation's ground) and on
    ``--terrain NAME``'s preset when given."""
    from warp_humanoid.deploy import policy_io
    from warp_humanoid.envs.terrain import terrain_preset

    grounds = []
    real = policy_io.policy_env

    def recording(*a, **kw):
        env, act, runner = real(*a, **kw)
        grounds.append(env.cfg.terrain)
        return env, act, runner

    monkeypatch.setattr(policy_io, "policy_env", recording)
    robust = ROOT / "policies" / "wbc_varying_robust" / "policy.onnx"
    for extra in ((), ("--terrain", "slope_up_10deg")):
        assert script("play").main(["--task", "wbc_terrain", "--checkpoint", str(robust), "--num-envs", "1",
                                    "--duration", "0.05", "--schedule", "wbc_varying_b", "--device", "cpu",
                                    *extra]) == 0
    assert grounds == [None, terrain_preset("slope_up_10deg")]
