"""What a training prints per iteration: one compact line by default, RSL-RL's block when verbose.

:class:`TrainLogger` is RSL-RL 5.5's :class:`~rsl_rl.utils.logger.Logger` (TensorBoard scalars
unchanged) whose console output is one line per iteration (iteration, total steps, steps/s, mean
reward and episode length, the largest reward terms, any curriculum's mean level, ETA); with
``verbose`` it prints RSL-RL's 40-line block instead, without its ANSI escape codes when stdout is
not a terminal. It keeps the mean reward of every iteration, for the run's summary
(:meth:`TrainLogger.best`).
"""

from __future__ import annotations

import contextlib
import datetime
import re
import statistics
import sys
from dataclasses import dataclass
from typing import Iterator, Optional

import rsl_rl.utils.logger as rsl_logger
from rsl_rl.utils.logger import Logger

ANSI_ESCAPE = re.compile(r"\x1b\[[0-9;]*m")
"""An ANSI SGR escape sequence (RSL-RL prints its iteration title in bold)."""

REWARD_PREFIX = "Episode_Reward/"
CURRICULUM_PREFIX = "Curriculum/"
"""The environment's curriculum scalars (``vec_env``: ``Curriculum/terrain_level``, the worlds' mean
terrain row), shown on the compact line so that a run's log tells its level without TensorBoard."""
KEY_TERMS = 3
"""Reward terms shown on the compact line: the largest nonzero ones in magnitude (all are 0 until an
episode has ended)."""


def strip_ansi(text: str) -> str:
    return ANSI_ESCAPE.sub("", text)


def stdout_is_terminal() -> bool:
    return bool(getattr(sys.stdout, "isatty", lambda: False)())


@contextlib.contextmanager
def rsl_console(show: bool) -> Iterator[None]:
    """Inside the block, the ``print`` of RSL-RL's logger module prints (``show``: ANSI codes
    removed unless stdout is a terminal) or drops its output."""
    def printed(*args, **kwargs):
        if show:
            text = " ".join(str(a) for a in args)
            print(text if stdout_is_terminal() else strip_ansi(text), **kwargs)

    before = vars(rsl_logger).get("print")
    rsl_logger.print = printed  # a module global shadows the builtin for that module's code
    try:
        yield
    finally:
        if before is None:
            del rsl_logger.print
        else:
            rsl_logger.print = before


@dataclass(frozen=True)
class IterationRecord:
    """What the compact line and the summary need of one iteration."""

    iteration: int
    total_steps: int
    mean_reward: Optional[float]


def _format_eta(seconds: float) -> str:
    return str(datetime.timedelta(seconds=int(round(seconds))))


def compact_line(it: int, total_it: int, total_steps: int, steps_per_s: float, mean_reward: Optional[float],
                 mean_length: Optional[float], terms: dict[str, float], eta_s: float,
                 curriculum: Optional[dict[str, float]] = None) -> str:
    """``[train] it 3/10 | 1,536 steps | 2,310 steps/s | reward 1.23 | ep len 45.0 | <terms> |
    [terrain_level 2.31 |] ETA 0:00:12``."""
    reward = f"reward {mean_reward:.3g}" if mean_reward is not None else "reward -"
    length = f"ep len {mean_length:.0f}" if mean_length is not None else "ep len -"
    top = sorted(((k, v) for k, v in terms.items() if v != 0.0), key=lambda kv: -abs(kv[1]))[:KEY_TERMS]
    parts = [f"it {it}/{total_it - 1}", f"{total_steps:,} steps", f"{steps_per_s:,.0f} steps/s", reward, length]
    if top:
        parts.append(" ".join(f"{k} {v:+.3g}" for k, v in top))
    if curriculum:
        parts.append(" ".join(f"{k} {v:.3g}" for k, v in sorted(curriculum.items())))
    parts.append(f"ETA {_format_eta(eta_s)}")
    return "[train] " + " | ".join(parts)


class TrainLogger(Logger):
    """RSL-RL's Logger with the compact console output of this module (``verbose``: RSL-RL's own)."""

    def __init__(self, *args, verbose: bool = False, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.verbose = verbose
        self.records: list[IterationRecord] = []

    def init_logging_writer(self) -> None:
        with rsl_console(self.verbose):  # "Storing git diff ..." lines
            super().init_logging_writer()

    def _extras_means(self, prefix: str) -> dict[str, float]:
        """Mean of each ``<prefix><name>`` extra over this iteration's steps (before RSL-RL clears
        them), keyed by ``<name>``: the reward terms (``REWARD_PREFIX``), the curriculum levels."""
        sums: dict[str, list[float]] = {}
        for ep in self.ep_extras:
            for key, value in ep.items():
                if key.startswith(prefix):
                    sums.setdefault(key[len(prefix):], []).append(float(value.float().mean())
                                                                  if hasattr(value, "float") else float(value))
        return {k: statistics.mean(v) for k, v in sums.items()}

    def log(self, it: int, start_it: int, total_it: int, collect_time: float, learn_time: float, **kwargs) -> None:
        if self.writer is None:  # another rank's logger: RSL-RL logs nothing either
            return super().log(it=it, start_it=start_it, total_it=total_it, collect_time=collect_time,
                               learn_time=learn_time, **kwargs)
        terms, curriculum = self._extras_means(REWARD_PREFIX), self._extras_means(CURRICULUM_PREFIX)
        with rsl_console(self.verbose):
            super().log(it=it, start_it=start_it, total_it=total_it, collect_time=collect_time,
                        learn_time=learn_time, **kwargs)
        reward = statistics.mean(self.rewbuffer) if self.rewbuffer else None
        length = statistics.mean(self.lenbuffer) if self.lenbuffer else None
        self.records.append(IterationRecord(it, self.tot_timesteps, reward))
        if not self.verbose:
            size = self.cfg["num_steps_per_env"] * self.num_envs * self.gpu_world_size
            done = it + 1 - start_it
            eta = self.tot_time / done * (total_it - start_it - done)
            print(compact_line(it, total_it, self.tot_timesteps, size / max(collect_time + learn_time, 1e-9),
                                   reward, length, terms, eta, curriculum), flush=True)

    def best(self) -> Optional[IterationRecord]:
        """The iteration of this run with the highest mean reward (None before any episode ended)."""
        scored = [r for r in self.records if r.mean_reward is not None]
        return max(scored, key=lambda r: r.mean_reward) if scored else None


__all__ = ["ANSI_ESCAPE", "KEY_TERMS", "REWARD_PREFIX", "CURRICULUM_PREFIX", "strip_ansi", "stdout_is_terminal",
           "rsl_console", "IterationRecord", "compact_line", "TrainLogger"]
