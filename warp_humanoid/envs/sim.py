"""mujoco_warp model/data for N worlds: buffer sizing from the model, the physics substeps,
the on-device overflow flag and CUDA-graph capture of a whole control step."""

from __future__ import annotations

import importlib
import math
import os
from typing import Callable, Optional

import mujoco
import mujoco_warp as mjw
import numpy as np
import warp as wp

from warp_humanoid.envs.broadphase import BROADPHASES, DEFAULT_BROADPHASE, check_broadphase
from warp_humanoid.envs.integrator import DEFAULT_INTEGRATOR
from warp_humanoid.envs.kernel_pruning import select_kernels
from warp_humanoid.envs.terrain_model import task_model

wp.set_module_options({"enable_backward": False})  # never differentiated: no adjoint code, half the compile time

# Overflow bits that mean dropped contacts or constraint rows (solver iteration caps are not
# errors: Newton stops at its cap with a usable solution).
FATAL_OVERFLOW = int(mjw.OverflowType.NEFC | mjw.OverflowType.NJMAX_NNZ | mjw.OverflowType.BROADPHASE
                     | mjw.OverflowType.NARROWPHASE | mjw.OverflowType.CCD | mjw.OverflowType.NVMAX)
# Our own bits (above mujoco_warp's) in the sticky flag.
OWN_NACON_BIT = 1 << 20
OWN_NEFC_BIT = 1 << 21


# The named Warp modules whose kernels one control step of HumanoidVecEnv launches (one source
# of truth for preload_step_modules; tests/envs/test_env.py checks it against what a step launches).
STEP_MODULES = tuple(f"mujoco_warp._src.{n}" for n in ("forward", "smooth", "passive", "solver", "support", "constraint")) \
    + tuple(f"warp_humanoid.{n}" for n in ("envs.step_kernels", "envs.sim", "envs.observations", "robot.geometry",
                                           "envs.rewards.kernels", "envs.resets"))
# Launched only while an evaluation records at the physics rate (envs/substep_recorder.py), never in training.
OPTIONAL_STEP_MODULES = ("warp_humanoid.envs.substep_recorder",)
# Launched only by a step with ``integrator="implicitfast"`` (envs/integrator.py): mujoco_warp's
# velocity derivative of the damping, which the default Euler step never needs.
IMPLICIT_STEP_MODULES = ("mujoco_warp._src.derivative",)
_preloaded_devices: set[str] = set()


def preload_step_modules(device: wp.context.Device | str, max_workers: Optional[int] = None) -> None:
    """Compile/load the Warp modules of :data:`STEP_MODULES` on ``device`` in parallel, once per
    device per process (later calls return at once).

    Cold start: with an empty kernel cache Warp compiles each module lazily at its first launch,
    one after the other. Measured on a 2-core CPU machine (Warp CPU device, ``wbc_varying``, 4
    worlds): make_env + the first step compile 52 modules serially, 42 s of module loads; these
    12 named modules take 25.6 s of it, and ``wp.force_load`` of them with 2 workers 16.4 s
    (nothing is compiled twice). The other 40 are mujoco_warp's per-call generated kernels, which
    cannot be preloaded. (``wp.force_load`` of every imported module would compile 46 named
    modules, most never launched: 6x the work.) End to end, make_env + first step went from 39-42 s
    to 34-35 s there (same 52 compiles). With a warm cache this only loads the cached binaries, as
    the first launches would have. ``HumanoidVecEnv`` calls it before building its Simulation.

    ``max_workers``: threads compiling at once; default ``min(os.cpu_count(), len(STEP_MODULES))``.

    CPU devices only; on a CUDA device this returns without loading anything. Measured on one
    NVIDIA H200: after ``wp.force_load`` of these modules
    with 12 threads, the environment's CUDA-graph capture fails (Warp CUDA error 906, a memset on
    the legacy stream while a stream is captured); with one thread, or without the preload, it
    succeeds. Their parallel compile took 18.0 s there against 31.2 s one after another. On CUDA
    ``envs/precompile.py`` compiles every module of the step, the generated ones too, in worker
    processes instead.
    """
    device = wp.get_device(device)
    if device.is_cuda or device.alias in _preloaded_devices:
        return
    for name in STEP_MODULES:
        importlib.import_module(name)   # registers its kernels (get_module of an unimported name is empty)
    modules = [wp.get_module(name) for name in STEP_MODULES]
    if max_workers is None:
        max_workers = min(os.cpu_count() or 1, len(modules))
    wp.force_load(device, modules=modules, max_workers=max_workers)
    _preloaded_devices.add(device.alias)


