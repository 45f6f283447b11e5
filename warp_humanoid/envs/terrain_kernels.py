"""The terrain on the Warp device: ground height query, spawn points and the level curriculum.

:class:`TerrainGrid` carries the heightfield (``terrain.generate_heights``, world metres) into
kernels; :func:`ground_height` is ``terrain.terrain_height`` (MuJoCo's triangulation) in Warp.
Without a terrain (``EnvConfig.terrain`` None) the grid is off and every height is 0, so the flat
tasks compute exactly what they computed before (x - 0.0 == x).

:class:`TerrainState` holds each world's patch (row = level, column = type), its spawn point and
the commanded distance of its episode, and moves a world's level at its reset
(``terrain.curriculum_levels`` is the NumPy reference of :func:`curriculum_kernel`).
"""

from __future__ import annotations

from typing import Optional

import numpy as np
import warp as wp

from warp_humanoid.envs.terrain import TerrainConfig, generate_heights, initial_levels, world_columns

wp.set_module_options({"enable_backward": False})


@wp.struct
class TerrainGrid:
    heights: wp.array2d(dtype=float)  # (rows along y, columns along x) world heights [m]
    x0: float                         # world x of column 0 [m]
    y0: float                         # world y of row 0 [m]
    inv_res: float                    # 1 / sample spacing [1/m]
    on: int                           # 0: no terrain, every height is 0
    # patch layout (spawn points): centre of patch (row, col) = (cx0 + col * length, cy0 + row * width)
    cx0: float
    cy0: float
    patch_length: float
    patch_width: float
    num_rows: int


@wp.func
def ground_height(g: TerrainGrid, x: float, y: float) -> float:
    """Ground height [m] at world (x, y): 0 without a terrain; outside the heightfield the nearest edge's."""
    if g.on == 0:
        return 0.0
    nr = g.heights.shape[0]
    nc = g.heights.shape[1]
    fx = wp.clamp((x - g.x0) * g.inv_res, 0.0, float(nc - 1))
    fy = wp.clamp((y - g.y0) * g.inv_res, 0.0, float(nr - 1))
    c = wp.min(int(wp.floor(fx)), nc - 2)
    r = wp.min(int(wp.floor(fy)), nr - 2)
    tx = fx - float(c)
    ty = fy - float(r)
    h00 = g.heights[r, c]
    h10 = g.heights[r, c + 1]
    h01 = g.heights[r + 1, c]
    h11 = g.heights[r + 1, c + 1]
    if tx >= ty:
        return h00 + tx * (h10 - h00) + ty * (h11 - h10)
    return h00 + ty * (h01 - h00) + tx * (h11 - h01)


