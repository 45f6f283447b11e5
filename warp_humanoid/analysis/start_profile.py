"""What one start of training compiles: Warp modules, their compile time, their kernels, and
which of those kernels the start launches.

Warp compiles a module whole (every kernel registered in it) at the first launch of any of its
kernels, so a module can cost compile time for kernels that a run never launches. A
:class:`StartRecorder` wraps Warp's module loader (``Module.load`` and its ``Module._compile``)
and its launch entry points (``wp.launch``, ``wp.launch_tiled``) for the duration of a ``with``
block:

* a *load* is one call of ``Module.load`` that reached the kernel cache (already loaded
  executables return before it and are not counted); it *compiled* when Warp's ``_compile``
  found no cached binary and built one. Its kernels are the module's unique kernels of that
  build (generic kernels by overload), named by their mangled symbol ``<key>_<hash8>``;
* a *launch* is a ``wp.launch`` (``wp.launch_tiled`` goes through it) whose kernel entry point
  Warp resolved, so a launch during graph capture (CUDA graph, or Warp's CPU capture) counts:
  the replays of the graph launch the same kernels. Warp's own entry-point queries outside a
  launch (``wp.get_suggested_block_size`` and the like) do not count.

Times are wall-clock seconds [s] per load; loads in parallel threads (``wp.force_load`` with
several workers) overlap, so :attr:`StartTotals.compile_wall_s` (the union of the compile
intervals) can be smaller than the sum. :func:`profile_training_start` runs one start of
training (environment build, control steps with resets, optionally one PPO iteration) under a
recorder; :func:`module_profiles` and :func:`start_totals` turn the record into the report.
"""

from __future__ import annotations

import dataclasses
import os
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Iterator, Optional, Sequence


@dataclass(frozen=True)
class KernelName:
    """A compiled kernel: its Warp key (the Python name) and its mangled symbol ``<key>_<hash8>``."""

    key: str
    symbol: str


@dataclass(frozen=True)
class ModuleLoad:
    """One load of a Warp module that reached the kernel cache."""

    module: str
    module_hash: str
    """First 7 hex digits, as Warp prints them."""
    device: str
    block_dim: int
    compiled: bool
    """True: no cached binary, Warp generated and compiled the code; False: loaded from the cache."""
    load_s: float
    compile_s: float
    """Seconds inside Warp's ``_compile`` (code generation and compiler; a cache hit's check too)."""
    start_s: float
    """Start of ``_compile``, seconds since the recorder started."""
    kernels: tuple[KernelName, ...]


@dataclass(frozen=True)
class ModuleProfile:
    """One Warp module over a start: its loads summed, its kernels and which of them launched."""

    module: str
    loads: int
    compiled_loads: int
    compile_s: float
    """Sum of ``compile_s`` over the compiled loads."""
    load_s: float
    """Sum of ``load_s`` over all loads."""
    kernels: tuple[KernelName, ...]
    """Distinct kernels of its loads, sorted by symbol."""
    launched: tuple[KernelName, ...]
    never_launched: tuple[KernelName, ...]

    def to_dict(self) -> dict[str, Any]:
        def names(ks: Sequence[KernelName]) -> list[str]:
            return [k.symbol for k in ks]

        return {"module": self.module, "loads": self.loads, "compiled_loads": self.compiled_loads,
                "compile_s": round(self.compile_s, 3), "load_s": round(self.load_s, 3),
                "kernels": names(self.kernels), "launched": names(self.launched),
                "never_launched": names(self.never_launched)}


@dataclass(frozen=True)
class StartTotals:
    """Totals of a start over its modules."""

    modules_loaded: int
    kernels_loaded: int
    """Distinct kernels of all loads, compiled or read from the cache."""
    kernels_loaded_never_launched: int
    modules_compiled: int
    kernels_compiled: int
    """Distinct kernels of the compiled loads."""
    kernels_launched: int
    """Of those, launched at least once."""
    kernels_never_launched: int
    compile_s: float
    """Sum over the compiled loads [s]."""
    compile_wall_s: float
    """Union of the compile intervals of the compiled loads [s] (parallel compiles overlap)."""
    compile_s_with_unlaunched: float
    """Compile seconds of the modules that hold at least one never-launched kernel."""
    share_with_unlaunched: float
    """``compile_s_with_unlaunched / compile_s`` (0 when nothing compiled)."""

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        return {k: round(v, 3) if isinstance(v, float) else v for k, v in d.items()}


@dataclass
class StartRecord:
    """What a :class:`StartRecorder` saw: module loads in order, launched kernel symbols by module."""

    loads: list[ModuleLoad] = field(default_factory=list)
    launched: dict[str, set[str]] = field(default_factory=dict)
    """Module name -> mangled symbols launched."""


