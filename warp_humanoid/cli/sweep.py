"""Train several seeds and variants of one or more tasks, evaluate each in C MuJoCo, rank them and
promote the best.

    python scripts/sweep.py --task wbc_varying_robust --seeds 0-3 --timesteps 30000000 --out sweeps/robust \\
        --deadline-s 420
    python scripts/sweep.py --task sym10_limits --seeds 0-1 --grid reward.w_torque_limit=-0.3,-1 timestep=0.001 \\
        --out sweeps/limits
    python scripts/sweep.py --resume DIR --promote           # a sweep's --out: finish what the deadline stopped, promote
    python scripts/sweep.py --resume DIR --stage eval --promote   # a GPU host's sweep, brought back: evaluate here
    python scripts/sweep.py --from-sweep DIR --grid timestep=0.001 --timesteps 5000000 --out DIR_1ms   # a stage
    python scripts/sweep.py --task wbc_omni --baseline policies/wbc_omni/checkpoint.pt --timesteps 0 --out sweeps/b
    python scripts/sweep.py --task wbc10_limits sym10_limits --seeds 0-3 --deadline-s 420 --out sweeps/fine \
        --init-from wbc10_limits=policies/wbc10_limits/checkpoint.pt sym10_limits=policies/sym10_limits/checkpoint.pt

Each run is an ordinary ``train`` run directory ``OUT/runs/<task>_s<seed>[_<field><value>...]``
(``warp_humanoid/sweep/plan.py``); ``--concurrent`` of them train side by side on the device, and
``--deadline-s`` stops every run with a final checkpoint before that many seconds
(``sweep/training.py``). As each run ends it is exported (ONNX + TorchScript) and evaluated with its
task's own evaluation in C MuJoCo at every step of ``--eval-dts`` (1 ms, 0.5 ms and the training step),
``--eval-workers`` processes at a time (``sweep/evaluation.py``), and ``OUT/leaderboard.json`` /
``leaderboard.md`` are rewritten (``sweep/leaderboard.py``: targets met, then score).
``--from-sweep DIR`` is a stage after sweep DIR: every run of it, warm-started from its newest
checkpoint, trains on with the grid's changes (a 1 ms fine-tune, another integrator or reward), one
run per parent run and grid point (``plan.finetune_runs``). ``--init-from`` warm-starts every run
from one checkpoint, or each task of a several-task sweep from its own (``TASK=CKPT``), so that one
command (one GPU lease) fine-tunes several tasks side by side.
``--baseline CKPT`` adds an existing checkpoint (or ONNX) as a row to beat; ``--promote`` also
evaluates the committed ``policies/<task>/policy.onnx`` and copies the best run of each task there
unless it misses a target the committed policy meets, in C MuJoCo or in the MuJoCo-Warp files of
its directory (``sweep/promote.py``). ``--resume OUT``
continues a sweep: unfinished runs resume from their newest checkpoint, evaluations already
written are kept. Every input is checked before anything starts; a refusal is one line, exit 2.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

from warp_humanoid.cli.errors import UserError, add_debug_option, tool_main
from warp_humanoid.cli.validate import add_output_argument

DEFAULT_CONCURRENT = 4
"""Runs side by side on one GPU: on an H200 four ``wbc_varying_robust`` runs trained 161 k env
steps/s together against 155 k for one alone (docs/performance.md), so side by side costs no
throughput and overlaps each run's start-up and evaluation with the others' training."""
DEFAULT_TIMESTEPS = 30_000_000
"""The hard tasks (robust, 10 km/h, steering) needed about 30 M steps, not 10 M (docs/results.md)."""
DEFAULT_EVAL_DTS = "0.001,0.0005,training"
"""The evaluation step, a finer one and the run's training step (``sweep/evaluation.py``): a real robot
has no physics step, so a policy should hold as the step shrinks (the robustness set runs at the first
only). ``--eval-dts 0.001,training`` screens at about half the evaluation time."""
SWEEP_FILE = "sweep.json"


STAGES = ("all", "train", "eval")
"""What one call of the sweep does: both steps, or only the GPU's (training) or only the CPU's
(export, C MuJoCo evaluation, leaderboard, promotion)."""


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", nargs="+", help="task(s) to train (see train.py --list-tasks)")
    ap.add_argument("--seeds", help="seeds, e.g. 0-3 or 0,2,5 (default 0)")
    ap.add_argument("--timesteps", type=int, default=None,
                    help=f"environment steps of each run (default {DEFAULT_TIMESTEPS:,}; 0: train nothing, "
                         "only evaluate --baseline rows)")
    ap.add_argument("--grid", nargs="+", default=[], metavar="KEY=V1,V2",
                    help="variants: reward.<field>, env.<field> (env.commands.<field>: a nested one), ppo.<field> "
                         "(train's --reward / --env / --ppo) or timestep, each with comma-separated values (a tuple "
                         "value in brackets: env.commands.vx_range=[-1.1,2.8],[-1.1,3.3]); every combination is a run")
    ap.add_argument("--init-from", nargs="+", default=[], metavar="[TASK=]CKPT",
                    help="warm start from checkpoints (train --init-from): one CKPT for every run, or TASK=CKPT "
                         "per task of a several-task sweep (a task named in none trains from scratch)")
    ap.add_argument("--from-sweep", metavar="DIR",
                    help="a stage after sweep DIR: each of its runs x each --grid point gets a run of the same task "
                         "and seed warm-started from that run's newest checkpoint, with its overrides and the "
                         "grid's (e.g. --grid timestep=0.001: the 1 ms fine-tune of a 2.5 ms sweep)")
    ap.add_argument("--num-envs", type=int, help="training worlds per run (default: the preset's)")
    ap.add_argument("--preset", help="training recipe (train --preset; default: fast on CUDA, paper on CPU)")
    ap.add_argument("--device", help="training device (default: CUDA if available); evaluation runs on the CPU")
    add_output_argument(ap, "--out", "dir", metavar="DIR", help="sweep directory (runs/, leaderboard.json, leaderboard.md)")
    ap.add_argument("--resume", metavar="DIR", help="continue the sweep in DIR (its sweep.json holds the plan)")
    ap.add_argument("--concurrent", type=int, default=DEFAULT_CONCURRENT,
                    help=f"runs training side by side (default {DEFAULT_CONCURRENT})")
    ap.add_argument("--deadline-s", type=float, metavar="S",
                    help="every run ends with a checkpoint within S seconds of the sweep's start (the "
                         "evaluation follows; leave it time: a 10-minute command takes --deadline-s 420)")
    ap.add_argument("--baseline", nargs="+", default=[], metavar="[TASK=]CKPT",
                    help="existing checkpoints (.pt, a run's config.json beside it is read) or .onnx policies "
                         "to evaluate as rows to beat (with --resume: added to the sweep's rows)")
    ap.add_argument("--promote", action="store_true",
                    help="copy the best run of each task into --promote-dir/<task> (see the description)")
    ap.add_argument("--promote-dir", default="policies", help="where --promote writes (default policies/)")
    ap.add_argument("--eval-envs", type=int, default=16, help="C MuJoCo instances per evaluation (default 16)")
    ap.add_argument("--eval-duration", type=float, default=20.0, help="simulated seconds per schedule evaluation")
    ap.add_argument("--eval-dts",
                    help=f"physics steps of the evaluation, comma-separated seconds or 'training' (default "
                         f"{DEFAULT_EVAL_DTS}; --resume: the sweep's own)")
    ap.add_argument("--eval-kinds", metavar="KIND[,KIND]",
                    help="run only these kinds of evaluation job (gait, course, robustness, terrain; default: "
                         "all): a screening pass, e.g. gait first, robustness later for the leaders; the targets "
                         "of the jobs left out show as missed until a later --resume runs them")
    ap.add_argument("--eval-workers", type=int, default=os.cpu_count() or 1,
                    help="evaluation processes at a time (default: the CPU count)")
    ap.add_argument("--stage", choices=STAGES, default="all",
                    help="all (default): train, then evaluate; train: only train (evaluate later with --resume "
                         "DIR --stage eval, e.g. on a CPU node); eval: only export and evaluate the runs that "
                         "have a checkpoint (and the baselines), training nothing")
    add_debug_option(ap)
    return ap.parse_args(argv)


def export_device(training_device: str | None) -> str:
    """The device of the export's short Warp rollout: the runs' training device, else CUDA when present."""
    if training_device:
        return training_device
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


def card_name() -> str:
    """The GPU's name (nvidia-smi), else ``CPU (<n> cores)``."""
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"], capture_output=True,
                             text=True, timeout=20)
        names = [n.strip() for n in out.stdout.splitlines() if n.strip()]
        if out.returncode == 0 and names:
            return names[0]
    except (OSError, subprocess.SubprocessError):
        pass
    return f"CPU ({os.cpu_count()} cores)"


