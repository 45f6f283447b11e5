"""The height scan (``envs/height_scan.py``): the Warp observation kernel's scan equals the sole
centres' heights above the ground measured with C MuJoCo's ``mj_ray`` against the ground geoms, and
the C MuJoCo observation builder gives the Warp env's whole policy row on the same state; the
mirror swaps the feet's points; ``wbc_terrain_scan`` is ``wbc_terrain`` plus the scan."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from warp_humanoid.envs.height_scan import NUM_SCAN, POINTS_PER_FOOT, height_scan, scan_offsets, scan_points
from warp_humanoid.envs.terrain import Ground, RoughPatch, SlopePatch, TerrainConfig

# worlds 0 and 2 on a 10 deg slope valley, 1 and 3 on +-3 cm rough ground; a 10 cm platform, so every
# scan point (up to 0.35 m ahead of a sole centre) sees ground of its own height
TERRAIN = TerrainConfig(patches=(SlopePatch(angle_deg=(10.0, 10.0)), RoughPatch(amplitude=(0.03, 0.03))),
                        patch_length=4.0, patch_width=2.0, border=0.5, platform=0.1, resolution=0.05)
N = 4
RAY_TOP = 2.0  # [m] start height of the downward rays, above every ground point and below no robot part that matters


@pytest.fixture(scope="module")
def scan_state():
    """A reset ``wbc_terrain_scan`` env on TERRAIN, headings drawn +-0.6 rad, no randomization: the
    policy row, qpos and the sole-sphere positions of the forward pass the observation read, the
    last two moved from each world's frame into the terrain's (C MuJoCo's)."""
    from warp_humanoid import make_env
    from warp_humanoid.robot.names import SIDES, sole_sphere_names

    env = make_env("wbc_terrain_scan", N, "cpu", terrain=TERRAIN, randomization=None, init_noise_hip=0.05,
                   init_noise_yaw=0.6)
    try:
        obs = env.reset()["policy"].numpy().copy()
        qpos = env.sim.d.qpos.numpy().copy()
        xpos = env.sim.d.geom_xpos.numpy().copy()
        offset = env.terrain.offset.numpy()
        qpos[:, :2] += offset[:, :2]
        xpos += offset[:, None, :]
        m = env.sim.mjm
        soles = np.array([[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in sole_sphere_names(s)]
                          for s in SIDES])
        yield {"obs": obs, "qpos": qpos, "soles": xpos[:, soles].mean(axis=2), "layout": env.policy_layout,
               "cfg": env.cfg, "control_dt": env.control_dt}
    finally:
        env.close()


def _heading(qpos_w: np.ndarray) -> float:
    from warp_humanoid.deploy.sim2sim import heading_tilt, rotation_from_quat_wxyz

    return float(heading_tilt(rotation_from_quat_wxyz(qpos_w[3:7]))[2])


def _mj_ray_ground(m: mujoco.MjModel, d: mujoco.MjData, x: float, y: float) -> float:
    """World height [m] of the ground under (x, y): a ray cast straight down that sees only the ground geoms."""
    from warp_humanoid.envs.terrain_model import ground_geom_ids

    geomgroup = np.array([0, 0, 0, 0, 0, 1], dtype=np.uint8)
    gid = np.zeros(1, dtype=np.int32)
    dist = mujoco.mj_ray(m, d, np.array([x, y, RAY_TOP]), np.array([0.0, 0.0, -1.0]), geomgroup, 1, -1, gid)
    assert dist >= 0 and gid[0] in ground_geom_ids(m), (x, y, dist)
    return RAY_TOP - dist


def test_warp_height_scan_is_the_sole_height_above_the_mj_ray_ground(scan_state):
    from warp_humanoid.envs.terrain_model import ground_geom_ids, task_model

    m = task_model("wbc", TERRAIN)
    m.geom_group[:] = 0
    m.geom_group[ground_geom_ids(m)] = 5
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    scan = scan_state["obs"][:, scan_state["layout"]["height_scan"]]
    assert scan.shape == (N, NUM_SCAN)
    for w in range(N):
        psi = _heading(scan_state["qpos"][w])
        pts = scan_points(scan_state["soles"][w], psi)
        ray = np.array([scan_state["soles"][w][k // POINTS_PER_FOOT, 2] - _mj_ray_ground(m, d, *p)
                        for k, p in enumerate(pts)])
        np.testing.assert_allclose(scan[w], ray, atol=2e-5, err_msg=f"world {w}")
        np.testing.assert_allclose(scan[w], height_scan(scan_state["soles"][w], psi, Ground(TERRAIN).height),
                                   atol=2e-5)
        assert np.ptp(scan[w][:POINTS_PER_FOOT]) > 0.01, scan[w]   # the points see different ground


def test_c_mujoco_observation_with_height_scan_matches_warp(scan_state):
    from warp_humanoid.deploy import sim2sim as s2
    from warp_humanoid.deploy.export import deployment_metadata
    from warp_humanoid.envs.terrain_model import task_model

    cfg = scan_state["cfg"]
    meta = deployment_metadata("wbc_terrain_scan", cfg.variant, scan_state["control_dt"], cfg.reward.period,
                               cfg.clock, observation=cfg.observation)
    assert np.allclose(meta["height_scan_offsets"], scan_offsets())
    m = task_model("wbc", TERRAIN)
    ix = s2.ModelIndex.from_model(m, meta)
    ground = Ground(TERRAIN)
    d = mujoco.MjData(m)
    vx = scan_state["obs"][:, scan_state["layout"]["vx_cmd"]][:, 0]
    for w in range(N):
        d.qpos[:] = scan_state["qpos"][w]
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        got = s2.observation_from_mujoco(m, d, np.zeros(meta["num_actions"]), 0.0, float(vx[w]), meta, ix,
                                         ground=ground, origin=ground.spawn(w, N))
        np.testing.assert_allclose(got, scan_state["obs"][w], atol=2e-5, err_msg=f"world {w}")
    with pytest.raises(ValueError, match="height_scan_offsets"):
        s2.check_metadata({**meta, "height_scan_offsets": (scan_offsets() + 0.01).tolist()})


def test_the_mirror_swaps_the_feet_points():
    from warp_humanoid.envs.observation_layout import observation_layout
    from warp_humanoid.robot.names import motor_names

    off = scan_offsets()
    lay = observation_layout(motor_names("wbc"), True, "sensor_scan")
    perm, sign = lay.mirror("policy", {n: 1.0 for n in motor_names("wbc")})
    b = lay.block("height_scan")
    for k in range(NUM_SCAN):
        src = perm[b.start + k] - b.start      # column k of the mirrored row reads column src
        assert sign[b.start + k] == 1.0
        np.testing.assert_array_equal(off[src] * [1.0, -1.0], off[k])   # the y-reflected point, on the other foot
        assert (src < POINTS_PER_FOOT) != (k < POINTS_PER_FOOT)


def test_wbc_terrain_scan_is_wbc_terrain_with_the_scan():
    import dataclasses

    from warp_humanoid.envs.registry import make_task_config

    blind, seeing = make_task_config("wbc_terrain"), make_task_config("wbc_terrain_scan")
    assert (blind.observation, seeing.observation) == ("sensor", "sensor_scan")
    assert seeing.randomization.obs_noise == {**blind.randomization.obs_noise, "height_scan": 0.02}
    strip = lambda c: dataclasses.replace(c, observation="sensor", randomization=None)
    assert strip(blind) == strip(seeing)
    with pytest.raises(ValueError, match="sensor-only"):
        from warp_humanoid.envs.observation_layout import with_height_scan
        with_height_scan("paper")
