"""The terrain on the Warp device: ground height query, spawn points and the level curriculum.

:class:`TerrainGrid` carries the heightfield (``terrain.generate_heights``, world metres) into
kernels; :func:`ground_height` is ``terrain.terrain_height`` (MuJoCo's triangulation) in Warp.
Without a terrain (``EnvConfig.terrain`` None) the grid is off and every height is 0, so the flat
tasks compute exactly what they computed before (x - 0.0 == x).

:class:`TerrainState` holds each world's patch (row = level, column = type), its spawn point and
the commanded distance of its episode, and moves a world's level at its reset
(``terrain.curriculum_levels`` is the NumPy reference of :func:`curriculum_kernel`, given the
rows the kernel drew for worlds promoted past the top row, :attr:`TerrainState.drawn`).

Each world simulates in its own frame, the terrain's moved by ``offset`` (the terrain-frame
position of the simulation origin: its patch centre), so a robot spawns at x = y = 0 on every
patch. mujoco_warp works in float32, and a state tens of metres from the origin is rounded more
coarsely: three identical worlds on flat patches at x = -30, 0 and 30 m drifted 1.2e-5 m apart in
8 control steps when simulated at their patches, 1.3e-6 m in their own frames (Warp CPU device;
``tests/envs/test_terrain_env.py``). A heightfield's collision still works in the heightfield's
own frame (``terrain.py``: why ``geometry="boxes"`` gives each rough patch its own). The ground
geoms are static, so mujoco_warp computes their ``geom_xpos`` once (``make_data``);
:meth:`TerrainState.place_ground` rewrites them per world at a reset, and the height queries add
the offset. C MuJoCo (float64) keeps the terrain's frame.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
import warp as wp

from warp_humanoid.envs.terrain import TerrainConfig, generate_heights, initial_levels, speed_caps, world_columns

CURRICULUM_STREAM = 0x2C1B3C6D
"""Mixed into the environment's seed for the curriculum's random rows (:func:`curriculum_seed`)."""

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
    offset: wp.array(dtype=wp.vec3)  # per world: terrain-frame position of its simulation origin [m] (z 0)
    speed_cap: wp.array2d(dtype=float)  # (num_rows, num_cols) command speed cap [m/s], inf: none


@wp.func
def ground_height(g: TerrainGrid, w: int, x: float, y: float) -> float:
    """Ground height [m] under point (x, y) of world ``w``'s simulation frame (the terrain's at
    (x, y) + offset): 0 without a terrain; outside the heightfield the nearest edge's."""
    if g.on == 0:
        return 0.0
    x = x + g.offset[w][0]
    y = y + g.offset[w][1]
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


@wp.func
def speed_cap_at(g: TerrainGrid, w: int, x: float, y: float) -> float:
    """Command speed cap [m/s] over point (x, y) of world ``w``'s simulation frame:
    ``terrain.speed_cap`` at (x, y) + offset; inf without a terrain and off the grid."""
    if g.on == 0:
        return wp.inf
    col = int(wp.floor((x + g.offset[w][0] - g.cx0) / g.patch_length + 0.5))
    row = int(wp.floor((y + g.offset[w][1] - g.cy0) / g.patch_width + 0.5))
    if col < 0 or col >= g.speed_cap.shape[1] or row < 0 or row >= g.num_rows:
        return wp.inf
    return g.speed_cap[row, col]


@wp.kernel
def speed_cap_kernel(g: TerrainGrid, world: wp.array(dtype=wp.int32), xy: wp.array2d(dtype=float),
                     out: wp.array(dtype=float)):
    """Point i: the command speed cap over ``xy[i]`` of world ``world[i]``'s simulation frame."""
    i = wp.tid()
    out[i] = speed_cap_at(g, world[i], xy[i, 0], xy[i, 1])


@wp.kernel
def ground_height_kernel(g: TerrainGrid, world: wp.array(dtype=wp.int32), xy: wp.array2d(dtype=float),
                         out: wp.array(dtype=float)):
    """Point i: the ground height under ``xy[i]`` of world ``world[i]``'s simulation frame."""
    i = wp.tid()
    out[i] = ground_height(g, world[i], xy[i, 0], xy[i, 1])


