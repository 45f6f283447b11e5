"""Checks of a tool's command line that run before any environment is built or rollout runs.

Each check raises :class:`~warp_humanoid.cli.errors.UserError` with a one-line message naming
the argument and the file. Output rule (every output flag of every tool, declared with
:func:`add_output_argument`): the check creates the missing parent directories of an output path
(as ``mkdir -p`` would), so the tool's write after its work cannot fail on them, and refuses the path
before any work when they cannot be created (a file in the way, no permission); an output path must
not be an existing path of the other kind (a directory given as a file, or the reverse); an existing
output file, or an output directory that already holds the files the tool writes there, is refused
unless ``--overwrite`` is given.
"""

from __future__ import annotations

import difflib
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Optional

from warp_humanoid.cli.errors import UserError

POLICY_SUFFIXES = (".pt", ".onnx")


def check_task(task: str, flag: str = "--task") -> str:
    """``task`` if it is registered, else a UserError with the closest names ("did you mean") and
    the registered tasks."""
    from warp_humanoid.envs.registry import task_names

    names = list(task_names())
    if task not in names:
        close = difflib.get_close_matches(str(task), names, n=3, cutoff=0.6)
        quoted = [repr(n) for n in close]
        hint = f"did you mean {' or '.join([', '.join(quoted[:-1]), quoted[-1]] if len(quoted) > 1 else quoted)}? " \
            if close else ""
        raise UserError(f"{flag} {task!r} is not a registered task; {hint}known: {', '.join(names)} "
                        "(see train --list-tasks)")
    return task


def check_schedule(schedule: Optional[str], flag: str = "--schedule") -> None:
    """A ``--schedule TASK`` names a registered task too."""
    if schedule is not None:
        check_task(schedule, flag)


def check_at_least(value: Optional[float], flag: str, minimum: float = 1) -> None:
    """``value >= minimum`` (None: not given, nothing to check)."""
    if value is not None and value < minimum:
        raise UserError(f"{flag} {value} is too small; it must be >= {minimum}")


def check_positive(value: Optional[float], flag: str) -> None:
    """``value > 0`` (None: not given)."""
    if value is not None and not value > 0:
        raise UserError(f"{flag} {value} must be > 0")


DEVICE_NAME = re.compile(r"cpu|cuda(:\d+)?")
"""The device names the tools take."""


def check_device_name(device: Optional[str], flag: str = "--device") -> None:
    """``device`` is None, 'cpu', 'cuda' or 'cuda:N' (checked without importing torch or Warp)."""
    if device is not None and not DEVICE_NAME.fullmatch(str(device)):
        raise UserError(f"{flag}: unknown device {device!r}; use 'cpu', 'cuda' or 'cuda:N'")


def check_device(device: Optional[str], flag: str = "--device") -> str:
    """The Warp device string of ``device`` (None: CUDA if available); an unknown name or CUDA
    without a GPU is a UserError."""
    check_device_name(device, flag)
    if device == "cpu":
        return device  # no torch or Warp import for the CPU
    from warp_humanoid.envs.make import resolve_device

    if device is not None and str(device).startswith("cuda"):
        try:
            import torch
        except ImportError:
            torch = None
        if torch is not None and not torch.cuda.is_available():  # before Warp's own CUDA warning
            raise UserError(f"{flag} {device!r}: no CUDA GPU is available on this machine; use --device cpu")
    try:
        return resolve_device(device)
    except ValueError as e:
        raise UserError(f"{flag}: {e}") from None


def config_dims(cfg) -> tuple[int, int]:
    """(policy observations, actions) of an EnvConfig, from the configuration alone (no env build)."""
    from warp_humanoid.envs.observation_layout import observation_layout
    from warp_humanoid.robot.names import motor_names

    names = motor_names(cfg.variant)
    return observation_layout(names, cfg.clock, cfg.observation).num_policy, len(names)