@wp.kernel
def ground_height_kernel(g: TerrainGrid, xy: wp.array2d(dtype=float), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = ground_height(g, xy[i, 0], xy[i, 1])


@wp.kernel
def curriculum_kernel(mask: wp.array(dtype=wp.bool), judge: int, qpos: wp.array2d(dtype=float), pelvis_qadr: int,
                      done: wp.array(dtype=wp.int32), time_out: wp.array(dtype=wp.int32),
                      commanded: wp.array(dtype=float), patch_length: float, num_rows: int,
                      origin: wp.array(dtype=wp.vec3), level: wp.array(dtype=wp.int32)):
    """Masked worlds, before their reset (``judge`` 1): one row harder when the pelvis got
    farther than patch_length / 2 from the spawn point without falling, one row easier when it
    fell or covered less than half the commanded distance; rows kept in [0, num_rows - 1]."""
    w = wp.tid()
    if not mask[w] or judge == 0:
        return
    dx = qpos[w, pelvis_qadr] - origin[w][0]
    dy = qpos[w, pelvis_qadr + 1] - origin[w][1]
    dist = wp.sqrt(dx * dx + dy * dy)
    fell = done[w] != 0 and time_out[w] == 0
    lv = level[w]
    if dist > 0.5 * patch_length and not fell:
        lv = lv + 1
    elif fell or dist < 0.5 * commanded[w]:
        lv = lv - 1
    level[w] = wp.clamp(lv, 0, num_rows - 1)


@wp.kernel
def spawn_kernel(mask: wp.array(dtype=wp.bool), g: TerrainGrid, level: wp.array(dtype=wp.int32),
                 column: wp.array(dtype=wp.int32), origin: wp.array(dtype=wp.vec3),
                 commanded: wp.array(dtype=float)):
    """Masked worlds: spawn point = their patch centre at the ground height there; commanded distance 0."""
    w = wp.tid()
    if not mask[w]:
        return
    x = g.cx0 + float(column[w]) * g.patch_length
    y = g.cy0 + float(level[w]) * g.patch_width
    origin[w] = wp.vec3(x, y, ground_height(g, x, y))
    commanded[w] = 0.0


@wp.kernel
def commanded_distance_kernel(cmd: wp.array2d(dtype=float), dt: float, commanded: wp.array(dtype=float)):
    """Add this control step's commanded planar distance |(v_x, v_y)| dt [m]."""
    w = wp.tid()
    commanded[w] = commanded[w] + wp.sqrt(cmd[w, 0] * cmd[w, 0] + cmd[w, 1] * cmd[w, 1]) * dt


def terrain_grid(cfg: Optional[TerrainConfig]) -> TerrainGrid:
    """The device grid of ``cfg`` (None: off, heights 0); allocate under the target device's scope."""
    g = TerrainGrid()
    if cfg is None:
        g.heights = wp.zeros((2, 2), dtype=float)
        g.x0 = g.y0 = g.cx0 = g.cy0 = 0.0
        g.inv_res = 1.0
        g.patch_length = g.patch_width = 1.0
        g.on, g.num_rows = 0, 1
        return g
    g.heights = wp.array(generate_heights(cfg).astype(np.float32), dtype=float)
    sx, sy = cfg.size
    g.x0, g.y0 = -0.5 * sx, -0.5 * sy
    g.inv_res = 1.0 / cfg.resolution
    c = cfg.patch_centre(0, 0)
    g.cx0, g.cy0 = float(c[0]), float(c[1])
    g.patch_length, g.patch_width = float(cfg.patch_length), float(cfg.patch_width)
    g.on, g.num_rows = 1, cfg.num_rows
    return g


class TerrainState:
    """Per-world terrain state of an environment: ``level``, ``column`` (int32 (N,)), ``origin``
    (vec3 (N,): spawn x, y and its ground height [m]) and ``commanded`` (commanded distance of
    the episode so far [m]). Allocate under the device's scope."""

    def __init__(self, cfg: Optional[TerrainConfig], num_envs: int, control_dt: float) -> None:
        self.cfg = cfg
        self.num_envs = num_envs
        self.control_dt = float(control_dt)
        self.grid = terrain_grid(cfg)
        self.origin = wp.zeros(num_envs, dtype=wp.vec3)
        self.commanded = wp.zeros(num_envs, dtype=float)
        if cfg is None:
            self.level = wp.zeros(num_envs, dtype=wp.int32)
            self.column = wp.zeros(num_envs, dtype=wp.int32)
            return
        self.level = wp.array(initial_levels(cfg, num_envs), dtype=wp.int32)
        self.column = wp.array(world_columns(cfg, num_envs), dtype=wp.int32)

    @property
    def on(self) -> bool:
        return self.cfg is not None

    def restart(self) -> None:
        """Back to the initial levels (a full ``reset`` of the environment)."""
        if self.cfg is not None:
            self.level.assign(initial_levels(self.cfg, self.num_envs))

    def before_reset(self, mask: wp.array, judge: bool, qpos: wp.array, pelvis_qadr: int, done: wp.array,
                     time_out: wp.array) -> None:
        """Masked worlds, before ``reset_data``: the curriculum's level move (with ``judge`` and
        ``TerrainConfig.curriculum``), then their new spawn points. No-op without a terrain."""
        if self.cfg is None:
            return
        if self.cfg.curriculum and judge:
            wp.launch(curriculum_kernel, self.num_envs,
                      inputs=[mask, 1, qpos, pelvis_qadr, done, time_out, self.commanded,
                              float(self.cfg.patch_length), self.cfg.num_rows],
                      outputs=[self.origin, self.level])
        wp.launch(spawn_kernel, self.num_envs, inputs=[mask, self.grid, self.level, self.column],
                  outputs=[self.origin, self.commanded])

    def after_step(self, cmd: wp.array) -> None:
        """Accumulate the commanded distance (curriculum only)."""
        if self.cfg is not None and self.cfg.curriculum:
            wp.launch(commanded_distance_kernel, self.num_envs, inputs=[cmd, self.control_dt],
                      outputs=[self.commanded])


__all__ = ["TerrainGrid", "ground_height", "ground_height_kernel", "curriculum_kernel", "spawn_kernel",
           "commanded_distance_kernel", "terrain_grid", "TerrainState"]