@wp.func
def random_row(seed: int, draws: int, num_worlds: int, w: int, num_rows: int) -> int:
    """World ``w``'s row, uniform in 0 .. num_rows - 1, of the curriculum's ``draws``-th draw
    (stream ``seed``; subsequence draws * num_worlds + w, as the reset noise keys its draws)."""
    rng = wp.rand_init(seed, draws * num_worlds + w)
    return wp.min(int(wp.randf(rng) * float(num_rows)), num_rows - 1)


@wp.kernel
def curriculum_kernel(mask: wp.array(dtype=wp.bool), judge: int, qpos: wp.array2d(dtype=float), pelvis_qadr: int,
                      done: wp.array(dtype=wp.int32), time_out: wp.array(dtype=wp.int32),
                      commanded: wp.array(dtype=float), patch_length: float, num_rows: int, seed: int,
                      draws: wp.array(dtype=wp.int32), origin: wp.array(dtype=wp.vec3),
                      level: wp.array(dtype=wp.int32), drawn: wp.array(dtype=wp.int32)):
    """Masked worlds, before their reset (``judge`` 1): one row harder when the pelvis got
    farther than patch_length / 2 from the spawn point without falling, one row easier when it
    fell or covered less than half the commanded distance, at least row 0; a world promoted past
    the top row takes the row it drew (:func:`random_row`, ``draws[0]``-th draw), which every
    judged world draws and writes to ``drawn``."""
    w = wp.tid()
    if not mask[w] or judge == 0:
        return
    dx = qpos[w, pelvis_qadr] - origin[w][0]
    dy = qpos[w, pelvis_qadr + 1] - origin[w][1]
    dist = wp.sqrt(dx * dx + dy * dy)
    fell = done[w] != 0 and time_out[w] == 0
    row = random_row(seed, draws[0], level.shape[0], w, num_rows)
    drawn[w] = row
    lv = level[w]
    if dist > 0.5 * patch_length and not fell:
        lv = lv + 1
    elif fell or dist < 0.5 * commanded[w]:
        lv = lv - 1
    if lv >= num_rows:
        lv = row
    level[w] = wp.max(lv, 0)


@wp.kernel
def advance_draws_kernel(draws: wp.array(dtype=wp.int32)):
    """The curriculum's next draw (one thread)."""
    draws[0] = draws[0] + 1


@wp.kernel
def spawn_kernel(mask: wp.array(dtype=wp.bool), g: TerrainGrid, level: wp.array(dtype=wp.int32),
                 column: wp.array(dtype=wp.int32), origin: wp.array(dtype=wp.vec3), offset: wp.array(dtype=wp.vec3),
                 commanded: wp.array(dtype=float)):
    """Masked worlds: the frame offset = their patch centre, so the spawn point ``origin`` is the
    simulation origin at the ground height there; commanded distance 0. ``offset`` is ``g.offset``."""
    w = wp.tid()
    if not mask[w]:
        return
    x = g.cx0 + float(column[w]) * g.patch_length
    y = g.cy0 + float(level[w]) * g.patch_width
    offset[w] = wp.vec3(x, y, 0.0)
    origin[w] = wp.vec3(0.0, 0.0, ground_height(g, w, 0.0, 0.0))
    commanded[w] = 0.0


@wp.kernel
def place_ground_kernel(mask: wp.array(dtype=wp.bool), geoms: wp.array(dtype=wp.int32),
                        terrain_xpos: wp.array(dtype=wp.vec3), offset: wp.array(dtype=wp.vec3),
                        geom_xpos: wp.array2d(dtype=wp.vec3)):
    """Masked worlds: each ground geom k at its terrain-frame position minus the world's offset.
    One thread per world: a control step resets few worlds, and a box terrain has hundreds of geoms."""
    w = wp.tid()
    if not mask[w]:
        return
    for k in range(geoms.shape[0]):
        geom_xpos[w, geoms[k]] = terrain_xpos[k] - offset[w]