def task_dims(task: str) -> tuple[int, int]:
    """(policy observations, actions) of a registered task."""
    from warp_humanoid.envs.registry import make_task_config

    return config_dims(make_task_config(task))


def check_readable_file(path: str | os.PathLike, flag: str, what: str = "file") -> Path:
    p = Path(path)
    if not p.exists():
        raise UserError(f"{flag} {str(p)!r}: no such {what}; check the path")
    if p.is_dir():
        raise UserError(f"{flag} {str(p)!r} is a directory; give a {what}")
    if not os.access(p, os.R_OK):
        raise UserError(f"{flag} {str(p)!r} is not readable; check its permissions")
    return p


def onnx_metadata(path: str | os.PathLike, flag: str = "--policy") -> dict:
    """The validated ``warp_humanoid`` metadata of an ONNX file; a corrupt file, a foreign ONNX
    or incomplete metadata is a UserError naming the file."""
    from warp_humanoid.deploy.sim2sim import read_policy_metadata

    try:
        return read_policy_metadata(path)
    except (ValueError, OSError) as e:
        raise UserError(f"{flag}: {e}") from None


@dataclass(frozen=True)
class PolicyFile:
    """A checked policy: its path, kind ('pt' or 'onnx') and, for an ONNX, its metadata."""

    path: Path
    kind: str
    metadata: Optional[dict] = None


def check_policy(path: str | os.PathLike, task: str, flag: str = "--policy", onnx_only: bool = False) -> PolicyFile:
    """``path`` is a readable ``model_*.pt`` checkpoint or ``.onnx`` export whose observation and
    action sizes (and, for an ONNX, model variant and clock) fit ``task``."""
    p = check_readable_file(path, flag, "policy file")
    if onnx_only and p.suffix != ".onnx":
        raise UserError(f"{flag} {str(p)!r} is not an .onnx export, and C MuJoCo runs only exported policies; give "
                        "a policy.onnx (play --export writes one)")
    if p.suffix not in POLICY_SUFFIXES:
        raise UserError(f"{flag} {str(p)!r} is neither a .pt checkpoint nor an .onnx export; give a model_*.pt "
                        "or a policy.onnx")
    num_obs, num_actions = task_dims(task)
    if p.suffix == ".onnx":
        meta = onnx_metadata(p, flag)
        from warp_humanoid.deploy.sim2sim import check_policy_task

        try:
            check_policy_task(meta, task)
        except ValueError as e:
            raise UserError(f"{flag} {str(p)!r}: {e}; give a policy of task {task!r}") from None
        if (int(meta["num_obs"]), int(meta["num_actions"])) != (num_obs, num_actions):
            raise UserError(f"{flag} {str(p)!r} expects {meta['num_obs']} observations and {meta['num_actions']} "
                            f"actions (task {meta.get('task')!r}), task {task!r} has {num_obs} and {num_actions}; "
                            f"give a policy of task {task!r}")
        return PolicyFile(p, "onnx", meta)
    from warp_humanoid.rl.checkpoint import check_checkpoint_matches, read_checkpoint

    try:
        ckpt = read_checkpoint(str(p))
        check_checkpoint_matches(ckpt, str(p), num_obs, num_actions, task)
    except ValueError as e:
        raise UserError(f"{flag}: {e}" + ("; give a checkpoint of task " + repr(task) if "another task" in str(e)
                                          else "")) from None
    return PolicyFile(p, "pt")


TRAINING_STEP = "training"
"""``evaluate --physics-dt`` / ``--integrator`` and ``sweep --eval-dts`` value that stands for the
policy's own training step or integrator (its ONNX metadata or run ``config.json``)."""


def _trained_with(policy: PolicyFile, metadata_key: str, flag: str):
    """``analysis.report.trained_with`` of ``policy`` for ``FLAG training``, a broken run
    ``config.json`` a UserError naming the flag."""
    from warp_humanoid.analysis.report import trained_with

    try:
        return trained_with(policy.path, metadata_key, policy.metadata if policy.kind == "onnx" else None)
    except ValueError as e:
        raise UserError(f"{flag} {TRAINING_STEP}: {e}") from None


