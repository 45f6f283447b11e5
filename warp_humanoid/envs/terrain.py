"""Terrain: typed configs of a grid of patches, its sampled surface, its boxes (NumPy) and the height query.

Beyond the paper (its Sect. 6 names slopes and stairs as the next environment). The terrain is
a grid of square-or-rectangular patches: **rows** (along world
y) are difficulty levels, rising from row 0; **columns** (along world x, the walking direction)
are patch types (:class:`FlatPatch`, :class:`SlopePatch`, :class:`StairsPatch`,
:class:`RoughPatch`), one per entry of ``TerrainConfig.patches``. A flat border of
``TerrainConfig.border`` surrounds the grid, and the grid is centred on the world origin.

Every patch has a flat square platform of side ``platform`` at its centre, where a world
spawns. Slopes and stairs vary along x only, symmetric about the patch centre and at height 0 on
the patch's x edges (so neighbouring patches meet without a cliff): "up" patches are valleys
(walking away from the centre, forwards or backwards, climbs), "down" patches are ridges. Along y
a patch does not change, so neighbouring levels of one column meet with a step between them.

How the physics sees the ground is ``TerrainConfig.geometry``. ``"heightfield"`` (the default)
makes the whole grid one heightfield, a stair riser a ramp one sample spacing wide. ``"boxes"``
builds flat ground, slopes and stairs from box geoms (:func:`ground_boxes`: one box per tread, one
tilted box per slope flank) and each rough patch as its own heightfield
(:func:`rough_blocks`): a riser is a vertical face, and a sole sphere off the rough ground gets
MuJoCo's closed-form sphere-box contact instead of mujoco_warp's GJK / EPA per heightfield prism.
The boxes do not make training cheaper: each sole sphere is paired with every box in the broad
phase (the training grid has 444 boxes): measured side by side, `wbc_terrain` trains at 62.6 k
steps/s on boxes against 65.1 k on the heightfield and 82.9 k on the plane (H200,
``docs/performance.md``). They train better: ``wbc_terrain``'s grid (``TERRAINS["training"]``) is
built as boxes because, from the same warm start and 36-38 M steps side by side (H200, one seed
each), the run on boxes ended at a mean curriculum level of 6.5 of 9 against 2.6 on the
heightfield, and survived the boxes test terrains more often in C MuJoCo on every test but rough
ground (docs/results.md, Terrain).

The whole-grid heightfield loses accuracy far from its centre: mujoco_warp builds each prism a sole
sphere meets in the heightfield's frame, in float32. With ``patch_length=16`` (the outer columns'
centres 40 m from the grid's centre) and exploration noise (std 1.16), 33 of 192 worlds of
``wbc_terrain``'s warm start fell within 1 s on all-flat patches, 13 and 12 of the 32 in the two
outer columns; on boxes, where each rough patch is its own heightfield (:func:`rough_blocks`), 5 of
192 fell on flat and 4 of 192 on rough patches, evenly across the columns (Warp CPU device). Trained
40 M steps from that warm start (H200), ``patch_length=16`` on the heightfield kept a mean episode of
at most 100 control steps (2.5 s) after its first 150 iterations, on level 0, while the default 8 m
climbed to level 4.2. A grid wider than the default wants boxes.

The height query samples the surface every ``resolution`` metres (:func:`generate_heights`);
between samples it is MuJoCo's triangulation of that grid (each cell split along its diagonal from
sample (r, c) to (r + 1, c + 1)), which :func:`terrain_height` evaluates exactly, as the collision
and ``mj_ray`` see a heightfield. On boxes it is exact on slopes, treads and rough ground; within
one sample spacing of a vertical face (a riser, the step between two levels of a column) it reads
a ramp between the two heights. World
frame: z up, heights in metres.

Light: NumPy only (no Warp, no MuJoCo).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Union

import numpy as np

Range = tuple[float, float]
GEOMETRIES = ("boxes", "heightfield")
"""``TerrainConfig.geometry`` values."""


def _check_range(owner: str, name: str, r, lo: float, hi: float) -> Range:
    try:
        a, b = (float(x) for x in r)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}.{name} must be a (level 0, last level) pair, got {r!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and lo <= a <= hi and lo <= b <= hi):
        raise ValueError(f"{owner}.{name} must lie in [{lo}, {hi}], got {r!r}")
    return (a, b)


def level_value(r: Range, level: int, num_rows: int) -> float:
    """The parameter of ``level`` (0 .. num_rows - 1), linear from r[0] at row 0 to r[1] at the
    last row; a one-row grid takes r[1]."""
    if num_rows == 1:
        return r[1]
    return r[0] + (r[1] - r[0]) * level / (num_rows - 1)


def _check_max_speed(owner: str, r) -> Optional[Range]:
    if r is None:
        return None
    a, b = _check_range(owner, "max_speed", r, 0.0, 10.0)
    if min(a, b) <= 0.0:
        raise ValueError(f"{owner}.max_speed must be None or speeds in (0, 10] m/s, got {r!r}")
    return (a, b)


@dataclass(frozen=True)
class FlatPatch:
    """A flat patch at height 0."""

    max_speed: Optional[Range] = None
    """Command speed cap [m/s] over this patch at row 0 and the last row; None: none (:func:`speed_caps`)."""
    kind: str = "flat"

    def __post_init__(self) -> None:
        _check_kind(self, "flat")
        object.__setattr__(self, "max_speed", _check_max_speed("FlatPatch", self.max_speed))


@dataclass(frozen=True)
class SlopePatch:
    """A slope along x: ``up`` a valley (centre platform low, |x| away from it climbs), else a ridge."""

    angle_deg: Range = (0.0, 10.0)
    """Slope angle [deg] at row 0 and at the last row (``level_value``)."""
    up: bool = True
    max_speed: Optional[Range] = None
    """Command speed cap [m/s] over this patch at row 0 and the last row; None: none (:func:`speed_caps`)."""
    kind: str = "slope"

    def __post_init__(self) -> None:
        _check_kind(self, "slope")
        object.__setattr__(self, "max_speed", _check_max_speed("SlopePatch", self.max_speed))
        object.__setattr__(self, "angle_deg", _check_range("SlopePatch", "angle_deg", self.angle_deg, 0.0, 45.0))


@dataclass(frozen=True)
class StairsPatch:
    """Stairs along x, as heightfield steps: ``up`` climbs away from the centre platform, else descends.
    A riser spans one sample spacing (``TerrainConfig.resolution``: 6 cm over 5 cm by default),
    not a vertical face: the heightfield has one height per sample."""

    step_height: Range = (0.0, 0.06)
    """Riser height [m] at row 0 and at the last row (``level_value``)."""
    step_depth: float = 0.3
    """Tread depth [m] along x; a multiple of ``TerrainConfig.resolution``."""
    up: bool = True
    max_speed: Optional[Range] = None
    """Command speed cap [m/s] over this patch at row 0 and the last row; None: none (:func:`speed_caps`)."""
    kind: str = "stairs"

    def __post_init__(self) -> None:
        _check_kind(self, "stairs")
        object.__setattr__(self, "max_speed", _check_max_speed("StairsPatch", self.max_speed))
        object.__setattr__(self, "step_height", _check_range("StairsPatch", "step_height", self.step_height, 0.0, 0.5))
        if not (isinstance(self.step_depth, (int, float)) and math.isfinite(self.step_depth) and self.step_depth > 0):
            raise ValueError(f"StairsPatch.step_depth must be a finite number > 0 [m], got {self.step_depth!r}")


@dataclass(frozen=True)
class RoughPatch:
    """Random ground: heights uniform in [-amplitude, amplitude] at knots every ``knot_spacing``
    metres (one NumPy generator per patch, seeded by (TerrainConfig.seed, row, column)), linearly
    interpolated between knots; 0 on the centre platform."""

    amplitude: Range = (0.0, 0.03)
    """Half-range [m] of the knot heights at row 0 and at the last row (``level_value``)."""
    knot_spacing: float = 0.1
    """Distance [m] between random knots; a multiple of ``TerrainConfig.resolution``."""
    max_speed: Optional[Range] = None
    """Command speed cap [m/s] over this patch at row 0 and the last row; None: none (:func:`speed_caps`)."""
    kind: str = "rough"

    def __post_init__(self) -> None:
        _check_kind(self, "rough")
        object.__setattr__(self, "max_speed", _check_max_speed("RoughPatch", self.max_speed))
        object.__setattr__(self, "amplitude", _check_range("RoughPatch", "amplitude", self.amplitude, 0.0, 0.5))
        if not (isinstance(self.knot_spacing, (int, float)) and math.isfinite(self.knot_spacing)
                and self.knot_spacing > 0):
            raise ValueError(f"RoughPatch.knot_spacing must be a finite number > 0 [m], got {self.knot_spacing!r}")


Patch = Union[FlatPatch, SlopePatch, StairsPatch, RoughPatch]
PATCH_TYPES: dict[str, type] = {"flat": FlatPatch, "slope": SlopePatch, "stairs": StairsPatch, "rough": RoughPatch}
"""``kind`` -> patch config class."""


def _check_kind(p, kind: str) -> None:
    if p.kind != kind:
        raise ValueError(f"{type(p).__name__}.kind is {kind!r}, got {p.kind!r}")


def _patch_of(value) -> Patch:
    if isinstance(value, tuple(PATCH_TYPES.values())):
        return value
    if isinstance(value, Mapping):
        kind = value.get("kind")
        if kind not in PATCH_TYPES:
            raise ValueError(f"unknown terrain patch kind {kind!r}; allowed: {', '.join(PATCH_TYPES)}")
        cls = PATCH_TYPES[kind]
        unknown = sorted(set(value) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"{', '.join(map(repr, unknown))}: not fields of {cls.__name__}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
    raise ValueError(f"a terrain patch must be one of {', '.join(c.__name__ for c in PATCH_TYPES.values())}, "
                     f"got {type(value).__name__}")


@dataclass(frozen=True)
class TerrainConfig:
    """A grid of ``num_rows`` levels (world y) x ``len(patches)`` types (world x), with a border.

    Lengths in metres; ``patch_length``, ``patch_width``, ``border``, ``platform`` and every
    patch's tread / knot spacing must be multiples of ``resolution`` (checked)."""

    patches: tuple = (FlatPatch(),)
    """One patch type per column, in x order."""
    num_rows: int = 1
    """Difficulty levels (rows along y); row r takes each parameter's ``level_value(r)``."""
    patch_length: float = 8.0
    """Patch extent [m] along x (the walking direction)."""
    patch_width: float = 8.0
    """Patch extent [m] along y."""
    border: float = 4.0
    """Width [m] of the flat border around the grid."""
    run_out: float = 0.0
    """Further flat ground [m] beyond the border at both x ends: room for a world that walks off
    the last patch column within its episode."""
    platform: float = 1.0
    """Side [m] of the flat square at each patch centre (the spawn point)."""
    resolution: float = 0.05
    """Sample spacing [m] of the heightfield (both axes)."""
    seed: int = 0
    """Seed of the rough patches."""
    curriculum: bool = False
    """Move a world one row harder / easier at its reset, one that solved the top row to a random row
    (``curriculum_levels``)."""
    max_init_level: int = 0
    """With ``curriculum``: worlds start on rows 0 .. max_init_level (``initial_levels``)."""
    geometry: str = "heightfield"
    """The physics' ground (module docstring): ``"heightfield"`` (one heightfield for the whole
    grid) or ``"boxes"`` (rough patches as heightfields). The height query is the same for both."""

    def __post_init__(self) -> None:
        patches = self.patches if isinstance(self.patches, (tuple, list)) else (self.patches,)
        if not patches:
            raise ValueError("TerrainConfig.patches needs at least one patch type")
        object.__setattr__(self, "patches", tuple(_patch_of(p) for p in patches))
        for name in ("num_rows", "seed", "max_init_level"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if name == "num_rows" else 0):
                raise ValueError(f"TerrainConfig.{name} must be an int >= {1 if name == 'num_rows' else 0}, got {v!r}")
        if self.geometry not in GEOMETRIES:
            raise ValueError(f"TerrainConfig.geometry must be one of {', '.join(GEOMETRIES)}, got {self.geometry!r}")
        if self.max_init_level >= self.num_rows:
            raise ValueError(f"TerrainConfig.max_init_level = {self.max_init_level} must be < num_rows = {self.num_rows}")
        res = self.resolution
        if not (isinstance(res, (int, float)) and math.isfinite(res) and res > 0):
            raise ValueError(f"TerrainConfig.resolution must be a finite number > 0 [m], got {res!r}")
        lengths = {"patch_length": self.patch_length, "patch_width": self.patch_width, "border": self.border,
                   "run_out": self.run_out, "platform": self.platform}
        for p in self.patches:
            if isinstance(p, StairsPatch):
                lengths[f"{p.kind}.step_depth"] = p.step_depth
            if isinstance(p, RoughPatch):
                lengths[f"{p.kind}.knot_spacing"] = p.knot_spacing
        for name, v in lengths.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"TerrainConfig.{name} must be a finite length >= 0 [m], got {v!r}")
            if abs(v / res - round(v / res)) > 1e-6:
                raise ValueError(f"TerrainConfig.{name} = {v} m is not a multiple of resolution = {res} m")
        if self.patch_length <= 0 or self.patch_width <= 0:
            raise ValueError("TerrainConfig.patch_length and patch_width must be > 0")
        if not self.platform < min(self.patch_length, self.patch_width):
            raise ValueError(f"TerrainConfig.platform = {self.platform} m must be smaller than the patch")

    @classmethod
    def of(cls, value) -> Optional["TerrainConfig"]:
        """None, a TerrainConfig, the name of a preset (:data:`TERRAINS`) or a dict (``to_dict``'s)."""
        if value is None or isinstance(value, TerrainConfig):
            return value
        if isinstance(value, str):
            return terrain_preset(value)
        if isinstance(value, Mapping):
            unknown = sorted(set(value) - {f.name for f in dataclasses.fields(cls)})
            if unknown:
                raise ValueError(f"{', '.join(map(repr, unknown))}: not fields of TerrainConfig")
            return cls(**value)
        raise ValueError(f"terrain must be None, a preset name or a TerrainConfig, got {type(value).__name__}")

    # ------------------------------------------------------------------ layout
    @property
    def num_cols(self) -> int:
        return len(self.patches)

    @property
    def size(self) -> tuple[float, float]:
        """Extent (x, y) [m] of the whole heightfield, border included."""
        return (self.num_cols * self.patch_length + 2 * (self.border + self.run_out),
                self.num_rows * self.patch_width + 2 * self.border)

    @property
    def shape(self) -> tuple[int, int]:
        """Heightfield samples (rows along y, columns along x)."""
        sx, sy = self.size
        return (int(round(sy / self.resolution)) + 1, int(round(sx / self.resolution)) + 1)

    def patch_centre(self, row, col) -> np.ndarray:
        """World (x, y) [m] of patch centres; ``row``, ``col`` ints or int arrays; shape (..., 2)."""
        sx, sy = self.size
        row, col = np.asarray(row), np.asarray(col)
        x = -0.5 * sx + self.border + self.run_out + (col + 0.5) * self.patch_length
        y = -0.5 * sy + self.border + (row + 0.5) * self.patch_width
        return np.stack(np.broadcast_arrays(x, y), axis=-1).astype(np.float64)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# ------------------------------------------------------------------ generation

