"""A sweep's leaderboard: one row per run, its task's targets met or missed, ranked.

A row's targets are its evaluations' checks (``analysis/targets.py``) gathered by kind and physics
step, e.g. ``segments@1ms`` (every segment of every schedule), ``limit_hits@2.5ms``,
``course_combined_vy@1ms``, ``robust_survival@1ms`` (every perturbation),
``terrain_rough_3cm_pelvis@1ms``: a gathered target is met when
each of its checks is, and shows its worst check (the largest ``Check.ratio``). An evaluation
that did not run counts as missed.

Ranking, within a task: more targets met first; then the lower **score**, the mean over the row's
gathered targets of ``Check.ratio`` (how much of its bound a value uses: 0 is perfect, 1 at the
bound; a missing value counts 10), so of two runs meeting the same number of targets the one with
more margin ranks higher.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from warp_humanoid.analysis.targets import (Check, course_checks, gait_checks, robustness_checks, task_targets,
                                            terrain_checks)
from warp_humanoid.sweep.evaluation import EvalJob, dt_label, load_result


def gathered_checks(task: str, jobs: list[EvalJob]) -> dict[str, Check]:
    """The row's targets: the checks of every job of ``jobs`` gathered by name and physics step."""
    targets = task_targets(task)
    groups: dict[str, list[Check]] = {}
    for job in jobs:
        result = load_result(job) or {}
        at = dt_label(job.physics_dt)
        if job.kind == "gait":
            for k, c in gait_checks(result, targets.gait).items():
                groups.setdefault(f"{'segments' if k.startswith('segment') else k}@{at}", []).append(c)
        elif job.kind == "course":
            for k, c in course_checks(result, targets.course).items():
                groups.setdefault(f"course_{job.course}_{k}@{at}", []).append(c)
        elif job.kind == "robustness":
            row = (result.get("rows") or {}).get(job.perturbation, {})
            for k, c in robustness_checks(row, targets.robustness).items():
                groups.setdefault(f"robust_{k}@{at}", []).append(c)
        elif job.kind == "terrain":
            test = next(t for t in targets.terrain.tests if t.terrain == job.terrain)
            for k, c in terrain_checks(result, test).items():
                groups.setdefault(f"terrain_{job.terrain}_{k}@{at}", []).append(c)
    return {key: max(checks, key=lambda c: (not c.met, c.ratio)) for key, checks in groups.items()}


@dataclass
class Row:
    """One run of the leaderboard."""

    run: str
    task: str
    seed: Optional[int]
    overrides: dict
    steps: Optional[int]
    wall_s: Optional[float]
    card: str
    commit: str
    status: str
    checks: dict[str, Check] = field(default_factory=dict)
    source: str = "sweep"
    """"sweep" (trained here), "baseline" (an existing checkpoint) or "committed" (policies/<task>)."""
    rank: Optional[int] = None

    @property
    def met(self) -> int:
        return sum(c.met for c in self.checks.values())

    @property
    def score(self) -> float:
        return sum(c.ratio for c in self.checks.values()) / len(self.checks) if self.checks else float("inf")

    def met_names(self) -> set[str]:
        return {k for k, c in self.checks.items() if c.met}

    def to_dict(self) -> dict:
        return {"rank": self.rank, "run": self.run, "task": self.task, "seed": self.seed, "overrides": self.overrides,
                "steps": self.steps, "wall_s": self.wall_s, "card": self.card, "commit": self.commit,
                "status": self.status, "source": self.source, "targets_met": self.met,
                "targets_total": len(self.checks),
                "score": round(self.score, 4) if self.checks else None,
                "targets": {k: c.to_dict() for k, c in sorted(self.checks.items())}}


def rank(rows: list[Row]) -> list[Row]:
    """``rows`` ordered by task, then targets met (more first), then score (lower first), then run
    name; ``rank`` numbered from 1 within each task."""
    ordered = sorted(rows, key=lambda r: (r.task, -r.met, r.score, r.run))
    counts: dict[str, int] = {}
    for r in ordered:
        counts[r.task] = counts.get(r.task, 0) + 1
        r.rank = counts[r.task]
    return ordered


def _fmt(c: Check) -> str:
    v = "-" if c.value is None else f"{c.value:.3g}"
    return f"{'ok' if c.met else 'MISS'} {v}"


def to_markdown(rows: list[Row]) -> str:
    """One table per task: rank, run, seed, overrides, M steps, wall time, card, commit, targets
    met and score, then one column per target (ok / MISS with the worst value)."""
    lines = ["# Sweep leaderboard", "",
             "Ranked by targets met, then by score (mean share of each target's bound used; lower is better). "
             "Targets: `warp_humanoid/analysis/targets.py`; evaluations in C MuJoCo.", ""]
    for task in sorted({r.task for r in rows}):
        trows = [r for r in rows if r.task == task]
        keys = sorted({k for r in trows for k in r.checks})
        lines += [f"## {task}", "",
                  "| rank | run | source | seed | overrides | M steps | wall s | card | commit | met | score | "
                  + " | ".join(f"`{k}`" for k in keys) + " |",
                  "|" + "---|" * (11 + len(keys))]
        for r in trows:
            ov = ", ".join(f"{k}={v}" for k, v in r.overrides.items()) or "-"
            steps = "-" if r.steps is None else f"{r.steps / 1e6:.1f}"
            wall = "-" if r.wall_s is None else f"{r.wall_s:.0f}"
            cells = [_fmt(r.checks[k]) if k in r.checks else "-" for k in keys]
            lines.append(f"| {r.rank} | {r.run} | {r.source} | {'-' if r.seed is None else r.seed} | {ov} | {steps} | "
                         f"{wall} | {r.card} | {r.commit} | {r.met}/{len(r.checks)} | {r.score:.3f} | "
                         + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def write_leaderboard(rows: list[Row], out_dir: Path) -> tuple[Path, Path]:
    """``out_dir/leaderboard.json`` and ``leaderboard.md`` of the ranked ``rows``."""
    ranked = rank(rows)
    j, m = out_dir / "leaderboard.json", out_dir / "leaderboard.md"
    j.write_text(json.dumps({"rows": [r.to_dict() for r in ranked]}, indent=2, allow_nan=False) + "\n")
    m.write_text(to_markdown(ranked) + "\n")
    return j, m


__all__ = ["gathered_checks", "Row", "rank", "to_markdown", "write_leaderboard"]