def check_physics_step(dt: float, task: str, flag: str = "--physics-dt", control_dt: Optional[float] = None) -> float:
    """``dt`` [s] as a physics step of ``task``: one the environment accepts (``EnvConfig.timestep``)
    that divides the control period ``control_dt`` (default: the task's, 25 ms), so the decimation
    ``control_dt / dt`` is an integer (``envs.config.timestep_overrides``); UserError otherwise."""
    from warp_humanoid.envs.config import timestep_overrides
    from warp_humanoid.envs.registry import make_task_config

    try:
        make_task_config(task, **timestep_overrides(float(dt), control_dt))
    except ValueError as e:
        raise UserError(f"{flag} {dt}: {str(e).removeprefix('EnvConfig.')}") from None
    return float(dt)


def check_physics_dt(value: Optional[str], policy: PolicyFile, task: str, flag: str = "--physics-dt") -> Optional[float]:
    """The physics step [s] of an evaluation: ``value`` in seconds, or ``training`` for the policy's
    training step (an ONNX's ``training_physics_dt``, a checkpoint's run ``config.json``), checked by
    :func:`check_physics_step`; None (not given) keeps each engine's default."""
    if value is None:
        return None
    if str(value).strip().lower() == TRAINING_STEP:
        dt = _trained_with(policy, "training_physics_dt", flag)
        where = ("its metadata names no training_physics_dt (exported before it was recorded, or from a "
                 "checkpoint without its run's config.json; play --export --training-physics-dt adds it)"
                 if policy.kind == "onnx" else "no config.json of its training run lies next to it")
        if dt is None:
            raise UserError(f"{flag} {TRAINING_STEP}: the training step of {str(policy.path)!r} is unknown: {where}; "
                            "give the step in seconds (e.g. 0.0025)")
    else:
        try:
            dt = float(value)
        except ValueError:
            raise UserError(f"{flag} {value!r} is neither a physics step in seconds (e.g. 0.001, 0.0025) nor "
                            f"{TRAINING_STEP!r}") from None
    control_dt = float(policy.metadata["control_dt"]) if policy.kind == "onnx" else None
    return check_physics_step(dt, task, flag, control_dt)


def check_integrator_option(value: Optional[str], policy: PolicyFile, flag: str = "--integrator") -> Optional[str]:
    """The physics integrator of an evaluation (``envs/integrator.py``): ``value``, or ``training``
    for the policy's training integrator (an ONNX's ``training_integrator``, a checkpoint's run
    ``config.json``); None (not given) keeps the model's Euler. UserError otherwise."""
    from warp_humanoid.envs.integrator import INTEGRATORS, check_integrator

    if value is None:
        return None
    if str(value).strip().lower() == TRAINING_STEP:
        name = _trained_with(policy, "training_integrator", flag)
        if name is None:
            raise UserError(f"{flag} {TRAINING_STEP}: the training integrator of {str(policy.path)!r} is unknown "
                            f"(no training_integrator in its metadata or run config.json); give one of "
                            f"{', '.join(INTEGRATORS)}")
        value = name
    try:
        return check_integrator(value, flag)
    except ValueError as e:
        raise UserError(str(e)) from None


def newest_checkpoint(run_dir: Path) -> Optional[Path]:
    """The ``model_<it>.pt`` with the highest iteration in ``run_dir`` (None if there is none)."""
    found = [(int(m.group(1)), p) for p in Path(run_dir).glob("model_*.pt")
             if (m := re.fullmatch(r"model_(\d+)\.pt", p.name))]
    return max(found)[1] if found else None


