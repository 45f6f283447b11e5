"""The robot model on a terrain: one definition for both engines.

:func:`task_model` is what the Warp environment (``envs/sim.py``) and the C MuJoCo sim-to-sim
rollout (``deploy/sim2sim.py``) compile: without a terrain the committed MJCF
(``robot.mjcf.load_model``, unchanged), with one the same model whose ground geom ``floor`` is a
terrain in place of the plane (``TerrainConfig.geometry``):

- ``"heightfield"``: ``floor`` becomes one heightfield (asset ``terrain``) of the whole grid;
- ``"boxes"``: ``floor`` stays a plane, moved down to the surface's lowest point
  (``terrain.ground_base``), with one box geom ``terrain_box_<i>`` per ``terrain.ground_boxes``
  entry and one heightfield geom ``terrain_rough_<k>`` (asset ``terrain_<k>``) per rough patch
  (``terrain.rough_blocks``).

Every ground geom collides as ``floor`` does (the same contype, conaffinity, condim and
friction): :func:`ground_geom_ids` lists them for the friction randomization. The MJCF
(:func:`terrain_xml`) declares each heightfield's grid (``nrow``, ``ncol``, ``size``) but no
elevation, so it stays readable; the heights, from ``terrain.generate_heights``, are written into
``MjModel.hfield_data`` after compiling, which ``mujoco_warp.put_model`` copies to the device.

Heightfield encoding (MuJoCo): geom-local height = data * size[2] with data in [0, 1]; the geom
sits at z = min height, so world height = min + data * (max - min). The whole-grid heightfield is centred
on the world origin, as ``TerrainConfig`` lays the grid out; a rough block's on its samples.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import Optional

import mujoco
import numpy as np

from warp_humanoid.envs.integrator import DEFAULT_INTEGRATOR, set_integrator
from warp_humanoid.envs.terrain import TerrainConfig, generate_heights, ground_base, ground_boxes, rough_blocks
from warp_humanoid.robot.mjcf import asset_path, load_model

HFIELD_NAME = "terrain"
GROUND_PREFIX = "terrain_"
"""Name prefix of the ground geoms a box terrain adds next to ``floor``."""
HFIELD_BASE = 0.1
"""Depth [m] of the heightfield's solid below its lowest point (MuJoCo ``size[3]``)."""
MIN_ELEVATION_RANGE = 0.01
"""The heightfield's z scale [m] when the terrain is (nearly) flat: MuJoCo needs size[2] > 0."""


def _encoding(heights: np.ndarray) -> tuple[float, float]:
    """(world z of the geom [m], z scale size[2] [m]) of a heightfield of ``heights``."""
    lo, hi = float(heights.min()), float(heights.max())
    return lo, max(hi - lo, MIN_ELEVATION_RANGE)


def _heightfields(terrain: TerrainConfig, heights: np.ndarray) -> list[tuple[str, np.ndarray, tuple[float, float]]]:
    """(asset name, heights [m], world (x, y) centre) of each heightfield of the terrain's MJCF."""
    if terrain.geometry == "heightfield":
        return [(HFIELD_NAME, heights, (0.0, 0.0))]
    sx, sy, res = terrain.size[0], terrain.size[1], terrain.resolution
    out = []
    for k, b in enumerate(rough_blocks(terrain)):
        block = heights[b.rows, b.cols]
        centre = (-0.5 * sx + res * (b.cols.start + 0.5 * (block.shape[1] - 1)),
                  -0.5 * sy + res * (b.rows.start + 0.5 * (block.shape[0] - 1)))
        out.append((f"{HFIELD_NAME}_{k}", block, centre))
    return out