class StartRecorder:
    """Context manager that records Warp module loads and kernel launches (see the module
    docstring); Warp's functions are restored on exit. Not re-entrant; thread-safe for loads."""

    def __init__(self) -> None:
        self.record = StartRecord()
        self._lock = threading.Lock()
        self._local = threading.local()
        self._saved: list[tuple[Any, str, Any]] = []
        self._t0 = 0.0

    def __enter__(self) -> "StartRecorder":
        import warp as wp
        from warp._src import context

        self._t0 = time.perf_counter()
        self._patch(context.Module, "load", self._wrap_load(context.Module.load))
        self._patch(context.Module, "_compile", self._wrap_compile(context.Module._compile))
        self._patch(context.ModuleExec, "get_kernel_hooks", self._wrap_hooks(context.ModuleExec.get_kernel_hooks))
        launch = self._wrap_launch(context.launch)
        for owner in (wp, context):   # launch_tiled calls context.launch; users call wp.launch
            self._patch(owner, "launch", launch)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        for owner, name, original in reversed(self._saved):
            setattr(owner, name, original)
        self._saved.clear()

    def _patch(self, owner: Any, name: str, replacement: Any) -> None:
        self._saved.append((owner, name, getattr(owner, name)))
        setattr(owner, name, replacement)

    def _wrap_launch(self, original):
        local = self._local

        def launch(*args, **kwargs):
            local.launch_depth = getattr(local, "launch_depth", 0) + 1
            try:
                return original(*args, **kwargs)
            finally:
                local.launch_depth -= 1

        return launch

    def _wrap_hooks(self, original):
        local, record, lock = self._local, self.record, self._lock

        def get_kernel_hooks(module_exec, kernel):
            hooks = original(module_exec, kernel)
            if getattr(local, "launch_depth", 0) > 0:
                symbol = module_exec.get_kernel_mangled_name(kernel)
                with lock:
                    record.launched.setdefault(kernel.module.name, set()).add(symbol)
            return hooks

        return get_kernel_hooks

    def _wrap_compile(self, original):
        local = self._local

        def _compile(module, *args, **kwargs):
            t = time.perf_counter()
            compiled = original(module, *args, **kwargs)
            local.compile = (bool(compiled), t - self._t0, time.perf_counter() - t)
            return compiled

        return _compile

    def _wrap_load(self, original):
        local, record, lock = self._local, self.record, self._lock

        def load(module, device, block_dim=None, *args, **kwargs):
            outer = getattr(local, "compile", None)
            local.compile = None
            t = time.perf_counter()
            try:
                module_exec = original(module, device, block_dim, *args, **kwargs)
                load_s = time.perf_counter() - t
                compile_info = local.compile
                if compile_info is not None and module_exec is not None:
                    load_record = _module_load(module, module_exec, compile_info, load_s)
                    with lock:
                        record.loads.append(load_record)
                return module_exec
            finally:
                local.compile = outer

        return load


def _module_load(module, module_exec, compile_info: tuple[bool, float, float], load_s: float) -> ModuleLoad:
    """The :class:`ModuleLoad` of ``module`` just loaded as ``module_exec``."""
    compiled, start_s, compile_s = compile_info
    hasher = module.hashers.get(module_exec.block_dim)
    kernels = () if hasher is None else tuple(sorted(
        {KernelName(k.key, k.get_mangled_name(kernel_hash=h)) for h, k in hasher.unique_kernels.items()},
        key=lambda k: k.symbol))
    return ModuleLoad(module=module.name, module_hash=(module_exec.module_hash or b"").hex()[:7],
                      device=str(module_exec.device), block_dim=int(module_exec.block_dim), compiled=compiled,
                      load_s=load_s, compile_s=compile_s, start_s=start_s, kernels=kernels)


def module_profiles(record: StartRecord) -> list[ModuleProfile]:
    """One :class:`ModuleProfile` per module name of ``record``, by compile time, longest first
    (then by load time, for a warm start)."""
    by_name: dict[str, list[ModuleLoad]] = {}
    for load in record.loads:
        by_name.setdefault(load.module, []).append(load)
    out = []
    for name, loads in by_name.items():
        kernels = sorted({k for load in loads for k in load.kernels}, key=lambda k: k.symbol)
        launched_symbols = record.launched.get(name, set())
        launched = tuple(k for k in kernels if k.symbol in launched_symbols)
        never = tuple(k for k in kernels if k.symbol not in launched_symbols)
        compiled = [load for load in loads if load.compiled]
        out.append(ModuleProfile(module=name, loads=len(loads), compiled_loads=len(compiled),
                                 compile_s=sum(load.compile_s for load in compiled),
                                 load_s=sum(load.load_s for load in loads), kernels=tuple(kernels),
                                 launched=launched, never_launched=never))
    return sorted(out, key=lambda p: (-p.compile_s, -p.load_s, p.module))