class SimulationOverflowError(RuntimeError):
    """Contacts or constraint rows did not fit the allocated buffers (they would be dropped)."""


def _rows_per_contact(mjm: mujoco.MjModel, condim: int) -> int:
    if condim == 1:
        return 1
    return 2 * (condim - 1) if mjm.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL else condim


HFIELD_CONTACTS_PER_PAIR = 4
"""Contacts mujoco_warp 4.0 writes at most for one heightfield-geom pair (``collision_convex``'s
heightfield kernel: the deepest prism contact and up to three spread around it)."""


GROUND_BOXES_TOUCHED = 4
"""Most boxes of a box terrain (``terrain.ground_boxes``) that one sole sphere touches at once: the
boxes tile the ground in strips at least a tread (0.3 m) wide, far wider than a sole sphere, so at
most the four around a corner where two strips of two rows meet."""

GROUND_HFIELDS_TOUCHED = 4
"""Most of the world's heightfields that one sole sphere touches at once: a box terrain gives each
rough patch its own (``terrain.rough_blocks``), and patches are metres wide, so at most the four
around a patch corner."""


def _contacts_per_pair(t1: int, t2: int) -> int:
    """Upper bound of contacts MuJoCo generates for one geom pair of these types."""
    G = mujoco.mjtGeom
    types = {t1, t2}
    if G.mjGEOM_HFIELD in types:
        return HFIELD_CONTACTS_PER_PAIR
    if G.mjGEOM_SPHERE in types:
        return 1
    if G.mjGEOM_CAPSULE in types and G.mjGEOM_PLANE in types:
        return 2
    return 8  # box/mesh pairs (mjMAXCONPAIR bound used by MuJoCo is 50; our model has none)


def colliding_pairs(mjm: mujoco.MjModel) -> list[tuple[int, int]]:
    """Geom pairs that pass MuJoCo's contype/conaffinity filter (different, non-welded bodies,
    parent-child filtered as MuJoCo does by default) plus explicit <pair>s."""
    pairs = []
    body_weld = mjm.body_weldid
    for i in range(mjm.ngeom):
        for j in range(i + 1, mjm.ngeom):
            ci, ai, cj, aj = mjm.geom_contype[i], mjm.geom_conaffinity[i], mjm.geom_contype[j], mjm.geom_conaffinity[j]
            if not ((ci & aj) or (cj & ai)):
                continue
            bi, bj = mjm.geom_bodyid[i], mjm.geom_bodyid[j]
            if body_weld[bi] == body_weld[bj]:
                continue
            pi, pj = body_weld[mjm.body_parentid[body_weld[bi]]], body_weld[mjm.body_parentid[body_weld[bj]]]
            if not (mjm.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT):
                if (pi == body_weld[bj] and body_weld[bj] != 0) or (pj == body_weld[bi] and body_weld[bi] != 0):
                    continue
            pairs.append((i, j))
    for p in range(mjm.npair):
        pairs.append((int(mjm.pair_geom1[p]), int(mjm.pair_geom2[p])))
    return pairs


