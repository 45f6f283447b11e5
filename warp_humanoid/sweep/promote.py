"""Promotion: the best run of each task of a sweep replaces ``policies/<task>/``.

The best run is rank 1 of its task (``leaderboard.rank``). It is promoted only if it misses no
target that the committed policy of the task meets (the sweep evaluates the committed policy as a
row of its own, ``source="committed"``); if the committed policy ranks first, it stays. The same
rule holds in MuJoCo-Warp: the run's Warp evaluations, made while promoting, must meet every target
that the committed directory's Warp files meet (:func:`warp_targets_lost`), else nothing changes.
A promoted directory holds the policy (``policy.onnx``, ``policy.pt``), its checkpoint and run
``config.json``, every C MuJoCo evaluation of the sweep and the MuJoCo-Warp evaluations at 1 ms of
its schedules or courses, under the names the rest of the repository reads (:func:`committed_name`:
``metrics_mujoco.json``, ``metrics_<schedule>.json``, ``course_combined_warp.json``,
``robustness_mujoco_<schedule>.json``, ...), and a README with the recipe (the training commands)
and its leaderboard row.
"""

from __future__ import annotations

import datetime as dt
import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

from warp_humanoid.sweep.evaluation import EVAL_STEP, EvalJob, dt_label, run_tool
from warp_humanoid.sweep.leaderboard import Row, gathered_checks, to_markdown


def committed_name(job: EvalJob, task: str, engine: str) -> str:
    """The file name of a job's evaluation in ``policies/<task>/``: ``metrics[_mujoco][_<schedule>]``
    for a schedule (no schedule part for the task's own), ``course[_<course>]_<engine>`` for a
    course (no course part for the scripted one), ``robustness_<engine>_<schedule>`` for the rows
    of the robustness set, ``terrain_<terrain>[_<geometry>]_<engine>`` for a test terrain (no
    geometry part on the terrain's own ground); a step other than the 1 ms evaluation step adds
    ``_<step>`` (``metrics_mujoco_2.5ms.json``)."""
    at = "" if abs(job.physics_dt - EVAL_STEP) < 1e-12 else f"_{dt_label(job.physics_dt)}"
    if job.kind == "gait":
        parts = ["metrics"] + (["mujoco"] if engine == "mujoco" else []) + ([job.schedule] if job.schedule != task else [])
    elif job.kind == "course":
        parts = ["course"] + ([job.course] if job.course != "scripted" else []) + [engine]
    elif job.kind == "terrain":
        parts = ["terrain", job.terrain] + ([job.geometry] if job.geometry else []) + [engine]
    else:
        parts = ["robustness", engine, job.schedule]
    return "_".join(parts) + at + ".json"


def write_robustness(jobs: list[EvalJob], task: str, dest: Path) -> None:
    """Merge the one-row robustness tables of ``jobs`` into one table per schedule (``committed_name``)."""
    tables: dict[str, dict] = {}
    for job in jobs:
        if job.kind != "robustness" or not job.out.exists():
            continue
        t = json.loads(job.out.read_text())
        name = committed_name(job, task, "mujoco")
        merged = tables.setdefault(name, {**{k: v for k, v in t.items() if k != "rows"}, "rows": {}})
        merged["rows"].update(t["rows"])
    for name, t in tables.items():
        (dest / name).write_text(json.dumps(t, indent=2) + "\n")


@dataclass(frozen=True)
class Decision:
    task: str
    row: Optional[Row]
    """The row to promote; None: nothing is promoted (``reason`` says why)."""
    reason: str


def decide(rows: list[Row]) -> list[Decision]:
    """Per task of the ranked ``rows``: promote its rank-1 row unless it is the committed policy
    or misses a target the committed policy meets."""
    out = []
    for task in sorted({r.task for r in rows}):
        trows = sorted((r for r in rows if r.task == task), key=lambda r: r.rank)
        best = trows[0]
        committed = next((r for r in trows if r.source == "committed"), None)
        if best.source == "committed":
            out.append(Decision(task, None, "the committed policy ranks first"))
            continue
        if not best.checks:
            out.append(Decision(task, None, f"{best.run} has no evaluation"))
            continue
        lost = sorted(committed.met_names() - best.met_names()) if committed else []
        if lost:
            out.append(Decision(task, None, f"{best.run} misses {', '.join(lost)}, which the committed policy meets"))
            continue
        out.append(Decision(task, best, f"{best.run} ranks first ({best.met}/{len(best.checks)} targets met)"))
    return out