def _patch_heights(p: Patch, u: np.ndarray, v: np.ndarray, level: int, cfg: TerrainConfig, col: int) -> np.ndarray:
    """Heights [m] of one patch at local coordinates u (x), v (y) relative to its centre: flat
    ground, slopes and stairs sample their :func:`_profile`, rough ground its random knots."""
    shape = np.broadcast(u, v).shape
    pieces = _profile(p, level, cfg)
    if pieces is not None:
        return np.broadcast_to(_profile_heights(pieces, u), shape).copy()
    half = 0.5 * cfg.patch_length
    # rough: knots on a grid of knot_spacing over the patch, linear interpolation between them
    amp = level_value(p.amplitude, level, cfg.num_rows)
    nx = int(round(cfg.patch_length / p.knot_spacing)) + 1
    ny = int(round(cfg.patch_width / p.knot_spacing)) + 1
    knots = np.random.default_rng([cfg.seed, level, col]).uniform(-amp, amp, size=(ny, nx))
    fx = (u + half) / p.knot_spacing
    fy = (v + 0.5 * cfg.patch_width) / p.knot_spacing
    i0 = np.clip(np.floor(fx + 1e-9).astype(int), 0, nx - 2)
    j0 = np.clip(np.floor(fy + 1e-9).astype(int), 0, ny - 2)
    tx, ty = fx - i0, fy - j0
    h = ((1 - tx) * (1 - ty) * knots[j0, i0] + tx * (1 - ty) * knots[j0, i0 + 1]
         + (1 - tx) * ty * knots[j0 + 1, i0] + tx * ty * knots[j0 + 1, i0 + 1])
    on_platform = (np.abs(u) < 0.5 * cfg.platform + 1e-9) & (np.abs(v) < 0.5 * cfg.platform + 1e-9)
    return np.where(on_platform, 0.0, h)