def worst_case_sizes(mjm: mujoco.MjModel) -> tuple[int, int]:
    """(contacts, constraint rows) per world in the worst case: every colliding pair in contact,
    every equality row, every joint limit active and every dof with friction loss. Of the world's
    box geoms (a box terrain's) a geom touches at most ``GROUND_BOXES_TOUCHED``, of its
    heightfields at most ``GROUND_HFIELDS_TOUCHED``."""
    G = mujoco.mjtGeom
    caps = {int(G.mjGEOM_BOX): GROUND_BOXES_TOUCHED, int(G.mjGEOM_HFIELD): GROUND_HFIELDS_TOUCHED}
    ncon, nrows_con = 0, 0
    touched: dict[tuple[int, int], list[tuple[int, int]]] = {}   # (moving geom, static type) -> (contacts, rows)
    for i, j in colliding_pairs(mjm):
        condim = max(int(mjm.geom_condim[i]), int(mjm.geom_condim[j]))
        k = _contacts_per_pair(int(mjm.geom_type[i]), int(mjm.geom_type[j]))
        rows = k * _rows_per_contact(mjm, condim)
        static = [g for g in (i, j) if mjm.body_weldid[mjm.geom_bodyid[g]] == 0 and int(mjm.geom_type[g]) in caps]
        if len(static) == 1:
            moving = j if static[0] == i else i
            touched.setdefault((moving, int(mjm.geom_type[static[0]])), []).append((k, rows))
            continue
        ncon += k
        nrows_con += rows
    for (_, kind), pairs in touched.items():
        worst = sorted(pairs, reverse=True)[:caps[kind]]
        ncon += sum(k for k, _ in worst)
        nrows_con += sum(r for _, r in worst)
    eq_rows = {int(mujoco.mjtEq.mjEQ_CONNECT): 3, int(mujoco.mjtEq.mjEQ_WELD): 6}
    neq_rows = sum(eq_rows.get(int(t), 1) for t in mjm.eq_type)
    nlimit = int(np.sum(mjm.jnt_limited)) + (int(np.sum(mjm.tendon_limited)) if mjm.ntendon else 0)
    nfriction = int(np.sum(mjm.dof_frictionloss > 0))
    return ncon, neq_rows + nrows_con + nlimit + nfriction