def portable_argv(argv: list[str]) -> list[str]:
    """``train`` arguments without the paths of the machine that ran them: the run directory
    (``--log-dir``) becomes ``<run dir>``, a checkpoint in it ``<run dir>/<file>``, and any other
    checkpoint (``--init-from``, ``--resume``) its file name."""
    out, log_dir = list(argv), None
    for i, a in enumerate(out[:-1]):
        if a == "--log-dir":
            log_dir, out[i + 1] = out[i + 1], "<run dir>"
    for i, a in enumerate(out[:-1]):
        if a in ("--init-from", "--resume"):
            path = Path(out[i + 1])
            out[i + 1] = f"<run dir>/{path.name}" if log_dir and path.parent == Path(log_dir) else path.name
    return out


def recipe_lines(run_dir: Path) -> list[str]:
    """The commands that trained the run: one ``python scripts/train.py ...`` per start
    (``sweep_run.json``, with :func:`portable_argv`), or the source of a baseline checkpoint."""
    state = run_dir / "sweep_run.json"
    if state.exists():
        starts = json.loads(state.read_text()).get("starts", [])
        lines = [f"python scripts/train.py {' '.join(portable_argv(s['argv']))}   # exit {s['exit']}, "
                 f"{s['wall_s']:.0f} s" for s in starts]
        if lines:
            return lines
    src = run_dir / "source.json"
    if src.exists():
        s = json.loads(src.read_text())
        lines = [f"checkpoint {s['path']} (evaluated as a baseline of the sweep, not trained by it)"]
        cfg = run_dir / "config.json"
        if cfg.exists():
            c = json.loads(cfg.read_text())
            lines.append(f"its run config.json: task {c.get('task')}, seed {c.get('seed')}, preset "
                         f"{c.get('preset_name')}, physics step {c.get('env_cfg', {}).get('timestep')} s, "
                         f"resume {c.get('resume')}, init_from {c.get('init_from')}")
        return lines
    return ["(no recipe recorded)"]


def point_at_committed(directory: Path, policy: Path) -> None:
    """Set the ``policy`` field of every evaluation in ``directory`` to ``policy``: the files were
    written for the run's export (or the promotion's temporary copy), which is byte-identical to
    the committed ONNX, and the run's path names the machine that ran it."""
    for f in sorted(directory.glob("*.json")):
        data = json.loads(f.read_text())
        if isinstance(data, dict) and "policy" in data and f.name != "config.json":
            data["policy"] = policy.as_posix()
            f.write_text(json.dumps(data, indent=2) + "\n")


def warp_jobs(jobs: list[EvalJob]) -> list[EvalJob]:
    """The jobs whose MuJoCo-Warp counterpart a promotion runs: schedules and courses at the
    evaluation step."""
    return [j for j in jobs if j.kind in ("gait", "course") and abs(j.physics_dt - EVAL_STEP) < 1e-12]


def warp_targets_lost(task: str, jobs: list[EvalJob], candidate: Path, committed: Path) -> list[str]:
    """The targets (``leaderboard.gathered_checks`` names) that the committed policy's MuJoCo-Warp
    files in ``committed`` meet and the candidate's in ``candidate`` miss, for the Warp
    counterparts of ``jobs`` (:func:`committed_name`); a file the committed directory lacks is
    not compared."""
    pairs = [(j, committed_name(j, task, "warp")) for j in warp_jobs(jobs)]
    before = gathered_checks(task, [j.writing_to(committed / n) for j, n in pairs if (committed / n).exists()])
    after = gathered_checks(task, [j.writing_to(candidate / n) for j, n in pairs])
    return sorted(k for k, c in before.items() if c.met and not (k in after and after[k].met))