def generate_heights(cfg: TerrainConfig) -> np.ndarray:
    """The heightfield [m], float64 (rows along y, columns along x; ``cfg.shape``), sample (r, c)
    at world (x0 + c * resolution, y0 + r * resolution), (x0, y0) = -size / 2. Deterministic."""
    nr, nc = cfg.shape
    res = cfg.resolution
    x = -0.5 * cfg.size[0] + res * np.arange(nc)
    y = -0.5 * cfg.size[1] + res * np.arange(nr)
    h = np.zeros((nr, nc))
    b, bx = int(round(cfg.border / res)), int(round((cfg.border + cfg.run_out) / res))
    pl, pw = int(round(cfg.patch_length / res)), int(round(cfg.patch_width / res))
    for row in range(cfg.num_rows):
        for col, p in enumerate(cfg.patches):
            r0, c0 = b + row * pw, bx + col * pl
            rs, cs = slice(r0, r0 + pw + 1), slice(c0, c0 + pl + 1)
            cx, cy = cfg.patch_centre(row, col)
            u, v = x[cs][None, :] - cx, y[rs][:, None] - cy
            # shared edge samples: the later patch writes them; slopes and stairs are 0 there
            h[rs, cs] = _patch_heights(p, u, v, row, cfg, col)
    return h


