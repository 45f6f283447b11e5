"""Terrain generator, height query and the heightfield model (NumPy and C MuJoCo; no Warp)."""

from __future__ import annotations

import dataclasses
import hashlib
import math

import mujoco
import numpy as np
import pytest

from warp_humanoid.envs.terrain import (TERRAINS, TEST_TERRAINS, FlatPatch, Ground, RoughPatch, SlopePatch,
                                        StairsPatch, TerrainConfig, capped_command, curriculum_levels,
                                        generate_heights, ground_base, has_speed_caps, initial_levels, speed_cap,
                                        speed_caps, terrain_height, terrain_preset, world_columns)
from warp_humanoid.envs.terrain_model import friction_geom_ids, ground_geom_ids, task_model, terrain_xml
from warp_humanoid.robot.mjcf import asset_path, load_model, model_xml

# sha256 of robot.mjcf.model_xml(variant) at the terrain branch point (commit 5b0f173): the flat
# tasks' model must stay byte-identical.
FLAT_XML_SHA256 = {"legs": "6629ef91d8a83717acd9d6ed85bbb0bd0c9030384ee0101f7f64a2c5415b9883",
                   "wbc": "60233dee604a4074c2a6b751062bea5f5b0d03d0982c63d231cad23a186fb602"}

SMALL = TerrainConfig(patches=(FlatPatch(), SlopePatch(angle_deg=(0.0, 10.0)), StairsPatch(step_height=(0.02, 0.06)),
                               RoughPatch(amplitude=(0.01, 0.03))),
                      num_rows=3, patch_length=4.0, patch_width=2.0, border=1.0, run_out=1.0, resolution=0.05)


@pytest.mark.parametrize("variant", ["legs", "wbc"])
def test_flat_model_is_byte_identical_to_the_branch_point(variant):
    xml = model_xml(variant)
    assert hashlib.sha256(xml.encode()).hexdigest() == FLAT_XML_SHA256[variant]
    assert asset_path(variant).read_text() == xml
    m = task_model(variant, None)
    assert m.nhfield == 0 and m.nq == load_model(variant).nq


def test_generation_is_deterministic_and_seeded():
    a, b = generate_heights(SMALL), generate_heights(SMALL)
    assert a.shape == SMALL.shape == (int(round(8 / 0.05)) + 1, int(round(20 / 0.05)) + 1)
    assert np.array_equal(a, b)
    c = generate_heights(TerrainConfig(**{**SMALL.to_dict(), "seed": 1}))
    rough_cols = slice(int(round((2 + 12) / 0.05)) + 1, int(round((2 + 16) / 0.05)))
    assert not np.array_equal(a[:, rough_cols], c[:, rough_cols])
    assert np.array_equal(a[:, :rough_cols.start - 1], c[:, :rough_cols.start - 1])


def test_patch_profiles_match_their_formulas():
    """Independent reference: the height formula of each patch type at the patch centres and edges."""
    h = generate_heights(SMALL)
    q = lambda x, y: float(terrain_height(SMALL, h, x, y))
    for row in range(3):
        level_angle = math.radians(5.0 * row)
        cx, cy = SMALL.patch_centre(row, 1)
        run = 2.0 - 0.5
        assert q(cx, cy) == pytest.approx(-math.tan(level_angle) * run, abs=1e-9)        # valley floor
        assert q(cx + 1.0, cy) == pytest.approx(-math.tan(level_angle) * 1.0, abs=1e-9)  # 1 m from the edge
        assert q(cx + 2.0, cy) == pytest.approx(0.0, abs=1e-9)                             # the edge
        sx, sy = SMALL.patch_centre(row, 2)
        step = 0.02 + 0.02 * row
        assert q(sx, sy) == pytest.approx(-5 * step, abs=1e-9)        # floor(1.5 / 0.3) = 5 steps down
        assert q(sx + 2.0 - 0.32, sy) == pytest.approx(-step, abs=1e-9)   # first tread
        assert q(sx + 2.0 - 0.1, sy) == pytest.approx(0.0, abs=1e-9)
        rx, ry = SMALL.patch_centre(row, 3)
        assert q(rx, ry) == 0.0 and q(rx + 0.4, ry + 0.4) == 0.0    # the flat platform
        amp = 0.01 + 0.01 * row
        patch = h[int(round((1 + 2 * row) / 0.05)):int(round((1 + 2 * row + 2) / 0.05)),
                  int(round((2 + 12) / 0.05)) + 1:int(round((2 + 16) / 0.05))]
        assert np.abs(patch).max() <= amp + 1e-12 and np.abs(patch).max() > 0.5 * amp
    assert np.all(h[:, :int(round(2 / 0.05)) + 1] == 0.0)          # border + run-out are flat
    assert np.all(h[:int(round(1 / 0.05))] == 0.0)