def promote(decision: Decision, run_dir: Path, checkpoint: Path, policy_dir: Path, jobs: list[EvalJob],
            dest_root: Path, leaderboard: Path, device: str, log: Callable[[str], None] = print) -> Optional[Path]:
    """Write ``dest_root/<task>/`` for ``decision.row`` (see the module docstring); the previous
    content of that directory is replaced. Returns the directory, or None where the run's
    MuJoCo-Warp evaluations miss a target the committed ones meet (the directory stays)."""
    row, task = decision.row, decision.task
    dest = dest_root / task
    tmp = dest_root / f".{task}.promoting"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name in ("policy.onnx", "policy.pt"):
        shutil.copy2(policy_dir / name, tmp / name)
    shutil.copy2(checkpoint, tmp / "checkpoint.pt")
    if (run_dir / "config.json").exists():
        shutil.copy2(run_dir / "config.json", tmp / "config.json")
    for job in jobs:
        if job.out.exists() and job.kind != "robustness":
            shutil.copy2(job.out, tmp / committed_name(job, task, "mujoco"))
    write_robustness(jobs, task, tmp)
    for job in warp_jobs(jobs):  # the same schedules / course in MuJoCo-Warp
        argv = list(job.writing_to(tmp / committed_name(job, task, "warp")).argv)
        argv[argv.index("--engine") + 1] = "warp"
        argv[argv.index("--policy") + 1] = str(tmp / "policy.onnx")
        argv += ["--device", device]
        code = run_tool("evaluate", argv, run_dir / "eval" / "evaluate_warp.log")
        log(f"[sweep] promote {task}: MuJoCo-Warp {job.name}" + ("" if code == 0 else f" FAILED (exit {code})"))
    lost = warp_targets_lost(task, jobs, tmp, dest)
    if lost:
        shutil.rmtree(tmp)
        log(f"[sweep] {task}: not promoted: in MuJoCo-Warp {row.run} misses {', '.join(lost)}, which the "
            f"committed policy meets")
        return None
    row_md = to_markdown([row]).split("\n")
    table = [ln for ln in row_md if ln.startswith("|")]
    readme = [f"# {task}", "",
              f"Promoted by `warp-humanoid sweep` on {dt.date.today().isoformat()}: run `{row.run}` ranked first "
              f"of its task in the sweep's leaderboard (`{leaderboard.name}` of that sweep), {row.met} of "
              f"{len(row.checks)} targets met; card {row.card}, commit {row.commit}.", "",
              "## Recipe", "", "```bash", *recipe_lines(run_dir), "```", "",
              "## Leaderboard row", "", *table, "",
              "## Targets (C MuJoCo; `warp_humanoid/analysis/targets.py`)", ""]
    for k, c in sorted(row.checks.items()):
        v = "-" if c.value is None else f"{c.value:.4g}"
        readme.append(f"- `{k}`: {'met' if c.met else 'MISSED'} ({v} {c.sense} {c.bound:g})")
    (tmp / "README.md").write_text("\n".join(readme) + "\n")
    point_at_committed(tmp, dest / "policy.onnx")
    dropped = dropped_files(dest, tmp)
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)
    log(f"[sweep] promoted {row.run} -> {dest}")
    if dropped:
        log(f"[sweep] {task}: the previous policy's {', '.join(dropped)} are gone (this sweep does not evaluate "
            f"them); measure them again for the new policy")
    return dest


def dropped_files(old: Path, new: Path) -> list[str]:
    """The files of the committed directory ``old`` that its replacement ``new`` does not hold
    (evaluations the sweep does not make, e.g. a steering policy's schedule runs), sorted."""
    if not old.is_dir():
        return []
    return sorted(p.relative_to(old).as_posix() for p in old.rglob("*")
                  if p.is_file() and not (new / p.relative_to(old)).exists())


__all__ = ["committed_name", "write_robustness", "Decision", "decide", "warp_jobs", "warp_targets_lost", "dropped_files",
           "portable_argv", "recipe_lines", "point_at_committed", "promote"]