def source_commit() -> str:
    """The package's git commit (``+dirty`` with uncommitted changes to tracked files), or ``unknown``."""
    root = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        if sha.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return sha.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def task_items(items: list[str], tasks: tuple[str, ...], flag: str) -> list[tuple[str, str]]:
    """``[TASK=]PATH`` items -> (task, path); TASK may be left out when the sweep has one task and
    must be a registered task (UserError naming ``flag`` otherwise)."""
    from warp_humanoid.cli.validate import check_task

    out = []
    for item in items:
        task, sep, path = item.partition("=")
        if not sep:
            if len(tasks) != 1:
                raise UserError(f"{flag} {item!r}: name its task (TASK=PATH) when the sweep has several tasks")
            task, path = tasks[0], item
        check_task(task, flag)
        out.append((task, path))
    return out


def parse_baselines(items: list[str], tasks: tuple[str, ...]) -> list[tuple[str, Path]]:
    """``--baseline`` items (:func:`task_items`), each checked as a policy of its task."""
    from warp_humanoid.cli.validate import check_policy

    out = []
    for task, path in task_items(items, tasks, "--baseline"):
        check_policy(path, task, "--baseline")
        out.append((task, Path(path)))
    return out


def parse_init_from(items: list[str], tasks: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    """``--init-from`` -> (task, checkpoint) of each warm-started task: one bare CKPT starts every
    task from it; otherwise one ``TASK=CKPT`` per task of the sweep (:func:`task_items`). A run
    directory stands for its newest checkpoint."""
    from warp_humanoid.cli.validate import resolve_checkpoint

    if len(items) == 1 and "=" not in items[0]:
        ckpt = str(resolve_checkpoint(items[0], "--init-from"))
        return tuple((t, ckpt) for t in tasks)
    pairs = task_items(items, tasks, "--init-from")
    named = [t for t, _ in pairs]
    for t in named:
        if t not in tasks:
            raise UserError(f"--init-from {t}=...: {t!r} is not a --task of this sweep ({', '.join(tasks)})")
    if len(set(named)) != len(named):
        raise UserError("--init-from names a task twice: give one checkpoint per task")
    return tuple((t, str(resolve_checkpoint(p, "--init-from"))) for t, p in pairs)


def check_eval_dts(dts: tuple[str, ...], tasks) -> None:
    """Each step of ``--eval-dts`` but ``training`` is a physics step of every task (``check_physics_step``)."""
    from warp_humanoid.cli.validate import check_physics_step
    from warp_humanoid.sweep.evaluation import TRAINING_STEP

    for d in dts:
        if d != TRAINING_STEP:
            for task in tasks:
                check_physics_step(float(d), task, "--eval-dts")


def parent_runs(root: Path) -> tuple[list[tuple["RunSpec", Path]], list[str]]:
    """The runs of the sweep in ``root`` with their newest checkpoints, and their tasks in order
    (``--from-sweep``); UserError if it is no sweep or a run has no checkpoint yet."""
    from warp_humanoid.cli.validate import newest_checkpoint
    from warp_humanoid.sweep.plan import RunSpec

    path = root / SWEEP_FILE
    if not path.is_file():
        raise UserError(f"--from-sweep {str(root)!r} holds no {SWEEP_FILE}; give a sweep directory")
    runs = [RunSpec.from_dict(d) for d in json.loads(path.read_text())["runs"]]
    found = [(r, newest_checkpoint(root / "runs" / r.name)) for r in runs]
    missing = [r.name for r, c in found if c is None]
    if not runs or missing:
        raise UserError(f"--from-sweep {str(root)!r}: " + (f"no checkpoint yet for {', '.join(missing)} (finish them "
                        "with --resume)" if missing else "the sweep has no training runs"))
    return found, list(dict.fromkeys(r.task for r in runs))


def refuse_cpu_training_of_a_gpu_sweep(root: Path, desc: dict) -> None:
    """UserError when resuming ``root`` would continue, on a host without CUDA, runs that a GPU
    trained (no device named): the CPU takes hours for what the card did in minutes, and a sweep
    brought back from a GPU host to be evaluated wants ``--stage eval``."""
    from warp_humanoid.sweep.training import RunState

    card = desc.get("card") or ""
    if not card or card.startswith("CPU"):
        return
    unfinished = [r["name"] for r in desc["runs"]
                  if r.get("device") is None and RunState.load(root / "runs" / r["name"]).to_train]
    if unfinished and export_device(None) == "cpu":
        raise UserError(f"--resume {str(root)!r}: {len(unfinished)} run(s) trained on {card} did not finish and this "
                        "host has no CUDA device, so they would train on the CPU; add --stage eval to evaluate "
                        "what they reached, or resume on a GPU host")


def parse_eval_kinds(text) -> tuple[str, ...]:
    """``--eval-kinds``: a comma-separated subset of ``EVAL_KINDS``, kept in their order; None: all."""
    from warp_humanoid.sweep.evaluation import EVAL_KINDS

    if text is None:
        return EVAL_KINDS
    kinds = {k.strip() for k in text.split(",")}
    unknown = sorted(kinds - set(EVAL_KINDS))
    if unknown:
        raise UserError(f"--eval-kinds {text!r}: unknown kind {', '.join(unknown)!r}; known: {', '.join(EVAL_KINDS)}")
    return tuple(k for k in EVAL_KINDS if k in kinds)


def validate(args) -> dict:
    """Every input, before anything starts; returns the sweep description written to sweep.json."""
    from warp_humanoid.cli.validate import check_at_least, check_device, check_output_dir, check_positive, check_task
    from warp_humanoid.sweep.evaluation import EVAL_KINDS, TRAINING_STEP
    from warp_humanoid.sweep.plan import SweepPlan, check_run, expand, finetune_runs, parse_grid, parse_seeds

    check_at_least(args.concurrent, "--concurrent")
    check_at_least(args.eval_envs, "--eval-envs")
    check_at_least(args.eval_workers, "--eval-workers")
    check_positive(args.eval_duration, "--eval-duration")
    if args.deadline_s is not None:
        check_positive(args.deadline_s, "--deadline-s")
    if args.promote and args.stage == "train":
        raise UserError("--promote needs the evaluation: drop --stage train (promote later with --resume DIR --promote)")
    args.eval_kinds = parse_eval_kinds(args.eval_kinds)
    if args.promote and args.eval_kinds != EVAL_KINDS:
        raise UserError("--promote judges every target: drop --eval-kinds")
    dts = tuple(d.strip() for d in (args.eval_dts or DEFAULT_EVAL_DTS).split(","))
    for d in dts:
        if d != TRAINING_STEP:
            try:
                float(d)
            except ValueError:
                raise UserError(f"--eval-dts {d!r} is neither a physics step in seconds nor {TRAINING_STEP!r}") from None
    if args.resume:
        given = [f for f, v in (("--task", args.task), ("--grid", args.grid), ("--out", args.out),
                                ("--init-from", args.init_from), ("--timesteps", args.timesteps),
                                ("--seeds", args.seeds), ("--from-sweep", args.from_sweep)) if v]
        if given:
            raise UserError(f"--resume takes its plan from {SWEEP_FILE}; drop {', '.join(given)}")
        path = Path(args.resume) / SWEEP_FILE
        if not path.is_file():
            raise UserError(f"--resume {args.resume!r} holds no {SWEEP_FILE}; give a sweep directory")
        desc = json.loads(path.read_text())
        if args.eval_dts:
            check_eval_dts(dts, desc["plan"]["tasks"])
            desc["eval_dts"] = list(dts)
        if args.stage != "eval":
            refuse_cpu_training_of_a_gpu_sweep(Path(args.resume), desc)
        known = {tuple(b) for b in desc["baselines"]}  # --baseline adds rows to the resumed sweep
        desc["baselines"] += [[t, str(p)] for t, p in parse_baselines(args.baseline, tuple(desc["plan"]["tasks"]))
                              if (t, str(p)) not in known]
        return desc
    parents = None
    if args.from_sweep:
        given = [f for f, v in (("--task", args.task), ("--seeds", args.seeds), ("--init-from", args.init_from)) if v]
        if given:
            raise UserError(f"--from-sweep takes each run's task, seed and checkpoint from its parent run; drop "
                            f"{', '.join(given)}")
        parents, args.task = parent_runs(Path(args.from_sweep))
    if not args.task:
        raise UserError("--task is required (or --resume DIR, or --from-sweep DIR)")
    if not args.out:
        raise UserError("--out DIR is required: the sweep's runs and leaderboard go there")
    for t in args.task:
        check_task(t)
    if len(set(args.task)) != len(args.task):
        raise UserError("--task names a task twice")
    check_eval_dts(dts, args.task)
    if args.device is not None:
        check_device(args.device)
    timesteps = DEFAULT_TIMESTEPS if args.timesteps is None else args.timesteps
    check_at_least(timesteps, "--timesteps", 0)
    check_output_dir(args.out, "--out", False, writes=(SWEEP_FILE,))
    try:
        seeds = parse_seeds(args.seeds or "0") if parents is None else tuple(sorted({r.seed for r, _ in parents}))
        grid = parse_grid(args.grid)
    except ValueError as e:
        raise UserError(str(e)) from None
    baselines = parse_baselines(args.baseline, tuple(args.task))
    init_from = parse_init_from(args.init_from, tuple(args.task)) if args.init_from else ()
    plan = SweepPlan(tuple(args.task), seeds, timesteps, grid, init_from, args.num_envs, args.device, args.preset)
    if parents is None:
        runs = expand(plan) if timesteps > 0 else ()
    else:
        runs = finetune_runs(tuple(r for r, _ in parents), {r.name: str(c) for r, c in parents}, grid, timesteps,
                             args.num_envs, args.device, args.preset) if timesteps > 0 else ()
    if not runs and not baselines:
        raise UserError("--timesteps 0 trains nothing: give --baseline checkpoints to evaluate")
    for run in runs:
        try:
            check_run(run)
        except ValueError as e:
            raise UserError(f"run {run.name}: {e}") from None
    return {"plan": {"tasks": list(plan.tasks), "seeds": list(seeds), "timesteps": timesteps,
                     "grid": {k: list(v) for k, v in grid},
                     **({"from_sweep": str(Path(args.from_sweep).resolve())} if parents is not None else {})},
            "runs": [r.to_dict() for r in runs], "baselines": [[t, str(p)] for t, p in baselines],
            "eval_dts": list(dts), "card": None, "commit": None}


class Sweep:
    """One sweep directory: its runs, their export and evaluation, the leaderboard."""

    def __init__(self, root: Path, desc: dict, args) -> None:
        from warp_humanoid.sweep.plan import RunSpec

        self.root, self.desc, self.args = root, desc, args
        self.runs = [RunSpec.from_dict(d) for d in desc["runs"]]
        self.lock = threading.Lock()
        self.jobs: dict[str, list] = {}
        self.meta: dict[str, dict] = {}
        self.eval_device = export_device(desc["runs"][0].get("device") if desc["runs"] else None)
        """Where the export's check rollout runs: the training device (a GPU host's bundle may have no
        Warp CPU compiler); the C MuJoCo evaluation itself always runs on the CPU."""
        self.slots = threading.BoundedSemaphore(max(1, args.eval_workers))
        """Evaluation processes of all rows together: rows are evaluated side by side (a row of a
        few jobs leaves the other cores to the next), at most ``--eval-workers`` processes at once."""

    def run_dir(self, name: str) -> Path:
        return self.root / "runs" / name

    def task_of(self, name: str) -> str:
        """The task of a row: an existing policy's, or the run's."""
        return self.meta[name]["task"] if name in self.meta else next(r.task for r in self.runs if r.name == name)

    def log(self, msg: str) -> None:
        with self.lock:
            print(msg, flush=True)

    # -- rows that are not trained here
    def add_baselines(self) -> None:
        for task, path in self.desc["baselines"]:
            name = f"baseline_{Path(path).parent.name}_{Path(path).stem}"
            self._add_existing(name, task, Path(path), "baseline")

    def add_committed(self) -> None:
        for task in sorted({r.task for r in self.runs} | {t for t, _ in self.desc["baselines"]}):
            onnx = Path(self.args.promote_dir) / task / "policy.onnx"
            if onnx.is_file():
                self._add_existing(f"committed_{task}", task, onnx, "committed")

    def _add_existing(self, name: str, task: str, path: Path, source: str) -> None:
        d = self.run_dir(name)
        d.mkdir(parents=True, exist_ok=True)
        (d / "source.json").write_text(json.dumps({"path": str(path), "task": task, "source": source}) + "\n")
        cfg = path.parent / "config.json"
        if path.suffix == ".pt" and cfg.is_file() and not (d / "config.json").exists():
            shutil.copy2(cfg, d / "config.json")
        self.meta[name] = {"task": task, "source": source, "path": path}

    # -- export and evaluation of one row
    def policy_of(self, name: str) -> tuple[Path | None, Path | None]:
        """(ONNX to evaluate, checkpoint it came from) of a row, exporting the checkpoint first."""
        from warp_humanoid.sweep.evaluation import export_argv, run_tool
        from warp_humanoid.sweep.training import newest_checkpoint

        meta = self.meta.get(name)
        d = self.run_dir(name)
        if meta is not None and meta["path"].suffix == ".onnx":
            return meta["path"], None
        ckpt = meta["path"] if meta is not None else newest_checkpoint(d)
        if ckpt is None:
            return None, None
        task = self.task_of(name)
        out = d / "export"
        stamp = out / "source.txt"
        # a run's own checkpoint is named relative to its directory, so a sweep moved whole (trained
        # on a GPU host, evaluated elsewhere) keeps its exports and evaluations; an older stamp holds
        # the absolute path
        source = str(ckpt.relative_to(d)) if ckpt.is_relative_to(d) else str(ckpt)
        stamped = stamp.read_text().strip() if stamp.exists() else None
        if not (stamped in (source, str(ckpt)) and (out / "policy.onnx").exists()):
            shutil.rmtree(out, ignore_errors=True)
            argv = export_argv(task, ckpt, out, self.eval_device)
            if meta is not None and (d / "config.json").exists():  # a baseline's run config, copied beside its row
                dt = json.loads((d / "config.json").read_text()).get("env_cfg", {}).get("timestep")
                if dt:
                    argv += ["--training-physics-dt", str(dt)]
            # a run of this sweep: export reads its training step from the config.json beside the checkpoint
            code = run_tool("play", argv, d / "export.log")
            if code != 0 or not (out / "policy.onnx").exists():
                self.log(f"[sweep] export of {name} FAILED (exit {code}, see {d / 'export.log'})")
                return None, ckpt
            stamp.write_text(f"{source}\n")
            for old in (d / "eval").glob("*.json"):  # evaluations of an older checkpoint
                old.unlink()
        return out / "policy.onnx", ckpt

    def evaluate(self, name: str) -> None:
        from warp_humanoid.rl.checkpoint import RUN_CONFIG
        from warp_humanoid.sweep.evaluation import (EVAL_STEP, TRAINING_STEP, dt_label, eval_jobs, resolve_dts,
                                                    run_jobs, training_integrator, training_step)

        task = self.task_of(name)
        onnx, _ = self.policy_of(name)
        d = self.run_dir(name)
        train_dt, train_int = training_step(d), training_integrator(d)
        if onnx is not None and name in self.meta and self.meta[name]["path"].suffix == ".onnx":
            from warp_humanoid.deploy.sim2sim import read_policy_metadata
            meta = read_policy_metadata(onnx)
            train_dt = meta.get("training_physics_dt") or train_dt
            train_int = meta.get("training_integrator") or train_int
        if train_dt is None:
            train_dt = EVAL_STEP
            if TRAINING_STEP in self.desc["eval_dts"]:
                self.log(f"[sweep] {name}: its training step is not recorded (no {RUN_CONFIG}, no "
                         f"training_physics_dt in its ONNX): '{TRAINING_STEP}' is judged at {dt_label(train_dt)}")
        train_dt = float(train_dt)
        dts = resolve_dts(tuple(self.desc["eval_dts"]), train_dt)
        jobs = [] if onnx is None else eval_jobs(task, onnx, d / "eval", dts, self.args.eval_envs,
                                                 self.args.eval_duration, (train_dt, train_int))
        self.jobs[name] = jobs  # every job's targets count; those of kinds left out stay missed
        run_jobs([(name, j) for j in jobs if j.kind in self.args.eval_kinds], self.args.eval_workers, self.log,
                 slots=self.slots)
        self.write_leaderboard()

    # -- leaderboard
    def rows(self):
        from warp_humanoid.sweep.leaderboard import Row, gathered_checks
        from warp_humanoid.sweep.training import RunState, run_steps

        rows = []
        for name, jobs in sorted(self.jobs.items()):
            d = self.run_dir(name)
            run = next((r for r in self.runs if r.name == name), None)
            meta = self.meta.get(name, {})
            state = RunState.load(d)
            task = run.task if run else meta["task"]
            rows.append(Row(run=name, task=task, seed=run.seed if run else None,
                            overrides=dict(run.overrides) if run else {},
                            steps=run_steps(d), wall_s=state.wall_s if run else None,
                            card=self.desc["card"] if run else "-", commit=self.desc["commit"] if run else "-",
                            status=state.status if run else meta.get("source", "-"),
                            checks=gathered_checks(task, jobs) if jobs else {},
                            source="sweep" if run else meta["source"]))
        return rows

    def write_leaderboard(self):
        from warp_humanoid.sweep.leaderboard import write_leaderboard

        with self.lock:
            rows = self.rows()
            write_leaderboard(rows, self.root)
        return rows


def _save(root: Path, desc: dict) -> None:
    (root / SWEEP_FILE).write_text(json.dumps(desc, indent=2) + "\n")


def print_table(rows) -> None:
    from warp_humanoid.sweep.leaderboard import rank

    for r in rank(rows):
        missed = [k for k, c in sorted(r.checks.items()) if not c.met]
        steps = "-" if r.steps is None else f"{r.steps / 1e6:.1f} M"
        print(f"[sweep] {r.task:20s} #{r.rank} {r.run:40s} {r.met:2d}/{len(r.checks):2d} met  score "
              f"{r.score:6.3f}  {steps:>8s}  missed: {', '.join(missed) or '-'}")


@tool_main
def main(argv=None) -> int:
    t0 = time.monotonic()
    args = parse_args(argv)
    desc = validate(args)
    root = Path(args.resume or args.out)
    root.mkdir(parents=True, exist_ok=True)
    desc["card"] = desc.get("card") or card_name()
    desc["commit"] = desc.get("commit") or source_commit()
    _save(root, desc)
    sweep = Sweep(root, desc, args)
    evaluating = args.stage != "train"
    if evaluating:
        sweep.add_baselines()
    if args.promote:
        sweep.add_committed()
    from warp_humanoid.sweep.training import train_runs

    print(f"[sweep] {len(sweep.runs)} run(s), {len(sweep.meta)} existing polic(ies) to evaluate -> {root} "
          f"(card {desc['card']}, commit {desc['commit']}, stage {args.stage})", flush=True)
    deadline = None if args.deadline_s is None else t0 + args.deadline_s
    with ThreadPoolExecutor(max_workers=max(1, args.eval_workers)) as evaluator:  # rows side by side, sharing slots
        pending: dict[str, Future] = {}

        def evaluate(name: str) -> None:
            """Evaluate a row once: two evaluations of one row side by side would export into one folder."""
            if name not in pending:
                pending[name] = evaluator.submit(sweep.evaluate, name)

        for name in sweep.meta:
            evaluate(name)
        if sweep.runs and args.stage != "eval":
            dirs = {r.name: sweep.run_dir(r.name) for r in sweep.runs}
            train_runs(sweep.runs, dirs, args.concurrent, deadline, sweep.log,
                       on_finished=(lambda run: evaluate(run.name)) if evaluating else None)
        if evaluating:
            for run in sweep.runs:  # runs trained by an earlier call (of a resumed sweep, or --stage eval)
                if (sweep.run_dir(run.name) / "config.json").exists():
                    evaluate(run.name)
        for f in list(pending.values()):
            f.result()
    rows = sweep.write_leaderboard()
    print_table(rows)
    print(f"[sweep] leaderboard: {root / 'leaderboard.md'} ({time.monotonic() - t0:.0f} s)")
    if args.promote:
        from warp_humanoid.sweep.leaderboard import rank
        from warp_humanoid.sweep.promote import decide, promote

        for dec in decide(rank(rows)):
            if dec.row is None:
                print(f"[sweep] {dec.task}: not promoted: {dec.reason}")
                continue
            onnx, ckpt = sweep.policy_of(dec.row.run)
            if ckpt is None:
                print(f"[sweep] {dec.task}: not promoted: {dec.row.run} has no checkpoint to commit")
                continue
            promote(dec, sweep.run_dir(dec.row.run), ckpt, onnx.parent, sweep.jobs[dec.row.run],
                    Path(args.promote_dir), root / "leaderboard.md", sweep.eval_device, sweep.log)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