def interval_union_s(intervals: Sequence[tuple[float, float]]) -> float:
    """Total length of the union of ``(start, end)`` intervals."""
    total, end = 0.0, float("-inf")
    for a, b in sorted(intervals):
        if b <= end:
            continue
        total += b - max(a, end)
        end = b
    return total


def start_totals(record: StartRecord, profiles: Optional[Sequence[ModuleProfile]] = None) -> StartTotals:
    """The :class:`StartTotals` of ``record`` (``profiles``: its :func:`module_profiles`, if at hand).
    Kernels are counted over the compiled loads only, so a warm start counts none."""
    profiles = module_profiles(record) if profiles is None else profiles
    compiled = [p for p in profiles if p.compiled_loads]
    compiled_kernels = [(p, k) for p in compiled for k in
                        {k for load in record.loads if load.module == p.module and load.compiled for k in load.kernels}]
    launched_symbols = record.launched
    n_launched = sum(1 for p, k in compiled_kernels if k.symbol in launched_symbols.get(p.module, ()))
    compile_s = sum(p.compile_s for p in compiled)
    with_unlaunched = sum(p.compile_s for p in compiled if p.never_launched)
    wall = interval_union_s([(load.start_s, load.start_s + load.compile_s) for load in record.loads if load.compiled])
    return StartTotals(modules_loaded=len(profiles), kernels_loaded=sum(len(p.kernels) for p in profiles),
                       kernels_loaded_never_launched=sum(len(p.never_launched) for p in profiles),
                       modules_compiled=len(compiled),
                       kernels_compiled=len(compiled_kernels), kernels_launched=n_launched,
                       kernels_never_launched=len(compiled_kernels) - n_launched, compile_s=compile_s,
                       compile_wall_s=wall, compile_s_with_unlaunched=with_unlaunched,
                       share_with_unlaunched=with_unlaunched / compile_s if compile_s > 0 else 0.0)


def kernel_keys(kernels: Sequence[KernelName]) -> str:
    """Comma-separated Warp keys of ``kernels``; a key compiled in several variants gets `` xN``."""
    counts: dict[str, int] = {}
    for k in kernels:
        counts[k.key] = counts.get(k.key, 0) + 1
    return ", ".join(k if n == 1 else f"{k} x{n}" for k, n in sorted(counts.items()))


def profile_table(profiles: Sequence[ModuleProfile], totals: StartTotals, limit: Optional[int] = None) -> str:
    """The stdout table: module, compile s, kernels, launched, never launched (keys), then totals."""
    rows = list(profiles)[:limit] if limit else list(profiles)
    width = max([len("module")] + [len(p.module) for p in rows])
    lines = [f"{'module':<{width}}  compile_s  kernels  launched  never launched"]
    for p in rows:
        lines.append(f"{p.module:<{width}}  {p.compile_s:9.2f}  {len(p.kernels):7d}  {len(p.launched):8d}  "
                     f"{kernel_keys(p.never_launched) or '-'}")
    if limit and len(profiles) > limit:
        lines.append(f"... {len(profiles) - limit} more modules (all of them in the JSON)")
    t = totals
    lines.append(f"modules loaded {t.modules_loaded} ({t.kernels_loaded} kernels, {t.kernels_loaded_never_launched} "
                 f"never launched), compiled {t.modules_compiled}; kernels compiled "
                 f"{t.kernels_compiled}, launched {t.kernels_launched}, never launched {t.kernels_never_launched}; "
                 f"compile {t.compile_s:.1f} s summed ({t.compile_wall_s:.1f} s wall), "
                 f"{100 * t.share_with_unlaunched:.0f}% of it in modules with never-launched kernels")
    return "\n".join(lines)


@contextmanager
def kernel_cache(path: str) -> Iterator[None]:
    """Point Warp's kernel cache at ``path`` inside the block (restored after), as
    ``WARP_CACHE_PATH=path`` does: Warp keeps its binaries in ``path/<warp version>``. Before Warp
    initialises this sets the variable, which initialisation reads; after, it re-initialises the
    cache directory, which every later module load reads."""
    import sys

    os.makedirs(path, exist_ok=True)
    previous_env = os.environ.get("WARP_CACHE_PATH")
    os.environ["WARP_CACHE_PATH"] = path
    config, build = sys.modules.get("warp.config"), sys.modules.get("warp._src.build")
    initialised = config is not None and build is not None and config.kernel_cache_dir is not None
    if initialised:
        previous = (config.kernel_cache_dir, build._resolved_kernel_cache_dir)
        build.init_kernel_cache(path)
    try:
        yield
    finally:
        if previous_env is None:
            os.environ.pop("WARP_CACHE_PATH", None)
        else:
            os.environ["WARP_CACHE_PATH"] = previous_env
        if initialised:
            config.kernel_cache_dir, build._resolved_kernel_cache_dir = previous