# ------------------------------------------------------------------ box geometry

BOX_FLOOR_DEPTH = 0.1
"""Depth [m] by which a box reaches below the ground plane (:func:`ground_base`): no gap under it."""
SLAB_THICKNESS = 0.2
"""Thickness [m] of the tilted box that carries a slope flank."""


@dataclass(frozen=True)
class GroundBox:
    """One box of a ``geometry="boxes"`` terrain: world centre [m], half extents [m] along its own
    axes, and its rotation ``pitch`` [rad] about world y (0 for treads and flat ground; a slope
    flank's box is turned by -atan(dz/dx) of its surface, so its local +z is the surface normal)."""

    centre: tuple[float, float, float]
    half: tuple[float, float, float]
    pitch: float = 0.0


@dataclass(frozen=True)
class RoughBlock:
    """The samples of one rough patch (``heights[rows, cols]``), which a ``geometry="boxes"``
    terrain makes a heightfield of its own."""

    rows: slice
    cols: slice


def ground_base(heights: np.ndarray) -> float:
    """World z [m] of the ground plane under a box terrain: the surface's lowest point (0 at most),
    so that ground at that height needs no box."""
    return min(0.0, float(heights.min()))


def _profile(p: Patch, level: int, cfg: TerrainConfig) -> Optional[list[tuple[float, float, float, float]]]:
    """A patch's surface along x as pieces (u0, u1, z0, z1) [m], local u from the patch centre,
    z linear from z0 at u0 to z1 at u1 over the patch's whole width; None for rough ground.
    Neighbouring pieces of equal constant height are merged. Stair risers are vertical steps at
    edge = k * step_depth; the heightfield samples this surface (:func:`_profile_heights`)."""
    half = 0.5 * cfg.patch_length
    p2 = 0.5 * cfg.platform
    if isinstance(p, RoughPatch):
        return None
    if isinstance(p, SlopePatch) and level_value(p.angle_deg, level, cfg.num_rows) > 0.0:
        rise = math.tan(math.radians(level_value(p.angle_deg, level, cfg.num_rows))) * (half - p2)
        top = -rise if p.up else rise
        pieces = [(-half, -p2, 0.0, top), (-p2, p2, top, top), (p2, half, top, 0.0)]
    elif isinstance(p, StairsPatch) and level_value(p.step_height, level, cfg.num_rows) > 0.0:
        h = level_value(p.step_height, level, cfg.num_rows) * (-1.0 if p.up else 1.0)
        steps = math.floor((half - p2) / p.step_depth + 1e-9)
        inner = half - steps * p.step_depth
        pieces = [(-half + k * p.step_depth, -half + (k + 1) * p.step_depth, h * k, h * k) for k in range(steps)]
        pieces.append((-inner, inner, h * steps, h * steps))
        pieces += [(half - (k + 1) * p.step_depth, half - k * p.step_depth, h * k, h * k) for k in reversed(range(steps))]
    else:
        return [(-half, half, 0.0, 0.0)]
    merged = [pieces[0]]
    for q in pieces[1:]:
        last = merged[-1]
        if last[2] == last[3] == q[2] == q[3]:
            merged[-1] = (last[0], q[1], q[2], q[3])
        else:
            merged.append(q)
    return merged


