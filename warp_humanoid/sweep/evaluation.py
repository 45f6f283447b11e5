"""Export a sweep's runs and evaluate each with its task's own evaluation, in parallel processes.

The evaluation of a task follows from its targets (``analysis/targets.py``) and its config: a
schedule evaluation per command schedule it is judged on (each of ``wbc_varying``'s a-d, or those
its gait targets name, as a steering task's), the
scripted, combined and random steering courses for a task with a command generator, and one robustness row per test perturbation
of ``analysis/robustness.py`` on the schedules its robustness targets name. Schedule and course
evaluations run at every physics step of ``physics_dts`` (default: the 1 ms evaluation step and
the run's training step, so a gap between them shows; a gait job at the training step also with
the training integrator); robustness rows at the first one. Each job
is one ``evaluate`` process in C MuJoCo (``--engine mujoco``) writing ``RUN_DIR/eval/<job>.json``;
a job whose file exists is not run again (``sweep --resume``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

from warp_humanoid.cli.validate import TRAINING_STEP
from warp_humanoid.envs.commands import JUDGED_COURSES
from warp_humanoid.envs.integrator import DEFAULT_INTEGRATOR

EVAL_STEP = 0.001
"""[s] The physics step every policy is judged at (the model's, Sect. 3.1)."""
COURSES = JUDGED_COURSES
"""Steering courses a task with course targets is evaluated on (``evaluate --course``)."""
EVAL_KINDS = ("gait", "course", "robustness", "terrain")
"""The kinds of evaluation job (``EvalJob.kind``), in the order :func:`eval_jobs` lists them."""


@dataclass(frozen=True)
class EvalJob:
    """One ``evaluate`` invocation of a run's policy."""

    name: str
    kind: str
    """One of :data:`EVAL_KINDS`."""
    physics_dt: float
    argv: tuple[str, ...]
    schedule: Optional[str] = None
    perturbation: Optional[str] = None
    course: Optional[str] = None
    terrain: Optional[str] = None
    geometry: Optional[str] = None
    """A terrain job's ground (``--terrain-geometry``); None: the test terrain's own."""

    @property
    def out(self) -> Path:
        """The JSON file the job writes (its ``--out``)."""
        return Path(self.argv[self.argv.index("--out") + 1])

    def writing_to(self, out: Path) -> "EvalJob":
        """The same job with ``--out`` ``out`` (e.g. another directory's file of the same evaluation)."""
        argv = list(self.argv)
        argv[argv.index("--out") + 1] = str(out)
        return dataclasses.replace(self, argv=tuple(argv))


def dt_label(dt: float) -> str:
    """0.001 -> "1ms", 0.0025 -> "2.5ms"."""
    return f"{dt * 1e3:g}ms"


def training_step(run_dir: Path) -> Optional[float]:
    """The physics step [s] a run trained at (``rl/checkpoint.run_physics_dt`` of its ``config.json``);
    None without one (unknown)."""
    from warp_humanoid.rl.checkpoint import RUN_CONFIG, run_physics_dt

    return run_physics_dt(run_dir / RUN_CONFIG)


def training_integrator(run_dir: Path) -> str:
    """The integrator a run trained with (``rl/checkpoint.run_integrator`` of its ``config.json``;
    the model's Euler without one)."""
    from warp_humanoid.rl.checkpoint import RUN_CONFIG, run_integrator

    return run_integrator(run_dir / RUN_CONFIG) or DEFAULT_INTEGRATOR


def resolve_dts(dts: tuple[str, ...], train_dt: float) -> tuple[float, ...]:
    """The evaluation steps of ``--eval-dts`` with ``training`` replaced by ``train_dt``, in
    order, without repeats."""
    out: list[float] = []
    for d in dts:
        v = train_dt if d == TRAINING_STEP else float(d)
        if not any(abs(v - o) < 1e-12 for o in out):
            out.append(v)
    return tuple(out)


def eval_jobs(task: str, policy: Path, out_dir: Path, physics_dts: tuple[float, ...], num_envs: int,
              duration: float, training: Optional[tuple[float, str]] = None) -> list[EvalJob]:
    """The jobs of ``task``'s evaluation of ``policy`` (ONNX), each writing ``out_dir/<name>.json``.
    ``training``: the run's (physics step [s], integrator); a gait or course job at that step runs
    with that integrator (``evaluate --integrator``) when it is not the model's Euler, so "at the
    training step" means as trained."""
    from warp_humanoid.analysis.robustness import PERTURBATIONS
    from warp_humanoid.analysis.targets import task_targets
    from warp_humanoid.envs.registry import make_task_config, schedule_tasks

    targets = task_targets(task)
    steering = make_task_config(task).commands is not None
    base = ("--task", task, "--policy", str(policy), "--engine", "mujoco", "--num-envs", str(num_envs),
            "--duration", f"{duration:g}", "--overwrite")
    jobs = []

    def job(name, kind, dt, extra, **kw):
        out = out_dir / f"{name}.json"
        jobs.append(EvalJob(name, kind, dt, (*base, "--physics-dt", f"{dt:g}", "--out", str(out), *extra), **kw))

    for dt in physics_dts:
        as_trained = (training is not None and abs(dt - training[0]) < 1e-12 and training[1] != DEFAULT_INTEGRATOR)
        integrator = ("--integrator", training[1]) if as_trained else ()
        if targets.gait is not None and (targets.gait.schedules or not steering):
            for sched in targets.gait.schedules or schedule_tasks(task) or (task,):
                extra = () if sched == task else ("--schedule", sched)
                job(f"gait_{sched}_{dt_label(dt)}", "gait", dt, extra + integrator, schedule=sched)
        if targets.course is not None:
            for course in COURSES:
                job(f"course_{course}_{dt_label(dt)}", "course", dt, ("--course", course, *integrator), course=course)
    if targets.robustness is not None:
        dt = physics_dts[0]
        for sched in targets.robustness.schedules or (task,):
            extra = () if sched == task else ("--schedule", sched)
            for p in PERTURBATIONS:
                job(f"robust_{sched}_{p.name}_{dt_label(dt)}", "robustness", dt, (*extra, "--perturb", p.name),
                    schedule=sched, perturbation=p.name)
    if targets.terrain is not None:
        dt, ground = physics_dts[0], targets.terrain.geometry
        geometry, tag = ((), "") if ground is None else (("--terrain-geometry", ground), f"_{ground}")
        for test in targets.terrain.tests:  # a judge's ground is in its file name: no reuse across grounds
            job(f"terrain_{test.terrain}{tag}_{dt_label(dt)}", "terrain", dt,
                ("--terrain", test.terrain, "--schedule", targets.terrain.schedule, *geometry),
                schedule=targets.terrain.schedule, terrain=test.terrain, geometry=ground)
    return jobs


def export_schedule(task: str) -> Optional[str]:
    """For a task with a command generator, a one-schedule task of the same model variant whose
    schedule the export's short check rollout follows (``play`` runs the 30 s course otherwise);
    None for a task that follows a schedule."""
    from warp_humanoid.envs.registry import make_task_config, task_names

    cfg = make_task_config(task)
    if cfg.commands is None:
        return None
    return next(n for n in task_names() if (c := make_task_config(n)).commands is None and c.variant == cfg.variant
                and len(c.command_schedules) == 1)


def export_argv(task: str, checkpoint: Path, out_dir: Path, device: str) -> list[str]:
    """``play``'s arguments that export ``checkpoint`` to ``out_dir/policy.onnx`` and ``policy.pt``
    (a 2-world, 1 s rollout checks the export's parity on the way)."""
    sched = export_schedule(task)
    return ["--task", task, "--checkpoint", str(checkpoint), "--num-envs", "2", "--duration", "1",
            *(["--schedule", sched] if sched else []), "--export", str(out_dir), "--device", device, "--overwrite"]


def run_tool(tool: str, argv: list[str] | tuple[str, ...], log_file: Path, python: str = sys.executable) -> int:
    """Run ``warp_humanoid.cli.<tool>`` with ``argv`` as a process, its output appended to ``log_file``."""
    log_file.parent.mkdir(parents=True, exist_ok=True)
    with open(log_file, "a") as f:
        f.write(f"$ {tool} {' '.join(argv)}\n")
        f.flush()
        return subprocess.run([python, "-m", f"warp_humanoid.cli.{tool}", *argv], stdout=f,
                              stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL).returncode


def run_jobs(jobs: list[tuple[str, EvalJob]], workers: int, log: Callable[[str], None] = print,
             python: str = sys.executable, slots: Optional[threading.Semaphore] = None) -> dict[tuple[str, str], int]:
    """Run (run name, job) pairs whose output is missing, ``workers`` processes at a time; returns
    each job's exit status (0 for a job already done). ``slots``, shared by calls running side by
    side (one per sweep row), caps their processes together."""
    def one(pair):
        run, job = pair
        out = job.out
        if out.exists():
            return pair, 0
        with slots if slots is not None else contextlib.nullcontext():
            code = run_tool("evaluate", job.argv, out.parent / "evaluate.log", python)
        log(f"[sweep] evaluated {run} {job.name}" + ("" if code == 0 else f": FAILED (exit {code}, see "
                                                      f"{out.parent / 'evaluate.log'})"))
        return pair, code

    results = {}
    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        for (run, job), code in pool.map(one, jobs):
            results[(run, job.name)] = code
    return results


def load_result(job: EvalJob) -> Optional[dict]:
    """The JSON a job wrote (None if it did not)."""
    return json.loads(job.out.read_text()) if job.out.exists() else None


__all__ = ["EVAL_STEP", "TRAINING_STEP", "EvalJob", "dt_label", "training_step", "training_integrator", "resolve_dts",
           "eval_jobs", "export_schedule", "export_argv", "run_tool", "run_jobs", "load_result"]
