"""A hand-made Warp module of two trivial kernels, for the tests that account compiles, launches
and kernel pruning (tests/analysis/test_start_profile.py, tests/envs/test_kernel_pruning.py).
Each test file asks for a module of its own name, since pruning changes a module's kernels."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Iterator

import warp as wp

from warp_humanoid.analysis.start_profile import kernel_cache


@dataclass(frozen=True)
class KernelPair:
    module: "wp.context.Module"
    add_one: "wp.Kernel"       # a[i] += 1
    scale_two: "wp.Kernel"     # a[i] *= 2

    @contextlib.contextmanager
    def in_empty_cache(self, cache_dir: str) -> Iterator[None]:
        """Warp's kernel cache at the empty ``cache_dir``; the module is unloaded before and after,
        so its first launch inside compiles it."""
        wp.init()
        self.module.unload()
        with kernel_cache(cache_dir):
            yield
        self.module.unload()


_PAIRS: dict[str, KernelPair] = {}


def kernel_pair(name: str) -> KernelPair:
    """The two-kernel module ``warp_humanoid_tests.<name>`` (made once per name)."""
    if name not in _PAIRS:
        module = wp.get_module(f"warp_humanoid_tests.{name}")

        @wp.kernel(module=module)
        def add_one(a: wp.array(dtype=wp.float32)):
            i = wp.tid()
            a[i] = a[i] + 1.0

        @wp.kernel(module=module)
        def scale_two(a: wp.array(dtype=wp.float32)):
            i = wp.tid()
            a[i] = a[i] * 2.0

        _PAIRS[name] = KernelPair(module, add_one, scale_two)
    return _PAIRS[name]
