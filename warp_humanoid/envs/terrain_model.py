"""The robot model on a terrain: one definition for both engines.

:func:`task_model` is what the Warp environment (``envs/sim.py``) and the C MuJoCo sim-to-sim
rollout (``deploy/sim2sim.py``) compile: without a terrain the committed MJCF
(``robot.mjcf.load_model``, unchanged), with one the same model whose ground geom ``floor`` is a
heightfield instead of the plane. The MJCF (:func:`terrain_xml`, the committed asset plus one
``<hfield>``) declares the heightfield's grid (``nrow``, ``ncol``, ``size``) but no elevation,
so it stays readable; the heights, from
``terrain.generate_heights``, are written into ``MjModel.hfield_data`` after compiling, which
``mujoco_warp.put_model`` copies to the device.

Heightfield encoding (MuJoCo): geom-local height = data * size[2] with data in [0, 1]; the geom
sits at z = min height, so world height = min + data * (max - min). The geom is centred on the
world origin, as ``TerrainConfig`` lays the grid out.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Optional

import mujoco
import numpy as np

from warp_humanoid.envs.integrator import DEFAULT_INTEGRATOR, set_integrator
from warp_humanoid.envs.terrain import TerrainConfig, generate_heights
from warp_humanoid.robot.mjcf import asset_path, load_model

HFIELD_NAME = "terrain"
HFIELD_BASE = 0.1
"""Depth [m] of the heightfield's solid below its lowest point (MuJoCo ``size[3]``)."""
MIN_ELEVATION_RANGE = 0.01
"""The heightfield's z scale [m] when the terrain is (nearly) flat: MuJoCo needs size[2] > 0."""


def _encoding(heights: np.ndarray) -> tuple[float, float]:
    """(world z of the geom [m], z scale size[2] [m]) of a heightfield of ``heights``."""
    lo, hi = float(heights.min()), float(heights.max())
    return lo, max(hi - lo, MIN_ELEVATION_RANGE)


def terrain_xml(variant: str, terrain: TerrainConfig, heights: Optional[np.ndarray] = None) -> str:
    """The MJCF of ``variant`` on ``terrain``: the committed asset (``robot.mjcf.asset_path``) with
    an ``<hfield>`` asset (grid and scale, no elevation) and its ground geom ``floor`` turned
    into that heightfield."""
    heights = generate_heights(terrain) if heights is None else heights
    z0, zscale = _encoding(heights)
    root = ET.fromstring(asset_path(variant).read_text())
    asset = root.find("asset")
    if asset is None:
        asset = ET.Element("asset")
        root.insert(list(root).index(root.find("worldbody")), asset)
    nrow, ncol = terrain.shape
    sx, sy = terrain.size
    ET.SubElement(asset, "hfield", {"name": HFIELD_NAME, "nrow": str(nrow), "ncol": str(ncol),
                                    "size": f"{0.5 * sx:g} {0.5 * sy:g} {zscale:.9g} {HFIELD_BASE:g}"})
    floor = root.find("worldbody/geom[@name='floor']")
    if floor is None:
        raise RuntimeError(f"the {variant} model has no ground geom 'floor'")
    floor.attrib.pop("size", None)
    floor.set("type", "hfield")
    floor.set("hfield", HFIELD_NAME)
    floor.set("pos", f"0 0 {z0:.9g}")
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def task_model(variant: str, terrain: Optional[TerrainConfig] = None,
               integrator: str = DEFAULT_INTEGRATOR) -> mujoco.MjModel:
    """The compiled C model of a task: ``robot.mjcf.load_model(variant)`` without a terrain; with
    one, :func:`terrain_xml` compiled, its heights written into ``hfield_data``; stepping with
    ``integrator`` (``envs/integrator.py``; the default is the MJCF's Euler)."""
    if terrain is None:
        return set_integrator(load_model(variant), integrator)
    heights = generate_heights(terrain)
    m = mujoco.MjModel.from_xml_string(terrain_xml(variant, terrain, heights))
    z0 = float(m.geom("floor").pos[2])
    m.hfield_data[:] = ((heights - z0) / float(m.hfield_size[0, 2])).astype(np.float32).ravel()
    return set_integrator(m, integrator)


__all__ = ["HFIELD_NAME", "terrain_xml", "task_model"]
