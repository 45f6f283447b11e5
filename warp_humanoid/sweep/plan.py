"""The runs of a sweep: tasks x seeds x the grid of typed overrides, each one ``train`` command.

A grid key names where its value goes: ``reward.<field>`` (``train --reward``), ``env.<field>``
(``--env``; dotted into a nested configuration: ``env.commands.fast_fraction``), ``ppo.<field>``
(``--ppo``), or ``timestep`` (``--timestep``, the physics step of training [s]); a tuple value goes in
brackets (``env.commands.vx_range=[-1.1,2.8],[-1.1,3.3]``). Every run is checked by ``train``'s own
resolution of its command line
(``cli/run_config.resolve_run_config``) before anything starts, so a bad key or value is one line.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field
from typing import Optional

GRID_GROUPS = ("reward", "env", "ppo")
"""Grid key prefixes and the ``train`` flag each goes to (``--reward``, ``--env``, ``--ppo``)."""
GRID_SCALARS = ("timestep",)
"""Grid keys that are ``train`` options of their own (``--timestep``)."""


@dataclass(frozen=True)
class RunSpec:
    """One training run of a sweep (``name`` is its directory under ``DIR/runs``)."""

    name: str
    task: str
    seed: int
    timesteps: int
    overrides: tuple[tuple[str, str], ...] = ()
    """(grid key, value text) pairs, e.g. (("reward.w_torque_limit", "-0.3"),)."""
    init_from: Optional[str] = None
    num_envs: Optional[int] = None
    device: Optional[str] = None
    preset: Optional[str] = None

    def train_argv(self, log_dir: str) -> list[str]:
        """``train``'s arguments for a fresh start of this run into ``log_dir``."""
        argv = ["--task", self.task, "--seed", str(self.seed), "--timesteps", str(self.timesteps),
                "--log-dir", log_dir]
        for flag, value in (("--num-envs", self.num_envs), ("--device", self.device), ("--preset", self.preset),
                            ("--init-from", self.init_from)):
            if value is not None:
                argv += [flag, str(value)]
        groups: dict[str, list[str]] = {}
        for key, value in self.overrides:
            group, _, name = key.partition(".")
            if group in GRID_SCALARS and not name:
                argv += [f"--{group}", value]
            else:
                groups.setdefault(group, []).append(f"{name}={value}")
        for group in GRID_GROUPS:
            if group in groups:
                argv += [f"--{group}", *groups[group]]
        return argv

    def to_dict(self) -> dict:
        return {"name": self.name, "task": self.task, "seed": self.seed, "timesteps": self.timesteps,
                "overrides": dict(self.overrides), "init_from": self.init_from, "num_envs": self.num_envs,
                "device": self.device, "preset": self.preset}

    @classmethod
    def from_dict(cls, d: dict) -> "RunSpec":
        return cls(name=d["name"], task=d["task"], seed=int(d["seed"]), timesteps=int(d["timesteps"]),
                   overrides=tuple((k, str(v)) for k, v in d.get("overrides", {}).items()),
                   init_from=d.get("init_from"), num_envs=d.get("num_envs"), device=d.get("device"),
                   preset=d.get("preset"))


@dataclass(frozen=True)
class SweepPlan:
    """What ``sweep`` was asked to train (``DIR/sweep.json`` keeps it for ``--resume``)."""

    tasks: tuple[str, ...]
    seeds: tuple[int, ...]
    timesteps: int
    grid: tuple[tuple[str, tuple[str, ...]], ...] = ()
    init_from: tuple[tuple[str, str], ...] = ()
    """(task, checkpoint) of each warm-started task; a task not in it trains from scratch."""
    num_envs: Optional[int] = None
    device: Optional[str] = None
    preset: Optional[str] = None
    runs: tuple[RunSpec, ...] = field(default=(), compare=False)