def _profile_heights(pieces: list[tuple[float, float, float, float]], u: np.ndarray) -> np.ndarray:
    """A :func:`_profile` (symmetric about u = 0) sampled at local u [m]: each sample, mirrored onto
    the half u <= 0, takes the piece whose left end it has reached, so the sample on a riser reads
    the tread above it on the outer side (the ``edge = k * step_depth`` of the profile's risers)."""
    w = -np.abs(np.asarray(u, dtype=np.float64))
    table = np.asarray(pieces, dtype=np.float64)               # rows (u0, u1, z0, z1)
    i = np.clip(np.searchsorted(table[:, 0], w + 1e-9, side="right") - 1, 0, len(pieces) - 1)
    a, b, z0, z1 = np.moveaxis(table[i], -1, 0)
    return z0 + (z1 - z0) * (w - a) / (b - a)


def _piece_box(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, base: float) -> GroundBox:
    """The box whose top face is the piece from (x0, z0) to (x1, z1) over y0 .. y1 (world metres):
    a block down to below ``base`` where z0 == z1, else a tilted slab of SLAB_THICKNESS."""
    yc, hy = 0.5 * (y0 + y1), 0.5 * (y1 - y0)
    if z0 == z1:
        bottom = base - BOX_FLOOR_DEPTH
        return GroundBox((0.5 * (x0 + x1), yc, 0.5 * (z0 + bottom)), (0.5 * (x1 - x0), hy, 0.5 * (z0 - bottom)))
    pitch = -math.atan2(z1 - z0, x1 - x0)
    nx, nz = math.sin(pitch), math.cos(pitch)               # the surface normal: the box's local +z
    t = 0.5 * SLAB_THICKNESS
    return GroundBox((0.5 * (x0 + x1) - t * nx, yc, 0.5 * (z0 + z1) - t * nz),
                     (0.5 * math.hypot(x1 - x0, z1 - z0), hy, t), pitch)