def terrain_xml(variant: str, terrain: TerrainConfig, heights: Optional[np.ndarray] = None) -> str:
    """The MJCF of ``variant`` on ``terrain``: the committed asset (``robot.mjcf.asset_path``) with
    the ground of the terrain's ``geometry`` (module docstring) in place of the plane; each
    ``<hfield>`` asset gives its grid and scale, no elevation."""
    heights = generate_heights(terrain) if heights is None else heights
    root = ET.fromstring(asset_path(variant).read_text())
    floor = root.find("worldbody/geom[@name='floor']")
    if floor is None:
        raise RuntimeError(f"the {variant} model has no ground geom 'floor'")
    asset = root.find("asset")
    if asset is None:
        asset = ET.Element("asset")
        root.insert(list(root).index(root.find("worldbody")), asset)
    contact = {k: v for k, v in floor.attrib.items() if k not in ("name", "type", "size", "pos", "rgba")}
    worldbody = root.find("worldbody")
    at = list(worldbody).index(floor) + 1
    res = terrain.resolution
    for k, (name, block, (cx, cy)) in enumerate(_heightfields(terrain, heights)):
        z0, zscale = _encoding(block)
        nrow, ncol = block.shape
        ET.SubElement(asset, "hfield", {"name": name, "nrow": str(nrow), "ncol": str(ncol),
                                        "size": f"{0.5 * res * (ncol - 1):g} {0.5 * res * (nrow - 1):g} "
                                                f"{zscale:.9g} {HFIELD_BASE:g}"})
        if terrain.geometry == "heightfield":
            floor.attrib.pop("size", None)
            floor.set("type", "hfield")
            floor.set("hfield", name)
            floor.set("pos", f"0 0 {z0:.9g}")
        else:
            worldbody.insert(at, ET.Element("geom", {"name": f"{GROUND_PREFIX}rough_{k}", "type": "hfield",
                                                     "hfield": name, "pos": f"{cx:.9g} {cy:.9g} {z0:.9g}",
                                                     **contact, "rgba": "0.5 0.55 0.5 1"}))
            at += 1
    if terrain.geometry == "boxes":
        floor.set("pos", f"0 0 {ground_base(heights):.9g}")
        for i, b in enumerate(ground_boxes(terrain, heights)):
            attrs = {"name": f"{GROUND_PREFIX}box_{i}", "type": "box",
                     "pos": " ".join(f"{v:.9g}" for v in b.centre), "size": " ".join(f"{v:.9g}" for v in b.half)}
            if b.pitch != 0.0:   # a quaternion: independent of the asset's compiler angle unit
                attrs["quat"] = f"{math.cos(0.5 * b.pitch):.12g} 0 {math.sin(0.5 * b.pitch):.12g} 0"
            shade = "0.6 0.62 0.66 1" if i % 2 else "0.52 0.56 0.6 1"
            worldbody.insert(at, ET.Element("geom", {**attrs, **contact, "rgba": shade}))
            at += 1
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def ground_geom_ids(m: mujoco.MjModel) -> list[int]:
    """Ids of the ground geoms: ``floor`` and every geom a terrain added (``GROUND_PREFIX``)."""
    return [i for i in range(m.ngeom) if (m.geom(i).name or "") == "floor"
            or (m.geom(i).name or "").startswith(GROUND_PREFIX)]


def friction_geom_ids(m: mujoco.MjModel) -> list[int]:
    """The geoms whose sliding friction the randomization sets (``RandomizationConfig.friction``):
    the ground's (:func:`ground_geom_ids`) and the sole spheres' (MuJoCo takes the larger of a
    contact's two, so both sides carry the draw)."""
    return ground_geom_ids(m) + [i for i in range(m.ngeom) if "_sole_" in (m.geom(i).name or "")]


def task_model(variant: str, terrain: Optional[TerrainConfig] = None,
               integrator: str = DEFAULT_INTEGRATOR) -> mujoco.MjModel:
    """The compiled C model of a task: ``robot.mjcf.load_model(variant)`` without a terrain; with
    one, :func:`terrain_xml` compiled, each heightfield's heights written into ``hfield_data``;
    stepping with ``integrator`` (``envs/integrator.py``; the default is the MJCF's Euler)."""
    if terrain is None:
        return set_integrator(load_model(variant), integrator)
    heights = generate_heights(terrain)
    m = mujoco.MjModel.from_xml_string(terrain_xml(variant, terrain, heights))
    for name, block, _ in _heightfields(terrain, heights):
        k = m.hfield(name).id
        z0 = float(m.geom_pos[[g for g in range(m.ngeom) if m.geom_dataid[g] == k
                               and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD][0], 2])
        adr, n = int(m.hfield_adr[k]), int(m.hfield_nrow[k] * m.hfield_ncol[k])
        m.hfield_data[adr:adr + n] = ((block - z0) / float(m.hfield_size[k, 2])).astype(np.float32).ravel()
    return set_integrator(m, integrator)


__all__ = ["HFIELD_NAME", "GROUND_PREFIX", "terrain_xml", "ground_geom_ids", "friction_geom_ids", "task_model"]