@wp.kernel
def commanded_distance_kernel(cmd: wp.array2d(dtype=float), dt: float, commanded: wp.array(dtype=float)):
    """Add this control step's commanded planar distance |(v_x, v_y)| dt [m]."""
    w = wp.tid()
    commanded[w] = commanded[w] + wp.sqrt(cmd[w, 0] * cmd[w, 0] + cmd[w, 1] * cmd[w, 1]) * dt


def curriculum_seed(env_seed: int) -> int:
    """Seed (int32) of the curriculum's random-row stream for an environment seed: an odd-multiplier
    hash, so it differs from the reset noise's (``env_seed``) and the command stream's."""
    return int((int(env_seed) * 2246822519 + CURRICULUM_STREAM) % (2 ** 31 - 1))


def terrain_grid(cfg: Optional[TerrainConfig], num_envs: int = 1) -> TerrainGrid:
    """The device grid of ``cfg`` (None: off, heights 0) for ``num_envs`` worlds (offsets 0);
    allocate under the target device's scope."""
    g = TerrainGrid()
    g.offset = wp.zeros(num_envs, dtype=wp.vec3)
    if cfg is None:
        g.heights = wp.zeros((2, 2), dtype=float)
        g.x0 = g.y0 = g.cx0 = g.cy0 = 0.0
        g.inv_res = 1.0
        g.patch_length = g.patch_width = 1.0
        g.on, g.num_rows = 0, 1
        g.speed_cap = wp.full((1, 1), np.inf, dtype=float)
        return g
    g.heights = wp.array(generate_heights(cfg).astype(np.float32), dtype=float)
    sx, sy = cfg.size
    g.x0, g.y0 = -0.5 * sx, -0.5 * sy
    g.inv_res = 1.0 / cfg.resolution
    c = cfg.patch_centre(0, 0)
    g.cx0, g.cy0 = float(c[0]), float(c[1])
    g.patch_length, g.patch_width = float(cfg.patch_length), float(cfg.patch_width)
    g.on, g.num_rows = 1, cfg.num_rows
    g.speed_cap = wp.array(speed_caps(cfg).astype(np.float32), dtype=float)
    return g


