"""Train a sweep's runs side by side on one machine, each an ordinary ``train`` process, within a
deadline.

Up to ``concurrent`` runs train at once; a run that starts gets a stop time: the deadline, or,
while more runs wait than slots remain, its share of the time left (the time left divided by the
waves still to come). At its stop time the run receives SIGINT and ``train`` saves a final
checkpoint (``model_<it>.pt``); ``STOP_MARGIN_S`` before the deadline leaves it the seconds that
takes. A run reaching its steps before its stop time ends on its own. Each run keeps its state in
``RUN_DIR/sweep_run.json``: ``pending``, ``stopped`` (interrupted, resumable), ``trained`` or
``failed``, the iterations it is to reach, and the wall time and exit status of every start; a
stopped run continues from its newest checkpoint (``train --resume``) for the iterations it lacks.

Runs that compile the same Warp modules (:func:`compile_key`) do not build their environments side
by side: the first starts, the others take their slots once it has logged its first iteration and
load the compiled modules from the kernel cache (:func:`next_startable`); a run of another key
meanwhile takes a free slot.
"""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Optional

from warp_humanoid.cli.validate import newest_checkpoint
from warp_humanoid.sweep.plan import RunSpec

STOP_MARGIN_S = 20.0
"""[s] A run is sent SIGINT this long before the deadline: saving the final checkpoint and exiting."""
KILL_AFTER_S = 15.0
"""[s] A run still alive this long after its SIGINT is killed (its last periodic checkpoint stays)."""
MIN_START_S = 45.0
"""[s] A run is not started with less time than this before its stop: its start-up alone (imports,
environment build, first collection) takes 15-70 s on a GPU."""
PROGRESS_S = 30.0
"""[s] Interval of the progress lines (one per training run)."""
STATE_FILE = "sweep_run.json"

_ITERATION = re.compile(r"(?:Learning iteration|\[train\] it(?:eration)?)\s+(\d+)\s*/\s*(\d+)")


@dataclass
class RunState:
    """What the sweep knows of one run's training (``RUN_DIR/sweep_run.json``)."""

    status: str = "pending"
    target_iterations: Optional[int] = None
    starts: list = field(default_factory=list)
    """One {"argv", "exit", "wall_s"} per start."""

    @property
    def wall_s(self) -> float:
        return sum(s.get("wall_s", 0.0) for s in self.starts)

    @property
    def to_train(self) -> bool:
        """Whether :func:`train_runs` (re)starts the run: every status but ``trained``."""
        return self.status != "trained"

    @classmethod
    def load(cls, run_dir: Path) -> "RunState":
        p = run_dir / STATE_FILE
        return cls(**json.loads(p.read_text())) if p.exists() else cls()

    def save(self, run_dir: Path) -> None:
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / STATE_FILE).write_text(json.dumps(asdict(self), indent=2) + "\n")


def checkpoint_iteration(path: Path) -> int:
    """The iteration of a ``model_<it>.pt`` checkpoint."""
    return int(re.fullmatch(r"model_(\d+)\.pt", path.name).group(1))


def run_steps(run_dir: Path) -> Optional[int]:
    """Environment steps the run's newest checkpoint has trained (iteration + 1 x worlds x steps
    per iteration, from its ``config.json``); None before the first checkpoint."""
    ckpt, cfg = newest_checkpoint(run_dir), run_dir / "config.json"
    if ckpt is None or not cfg.exists():
        return None
    c = json.loads(cfg.read_text())
    return (checkpoint_iteration(ckpt) + 1) * int(c["num_envs"]) * int(c["world_size"]) * \
        int(c["train_cfg"]["num_steps_per_env"])


def start_argv(run: RunSpec, run_dir: Path, state: RunState) -> Optional[list[str]]:
    """``train``'s arguments for the next start of ``run``: a fresh start, or a resume from its
    newest checkpoint for the iterations still missing; None if nothing is missing."""
    ckpt = newest_checkpoint(run_dir)
    if ckpt is None or state.target_iterations is None:
        return run.train_argv(str(run_dir)) + (["--overwrite"] if (run_dir / "config.json").exists() else [])
    missing = state.target_iterations - (checkpoint_iteration(ckpt) + 1)
    if missing <= 0:
        return None
    base = run.train_argv(str(run_dir))
    drop = {"--timesteps", "--init-from"}
    argv, skip = [], False
    for a in base:
        if skip:
            skip = False
            continue
        if a in drop:
            skip = True
            continue
        argv.append(a)
    return argv + ["--resume", str(ckpt), "--max-iterations", str(missing)]


def compile_key(run: RunSpec) -> tuple:
    """What decides the Warp modules a run compiles: its task and its environment, reward and
    physics-step overrides (PPO settings and the seed compile nothing)."""
    return run.task, tuple(kv for kv in run.overrides if not kv[0].startswith("ppo.")), run.num_envs