class Simulation:
    """``num_envs`` worlds of one model variant on one Warp device.

    ``nconmax``/``njmax`` default to the model's worst case (see :func:`worst_case_sizes`:
    legs: 8 sole contacts; 18 loop-closure rows + 8 x 4 pyramidal contact rows + 30 joint limits
    = 80 rows; on a heightfield terrain up to 4 contacts per sole sphere, 32, of which walking on
    +-3 cm rough ground used at most 10 per world; a box terrain adds up to 4 boxes and 4 rough
    patches' heightfields per sphere) times ``safety``. Overflow is accumulated on device into a sticky flag by
    :meth:`record_overflow` (graph-capturable, no host sync) and raised by :meth:`check_overflow`.
    """

    def __init__(self, variant: str, num_envs: int, device: wp.context.Device, nconmax: Optional[int] = None,
                 njmax: Optional[int] = None, safety: float = 1.5, timestep: Optional[float] = None,
                 batch_fields: tuple[str, ...] = (), prune_kernels: bool = True, terrain=None,
                 integrator: str = DEFAULT_INTEGRATOR, broadphase: str = DEFAULT_BROADPHASE,
                 solver_iterations: Optional[int] = None) -> None:
        """``terrain``: ``EnvConfig.terrain`` (None: the flat plane; ``terrain_model.task_model``).
        ``integrator``: ``EnvConfig.integrator``, set on the model before pruning and ``put_model``.
        ``broadphase``: ``EnvConfig.broadphase`` (``envs/broadphase.py``), set on the device model.
        ``solver_iterations``: ``EnvConfig.solver_iterations`` (None: the model's), set on the model
        before ``put_model``; a cap also silences mujoco_warp's "iterations limit reached" warning,
        which it then reports every step by design.
        ``batch_fields``: model fields that get one row per world (``put_model`` batch sizes,
        the domain randomization's); empty keeps every field shared. ``prune_kernels``:
        ``EnvConfig.prune_kernels`` (:func:`~warp_humanoid.envs.kernel_pruning.select_kernels`)."""
        check_broadphase(broadphase, "broadphase")
        self.variant = variant
        self.num_envs = int(num_envs)
        self.device = device
        self.mjm = task_model(variant, terrain, integrator)
        if timestep is not None:
            self.mjm.opt.timestep = float(timestep)
        if solver_iterations is not None:
            self.mjm.opt.iterations = int(solver_iterations)
        ncon, nrows = worst_case_sizes(self.mjm)
        self.nconmax = int(nconmax) if nconmax is not None else max(1, math.ceil(safety * ncon))
        self.njmax = int(njmax) if njmax is not None else max(1, math.ceil(safety * nrows))
        select_kernels(self.mjm, prune_kernels)
        with wp.ScopedDevice(device):
            self.m = mjw.put_model(self.mjm, {f: self.num_envs for f in batch_fields} or None)
            self.m.opt.broadphase = mjw.BroadphaseType(BROADPHASES[broadphase])
            if solver_iterations is not None:
                self.m.opt.warn_overflow &= ~int(mjw.OverflowType.ITERATIONS)
            self.d = mjw.make_data(self.mjm, nworld=self.num_envs, nconmax=self.nconmax, njmax=self.njmax)
            self.overflow_flag = wp.zeros(1, dtype=wp.int32)
        self.timestep = float(self.mjm.opt.timestep)
        self._scrub_views = self._per_world_float_views()
        # one world's rows as make_data wrote them: what a non-finite entry is replaced by. Entries
        # that no pass rewrites (the world body's frame, hence the ground plane's geom_xmat, and
        # static lights) must get their real values back, not 0.
        self._scrub_clean = [wp.clone(v[0]) for v in self._scrub_views]  # on the device, no host copy

    def _per_world_float_views(self) -> list[wp.array]:
        """(nworld, -1) float32 views of every per-world float array of Data (and its efc)."""
        views = []
        for obj in (self.d, self.d.efc):
            for name in sorted(vars(obj)):
                a = getattr(obj, name, None)
                if not isinstance(a, wp.array) or a.ndim < 1 or a.shape[0] != self.num_envs or a.size == 0:
                    continue
                if getattr(a.dtype, "_wp_scalar_type_", a.dtype) != wp.float32 or not a.is_contiguous:
                    continue
                flat = a.view(wp.float32) if a.dtype != wp.float32 else a
                views.append(flat.reshape((self.num_envs, flat.size // self.num_envs)))
        return views

    def scrub_nonfinite(self, mask: wp.array, flagged: wp.array) -> None:
        """Replace NaN/Inf, in every per-world float array of the worlds that are in ``mask``
        (being reset) and ``flagged`` (int32, non-zero where the state was found non-finite), by
        the value ``make_data`` gave that entry (0 for most; the identity frame of the world body).

        ``reset_data`` resets the state, but mujoco_warp's forward pass reads some derived arrays
        before rewriting them (``cvel``/``cdof_dot`` were observed), so a NaN of a diverged world
        would survive its reset; finite values are left untouched. A world that ended normally
        has finite data (a non-finite derived value reaches qacc and so qvel within a substep,
        which flags the world), so only flagged worlds walk their rows, one thread per world;
        the others cost one read of each flag."""
        for v, clean in zip(self._scrub_views, self._scrub_clean):
            wp.launch(_scrub_kernel, self.num_envs, inputs=[mask, flagged, clean], outputs=[v], device=self.device)

    @property
    def naconmax(self) -> int:
        return int(self.d.naconmax)

    def step(self, nsteps: int, after_substep: Optional[Callable[[int], None]] = None) -> None:
        """``nsteps`` physics steps of every world (ctrl held); ``after_substep(i)``, if given, runs
        after step i (device launches only, e.g. ``SubstepRecorder.record``)."""
        for i in range(nsteps):
            mjw.step(self.m, self.d)
            if after_substep is not None:
                after_substep(i)

    def record_overflow(self) -> None:
        """OR this step's overflow state of every world into the sticky flag (device only)."""
        wp.launch(_record_overflow_kernel, self.num_envs,
                  inputs=[self.d.overflow, self.d.nacon, self.d.nefc, self.naconmax, self.njmax, FATAL_OVERFLOW],
                  outputs=[self.overflow_flag], device=self.device)

    def clear_overflow(self) -> None:
        self.overflow_flag.zero_()

    def check_overflow(self) -> None:
        """Raise :class:`SimulationOverflowError` if any recorded step overflowed (host sync)."""
        flag = int(self.overflow_flag.numpy()[0])
        if flag == 0:
            return
        names = [t.name for t in mjw.OverflowType if t.value and t.value & flag and t != mjw.OverflowType.ALL]
        if flag & OWN_NACON_BIT:
            names.append("nacon > naconmax")
        if flag & OWN_NEFC_BIT:
            names.append("nefc > njmax")
        raise SimulationOverflowError(
            f"mujoco_warp buffer overflow ({', '.join(sorted(set(names)))}): contacts or constraint rows were "
            f"dropped. Allocated nconmax={self.nconmax} per world (naconmax={self.naconmax}), njmax={self.njmax}; "
            "raise EnvConfig.nconmax / njmax / size_safety_factor.")


@wp.kernel
def _record_overflow_kernel(overflow: wp.array(dtype=int), nacon: wp.array(dtype=int), nefc: wp.array(dtype=int),
                            naconmax: int, njmax: int, fatal: int, flag: wp.array(dtype=wp.int32)):
    w = wp.tid()
    bits = overflow[w] & fatal
    if w == 0 and nacon[0] > naconmax:
        bits = bits | 1048576  # OWN_NACON_BIT
    if nefc[w] > njmax:
        bits = bits | 2097152  # OWN_NEFC_BIT
    if bits != 0:
        wp.atomic_or(flag, 0, bits)


@wp.kernel
def _scrub_kernel(mask: wp.array(dtype=wp.bool), flagged: wp.array(dtype=wp.int32), clean: wp.array(dtype=wp.float32),
                  a: wp.array2d(dtype=wp.float32)):
    w = wp.tid()
    if not mask[w] or flagged[w] == 0:
        return
    for i in range(a.shape[1]):
        if not wp.isfinite(a[w, i]):
            a[w, i] = clean[i]


class ControlStepGraph:
    """Runs ``fn`` (a sequence of Warp launches writing only preallocated arrays), captured once
    as a graph and replayed (CUDA graph on GPU, Warp's CPU capture on the CPU); called directly
    when disabled.

    The first call on CUDA runs ``fn`` eagerly (loads every module), the second captures it;
    ``warmup()`` does the eager run explicitly so that the caller can undo its effect."""

    def __init__(self, fn: Callable[[], None], device: wp.context.Device, enabled: bool = True) -> None:
        self.fn = fn
        self.device = device
        self.enabled = bool(enabled)
        self.graph = None
        self._warm = False

    @property
    def captured(self) -> bool:
        return self.graph is not None

    def warmup(self) -> None:
        with wp.ScopedDevice(self.device):
            self.fn()
        self._warm = True

    def capture(self) -> None:
        if not self.enabled or self.graph is not None:
            return
        with wp.ScopedDevice(self.device):
            with wp.ScopedCapture() as cap:
                self.fn()
        self.graph = cap.graph

    def __call__(self) -> None:
        if self.graph is not None:
            wp.capture_launch(self.graph)
        else:
            with wp.ScopedDevice(self.device):
                self.fn()


__all__ = ["Simulation", "SimulationOverflowError", "ControlStepGraph", "worst_case_sizes", "colliding_pairs",
           "FATAL_OVERFLOW", "STEP_MODULES", "OPTIONAL_STEP_MODULES", "IMPLICIT_STEP_MODULES",
           "preload_step_modules"]