def ground_boxes(cfg: TerrainConfig, heights: np.ndarray) -> tuple[GroundBox, ...]:
    """The boxes of a ``geometry="boxes"`` terrain (``heights``: :func:`generate_heights` of
    ``cfg``): each patch's pieces (:func:`_profile`), one box per piece spanning the patch's width,
    a piece of consecutive rows of one column that is the same merged into one box; the flat border
    and run-out; nothing where the surface is the ground plane's height (:func:`ground_base`) and
    nothing on rough patches (:func:`rough_blocks`)."""
    base = ground_base(heights)
    sx, sy = cfg.size
    x_grid, y_grid = -0.5 * sx + cfg.border + cfg.run_out, -0.5 * sy + cfg.border
    boxes: list[GroundBox] = []
    for col, p in enumerate(cfg.patches):
        cx = x_grid + (col + 0.5) * cfg.patch_length
        open_: dict[tuple, float] = {}                       # piece -> y where its run of rows began
        for row in range(cfg.num_rows + 1):
            pieces = set(_profile(p, row, cfg) or ()) if row < cfg.num_rows else set()
            y = y_grid + row * cfg.patch_width
            for q in [q for q in open_ if q not in pieces]:
                y0 = open_.pop(q)
                u0, u1, z0, z1 = q
                if not z0 == z1 == base:
                    boxes.append(_piece_box(cx + u0, cx + u1, y0, y, z0, z1, base))
            for q in sorted(pieces):
                open_.setdefault(q, y)
    if base < 0.0:
        x_end = cfg.border + cfg.run_out
        for y0, y1 in ((-0.5 * sy, y_grid), (-y_grid, 0.5 * sy)):
            boxes.append(_piece_box(-0.5 * sx, 0.5 * sx, y0, y1, 0.0, 0.0, base))
        for x0, x1 in ((-0.5 * sx, -0.5 * sx + x_end), (0.5 * sx - x_end, 0.5 * sx)):
            boxes.append(_piece_box(x0, x1, y_grid, -y_grid, 0.0, 0.0, base))
    return tuple(boxes)


def rough_blocks(cfg: TerrainConfig) -> tuple[RoughBlock, ...]:
    """One :class:`RoughBlock` per rough patch, column by column and row by row within a column:
    its samples of :func:`generate_heights`, edge samples included (they are the neighbours'
    edges, as the height query has them). A heightfield per patch, not per column, keeps a sole's
    collision within half a patch of its heightfield's centre (module docstring)."""
    b, bx = int(round(cfg.border / cfg.resolution)), int(round((cfg.border + cfg.run_out) / cfg.resolution))
    pl, pw = int(round(cfg.patch_length / cfg.resolution)), int(round(cfg.patch_width / cfg.resolution))
    return tuple(RoughBlock(slice(b + row * pw, b + (row + 1) * pw + 1), slice(bx + col * pl, bx + (col + 1) * pl + 1))
                 for col, p in enumerate(cfg.patches) if isinstance(p, RoughPatch) for row in range(cfg.num_rows))


def terrain_height(cfg: TerrainConfig, heights: np.ndarray, x, y) -> np.ndarray:
    """Ground height [m] at world (x, y) (arrays broadcast), on MuJoCo's triangulation of the
    heightfield ``heights`` (:func:`generate_heights` of ``cfg``). Points outside the heightfield
    take the height of its nearest edge point (the flat border's 0 for a generated terrain)."""
    nr, nc = heights.shape
    res = cfg.resolution
    fx = (np.asarray(x, dtype=np.float64) + 0.5 * cfg.size[0]) / res
    fy = (np.asarray(y, dtype=np.float64) + 0.5 * cfg.size[1]) / res
    fx, fy = np.clip(fx, 0.0, nc - 1.0), np.clip(fy, 0.0, nr - 1.0)
    c = np.minimum(np.floor(fx).astype(int), nc - 2)
    r = np.minimum(np.floor(fy).astype(int), nr - 2)
    tx, ty = fx - c, fy - r
    h00, h10 = heights[r, c], heights[r, c + 1]          # h10: one column (x) further
    h01, h11 = heights[r + 1, c], heights[r + 1, c + 1]  # h01: one row (y) further
    lower = h00 + tx * (h10 - h00) + ty * (h11 - h10)    # triangle (r,c), (r,c+1), (r+1,c+1): tx >= ty
    upper = h00 + ty * (h01 - h00) + tx * (h11 - h01)    # triangle (r,c), (r+1,c+1), (r+1,c): ty > tx
    return np.where(tx >= ty, lower, upper)


def speed_caps(cfg: TerrainConfig) -> np.ndarray:
    """Command speed cap [m/s] of each patch, float64 (num_rows, num_cols); inf where its
    ``max_speed`` is None. While the pelvis is over patch (row, col) the planar command
    |(v_x, v_y)| is held to at most this (:func:`capped_command`); on the border and the run-out
    it is free. A blind policy cannot see the ground: without caps it is commanded the same
    speeds on every patch and may settle on one slow gait for all of them; with caps, fast
    commands come on easy ground only, as an operator would give them."""
    caps = np.full((cfg.num_rows, cfg.num_cols), np.inf)
    for col, p in enumerate(cfg.patches):
        if p.max_speed is not None:
            caps[:, col] = [level_value(p.max_speed, row, cfg.num_rows) for row in range(cfg.num_rows)]
    return caps


def has_speed_caps(cfg: Optional[TerrainConfig]) -> bool:
    """Whether some patch of ``cfg`` caps the command (:func:`speed_caps` has a finite entry); False
    on the plane (None)."""
    return cfg is not None and any(p.max_speed is not None for p in cfg.patches)