@pytest.mark.parametrize("name", ["rough_3cm", "steps_down_6cm"])
def test_height_query_matches_c_mujoco_ray_on_the_heightfield(name):
    """Independent reference: C MuJoCo's ray cast onto the compiled heightfield geom."""
    cfg = terrain_preset(name)
    assert cfg.geometry == "heightfield"
    m = task_model("legs", cfg)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    h = generate_heights(cfg)
    pts = np.random.default_rng(0).uniform([-30, -3.5], [30, 3.5], size=(100, 2))
    geomid = np.zeros(1, np.int32)
    floor = m.geom("floor").id
    for x, y in pts:
        dist = mujoco.mj_ray(m, d, np.array([x, y, 10.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid)
        assert geomid[0] == floor
        assert 10.0 - dist == pytest.approx(float(terrain_height(cfg, h, x, y)), abs=2e-6)


def ray_heights(m: mujoco.MjModel, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(surface z [m], geom id) where a ray straight down from z = 10 m hits, at each (x, y)."""
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    geomid = np.zeros(1, np.int32)
    z, ids = [], []
    for x, y in xy:
        z.append(10.0 - mujoco.mj_ray(m, d, np.array([x, y, 10.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid))
        ids.append(int(geomid[0]))
    return np.array(z), np.array(ids)


@pytest.mark.parametrize("name", ["training", "slope_up_10deg", "steps_down_6cm", "rough_3cm"])
def test_box_terrain_surface_is_the_height_query_beside_vertical_steps(name):
    """Independent reference: C MuJoCo's ray casts onto the boxes, tilted slabs and rough
    heightfields of a ``geometry="boxes"`` terrain. The query samples the surface every
    ``resolution``, so where a riser or a patch's y edge is a vertical face the ray may hit the
    tread one sample spacing over; everywhere else it is the query to float precision."""
    cfg = dataclasses.replace(terrain_preset(name), geometry="boxes")
    m = task_model("legs", cfg)
    h, r = generate_heights(cfg), cfg.resolution
    sx, sy = cfg.size
    xy = np.random.default_rng(0).uniform([-0.5 * sx + r, -0.5 * sy + r], [0.5 * sx - r, 0.5 * sy - r], size=(600, 2))
    z, ids = ray_heights(m, xy)
    assert set(ids) <= set(ground_geom_ids(m)) and len(ground_geom_ids(m)) > 1
    q = np.stack([terrain_height(cfg, h, xy[:, 0] + dx, xy[:, 1] + dy)
                  for dx, dy in ((0, 0), (r, 0), (-r, 0), (0, r), (0, -r))])
    err = np.abs(q - z)
    assert np.all(err.min(axis=0) < 2e-6)
    assert np.mean(err[0] < 2e-6) > 0.9


def test_box_terrain_has_no_heightfield_without_rough_ground_and_keeps_the_plane_lowest():
    cfg = dataclasses.replace(terrain_preset("steps_up_6cm"), geometry="boxes")
    m = task_model("wbc", cfg)
    assert m.nhfield == 0 and m.geom_type[m.geom("floor").id] == mujoco.mjtGeom.mjGEOM_PLANE
    assert m.geom("floor").pos[2] == pytest.approx(ground_base(generate_heights(cfg))) == pytest.approx(-0.06 * 65)
    boxes = [g for g in ground_geom_ids(m) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    assert len(boxes) == len(ground_geom_ids(m)) - 1 > 100
    floor = m.geom("floor").id
    for g in boxes:                       # every ground geom contacts as the plane does
        assert (m.geom_contype[g], m.geom_conaffinity[g], m.geom_condim[g]) == \
            (m.geom_contype[floor], m.geom_conaffinity[floor], m.geom_condim[floor])
    assert set(ground_geom_ids(m)) < set(friction_geom_ids(m))
    assert len(friction_geom_ids(m)) == len(ground_geom_ids(m)) + 8
    with pytest.raises(ValueError, match="geometry must be one of boxes, heightfield"):
        TerrainConfig(geometry="mesh")


def test_terrain_xml_is_readable_and_compiles():
    xml = terrain_xml("wbc", TERRAINS["steps_up_6cm"])
    assert "elevation" not in xml and len(xml) < 2 * len(asset_path("wbc").read_text())
    assert '<hfield name="terrain" nrow="161" ncol="1481"' in xml
    m = mujoco.MjModel.from_xml_string(xml)
    assert m.nhfield == 1 and m.geom_type[m.geom("floor").id] == mujoco.mjtGeom.mjGEOM_HFIELD


def test_presets_and_bad_input():
    assert set(TEST_TERRAINS) <= set(TERRAINS)
    for name in TEST_TERRAINS:
        assert TERRAINS[name].num_rows == 1 and len(TERRAINS[name].patches) == 1
    with pytest.raises(ValueError, match="unknown terrain 'moon'; known: slope_up_10deg"):
        terrain_preset("moon")
    with pytest.raises(ValueError, match="not a multiple of resolution"):
        TerrainConfig(patch_length=4.03)
    with pytest.raises(ValueError, match="angle_deg must lie in"):
        SlopePatch(angle_deg=(0.0, 60.0))
    with pytest.raises(ValueError, match="max_init_level"):
        TerrainConfig(num_rows=2, max_init_level=2)
    assert TerrainConfig.of(SMALL.to_dict()) == SMALL
    assert TerrainConfig.of("rough_3cm") is TERRAINS["rough_3cm"]


def test_worlds_on_patches_and_curriculum_rule():
    cfg = TERRAINS["training"]
    assert initial_levels(cfg, 7).tolist() == [0, 1, 2, 0, 1, 2, 0]
    cols = world_columns(cfg, 12)
    assert cols.tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5]
    # up, fell, up past the top row (-> its random row), short, kept, fell on row 0; then the top row kept
    move = dict(distance=[5.0, 5.0, 5.0, 1.0, 3.0, 0.0, 3.0], commanded_distance=[8.0, 8.0, 8.0, 8.0, 4.0, 0.0, 4.0],
                fell=[False, True, False, False, False, True, False], num_rows=10, patch_length=8.0)
    new = curriculum_levels([0, 5, 9, 3, 3, 0, 9], **move, random_rows=[7, 7, 4, 7, 7, 7, 7])
    assert new.tolist() == [1, 4, 4, 2, 3, 0, 9]
    for levels, rows in (([0, 5, 10, 3, 3, 0, 9], [0] * 7), ([0] * 7, [0, 0, 10, 0, 0, 0, 0]), ([0] * 7, [0] * 6)):
        with pytest.raises(ValueError, match="rows in 0..9"):
            curriculum_levels(levels, **move, random_rows=rows)


CAPPED = dataclasses.replace(SMALL, patches=(FlatPatch(), SlopePatch(angle_deg=(0.0, 10.0), max_speed=(2.0, 1.0)),
                                              StairsPatch(step_height=(0.02, 0.06), max_speed=(0.5, 0.5)),
                                              RoughPatch(amplitude=(0.01, 0.03), max_speed=[3.0, 1.5])))


def test_speed_caps_are_per_patch_and_level_and_found_under_a_point():
    caps = speed_caps(CAPPED)
    np.testing.assert_allclose(caps, [[np.inf, 2.0, 0.5, 3.0], [np.inf, 1.5, 0.5, 2.25], [np.inf, 1.0, 0.5, 1.5]])
    assert np.isinf(speed_caps(TERRAINS["training"])).all()
    # a point takes the cap of the patch whose square holds it (patch_centre +- half its size); off the grid: none
    rng = np.random.default_rng(3)
    sx, sy = CAPPED.size
    x, y = rng.uniform(-0.5 * sx, 0.5 * sx, 2000), rng.uniform(-0.5 * sy, 0.5 * sy, 2000)
    want = np.full(x.shape, np.inf)
    for row in range(CAPPED.num_rows):
        for col in range(CAPPED.num_cols):
            cx, cy = CAPPED.patch_centre(row, col)
            inside = (np.abs(x - cx) < 0.5 * CAPPED.patch_length) & (np.abs(y - cy) < 0.5 * CAPPED.patch_width)
            want[inside] = caps[row, col]
    np.testing.assert_array_equal(speed_cap(CAPPED, x, y), want)
    assert (speed_cap(CAPPED, x, y) < np.inf).mean() > 0.3         # the draw reaches the capped patches


def test_capped_command_keeps_the_direction_and_holds_the_planar_speed():
    rng = np.random.default_rng(4)
    vx, vy, cap = rng.uniform(-3, 3, 500), rng.uniform(-1, 1, 500), rng.uniform(0.1, 2.5, 500)
    cx, cy = capped_command(vx, vy, cap)
    np.testing.assert_allclose(np.hypot(cx, cy), np.minimum(np.hypot(vx, vy), cap), rtol=1e-12)
    np.testing.assert_allclose(cx * vy - cy * vx, 0.0, atol=1e-12)                 # parallel ...
    assert (cx * vx + cy * vy >= 0).all()                                          # ... and the same way
    assert capped_command(0.0, 0.0, 0.5) == (0.0, 0.0) and capped_command(1.0, 0.0, np.inf) == (1.0, 0.0)
    ground, x_stairs = Ground(CAPPED), CAPPED.patch_centre(0, 2)
    np.testing.assert_allclose(ground.command(*x_stairs, [-1.5, 0.0, 0.3]), [-0.5, 0.0, 0.3])  # yaw rate kept
    np.testing.assert_allclose(Ground(None).command(0.0, 0.0, [2.5]), [2.5])


def test_speed_caps_of_the_capped_training_grid_and_bad_caps():
    caps = speed_caps(TERRAINS["training_capped"])
    kinds = [p.kind for p in TERRAINS["training_capped"].patches]
    assert np.isinf(caps[:, kinds.index("flat")]).all()
    np.testing.assert_allclose(caps[0, 1:], 2.78)
    np.testing.assert_allclose(caps[-1, 1:], 1.67)
    assert TerrainConfig.of(CAPPED.to_dict()) == CAPPED                      # config.json round trip
    for name, cfg in TERRAINS.items():   # has_speed_caps: a finite entry of the cap table
        assert has_speed_caps(cfg) == bool(np.isfinite(speed_caps(cfg)).any()), name
    assert has_speed_caps(TERRAINS["training_capped"]) and not has_speed_caps(TERRAINS["training"])
    assert has_speed_caps(CAPPED) and not has_speed_caps(None)
    for bad in ((0.0, 1.0), (1.0, 11.0), (1.0,), "fast"):
        with pytest.raises(ValueError, match=r"^SlopePatch.max_speed must "):
            SlopePatch(max_speed=bad)


def test_env_config_takes_a_terrain_by_name_from_the_command_line():
    from warp_humanoid.cli.overrides import parse_overrides
    from warp_humanoid.envs.config import EnvConfig, EnvOverrides
    from warp_humanoid.envs.registry import make_task_config

    fields = parse_overrides(EnvConfig, ["terrain=rough_3cm"], "--env", "env")
    cfg = EnvOverrides(fields=fields).apply(make_task_config("sym6"))
    assert cfg.terrain is TERRAINS["rough_3cm"]
    assert TerrainConfig.of(cfg.to_dict()["terrain"]) == cfg.terrain      # config.json round trip
    assert "terrain" not in make_task_config("sym6").to_dict()              # flat tasks write the keys they wrote
    with pytest.raises(ValueError, match=r"^EnvConfig.terrain: unknown terrain 'moon'; known: "):
        EnvOverrides(fields=parse_overrides(EnvConfig, ["terrain=moon"], "--env", "env")).apply(cfg)
    terrain_task = make_task_config("wbc_terrain")
    assert terrain_task.terrain is TERRAINS["training"] and terrain_task.terrain.curriculum
    assert terrain_task.observation == "sensor" and terrain_task.randomization is not None


def test_box_terrain_pools_count_four_boxes_per_sole_sphere():
    """``sim.worst_case_sizes`` on boxes: a sole sphere meets at most GROUND_BOXES_TOUCHED of the
    hundreds of boxes, plus the plane and up to 4 contacts on each of GROUND_HFIELDS_TOUCHED of the
    ten rough heightfields (one per rough patch); 4 pyramidal rows a contact (condim 3) on top of
    the flat model's other rows."""
    from warp_humanoid.envs.sim import (GROUND_BOXES_TOUCHED, GROUND_HFIELDS_TOUCHED, HFIELD_CONTACTS_PER_PAIR,
                                        worst_case_sizes)

    flat_con, flat_rows = worst_case_sizes(task_model("legs", None))
    boxes = TERRAINS["training"]                 # wbc_terrain's grid is built as boxes
    assert boxes.geometry == "boxes"
    m = task_model("legs", boxes)
    assert len(ground_geom_ids(m)) > 400 and m.nhfield == 10
    per_sphere = GROUND_BOXES_TOUCHED + 1 + GROUND_HFIELDS_TOUCHED * HFIELD_CONTACTS_PER_PAIR
    assert worst_case_sizes(m) == (8 * per_sphere, flat_rows + 4 * 8 * (per_sphere - 1))
    assert flat_con == 8


SPHERE_ON_GROUND = """<mujoco><asset><hfield name="hf" nrow="161" ncol="161" size="4 4 0.01 0.1"/></asset>
<worldbody><geom type="{ground}" {ground_attr}/><body pos="{x} {y} 0.0095"><freejoint/>
<geom type="sphere" size="0.01" mass="0.1"/></body></worldbody></mujoco>"""


@pytest.mark.parametrize("x, y, contacts", [(0.0, 0.0, 6), (0.02, 0.0, 2), (0.0125, 0.03, 1)])
def test_c_mujoco_repeats_a_sole_contact_on_a_flat_heightfield(x, y, contacts):
    """The C MuJoCo behaviour behind the ``flat_heightfield`` control (docs/results.md, Terrain): a
    sole-sized sphere (1 cm) 0.5 mm into a heightfield of zeros (5 cm samples) gets one contact per
    prism it reaches, all at the same point: 6 on a sample, 2 on a cell edge, 1 inside a triangle;
    on the plane, 1 wherever it stands."""
    for ground, attr, expected in (("hfield", 'hfield="hf"', contacts), ("plane", 'size="4 4 0.1"', 1)):
        m = mujoco.MjModel.from_xml_string(SPHERE_ON_GROUND.format(ground=ground, ground_attr=attr, x=x, y=y))
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        assert d.ncon == expected, ground
        for c in d.contact[:d.ncon]:
            assert c.pos[:2] == pytest.approx([x, y], abs=1e-6) and c.dist == pytest.approx(-0.0005, abs=1e-6)