def resolve_checkpoint(path: str | os.PathLike, flag: str) -> Path:
    """A checkpoint path, or for a run directory its newest ``model_<it>.pt``."""
    p = Path(path)
    if p.is_dir():
        ckpt = newest_checkpoint(p)
        if ckpt is None:
            raise UserError(f"{flag} {str(p)!r} is a directory without model_*.pt checkpoints; give a run "
                            "directory of train or a checkpoint file")
        return ckpt
    return check_readable_file(p, flag, "checkpoint")


OUTPUT_KINDS = ("file", "dir")
"""What an output flag names (``add_output_argument``)."""


def add_output_argument(ap, flag: str, kind: str, **kwargs):
    """``ap.add_argument(flag, **kwargs)`` for an output path; ``kind`` ('file' or 'dir') is kept on
    the action as ``output_kind``, so the output rule can be tested over every tool's parser."""
    if kind not in OUTPUT_KINDS:
        raise ValueError(f"output kind {kind!r} is not one of {OUTPUT_KINDS}")
    action = ap.add_argument(flag, **kwargs)
    action.output_kind = kind
    return action


def _make_parents(p: Path, flag: str) -> None:
    """Create the missing parent directories of ``p``; UserError if a file is in the way or a
    parent is not writable."""
    parent = p.absolute().parent
    ancestor = parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UserError(f"{flag} {str(p)!r} cannot be created: {str(ancestor)!r} is a file; choose another path")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise UserError(f"{flag} {str(p)!r} cannot be created: {str(ancestor)!r} is not writable; "
                        "choose a writable location")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"{flag} {str(p)!r}: cannot create {str(parent)!r} ({e.strerror}); "
                        "choose a writable location") from None


def check_output_file(path: Optional[str | os.PathLike], flag: str, overwrite: bool = False) -> None:
    """An output file: its parents created, not a directory, not an existing file unless ``overwrite``."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise UserError(f"{flag} {str(p)!r} is a directory; give a file path")
    if p.exists():
        if not overwrite:
            raise UserError(f"{flag} {str(p)!r} already exists; pass --overwrite to replace it, or choose "
                            "another path")
        if not os.access(p, os.W_OK):
            raise UserError(f"{flag} {str(p)!r} is not writable; check its permissions")
        return
    _make_parents(p, flag)


def check_output_dir(path: Optional[str | os.PathLike], flag: str, overwrite: bool = False,
                     writes: Iterable[str] = ()) -> None:
    """An output directory: its parents created, not an existing file; if it exists, none of the names
    (glob patterns) in ``writes`` may exist in it unless ``overwrite``."""
    if path is None:
        return
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UserError(f"{flag} {str(p)!r} is an existing file; give a directory")
    if not p.exists():
        _make_parents(p, flag)
        return
    if not os.access(p, os.W_OK | os.X_OK):
        raise UserError(f"{flag} {str(p)!r} is not writable; choose a writable directory")
    present = sorted({q.name for pattern in writes for q in p.glob(pattern)})
    if present and not overwrite:
        raise UserError(f"{flag} {str(p)!r} already holds {', '.join(present[:4])}"
                        f"{' ...' if len(present) > 4 else ''}; pass --overwrite to replace them, or choose "
                        "another directory")


def add_overwrite_option(ap) -> None:
    """``--overwrite``: replace existing outputs (refused otherwise, see the module docstring)."""
    ap.add_argument("--overwrite", action="store_true", help="replace existing output files (refused otherwise)")


__all__ = ["check_task", "check_schedule", "check_at_least", "check_positive", "DEVICE_NAME", "check_device_name",
           "check_device", "config_dims", "task_dims", "check_readable_file", "onnx_metadata", "PolicyFile",
           "check_policy", "TRAINING_STEP", "check_physics_step", "check_physics_dt",
           "check_integrator_option", "newest_checkpoint",
           "resolve_checkpoint", "OUTPUT_KINDS", "add_output_argument", "check_output_file", "check_output_dir",
           "add_overwrite_option"]
