"""What the command-line tools print while they work.

Warp announces every module it loads (``Module ... load on device 'cpu' took ... ms (cached)``,
about 50 lines per environment); the tools hide these unless ``--verbose`` and print instead one
progress line every few seconds during the slow phases (environment build and kernel compilation,
the first collection of a training, long rollouts), and a summary of how many Warp modules the
phase loaded and how long it took.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from typing import Callable, Optional

PROGRESS_PERIOD_S = 5.0
"""Seconds between two progress lines of a running phase."""


def add_verbose_option(ap: argparse.ArgumentParser, also: str = "") -> None:
    """``--verbose``: Warp's per-module load lines (and ``also``, a tool's own detail)."""
    ap.add_argument("--verbose", action="store_true",
                    help=f"also print Warp's per-module load lines{also} (hidden by default)")


def configure_warp_output(verbose: bool, device: Optional[str] = None) -> None:
    """Warp's per-module load lines on (``verbose``) or off, and for ``device == "cpu"`` no
    no-CUDA-driver warning (``warp_humanoid.envs.warp_log.quiet_warp``)."""
    from warp_humanoid.envs.warp_log import quiet_warp

    quiet_warp(verbose, device)


def loaded_warp_modules() -> int:
    """How many (module, device) executables Warp has loaded in this process so far."""
    import sys as _sys

    context = _sys.modules.get("warp._src.context")
    if context is None:
        return 0
    modules = getattr(context, "user_modules", {})
    return sum(len(getattr(m, "execs", ())) for m in list(modules.values()))


class Progress:
    """Context manager of a slow phase: prints ``<tag> <what>: <elapsed> s[, <detail>]`` every
    ``period`` seconds from a background thread, and ``<tag> <what> done in <elapsed> s (<n> Warp
    modules loaded)`` at the end. ``detail()`` (optional) says how far the phase is."""

    def __init__(self, tag: str, what: str, detail: Optional[Callable[[], str]] = None,
                 period: float = PROGRESS_PERIOD_S, stream=None) -> None:
        self.tag, self.what, self.detail, self.period = tag, what, detail, period
        self.stream = stream if stream is not None else sys.stdout
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None

    def _modules(self) -> int:
        return loaded_warp_modules() - self._modules0

    def _line(self) -> str:
        parts = [f"{time.monotonic() - self._t0:.0f} s"]
        if (n := self._modules()) > 0:
            parts.append(f"{n} Warp modules loaded")
        if self.detail is not None:
            parts.append(self.detail())
        return f"{self.tag} {self.what}: " + ", ".join(p for p in parts if p)

    def _tick(self) -> None:
        while not self._stop.wait(self.period):
            print(self._line(), file=self.stream, flush=True)

    def __enter__(self) -> "Progress":
        self._t0, self._modules0 = time.monotonic(), loaded_warp_modules()
        print(f"{self.tag} {self.what} ...", file=self.stream, flush=True)
        self._thread = threading.Thread(target=self._tick, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if exc_type is None:
            n = self._modules()
            mods = f" ({n} Warp modules loaded)" if n else ""
            print(f"{self.tag} {self.what} done in {time.monotonic() - self._t0:.1f} s{mods}", file=self.stream,
                  flush=True)


class StepCounter:
    """Counts the calls of ``env.step`` for a progress line (``detail``), as a wrapper installed
    on the instance; ``remove`` restores the class's method. Only counting: the steps are unchanged.
    ``scale`` converts steps to the unit shown (``env.control_dt``: simulated seconds);
    ``on_total`` runs once when ``total`` steps are done."""

    def __init__(self, env, total: Optional[int] = None, unit: str = "steps", scale: float = 1.0,
                 on_total: Optional[Callable[[], None]] = None) -> None:
        self.env, self.total, self.unit, self.scale, self.on_total, self.count = env, total, unit, scale, on_total, 0
        step = type(env).step.__get__(env)

        def counted(*args, **kwargs):
            out = step(*args, **kwargs)
            self.count += 1
            if self.count == self.total and self.on_total is not None:
                self.on_total()
            return out

        env.step = counted

    def detail(self) -> str:
        def fmt(n: int) -> str:
            return f"{n * self.scale:.1f}" if self.scale != 1.0 else str(n)

        total = f"/{fmt(self.total)}" if self.total else ""
        return f"{fmt(self.count)}{total} {self.unit}"

    def remove(self) -> None:
        if "step" in vars(self.env):
            del self.env.step


def rollout_progress(tag: str, env, duration_s: float) -> "RolloutProgress":
    """Progress of a rollout of ``duration_s`` simulated seconds on ``env`` (simulated seconds done)."""
    return RolloutProgress(tag, env, duration_s)


class RolloutProgress(Progress):
    """:class:`Progress` of a rollout, counting ``env.step`` calls as simulated seconds."""

    def __init__(self, tag: str, env, duration_s: float) -> None:
        self.counter = StepCounter(env, int(round(duration_s / env.control_dt)), "simulated s", env.control_dt)
        super().__init__(tag, f"rollout of {duration_s:g} s in {env.num_envs} worlds", self.counter.detail)

    def __exit__(self, exc_type, exc, tb) -> None:
        self.counter.remove()
        super().__exit__(exc_type, exc, tb)


__all__ = ["PROGRESS_PERIOD_S", "add_verbose_option", "configure_warp_output", "loaded_warp_modules", "Progress",
           "StepCounter", "rollout_progress", "RolloutProgress"]