class _Active:
    def __init__(self, run: RunSpec, run_dir: Path, argv: list[str], stop_at: float, python: str, module: str):
        self.run, self.run_dir, self.argv, self.stop_at = run, run_dir, argv, stop_at
        self.t0 = time.monotonic()
        run_dir.mkdir(parents=True, exist_ok=True)
        self.log_start = (run_dir / "train.log").stat().st_size if (run_dir / "train.log").exists() else 0
        self.log = open(run_dir / "train.log", "a")
        self.proc = subprocess.Popen([python, "-m", module, *argv], stdout=self.log,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.interrupted_at: Optional[float] = None
        self._compiled = False

    def _iterations(self) -> list[tuple[str, str]]:
        """The ``Learning iteration i/n`` lines this start of the run has logged."""
        with open(self.run_dir / "train.log", "rb") as f:
            f.seek(max(self.log_start, f.seek(0, 2) - 20000))
            return _ITERATION.findall(f.read().decode(errors="replace"))

    def compiled(self) -> bool:
        """Whether this start has passed its environment build (its first iteration is logged, or it
        ended): its Warp modules are then in the kernel cache."""
        self._compiled = self._compiled or self.proc.poll() is not None or bool(self._iterations())
        return self._compiled

    def progress(self) -> str:
        """The newest ``Learning iteration i/n`` of the run's log, and its elapsed time."""
        found = self._iterations()
        it = f"iteration {found[-1][0]}/{found[-1][1]}" if found else "starting"
        return f"{self.run.name}: {it}, {time.monotonic() - self.t0:.0f} s"


def next_startable(queue: list[RunSpec], active: list["_Active"]) -> Optional[int]:
    """Index in ``queue`` of the first run that need not wait for a compilation: no active run with
    its :func:`compile_key` is still building its environment. The first run of each key starts at
    once and compiles; the others then load its modules from Warp's cache instead of compiling the
    same ones side by side (four cold H100 starts side by side spent 73 s each in the warm-up, one
    alone 39 s: docs/performance.md)."""
    building = {compile_key(a.run) for a in active if not a.compiled()}
    return next((i for i, r in enumerate(queue) if compile_key(r) not in building), None)


def train_runs(runs: list[RunSpec], run_dirs: dict[str, Path], concurrent: int, deadline: Optional[float],
               log: Callable[[str], None] = print, python: str = sys.executable,
               on_finished: Optional[Callable[[RunSpec], None]] = None,
               module: str = "warp_humanoid.cli.train") -> dict[str, RunState]:
    """Train every run of ``runs`` that is not ``trained`` yet, ``concurrent`` at a time, until
    each is trained or ``deadline`` (``time.monotonic()`` seconds; None: none) stops it. Returns
    the final state of every run. ``on_finished(run)`` is called as each training process ends;
    ``module`` is the training program (``python -m module ARGS``, ``train``'s command line)."""
    states = {r.name: RunState.load(run_dirs[r.name]) for r in runs}
    queue = [r for r in runs if states[r.name].to_train]
    active: list[_Active] = []
    last_progress = time.monotonic()
    try:
        while queue or active:
            now = time.monotonic()
            while queue and len(active) < concurrent:
                left = None if deadline is None else deadline - STOP_MARGIN_S - now
                share = None if left is None else left / math.ceil(len(queue) / concurrent)  # per wave to come
                if share is not None and share < MIN_START_S:
                    log(f"[sweep] {len(queue)} run(s) not started: {max(0.0, left):.0f} s left before the deadline")
                    queue.clear()
                    break
                i = next_startable(queue, active)
                if i is None:
                    break  # each waits for a run of its key to finish compiling
                run = queue.pop(i)
                state = states[run.name]
                argv = start_argv(run, run_dirs[run.name], state)
                if argv is None:
                    state.status = "trained"
                    state.save(run_dirs[run.name])
                    continue
                stop_at = float("inf") if share is None else now + share
                active.append(_Active(run, run_dirs[run.name], argv, stop_at, python, module))
                log(f"[sweep] start {run.name}" + ("" if share is None else f" (stops within {share:.0f} s)"))
            time.sleep(0.5)
            now = time.monotonic()
            for a in list(active):
                if a.proc.poll() is None:
                    if a.interrupted_at is None and now >= a.stop_at:
                        a.proc.send_signal(signal.SIGINT)
                        a.interrupted_at = now
                    elif a.interrupted_at is not None and now - a.interrupted_at > KILL_AFTER_S:
                        a.proc.kill()
                    continue
                active.remove(a)
                _finish(a, states[a.run.name], log)
                if on_finished is not None:
                    on_finished(a.run)
            if active and now - last_progress >= PROGRESS_S:
                last_progress = now
                for a in active:
                    log(f"[sweep]   {a.progress()}")
    except KeyboardInterrupt:
        for a in active:
            if a.proc.poll() is None:
                a.proc.send_signal(signal.SIGINT)
        for a in active:
            try:
                a.proc.wait(timeout=KILL_AFTER_S)
            except subprocess.TimeoutExpired:
                a.proc.kill()
                a.proc.wait()
            _finish(a, states[a.run.name], log)
        raise
    return states


def _finish(a: _Active, state: RunState, log: Callable[[str], None]) -> None:
    """Record the end of one training process in the run's state."""
    code = a.proc.wait()
    a.log.close()
    wall = time.monotonic() - a.t0
    cfg = a.run_dir / "config.json"
    if state.target_iterations is None and cfg.exists() and "--resume" not in a.argv:
        state.target_iterations = int(json.loads(cfg.read_text())["iterations"])
    state.starts.append({"argv": a.argv, "exit": code, "wall_s": round(wall, 1)})
    has_ckpt = newest_checkpoint(a.run_dir) is not None
    if code == 0:
        state.status = "trained"
    elif code in (130, -signal.SIGINT, -signal.SIGKILL, 137) and has_ckpt:
        state.status = "stopped"
    else:
        state.status = "failed"
    state.save(a.run_dir)
    steps = run_steps(a.run_dir)
    log(f"[sweep] {a.run.name}: {state.status} (exit {code}) after {wall:.0f} s"
        + ("" if steps is None else f", {steps / 1e6:.1f} M steps"))


__all__ = ["STOP_MARGIN_S", "KILL_AFTER_S", "MIN_START_S", "PROGRESS_S", "RunState", "newest_checkpoint",
           "checkpoint_iteration", "run_steps", "start_argv", "compile_key", "next_startable", "train_runs"]