@dataclass
class StartRun:
    """One profiled start: what ran, its phase times [s] and the record."""

    task: str
    num_envs: int
    device: str
    steps: int
    ppo_iteration: bool
    cache_dir: str
    cache_was_empty: bool
    phases_s: dict[str, float]
    record: StartRecord

    def to_dict(self) -> dict[str, Any]:
        profiles = module_profiles(self.record)
        return {"task": self.task, "num_envs": self.num_envs, "device": self.device, "steps": self.steps,
                "ppo_iteration": self.ppo_iteration, "cache_was_empty": self.cache_was_empty,
                "phases_s": {k: round(v, 3) for k, v in self.phases_s.items()},
                "totals": start_totals(self.record, profiles).to_dict(),
                "modules": [p.to_dict() for p in profiles],
                "loads": [{"module": load.module, "hash": load.module_hash, "device": load.device,
                           "block_dim": load.block_dim, "compiled": load.compiled, "load_s": round(load.load_s, 3),
                           "compile_s": round(load.compile_s, 3), "start_s": round(load.start_s, 3)}
                          for load in self.record.loads]}


def fast_recipe_env_config(task: str, num_envs: int, seed: int = 0):
    """The EnvConfig that ``train --preset fast`` builds for ``task`` with ``num_envs`` worlds."""
    from warp_humanoid.envs.registry import make_task_config, task_recipe

    return task_recipe(task, "fast").env.apply(make_task_config(task, num_envs=num_envs, seed=seed))


def profile_training_start(task: str, num_envs: int = 8, device: str = "cpu", steps: int = 30,
                           ppo_iteration: bool = True, cache_dir: Optional[str] = None, seed: int = 0,
                           prune_kernels: bool = True) -> StartRun:
    """Profile one start of ``train --preset fast`` of ``task``: build the environment of the fast
    recipe with ``num_envs`` worlds on ``device``, take ``steps`` control steps of uniform random
    actions in [-1, 1] (terminations reset their worlds inside the step), reset every world, and
    with ``ppo_iteration`` run one PPO iteration of the fast preset. ``cache_dir``: Warp's kernel
    cache for the run (None: a fresh temporary directory, i.e. a cold start). ``prune_kernels``:
    ``EnvConfig.prune_kernels`` of the environment (envs/kernel_pruning.py)."""
    import tempfile

    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise ValueError(f"steps must be an int >= 0, got {steps!r}")
    tmp = None
    if cache_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="warp_cache_")
        cache_dir = tmp.name
    empty = not os.path.isdir(cache_dir) or not any(os.scandir(cache_dir))
    phases: dict[str, float] = {}
    try:
        with kernel_cache(cache_dir):
            t = time.perf_counter()
            import torch
            import warp as wp  # noqa: F401

            import warp_humanoid.envs.vec_env  # noqa: F401
            from warp_humanoid.envs.make import build_env
            phases["imports"] = time.perf_counter() - t
            cfg = dataclasses.replace(fast_recipe_env_config(task, num_envs, seed), prune_kernels=prune_kernels)
            with StartRecorder() as recorder:
                t = time.perf_counter()
                env = build_env(cfg, device)
                env.get_observations()
                phases["environment"] = time.perf_counter() - t
                t = time.perf_counter()
                gen = torch.Generator(device=env.device).manual_seed(seed)
                for _ in range(steps):
                    env.step(torch.rand(env.num_envs, env.num_actions, generator=gen, device=env.device) * 2 - 1)
                env.reset()
                phases["steps"] = time.perf_counter() - t
                if ppo_iteration:
                    t = time.perf_counter()
                    one_ppo_iteration(env, task, device)
                    phases["ppo_iteration"] = time.perf_counter() - t
    finally:
        if tmp is not None:
            tmp.cleanup()
    return StartRun(task=task, num_envs=num_envs, device=device, steps=steps, ppo_iteration=ppo_iteration,
                    cache_dir=cache_dir, cache_was_empty=empty, phases_s=phases, record=recorder.record)


def one_ppo_iteration(env, task: str, device: str) -> None:
    """One learning iteration (collection and update) of the fast preset on ``env``, no logging."""
    from warp_humanoid.envs.registry import task_recipe
    from warp_humanoid.rl.runner import Runner, train_config

    cfg = train_config(task_recipe(task, "fast").agent, env.num_envs, device)
    Runner(env, cfg, log_dir=None, device=device).learn(num_learning_iterations=1)


__all__ = ["KernelName", "ModuleLoad", "ModuleProfile", "StartTotals", "StartRecord", "StartRecorder", "StartRun",
           "module_profiles", "start_totals", "interval_union_s", "kernel_keys", "profile_table", "kernel_cache",
           "fast_recipe_env_config", "profile_training_start", "one_ppo_iteration"]
