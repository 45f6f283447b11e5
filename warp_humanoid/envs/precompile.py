"""Cold start on CUDA: compile every Warp module an environment launches, in parallel processes.

With an empty kernel cache Warp compiles a module at the first launch of one of its kernels, so
building a :class:`~warp_humanoid.envs.vec_env.HumanoidVecEnv` and running its first step compiles
about 53 modules one after another (80 s on an NVIDIA H200, docs/performance.md; 41 of them are
kernels that mujoco_warp generates for the model, which exist only once its ``step`` has built
them, so they cannot be named ahead). Compiling them with threads in the training process broke
the later CUDA-graph capture (Warp CUDA error 906, NVIDIA H200), so here separate worker
processes do it:

1. each worker builds the same environment (few worlds, no graph) with ``Module.load`` replaced
   by a recorder, and runs one reset and one step. Warp's own ``launch`` then does all its usual
   work (block size, generic overloads, zero-size launches skipped) up to loading the module,
   and the recorder notes ``(module, block_dim)`` and returns None, which makes ``launch``
   return without running the kernel. ``wp.capture_while`` / ``wp.capture_if`` are replaced by
   calls of their bodies, whose host loops would otherwise wait on conditions no kernel writes,
   and ``wp.get_suggested_block_size`` (which loads the module on CUDA) by a recorded load.
   No kernel runs, so nothing reads the (unwritten) device data. The environment removes
   mujoco_warp's unused kernels as ``cfg.prune_kernels`` says before anything loads, as the
   training process's does (``envs/kernel_pruning.py``), so the module hashes agree;
2. the workers then take the recorded modules one at a time (an ``O_EXCL`` claim file per
   module, so each is compiled once) and load them for real, which compiles each into Warp's
   kernel cache;
3. the training process, which waited, finds every module in the cache.

Opt-in (``EnvConfig.parallel_compile``, ``train.py --parallel-compile``): on an H100 with 16 cores it lost
11.8 s against Warp's in-process compilation of a fresh ``wbc_varying`` start (docs/performance.md).

A stamp file in Warp's kernel cache directory, named by a hash of what decides the modules
(package and model sources, the environment config with the seed dropped, the Warp,
mujoco_warp and MuJoCo versions, the GPU), lets a warm start skip the workers. A stale stamp
costs only time: Warp's cache stays the authority on what is compiled.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import pickle
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterator, Optional

import warp as wp

from warp_humanoid.envs.config import EnvConfig

WORKER_NUM_ENVS = 64
"""Worlds of a worker's recording environment. The recorded modules do not depend on the world
count (4 and 64 worlds record the same 52 module hashes on the CPU device)."""
_STAMP_DIR = "warp_humanoid_precompiled"


@contextlib.contextmanager
def recording_module_loads() -> Iterator[list[tuple[object, object, Optional[int]]]]:
    """Within the block, ``wp.launch`` records ``(module, device, block_dim)`` instead of loading
    the module and running the kernel; ``capture_while`` / ``capture_if`` run their bodies once.
    Process-global: meant for a worker process, not for a process that runs kernels meanwhile."""
    context = wp._src.context
    records: list[tuple[object, object, Optional[int]]] = []
    warp_suggest = wp.get_suggested_block_size
    saved = context.Module.load, wp.capture_while, wp.capture_if, warp_suggest

    def record_load(module, device, block_dim=None, *args, **kwargs):
        records.append((module, context.runtime.get_device(device), block_dim))
        return None

    def suggest(kernel, device=None):
        return suggested_block_size_unloaded(kernel, context.runtime.get_device(device), records, warp_suggest)

    def body_once(condition, while_body, stream=None, **kwargs):
        while_body(**kwargs)

    def both_branches(condition, on_true=None, on_false=None, stream=None, **kwargs):
        for branch in (on_true, on_false):
            if callable(branch):
                branch(**kwargs)

    context.Module.load, wp.capture_while, wp.capture_if, wp.get_suggested_block_size = (
        record_load, body_once, both_branches, suggest)
    try:
        yield records
    finally:
        context.Module.load, wp.capture_while, wp.capture_if, wp.get_suggested_block_size = saved


def suggested_block_size_unloaded(kernel, device, records: list, warp_suggest) -> tuple[int, int]:
    """``wp.get_suggested_block_size`` while recording. On CUDA Warp's own version loads the
    kernel's module (default block size) to ask the driver for its occupancy, and raises when the
    recording ``load`` returns None; mujoco_warp calls it in every step (its nxn broadphase sizes
    ``max_blocks`` from it), which is why a CUDA cold start compiles that module twice. So: record
    that load (block_dim None, as Warp's call makes it) and return the module's block size and one
    block per SM. The numbers only size launches that the recorder does not run; no module hash
    depends on them in our model's step. On the CPU Warp loads nothing and returns (1, 1)."""
    if not device.is_cuda:
        return warp_suggest(kernel, device)
    records.append((kernel.module, device, None))
    return int(kernel.module.options.get("block_dim", 256)), max(1, int(device.sm_count))


def record_env_modules(cfg: EnvConfig, device: str) -> list[tuple[object, Optional[int]]]:
    """The distinct ``(module, block_dim)`` that building ``cfg``'s environment on ``device``, one
    reset and one step load, in launch order (kernels recorded, none run)."""
    import torch

    from warp_humanoid.envs.vec_env import HumanoidVecEnv

    small = dataclasses.replace(cfg, num_envs=min(cfg.num_envs, WORKER_NUM_ENVS), capture_graph=False,
                                parallel_compile=False)
    with recording_module_loads() as records:
        env = HumanoidVecEnv(small, device)
        env.reset()
        env.step(torch.zeros(env.num_envs, env.num_actions, device=env.device))
    seen: dict[tuple[str, Optional[int]], tuple[object, Optional[int]]] = {}
    for module, _, block_dim in records:
        seen.setdefault((module.name, block_dim), (module, block_dim))
    return list(seen.values())


def _compile_order(item: tuple[object, Optional[int]]) -> tuple[bool, bool]:
    """Longest first, so that no long compile starts last: mujoco_warp's tile-Cholesky kernels
    (about 11 s each on an H200), then the named modules (whole source files), then the rest."""
    name = item[0].name
    return "cholesky" not in name, "__locals__" in name


def _claim(claim_dir: str, module_name: str, block_dim: Optional[int]) -> bool:
    path = os.path.join(claim_dir, re.sub(r"[^A-Za-z0-9_.-]", "_", f"{module_name}-{block_dim}"))
    try:
        os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        return True
    except FileExistsError:
        return False


def compile_claimed(cfg: EnvConfig, device: str, claim_dir: str) -> dict:
    """Worker: record ``cfg``'s modules, then load (compile into the cache) each one it claims."""
    wp.config.quiet = True
    t0 = time.perf_counter()
    items = sorted(record_env_modules(cfg, device), key=_compile_order)
    t1 = time.perf_counter()
    compiled = []
    for module, block_dim in items:
        if _claim(claim_dir, module.name, block_dim):
            module.load(device, block_dim)
            compiled.append(module.name)
    return {"recorded": len(items), "loaded": compiled, "record_s": round(t1 - t0, 2),
            "load_s": round(time.perf_counter() - t1, 2)}


def _source_digest() -> str:
    """Hash of this package's Python sources and the model files (what the kernels come from)."""
    from warp_humanoid.robot.spec import ASSETS_DIR

    h = hashlib.sha256()
    package = Path(__file__).resolve().parents[1]
    for path in sorted(package.rglob("*.py")) + sorted(Path(ASSETS_DIR).glob("*")):
        if path.is_file():
            h.update(str(path.relative_to(path.parents[1])).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def stamp_path(cfg: EnvConfig, device: str) -> Path:
    """Stamp file that marks ``cfg``'s modules as compiled for ``device`` in Warp's kernel cache."""
    import mujoco
    import mujoco_warp

    dev = wp.get_device(device)
    key = json.dumps({"cfg": repr(dataclasses.replace(cfg, seed=0)), "src": _source_digest(),
                      "warp": wp.config.version, "mujoco_warp": getattr(mujoco_warp, "__version__", "?"),
                      "mujoco": mujoco.__version__, "device": [dev.name, dev.arch], "mode": wp.config.mode})
    return Path(wp.config.kernel_cache_dir) / _STAMP_DIR / hashlib.sha256(key.encode()).hexdigest()[:32]


def compile_in_workers(cfg: EnvConfig, device: str, workers: int, timeout_s: float = 300.0) -> dict:
    """Run ``workers`` worker processes that compile ``cfg``'s modules for ``device`` into Warp's
    kernel cache (any device; the workers inherit this process's environment, so
    ``WARP_CACHE_PATH`` too). Workers still running after ``timeout_s`` (all of them together;
    the serial cold start takes about 80 s on an H200) are killed and reported. Returns
    ``{"workers", "modules" (compiled or loaded by the workers), "recorded", "seconds", "errors"}``."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    if not timeout_s > 0:
        raise ValueError(f"timeout_s must be > 0 seconds, got {timeout_s!r}")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="warp_humanoid_claims_") as claim_dir:
        payload = pickle.dumps((cfg, device, claim_dir))
        procs = []
        for i in range(workers):
            log = open(os.path.join(claim_dir, f"worker{i}.log"), "w+b")
            p = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE, stdout=log,
                                 stderr=subprocess.STDOUT)
            p.stdin.write(payload)
            p.stdin.close()
            procs.append((p, log))
        results, errors = [], []
        deadline = time.monotonic() + timeout_s
        for p, log in procs:
            killed = ""
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
                killed = " (killed after the timeout)"
            log.seek(0)
            text = log.read().decode(errors="replace")
            log.close()
            last = text.strip().splitlines()[-1:] or [""]
            if p.returncode == 0 and last[0].startswith("{"):
                results.append(json.loads(last[0]))
            else:
                errors.append(f"worker exit {p.returncode}{killed}: {text[-2000:]}")
    return {"workers": workers, "modules": sum(len(r["loaded"]) for r in results),
            "recorded": max((r["recorded"] for r in results), default=0),
            "seconds": round(time.perf_counter() - t0, 1), "errors": errors}


def precompile_env_modules(cfg: EnvConfig, device: str, workers: Optional[int] = None) -> Optional[dict]:
    """On a CUDA ``device``, unless the stamp says it was done: :func:`compile_in_workers` with
    ``workers`` processes (default: this host's cores over torchrun's ``LOCAL_WORLD_SIZE``, at most
    16), then the stamp. Returns its summary, or None when nothing ran (CPU device, or stamp
    found). A failed worker is reported on stderr, not raised: its modules compile lazily in this
    process as they would have."""
    dev = wp.get_device(device)
    if not dev.is_cuda:
        return None
    stamp = stamp_path(cfg, device)
    if stamp.exists():
        return None
    if workers is None:   # torchrun: the ranks of a host share its cores
        per_rank = (os.cpu_count() or 1) // max(1, int(os.environ.get("LOCAL_WORLD_SIZE", "1")))
        workers = max(1, min(per_rank, 16))
    summary = compile_in_workers(cfg, dev.alias, workers)
    if summary["errors"]:
        print(f"warp_humanoid: parallel compile: {len(summary['errors'])} of {summary['workers']} workers "
              f"failed; their modules compile lazily.\n{summary['errors'][0]}", file=sys.stderr, flush=True)
    else:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(json.dumps(summary))
    print(f"warp_humanoid: {summary['workers']} processes compiled or loaded {summary['modules']} of "
          f"{summary['recorded']} Warp modules in {summary['seconds']} s", file=sys.stderr, flush=True)
    return summary


def _worker_main() -> None:
    cfg, device, claim_dir = pickle.loads(sys.stdin.buffer.read())
    result = compile_claimed(cfg, device, claim_dir)
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    _worker_main()