class TerrainState:
    """Per-world terrain state of an environment: ``level``, ``column`` (int32 (N,)), ``offset``
    (vec3 (N,): terrain-frame position of the world's simulation origin, its patch centre [m]),
    ``origin`` (vec3 (N,): the spawn point in the simulation frame, (0, 0, its ground height) [m])
    and ``commanded`` (commanded distance of the episode so far [m]). ``ground_geoms`` (ids) and
    ``ground_xpos`` ((n, 3) [m], their model ``geom_pos``: world-body geoms, so the terrain frame) are the
    ground geoms :meth:`place_ground` moves. With the curriculum, ``drawn`` (int32 (N,)) holds the row
    each world judged at its last reset drew for a promotion past the top row (:func:`random_row`,
    stream :func:`curriculum_seed` of ``seed``, the environment's seed; ``draws`` counts the
    curriculum's launches, one per control step). Allocate under the device's scope."""

    def __init__(self, cfg: Optional[TerrainConfig], num_envs: int, control_dt: float,
                 ground_geoms: Sequence[int] = (), ground_xpos: Optional[np.ndarray] = None, seed: int = 0) -> None:
        self.cfg = cfg
        self.seed = int(seed)
        self.num_envs = num_envs
        self.control_dt = float(control_dt)
        self.grid = terrain_grid(cfg, num_envs)
        self.offset = self.grid.offset
        self._ground_geoms = wp.array(np.asarray(ground_geoms, dtype=np.int32), dtype=wp.int32)
        self._ground_xpos = wp.array(np.asarray(ground_xpos if ground_xpos is not None else np.zeros((0, 3)),
                                                dtype=np.float32).reshape(-1, 3), dtype=wp.vec3)
        if len(ground_geoms) != self._ground_xpos.shape[0]:
            raise ValueError(f"{len(ground_geoms)} ground geoms but {self._ground_xpos.shape[0]} positions")
        self.origin = wp.zeros(num_envs, dtype=wp.vec3)
        self.commanded = wp.zeros(num_envs, dtype=float)
        self.draws = wp.zeros(1, dtype=wp.int32)
        self.drawn = wp.zeros(num_envs, dtype=wp.int32)
        if cfg is None:
            self.level = wp.zeros(num_envs, dtype=wp.int32)
            self.column = wp.zeros(num_envs, dtype=wp.int32)
            return
        self._start_levels = initial_levels(cfg, num_envs)
        self.level = wp.array(self._start_levels, dtype=wp.int32)
        self.column = wp.array(world_columns(cfg, num_envs), dtype=wp.int32)

    @property
    def on(self) -> bool:
        return self.cfg is not None

    def restart(self) -> None:
        """Back to the start levels (a full ``reset`` of the environment): ``initial_levels``, or
        those :meth:`resume_levels` set; the random rows' stream rewound (the same seed draws the
        same rows again)."""
        if self.cfg is not None:
            self.level.assign(self._start_levels)
            self.draws.zero_()

    def resume_levels(self, levels) -> None:
        """Start from ``levels`` (one int per world, rows of the grid) at the next full reset: a
        resumed run continues its curriculum. ValueError for a terrain without a curriculum or
        levels that do not fit this grid and world count."""
        if self.cfg is None or not self.cfg.curriculum:
            raise ValueError("terrain levels to resume, but this environment's terrain has no curriculum")
        lv = np.asarray(levels)
        if lv.shape != (self.num_envs,) or not np.issubdtype(lv.dtype, np.integer):
            raise ValueError(f"terrain levels to resume must be {self.num_envs} ints (one per world), got shape "
                             f"{lv.shape} of {lv.dtype}; resume with the --num-envs the run had")
        if lv.min() < 0 or lv.max() >= self.cfg.num_rows:
            raise ValueError(f"terrain levels to resume lie in [{lv.min()}, {lv.max()}], outside the grid's rows "
                             f"0..{self.cfg.num_rows - 1}")
        self._start_levels = lv.astype(np.int32)

    def before_reset(self, mask: wp.array, judge: bool, qpos: wp.array, pelvis_qadr: int, done: wp.array,
                     time_out: wp.array) -> None:
        """Masked worlds, before ``reset_data``: the curriculum's level move (with ``judge`` and
        ``TerrainConfig.curriculum``; the next draw of the random rows), then their new spawn
        points. No-op without a terrain."""
        if self.cfg is None:
            return
        if self.cfg.curriculum and judge:
            wp.launch(curriculum_kernel, self.num_envs,
                      inputs=[mask, 1, qpos, pelvis_qadr, done, time_out, self.commanded,
                              float(self.cfg.patch_length), self.cfg.num_rows, curriculum_seed(self.seed), self.draws],
                      outputs=[self.origin, self.level, self.drawn])
            wp.launch(advance_draws_kernel, 1, outputs=[self.draws])
        wp.launch(spawn_kernel, self.num_envs, inputs=[mask, self.grid, self.level, self.column],
                  outputs=[self.origin, self.offset, self.commanded])

    def place_ground(self, mask: wp.array, geom_xpos: wp.array) -> None:
        """Masked worlds, after ``reset_data`` (and the non-finite scrub, which restores
        ``make_data``'s positions, the model's): their ground geoms in their own frame (the offsets
        ``before_reset`` set). No-op without a terrain."""
        if self.cfg is None or self._ground_geoms.shape[0] == 0:
            return
        wp.launch(place_ground_kernel, self.num_envs,
                  inputs=[mask, self._ground_geoms, self._ground_xpos, self.offset], outputs=[geom_xpos])

    def after_step(self, cmd: wp.array) -> None:
        """Accumulate the commanded distance (curriculum only)."""
        if self.cfg is not None and self.cfg.curriculum:
            wp.launch(commanded_distance_kernel, self.num_envs, inputs=[cmd, self.control_dt],
                      outputs=[self.commanded])


__all__ = ["TerrainGrid", "ground_height", "ground_height_kernel", "speed_cap_at", "speed_cap_kernel", "random_row",
           "curriculum_kernel", "advance_draws_kernel", "spawn_kernel", "place_ground_kernel",
           "commanded_distance_kernel", "CURRICULUM_STREAM", "curriculum_seed", "terrain_grid", "TerrainState"]