def parse_seeds(text: str) -> tuple[int, ...]:
    """``0-3`` -> (0, 1, 2, 3); ``0,2,5`` and mixtures (``0-1,7``) too; ValueError otherwise."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise ValueError(f"--seeds {text!r}: expected seeds like 0-3 or 0,2,5 (non-negative integers)")
        lo, hi = int(m.group(1)), int(m.group(2) if m.group(2) is not None else m.group(1))
        if hi < lo:
            raise ValueError(f"--seeds {text!r}: range {part!r} runs backwards")
        seeds += range(lo, hi + 1)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r} names a seed twice")
    return tuple(seeds)


def split_grid_values(item: str, text: str) -> tuple[str, ...]:
    """The comma-separated values of a grid item; a value in brackets is one value however many
    commas it holds (a tuple field: ``[-1.1,2.8],[-1.1,3.3]`` -> ``-1.1,2.8`` and ``-1.1,3.3``)."""
    values, depth, current = [], 0, ""
    for ch in text:
        if ch == "[":
            depth += 1
            if depth > 1:
                raise ValueError(f"--grid {item!r}: brackets do not nest; one pair holds one tuple value")
        elif ch == "]":
            depth -= 1
            if depth < 0:
                raise ValueError(f"--grid {item!r}: a ']' without its '['")
        elif ch == "," and depth == 0:
            values.append(current)
            current = ""
            continue
        current += ch
    if depth:
        raise ValueError(f"--grid {item!r}: a '[' without its ']'")
    values.append(current)
    out = []
    for v in (v.strip() for v in values):
        inner = v[1:-1].strip() if v.startswith("[") and v.endswith("]") else v
        if "[" in inner or "]" in inner:
            raise ValueError(f"--grid {item!r}: a bracketed value is the whole value, e.g. [-1.1,3.3]")
        out.append(inner)
    return tuple(out)


def parse_grid(items: list[str]) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """``["reward.w_torque_limit=-0.3,-1", "timestep=0.001"]`` -> ((key, values), ...); the
    key's group and field are checked later, against the task (:func:`check_plan`)."""
    grid: list[tuple[str, tuple[str, ...]]] = []
    for item in items:
        key, sep, text = item.partition("=")
        group, dot, name = key.partition(".")
        if not sep or not text:
            raise ValueError(f"--grid {item!r}: expected KEY=V1,V2,... (e.g. reward.w_torque_limit=-0.3,-1)")
        if not ((group in GRID_GROUPS and dot and name) or (group in GRID_SCALARS and not dot)):
            raise ValueError(f"--grid {key!r}: a key is {', '.join(g + '.<field>' for g in GRID_GROUPS)} or "
                             f"{', '.join(GRID_SCALARS)}")
        if any(k == key for k, _ in grid):
            raise ValueError(f"--grid {key!r} is given twice; list its values once, comma-separated")
        values = split_grid_values(item, text)
        if any(not v for v in values) or len(set(values)) != len(values):
            raise ValueError(f"--grid {item!r}: values must be non-empty and distinct")
        grid.append((key, values))
    return tuple(grid)


def _safe_name(stem: str, overrides: tuple[tuple[str, str], ...]) -> str:
    """``stem`` plus ``_<field><value>`` per override, in file-name-safe characters."""
    parts = [stem] + [f"{k.rpartition('.')[2]}{v}" for k, v in overrides]
    return re.sub(r"[^A-Za-z0-9._-]", "_", "_".join(parts))


def run_name(task: str, seed: int, overrides: tuple[tuple[str, str], ...]) -> str:
    """``<task>_s<seed>`` plus ``_<field><value>`` per override, in file-name-safe characters."""
    return _safe_name(f"{task}_s{seed}", overrides)


def expand(plan: SweepPlan) -> tuple[RunSpec, ...]:
    """Every (task, grid point, seed) combination as a :class:`RunSpec`, in that order."""
    keys = [k for k, _ in plan.grid]
    runs = []
    for task in plan.tasks:
        for point in itertools.product(*(vals for _, vals in plan.grid)):
            overrides = tuple(zip(keys, point))
            for seed in plan.seeds:
                runs.append(RunSpec(run_name(task, seed, overrides), task, seed, plan.timesteps, overrides,
                                    dict(plan.init_from).get(task), plan.num_envs, plan.device, plan.preset))
    return tuple(runs)


def finetune_runs(parents: tuple[RunSpec, ...], checkpoints: dict[str, str], grid, timesteps: int,
                  num_envs: Optional[int] = None, device: Optional[str] = None,
                  preset: Optional[str] = None) -> tuple[RunSpec, ...]:
    """A stage after a sweep (``sweep --from-sweep DIR``): for every parent run and grid point a run
    ``<parent>_ft[_<field><value>...]`` of the parent's task and seed, warm-started from the
    parent's newest checkpoint (``checkpoints[parent.name]``, ``train --init-from``) with the
    parent's overrides and then the grid point's (the point wins on the same key), e.g. the 1 ms
    fine-tune of 2.5 ms runs (``--grid timestep=0.001``). ``num_envs`` / ``device`` / ``preset``:
    None keeps the parent's."""
    keys = [k for k, _ in grid]
    runs = []
    for parent in parents:
        for point in itertools.product(*(vals for _, vals in grid)):
            new = tuple(zip(keys, point))
            overrides = tuple((k, v) for k, v in parent.overrides if k not in keys) + new
            runs.append(RunSpec(_safe_name(f"{parent.name}_ft", new), parent.task, parent.seed, timesteps, overrides,
                                checkpoints[parent.name],
                                parent.num_envs if num_envs is None else num_envs,
                                parent.device if device is None else device,
                                parent.preset if preset is None else preset))
    return tuple(runs)


def check_run(run: RunSpec) -> None:
    """Resolve ``run``'s train command line as ``train`` does, without building anything
    (ValueError, one line, naming the flag, on a bad key or value)."""
    import warp_humanoid.cli.train as train
    from warp_humanoid.cli.run_config import resolve_run_config

    args = train.parse_args(run.train_argv("unused"))
    device = run.device or "cuda:0"   # the sweep's default device; the fast preset's recipe
    resolve_run_config(args, device if device.startswith("cuda") else "cpu")


__all__ = ["GRID_GROUPS", "GRID_SCALARS", "RunSpec", "SweepPlan", "parse_seeds", "parse_grid", "split_grid_values",
           "run_name", "expand", "finetune_runs", "check_run"]
