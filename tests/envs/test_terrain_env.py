"""The Warp environment on a terrain (Warp CPU device), against NumPy and C MuJoCo references;
and the flat tasks' observations against a snapshot of the branch point."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
import warp as wp

from warp_humanoid.envs.terrain import (FlatPatch, Ground, RoughPatch, SlopePatch, StairsPatch, TerrainConfig,
                                        curriculum_levels, generate_heights, terrain_height)

DATA = Path(__file__).resolve().parents[1] / "data"

# one world per column: a 10 deg ridge (down), 6 cm stairs up, +-3 cm rough ground
TERRAIN = TerrainConfig(patches=(SlopePatch(angle_deg=(10.0, 10.0), up=False), StairsPatch(step_height=(0.06, 0.06)),
                                 RoughPatch(amplitude=(0.03, 0.03))),
                        patch_length=4.0, patch_width=2.0, border=1.0, resolution=0.05)
SETTLE_STEPS = 16  # control steps (0.4 s) of zero actions


@pytest.fixture(scope="session")
def terrain_env():
    from warp_humanoid import make_env

    env = make_env("wbc6", 3, "cpu", terrain=TERRAIN)
    yield env
    env.close()


@pytest.fixture(scope="session")
def settled(terrain_env):
    """The terrain env after SETTLE_STEPS zero-action steps at the physics rate: (loop residual
    (steps, N), contacts per world (steps, N), the last observations)."""
    env = terrain_env
    env.set_substep_recording(True)
    env.reset()
    res, ncon = [], []
    for _ in range(SETTLE_STEPS):
        obs, _, done, _ = env.step(torch.zeros(env.num_envs, env.num_actions))
        assert not done.any()
        res.append(env.substep_recorder.loop_residual.numpy().copy())
        n = int(env.sim.d.nacon.numpy()[0])
        ncon.append(np.bincount(env.sim.d.contact.worldid.numpy()[:n], minlength=env.num_envs))
    env.check_overflow()
    return np.array(res), np.array(ncon), obs


def test_warp_ground_height_is_the_numpy_height_query(terrain_env):
    """The Warp query under a point of world w's frame is the NumPy height at that point + w's offset."""
    from warp_humanoid.envs.terrain_kernels import ground_height_kernel

    terrain_env.reset()
    offset = terrain_env.terrain.offset.numpy()
    h = generate_heights(TERRAIN)
    xy = np.random.default_rng(1).uniform([-8.5, -2.5], [8.5, 2.5], size=(400, 2))
    xy = np.concatenate([xy, [[-20.0, 0.0], [0.0, 5.0]]])   # outside: the edge's height (0)
    world = np.arange(len(xy)) % 3
    sim_xy = (xy - offset[world, :2]).astype(np.float32)
    out = wp.zeros(len(xy), dtype=float, device="cpu")
    wp.launch(ground_height_kernel, len(xy), inputs=[terrain_env.terrain.grid,
                                                     wp.array(world.astype(np.int32), dtype=wp.int32, device="cpu"),
                                                     wp.array(sim_xy, dtype=float, device="cpu")],
              outputs=[out], device="cpu")
    ref = terrain_height(TERRAIN, h, xy[:, 0].astype(np.float32), xy[:, 1].astype(np.float32))
    np.testing.assert_allclose(out.numpy(), ref, atol=2e-5)
    assert out.numpy()[-2:].tolist() == [0.0, 0.0]


def test_reset_spawns_each_world_at_its_origin_with_its_patch_moved_there(terrain_env):
    """A world's frame has its patch centre at the origin: the pelvis spawns at x = y = 0, the
    offset is the patch centre, and every ground geom sits at its ``make_data`` position minus it."""
    from warp_humanoid.envs.terrain_model import ground_geom_ids

    env = terrain_env
    obs = env.reset()
    q = env.sim.d.qpos.numpy()
    key_z = float(env.sim.mjm.key("init").qpos[2])
    ground = Ground(TERRAIN)
    offset = env.terrain.offset.numpy()
    ids = ground_geom_ids(env.sim.mjm)
    xpos = env.sim.d.geom_xpos.numpy()[:, ids]
    for w in range(3):
        spawn = ground.spawn(w, 3)
        np.testing.assert_allclose(q[w, :2], 0.0, atol=1e-6)
        np.testing.assert_allclose(offset[w], [*TERRAIN.patch_centre(0, w), 0.0], atol=1e-6)
        np.testing.assert_allclose(xpos[w], env.sim.mjm.geom_pos[ids] - offset[w], atol=1e-5)
        assert q[w, 2] == pytest.approx(key_z + spawn[2], abs=1e-6)
    assert [round(ground.spawn(w, 3)[2], 6) for w in range(3)] == [round(np.tan(np.radians(10.0)) * 1.5, 6), -0.3, 0.0]
    lay = env.policy_layout
    np.testing.assert_allclose(obs["policy"][:, lay["dz"]].numpy(), 0.0, atol=1e-6)  # dz above the local ground
    np.testing.assert_allclose(obs["policy"][:, lay["y"]].numpy(), 0.0, atol=1e-6)   # y from the spawn point


def test_worlds_far_apart_on_the_grid_step_alike():
    """Three identical worlds on flat patches at x = -30, 0 and 30 m start at their own origins and
    stay within 3 um of each other over 8 control steps of the same random actions. Only the
    heightfield collision still sees the 30 m (in the heightfield's frame); simulated at their
    patches, the worlds drifted 1.2e-5 m apart (float32, Warp CPU device)."""
    from warp_humanoid import make_env

    cfg = TerrainConfig(patches=(FlatPatch(),) * 3, patch_length=30.0, patch_width=2.0, border=1.0, resolution=0.5)
    env = make_env("sym6", 3, "cpu", terrain=cfg, init_noise_hip=0.0, init_noise_yaw=0.0)
    try:
        env.reset()
        assert env.terrain.offset.numpy()[:, 0].tolist() == [-30.0, 0.0, 30.0]
        g = torch.Generator().manual_seed(0)
        for _ in range(8):
            a = 0.5 * torch.randn(1, env.num_actions, generator=g).expand(3, -1)
            env.step(a.contiguous())
        q = env.sim.d.qpos.numpy()
        assert np.abs(q[:, :2]).max() > 1e-3          # they moved
        assert np.abs(q[[0, 2]] - q[1]).max() < 3e-6
    finally:
        env.close()


def test_termination_uses_height_above_the_local_ground(terrain_env):
    """On the ridge (ground 0.26 m above z = 0) a pelvis 0.55 m below its standing height above the
    ground is a fall, though only 0.29 m below the world-z standing height; in the stairs valley
    (ground -0.3 m) a pelvis 0.45 m below the world-z standing height stands 0.15 m below its own."""
    env = terrain_env
    env.reset()
    key_z = float(env.sim.mjm.key("init").qpos[2])
    q = env.sim.d.qpos.numpy()
    ridge = float(np.tan(np.radians(10.0)) * 1.5)
    q[0, 2] = ridge + key_z - 0.55
    q[1, 2] = -0.3 + key_z - 0.15
    env.sim.d.qpos.assign(q)
    env.observe_state()
    fall = env.termination_causes["fall"].numpy()
    assert fall.tolist() == [1, 0, 0]
    env.reset()


def test_settling_on_slope_stairs_and_rough_keeps_the_loops_closed(settled):
    res, ncon, obs = settled
    assert res.max() < 1e-3, res.max(0)                  # loop-closure residual < 1 mm in every world
    assert ncon.max() <= 32 and ncon.min() >= 4          # 8 sole spheres, up to 4 contacts each on a heightfield


def box_terrain_env(broadphase: str = "nxn"):
    """:data:`TERRAIN` as boxes (``geometry="boxes"``; the rough patch its own heightfield)."""
    import dataclasses

    from warp_humanoid import make_env

    return make_env("wbc6", 3, "cpu", terrain=dataclasses.replace(TERRAIN, geometry="boxes"), broadphase=broadphase)


@pytest.fixture(scope="module")
def box_env():
    env = box_terrain_env()
    yield env
    env.close()


def test_the_box_geometry_settles_where_the_heightfield_does(box_env, terrain_env, settled):
    """Each world spawns on its flat platform, so both geometries hold the robot at the same height
    after settling, and the box worlds keep their loops closed."""
    env = box_env
    assert env.sim.mjm.nhfield == 1 and env.sim.mjm.ngeom > terrain_env.sim.mjm.ngeom + 10
    env.set_substep_recording(True)
    env.reset()
    for _ in range(SETTLE_STEPS):
        env.step(torch.zeros(env.num_envs, env.num_actions))
        assert env.substep_recorder.loop_residual.numpy().max() < 1e-3
    env.check_overflow()
    np.testing.assert_allclose(env.sim.d.qpos.numpy()[:, 2], terrain_env.sim.d.qpos.numpy()[:, 2], atol=2e-3)


def test_sweep_and_prune_finds_the_contacts_all_pairs_does(box_env):
    """``broadphase="sap_tile"`` on the box terrain steps as mujoco_warp's default all-pairs broad
    phase does: the same contacts every control step and the same state up to float32 rounding
    (the pairs reach the solver in another order), under the same non-zero actions."""
    import mujoco_warp as mjw

    from warp_humanoid.envs.broadphase import BROADPHASES

    assert {n: int(mjw.BroadphaseType[n.upper()]) for n in BROADPHASES} == BROADPHASES
    sap = box_terrain_env("sap_tile")
    try:
        assert int(sap.sim.m.opt.broadphase) == BROADPHASES["sap_tile"]
        assert int(box_env.sim.m.opt.broadphase) == BROADPHASES["nxn"]
        box_env.set_substep_recording(False)
        actions = 0.3 * torch.sin(torch.arange(box_env.num_actions, dtype=torch.float32) + 1.0).repeat(3, 1)
        for env in (box_env, sap):
            env.reset()
        for name in ("qpos", "qvel"):                    # the same start, whatever each env drew before
            wp.copy(getattr(sap.sim.d, name), getattr(box_env.sim.d, name))
        for _ in range(8):
            for env in (box_env, sap):
                env.step(actions)
            assert (sap.sim.d.nacon.numpy() == box_env.sim.d.nacon.numpy()).all()
        sap.check_overflow()
        np.testing.assert_allclose(sap.sim.d.qpos.numpy(), box_env.sim.d.qpos.numpy(), atol=1e-4)
    finally:
        sap.close()


def test_an_unknown_broadphase_is_refused_in_one_line():
    from warp_humanoid.envs.config import EnvConfig

    with pytest.raises(ValueError, match=r"^EnvConfig.broadphase 'sap' is not a broad phase; allowed: nxn, "):
        EnvConfig(broadphase="sap")


def test_c_mujoco_settles_where_warp_does(terrain_env, settled):
    """Same model, same spawn, same PD targets: the C MuJoCo pelvis height after settling matches Warp's."""
    from warp_humanoid.deploy.sim2sim import reset_to_init
    from warp_humanoid.envs.terrain_model import task_model
    from warp_humanoid.robot.mjcf import connect_gaps

    m = task_model("wbc", TERRAIN)
    ground = Ground(TERRAIN)
    q_warp = terrain_env.sim.d.qpos.numpy()
    mid = m.actuator_ctrlrange.mean(axis=1)
    for w in range(3):
        d = mujoco.MjData(m)
        reset_to_init(m, d, np.random.default_rng(0), origin=ground.spawn(w, 3))
        d.ctrl[:] = mid           # zero actions: the middle of each motor's range (Eq. 7)
        gaps = []
        for _ in range(SETTLE_STEPS * 25):
            mujoco.mj_step(m, d)
            gaps.append(np.abs(np.linalg.norm(connect_gaps(m, d), axis=1)).max())
        assert max(gaps) < 1e-3
        assert d.qpos[2] == pytest.approx(q_warp[w, 2], abs=3e-3)


def _curriculum_step(levels, dist, cmd, fell, num_rows: int, draws: int = 0, seed: int = 0):
    """One launch of the curriculum kernel on worlds spawned at x = 10 m whose pelvis moved ``dist``
    [m] along x (every world masked and judged): (new levels, the rows they drew)."""
    from warp_humanoid.envs.terrain_kernels import curriculum_kernel

    n, dev = len(levels), "cpu"
    qpos = np.zeros((n, 7), np.float32)
    qpos[:, 0] = 10.0 + np.asarray(dist, np.float32)
    origin = np.zeros((n, 3), np.float32)
    origin[:, 0] = 10.0
    lv = wp.array(np.asarray(levels, np.int32), dtype=wp.int32, device=dev)
    drawn = wp.zeros(n, dtype=wp.int32, device=dev)
    wp.launch(curriculum_kernel, n, inputs=[wp.array(np.ones(n, bool), dtype=wp.bool, device=dev), 1,
                                            wp.array(qpos, dtype=float, device=dev), 0,
                                            wp.array(np.ones(n, np.int32), dtype=wp.int32, device=dev),
                                            wp.array((~np.asarray(fell, bool)).astype(np.int32), dtype=wp.int32,
                                                     device=dev),
                                            wp.array(np.asarray(cmd, np.float32), dtype=float, device=dev), 8.0,
                                            num_rows, seed, wp.array([draws], dtype=wp.int32, device=dev)],
              outputs=[wp.array(origin, dtype=wp.vec3, device=dev), lv, drawn], device=dev)
    return lv.numpy(), drawn.numpy()


def test_curriculum_kernel_matches_the_numpy_rule_and_draws_uniform_rows():
    """The kernel against ``curriculum_levels`` given the rows it drew: world 2 solved the top row and
    takes its draw, world 6 (top row, no promotion) stays. 20 000 worlds promoted past the top row
    land on each of the 10 rows 10 +- 1 % of the time; the next draw is another row for ~90 % of them."""
    levels = np.array([0, 5, 9, 3, 3, 0, 9], np.int32)
    dist = np.array([5.0, 5.0, 5.0, 1.0, 3.0, 0.0, 3.0])
    cmd = np.array([8.0, 8.0, 8.0, 8.0, 4.0, 0.0, 4.0])
    fell = np.array([0, 1, 0, 0, 0, 1, 0], bool)
    new, drawn = _curriculum_step(levels, dist, cmd, fell, 10)
    assert new.tolist() == curriculum_levels(levels, dist, cmd, fell, 10, 8.0, drawn).tolist()
    assert new.tolist() == [1, 4, drawn[2], 2, 3, 0, 9] and drawn[2] != 9   # (seed 0 draws row 5 for world 2)
    n = 20_000
    top = (np.full(n, 9), np.full(n, 5.0), np.full(n, 8.0), np.zeros(n, bool), 10)
    first, drawn0 = _curriculum_step(*top)
    second, _ = _curriculum_step(*top, draws=1)
    assert (first == drawn0).all()
    np.testing.assert_allclose(np.bincount(first, minlength=10) / n, 0.1, atol=0.01)
    assert 0.88 < (first != second).mean() < 0.92


def test_curriculum_moves_levels_at_reset_and_logs_them():
    from warp_humanoid import make_env

    cfg = TerrainConfig(patches=(FlatPatch(),), num_rows=3, patch_length=2.0, patch_width=2.0, border=1.0,
                        resolution=0.1, curriculum=True, max_init_level=1)
    env = make_env("sym6", 2, "cpu", terrain=cfg, episode_length_s=0.05)   # 2 control steps per episode
    try:
        env.reset()
        assert env.terrain.level.numpy().tolist() == [0, 1]
        y_row1 = cfg.patch_centre(1, 0)[1]
        assert env.terrain.offset.numpy()[1, 1] == pytest.approx(y_row1, abs=1e-6)
        q = env.sim.d.qpos.numpy()
        q[0, 0] += 1.5     # world 0 "walked" 1.5 m > half the patch: one row harder at its time-out
        env.sim.d.qpos.assign(q)
        zero = torch.zeros(2, env.num_actions)
        env.step(zero)
        _, _, done, extras = env.step(zero)
        assert done.tolist() == [1, 1] and extras["time_outs"].tolist() == [True, True]
        # world 0: 1.5 m -> row 1; world 1 stood (0 m of 2 x 25 ms x 1.67 m/s commanded: short) -> row 0
        assert env.terrain.level.numpy().tolist() == [1, 0]
        assert env.terrain.offset.numpy()[0, 1] == pytest.approx(y_row1, abs=1e-6)
        log = extras["log"]
        assert float(log["Curriculum/terrain_level"]) == pytest.approx(0.5)
        assert (float(log["Curriculum/terrain_level_max"]), float(log["Curriculum/terrain_top_fraction"])) == (1.0, 0.0)
        # both on the top row: world 0 solves it again and goes to the row it drew, world 1 stands (one row down)
        env.resume_curriculum(np.array([2, 2]))
        q = env.sim.d.qpos.numpy()
        q[0, 0] += 1.5
        env.sim.d.qpos.assign(q)
        env.step(zero)
        _, _, done, extras = env.step(zero)
        drawn = int(env.terrain.drawn.numpy()[0])
        assert done.tolist() == [1, 1] and env.terrain.level.numpy().tolist() == [drawn, 1]
        assert float(extras["log"]["Curriculum/terrain_top_fraction"]) == (0.5 if drawn == 2 else 0.0)
        assert float(extras["log"]["Curriculum/terrain_level_max"]) == max(drawn, 1)
    finally:
        env.close()


def test_warp_speed_cap_is_the_numpy_cap_under_a_point():
    """``speed_cap_at`` of world w's frame is ``terrain.speed_cap`` at that point + w's offset, off the grid too."""
    from warp_humanoid.envs.terrain import speed_cap
    from warp_humanoid.envs.terrain_kernels import speed_cap_kernel, terrain_grid

    cfg = TerrainConfig(patches=(FlatPatch(max_speed=(2.0, 1.0)), FlatPatch(), FlatPatch(max_speed=(0.5, 0.5))),
                        num_rows=3, patch_length=2.0, patch_width=1.0, border=1.0, platform=0.5, resolution=0.1)
    offset = np.array([cfg.patch_centre(0, 0), cfg.patch_centre(2, 2)])
    with wp.ScopedDevice("cpu"):
        grid = terrain_grid(cfg, 2)
        grid.offset = wp.array(np.c_[offset, np.zeros(2)].astype(np.float32), dtype=wp.vec3)
        rng = np.random.default_rng(5)
        xy = rng.uniform([-5.0, -3.0], [5.0, 3.0], size=(600, 2))     # the grid is 8 m x 5 m, centred
        world = np.arange(len(xy)) % 2
        out = wp.zeros(len(xy), dtype=float)
        wp.launch(speed_cap_kernel, len(xy), inputs=[grid, wp.array(world.astype(np.int32), dtype=wp.int32),
                                                     wp.array((xy - offset[world]).astype(np.float32), dtype=float)],
                  outputs=[out])
    ref = speed_cap(cfg, xy[:, 0], xy[:, 1])
    assert np.isinf(ref).any() and (ref == 1.5).any() and (ref == 0.5).any()
    np.testing.assert_allclose(out.numpy(), ref, rtol=1e-6)
    flat = terrain_grid(None, 1)
    assert flat.on == 0 and np.isinf(flat.speed_cap.numpy()).all()


def test_the_command_is_held_to_the_speed_cap_of_the_patch_under_the_pelvis():
    """Worlds on a capped column get the schedule's 6 km/h held to their row's cap, in the observation,
    the reward's command and the curriculum's commanded distance; a world that walks onto another
    patch gets that patch's cap (NumPy reference: ``Ground.command`` at the terrain-frame pelvis)."""
    from warp_humanoid import make_env

    cfg = TerrainConfig(patches=(FlatPatch(), FlatPatch(max_speed=(1.0, 0.5))), num_rows=2, patch_length=2.0,
                        patch_width=2.0, border=1.0, resolution=0.1, curriculum=True, max_init_level=1)
    env = make_env("sym6", 4, "cpu", terrain=cfg)       # columns 0, 0, 1, 1; rows 0, 1, 0, 1
    ground, v = Ground(cfg), float(env.cfg.command_schedule[0][1])

    def reference():
        q, offset = env.sim.d.qpos.numpy(), env.terrain.offset.numpy()
        return [ground.command(q[w, 0] + offset[w, 0], q[w, 1] + offset[w, 1], [v])[0] for w in range(4)]

    try:
        obs = env.reset()
        col = env.policy_layout["vx_cmd"]
        np.testing.assert_allclose(obs["policy"][:, col].numpy().ravel(), [v, v, 1.0, 0.5], rtol=1e-6)
        assert float(env.step(torch.zeros(4, env.num_actions))[3]["log"]["Curriculum/command_capped_fraction"]) == 0.5
        q = env.sim.d.qpos.numpy()
        q[0, 0] += 2.0        # world 0 onto (row 0, column 1): cap 1 m/s
        q[3, 0] -= 2.0        # world 3 onto (row 1, column 0): no cap
        env.sim.d.qpos.assign(q)
        obs, _, _, extras = env.step(torch.zeros(4, env.num_actions))
        np.testing.assert_allclose(obs["policy"][:, col].numpy().ravel(), [1.0, v, 1.0, v], rtol=1e-6)
        assert float(extras["log"]["Curriculum/command_capped_fraction"]) == 0.5
        np.testing.assert_allclose(obs["policy"][:, col].numpy().ravel(), reference(), rtol=1e-6)
        np.testing.assert_allclose(env.command[:, 0].numpy(), reference(), rtol=1e-6)
        # the commanded distance adds each step's held command: [v, v, 1, 0.5], then [1, v, 1, v]
        held = np.array([v + 1.0, 2 * v, 2.0, 0.5 + v])
        np.testing.assert_allclose(env.terrain.commanded.numpy(), held * env.control_dt, rtol=1e-5)
    finally:
        env.close()


def test_resume_curriculum_respawns_every_world_on_its_level_and_refuses_levels_that_do_not_fit():
    from warp_humanoid import make_env

    cfg = TerrainConfig(patches=(FlatPatch(),), num_rows=3, patch_length=2.0, patch_width=2.0, border=1.0,
                        resolution=0.1, curriculum=True, max_init_level=0)
    env = make_env("sym6", 2, "cpu", terrain=cfg)
    try:
        env.reset()
        assert env.curriculum_state().tolist() == [0, 0]
        env.resume_curriculum(np.array([2, 1]))
        assert env.curriculum_state().tolist() == [2, 1]
        np.testing.assert_allclose(env.terrain.offset.numpy()[:, 1], cfg.patch_centre([2, 1], 0)[:, 1], atol=1e-6)
        env.reset()                                   # a later full reset starts there too
        assert env.curriculum_state().tolist() == [2, 1]
        for bad, match in ((np.array([0, 3]), "outside the grid's rows 0..2"), (np.array([0, 1, 2]), "2 ints"),
                           (np.array([0.0, 1.0]), "2 ints")):
            with pytest.raises(ValueError, match=match):
                env.resume_curriculum(bad)
    finally:
        env.close()
    flat = make_env("sym6", 1, "cpu")
    try:
        assert flat.curriculum_state() is None
        with pytest.raises(ValueError, match="has no curriculum"):
            flat.resume_curriculum(np.array([0]))
    finally:
        flat.close()


def _flat_snapshot() -> dict[str, np.ndarray]:
    """Observations (policy, critic) and rewards of 6 steps of seeded random actions after a
    reset, 2 worlds of sym6 and of wbc_varying_robust, one row per world. ``tests/data/
    flat_obs_5b0f173.npz`` holds what this recorded at the terrain branch point (commit 5b0f173)."""
    from warp_humanoid import make_env

    out = {}
    for task, n in (("sym6", 2), ("wbc_varying_robust", 2)):
        env = make_env(task, n, "cpu")
        obs = env.reset()
        g = torch.Generator().manual_seed(0)
        rows = [obs["policy"].numpy().copy(), obs["critic"].numpy().copy()]
        for _ in range(6):
            obs, rew, _, _ = env.step(0.3 * torch.randn(n, env.num_actions, generator=g))
            rows += [obs["policy"].numpy().copy(), obs["critic"].numpy().copy(), rew.numpy().copy()[:, None]]
        out[task] = np.concatenate([r.reshape(n, -1) for r in rows], axis=1)
        env.close()
    return out


def test_flat_tasks_step_as_at_the_branch_point():
    """The flat code path (no terrain) against the branch point's snapshot; bit-identical on the
    machine that wrote it, 1e-5 allowed for another CPU's floating point."""
    ref = np.load(DATA / "flat_obs_5b0f173.npz")
    now = _flat_snapshot()
    for task in ("sym6", "wbc_varying_robust"):
        np.testing.assert_allclose(now[task], ref[task], rtol=0, atol=1e-5, err_msg=task)