def speed_cap(cfg: TerrainConfig, x, y, caps: Optional[np.ndarray] = None) -> np.ndarray:
    """Command speed cap [m/s] at terrain-frame (x, y) (arrays broadcast): the cap of the patch
    that holds the point (:func:`speed_caps`, or ``caps`` where the caller holds them already; a
    point on a shared edge belongs to the later patch), inf off the grid."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    c0 = cfg.patch_centre(0, 0)
    col = np.floor((x - c0[0]) / cfg.patch_length + 0.5).astype(int)
    row = np.floor((y - c0[1]) / cfg.patch_width + 0.5).astype(int)
    inside = (col >= 0) & (col < cfg.num_cols) & (row >= 0) & (row < cfg.num_rows)
    caps = speed_caps(cfg) if caps is None else caps
    return np.where(inside, caps[np.clip(row, 0, cfg.num_rows - 1), np.clip(col, 0, cfg.num_cols - 1)], np.inf)


def capped_command(vx, vy, cap):
    """(v_x, v_y) [m/s] scaled down to planar speed ``cap`` where faster (arrays broadcast): the
    direction is kept, a command within the cap is unchanged."""
    vx, vy, cap = (np.asarray(a, dtype=np.float64) for a in (vx, vy, cap))
    speed = np.hypot(vx, vy)
    f = np.where(speed > cap, cap / np.where(speed > 0.0, speed, 1.0), 1.0)
    return vx * f, vy * f


# ------------------------------------------------------------------ worlds on patches

def initial_levels(cfg: TerrainConfig, num_envs: int) -> np.ndarray:
    """Row of each world at the start (int32 (N,)): with the curriculum ``w % (max_init_level + 1)``,
    without it ``w % num_rows`` (every level alike)."""
    n = cfg.max_init_level + 1 if cfg.curriculum else cfg.num_rows
    return (np.arange(num_envs) % n).astype(np.int32)


def world_columns(cfg: TerrainConfig, num_envs: int) -> np.ndarray:
    """Column (patch type) of each world, fixed for the run (int32 (N,)): ``w * num_cols // N``,
    equal blocks of consecutive worlds per type."""
    return (np.arange(num_envs) * cfg.num_cols // num_envs).astype(np.int32)


def curriculum_levels(levels, distance, commanded_distance, fell, num_rows: int, patch_length: float,
                      random_rows) -> np.ndarray:
    """New rows at a reset (NumPy reference of the Warp kernel): one row harder where the world got
    farther than ``patch_length / 2`` [m] from its spawn point without falling; one row easier where
    it fell or covered less than half its ``commanded_distance`` (integral of |commanded planar
    speed| over the episode [m]); else unchanged. A world promoted past the top row goes to its
    entry of ``random_rows`` (one row per world, drawn uniformly in 0 .. num_rows - 1: the kernel's
    draws), as legged_gym and Isaac Lab send a robot that solved the last row, so that solved worlds
    spread over the grid instead of piling up on the top row; row 0 keeps a world that keeps
    failing. ValueError for rows outside the grid."""
    levels = np.asarray(levels, dtype=np.int64)
    random_rows = np.asarray(random_rows, dtype=np.int64)
    for name, rows in (("levels", levels), ("random_rows", random_rows)):
        if rows.shape != levels.shape or (rows.size and (rows.min() < 0 or rows.max() >= num_rows)):
            got = f"[{rows.min()}, {rows.max()}]" if rows.size else "none"
            raise ValueError(f"curriculum {name} must be {levels.shape} rows in 0..{num_rows - 1}, got shape "
                             f"{rows.shape} in {got}")
    distance = np.asarray(distance, dtype=np.float64)
    fell = np.asarray(fell, dtype=bool)
    up = (distance > 0.5 * patch_length) & ~fell
    down = ~up & (fell | (distance < 0.5 * np.asarray(commanded_distance, dtype=np.float64)))
    new = np.maximum(levels + up.astype(np.int64) - down.astype(np.int64), 0)
    return np.where(new >= num_rows, random_rows, new).astype(np.int32)


class Ground:
    """The ground of a task in NumPy (C MuJoCo rollouts, tests): ``height(x, y)``, the command a
    pelvis there gets and the spawn point of a world; ``Ground(None)`` is the flat plane (height 0,
    no speed cap, spawn at the origin)."""

    def __init__(self, cfg: Optional[TerrainConfig]) -> None:
        self.cfg = cfg
        self.heights = None if cfg is None else generate_heights(cfg)
        self.caps = None if cfg is None else speed_caps(cfg)
        self._capped = has_speed_caps(cfg)

    def height(self, x, y) -> float:
        """Ground height [m] at world (x, y) (:func:`terrain_height`)."""
        return 0.0 if self.cfg is None else float(terrain_height(self.cfg, self.heights, x, y))

    def command(self, x: float, y: float, command) -> np.ndarray:
        """``command`` (v_x [, v_y [, yaw rate]]) as the Warp environment gives it to a pelvis at world
        (x, y): its planar part held to the patch's speed cap (:func:`speed_cap`, :func:`capped_command`);
        unchanged on the plane and off capped patches. float64 (len(command),)."""
        c = np.array(command, dtype=np.float64).reshape(-1)
        if self._capped:
            vx, vy = capped_command(c[0], c[1] if c.size > 1 else 0.0, speed_cap(self.cfg, x, y, self.caps))
            c[0] = vx
            if c.size > 1:
                c[1] = vy
        return c

    def spawn(self, world: int, num_envs: int) -> np.ndarray:
        """(x, y, ground height) [m] where ``world`` of ``num_envs`` starts: the centre of its patch
        (``initial_levels``, ``world_columns``), as the Warp environment places it."""
        if self.cfg is None:
            return np.zeros(3)
        x, y = self.cfg.patch_centre(initial_levels(self.cfg, num_envs)[world], world_columns(self.cfg, num_envs)[world])
        return np.array([x, y, self.height(x, y)])


# ------------------------------------------------------------------ presets

def _test(patch: Patch) -> TerrainConfig:
    """A one-patch test terrain: 40 m of it along x, then 15 m of flat run-out (20 s at 6 km/h from
    the centre, 33 m, stays on the ground)."""
    return TerrainConfig(patches=(patch,), patch_length=40.0, patch_width=4.0, border=2.0, run_out=15.0,
                         platform=1.0, resolution=0.05)


def _training(**caps: Range) -> TerrainConfig:
    """The training grid of ``wbc_terrain``; ``caps``: ``max_speed`` of the slope, stairs and rough patches."""
    return TerrainConfig(
        patches=(FlatPatch(), SlopePatch(up=True, max_speed=caps.get("slope")),
                 SlopePatch(up=False, max_speed=caps.get("slope")), StairsPatch(up=True, max_speed=caps.get("stairs")),
                 StairsPatch(up=False, max_speed=caps.get("stairs")), RoughPatch(max_speed=caps.get("rough"))),
        num_rows=10, patch_length=8.0, patch_width=8.0, border=2.0, run_out=40.0, curriculum=True, max_init_level=2,
        geometry="boxes")


TERRAINS: dict[str, TerrainConfig] = {
    "slope_up_10deg": _test(SlopePatch(angle_deg=(10.0, 10.0), up=True)),
    "slope_down_10deg": _test(SlopePatch(angle_deg=(10.0, 10.0), up=False)),
    "steps_up_6cm": _test(StairsPatch(step_height=(0.06, 0.06), step_depth=0.3, up=True)),
    "steps_down_6cm": _test(StairsPatch(step_height=(0.06, 0.06), step_depth=0.3, up=False)),
    "rough_3cm": _test(RoughPatch(amplitude=(0.03, 0.03))),
    "flat_heightfield": _test(FlatPatch()),
    "training": _training(),
    "training_capped": _training(slope=(2.78, 1.67), stairs=(2.78, 1.67), rough=(2.78, 1.67)),
}
"""Named terrains (``EnvConfig.terrain`` / ``--env terrain=NAME``): the fixed test terrains of
evaluations (one patch, full difficulty); ``flat_heightfield``, their layout at height 0, the
control that separates what a heightfield's contacts do from what the terrain's shape does (as
``geometry="boxes"`` it is the plane); the training grid of ``wbc_terrain`` (10 levels:
slopes 0-10 deg, steps 0-6 cm, rough +-0-3 cm; curriculum on), built as boxes (module docstring);
and ``training_capped``, the same grid with command speed caps (:func:`speed_caps`) on its slopes,
stairs and rough ground, from 10 km/h on row 0 to 6 km/h on the last row, the top speed of the
schedule the terrain targets judge (b); flat patches stay free."""
TEST_TERRAINS = ("slope_up_10deg", "slope_down_10deg", "steps_up_6cm", "steps_down_6cm", "rough_3cm")


def terrain_preset(name: str) -> TerrainConfig:
    """The terrain of :data:`TERRAINS` called ``name``; one-line ValueError for an unknown name."""
    if name not in TERRAINS:
        raise ValueError(f"unknown terrain {name!r}; known: {', '.join(TERRAINS)}")
    return TERRAINS[name]


__all__ = ["FlatPatch", "SlopePatch", "StairsPatch", "RoughPatch", "PATCH_TYPES", "TerrainConfig", "TERRAINS",
           "GEOMETRIES", "GroundBox", "RoughBlock", "ground_base", "ground_boxes", "rough_blocks",
           "TEST_TERRAINS", "terrain_preset", "level_value", "generate_heights", "terrain_height", "initial_levels",
           "world_columns", "curriculum_levels", "speed_caps", "has_speed_caps", "speed_cap", "capped_command", "Ground"]
