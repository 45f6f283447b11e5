"""Run a trained policy deterministically, print a gait summary, export, record a video.

    python scripts/play.py --task wbc_varying --checkpoint policies/wbc_varying/policy.onnx
    python scripts/play.py --task sym6 --checkpoint logs/sym6/<stamp>/model_99.pt --export /tmp/sym6_export
    python scripts/play.py --task sym10_limits --checkpoint <copied>.pt --export /tmp/x --training-physics-dt 0.0025
    python scripts/play.py --task sym6 --checkpoint policies/sym6/policy.onnx --video sym6.mp4
    python scripts/play.py --task wbc_omni --checkpoint logs/wbc_omni/<stamp>/model_<it>.pt --export /tmp/wbc_omni
    python scripts/play.py --task wbc_omni --checkpoint /tmp/wbc_omni/policy.onnx --drive keyboard

Every task plays on the flat plane, the ground of its evaluation; ``--terrain NAME`` plays it on a
preset of ``envs/terrain.py`` (``training``: a terrain task's training grid; the test terrains), in
Warp.

A steering task (``wbc_omni``, ``legs_omni``) draws random commands per world; without
``--schedule`` or ``--drive`` it plays the scripted 30 s course (``envs/commands.py``) in Warp in
every world and prints the per-segment tracking, as ``evaluate.py`` does.

``--export DIR`` writes ``DIR/policy.onnx`` (dynamic batch, observation normaliser, deployment
metadata) and ``DIR/policy.pt`` (TorchScript) from a ``.pt`` checkpoint, after checking that both
reproduce the torch policy to 1e-5. The metadata's ``training_physics_dt`` is the step of the run
that wrote the checkpoint (its ``config.json``), or ``--training-physics-dt`` for a checkpoint
copied without one; ``training_integrator`` that run's integrator (unknown without the file);
the command ranges and randomization those the run trained with (its ``env_overrides`` on the
task's configuration; the task's own without the file).
Every input is checked before the environment is built; existing outputs (``--json``, ``--video``,
the export's files, PNGs in ``--plots``) are replaced only with ``--overwrite``; a refusal is one
line and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Callable

from warp_humanoid.cli.errors import UserError, tool_main
from warp_humanoid.cli.validate import add_output_argument
from warp_humanoid.cli.output import Progress, configure_warp_output, rollout_progress
from warp_humanoid.cli.rollout_options import (add_rollout_arguments, check_rollout_arguments,
                                               parse_rollout_command_line)

DURATION = 10.0  # default --duration [s] of a rollout (the keyboard drive's default is 600 s)


def plays_the_course(args) -> bool:
    """A steering task without ``--schedule`` or ``--drive``: its random per-world commands have no
    one summary, so play runs the scripted course instead."""
    from warp_humanoid.envs.registry import make_task_config

    return not args.drive and args.schedule is None and make_task_config(args.task).commands is not None


def validate(args) -> None:
    """Every input, before any environment is built or rollout runs (UserError otherwise)."""
    from warp_humanoid.cli.validate import check_output_dir, check_output_file, check_policy

    check_rollout_arguments(args, warp_device=not args.drive)
    if plays_the_course(args):
        given = [f for f, v in (("--plots", args.plots), ("--video", args.video), ("--viewer", args.viewer),
                                ("--duration", args.duration != DURATION)) if v]
        if given:
            raise UserError(f"{', '.join(given)}: task {args.task!r} draws random commands, so play runs the 30 s "
                            "steering course, which takes none of these; give --schedule TASK (e.g. "
                            "wbc_varying_a) or --drive keyboard --video FILE")
    if args.terrain is not None:
        from warp_humanoid.envs.terrain import terrain_preset

        if args.drive:
            raise UserError("--terrain plays in Warp; --drive runs C MuJoCo on the flat plane: give one of them")
        try:
            terrain_preset(args.terrain)
        except ValueError as e:
            raise UserError(f"--terrain: {e}") from None
    policy = check_policy(args.checkpoint, args.task, "--checkpoint", onnx_only=bool(args.drive))
    if args.export and policy.kind != "pt":
        raise UserError(f"--export needs a .pt checkpoint, --checkpoint {args.checkpoint!r} is already an export; "
                        "give a model_*.pt")
    check_output_dir(args.export, "--export", args.overwrite, writes=("policy.onnx", "policy.pt"))
    args.training_physics_dt = export_training_step(args)
    args.training_integrator = export_training_integrator(args)
    args.trained_config = export_trained_config(args)
    check_output_file(args.json, "--json", args.overwrite)
    check_output_file(args.video, "--video", args.overwrite)
    if args.video:
        check_video_rendering()
    check_output_dir(args.plots, "--plots", args.overwrite, writes=("*.png",))


def export_training_step(args) -> float | None:
    """The training step [s] an export's metadata names: ``--training-physics-dt`` or the
    checkpoint's run configuration (``rl.checkpoint.run_physics_dt``); they must agree; None if
    neither knows it. UserError for a step given without --export or one that does not divide T_s."""
    from warp_humanoid.cli.validate import check_physics_step
    from warp_humanoid.rl.checkpoint import run_physics_dt

    given = args.training_physics_dt
    if given is not None and not args.export:
        raise UserError("--training-physics-dt names the training step in an export's metadata; give --export DIR too")
    if not args.export:
        return None
    if given is not None:
        check_physics_step(given, args.task, "--training-physics-dt")
    recorded = _from_run_config(args, run_physics_dt)
    if given is not None and recorded is not None and abs(given - recorded) > 1e-12:
        raise UserError(f"--training-physics-dt {given} disagrees with the run's config.json next to "
                        f"{str(args.checkpoint)!r}, which trained at {recorded} s; leave the flag out")
    return recorded if given is None else float(given)


def check_video_rendering() -> None:
    """``--video`` needs MuJoCo's offscreen renderer: refused before the rollout where it cannot run."""
    from warp_humanoid.analysis.video import offscreen_rendering_problem

    problem = offscreen_rendering_problem()
    if problem is not None:
        raise UserError(f"--video: MuJoCo's offscreen renderer cannot run here ({problem}); without a display set "
                        "MUJOCO_GL=egl (or osmesa) in the environment, or drop --video")


def _from_run_config(args, read: Callable):
    """``read(checkpoint)`` of the checkpoint's run configuration for an export; None without
    --export; an unreadable run configuration is a UserError naming --checkpoint."""
    if not args.export:
        return None
    try:
        return read(args.checkpoint)
    except ValueError as e:
        raise UserError(f"--checkpoint: {e}") from None


def export_training_integrator(args) -> str | None:
    """The training integrator an export's metadata names: the checkpoint's run configuration
    (``rl.checkpoint.run_integrator``); None without --export or without that file."""
    from warp_humanoid.rl.checkpoint import run_integrator

    return _from_run_config(args, run_integrator)


def export_trained_config(args):
    """The EnvConfig the checkpoint's run trained with (``rl.checkpoint.run_trained_config``), for an
    export's command ranges and randomization; None without --export or without a run config."""
    from warp_humanoid.rl.checkpoint import run_trained_config

    return _from_run_config(args, lambda checkpoint: run_trained_config(checkpoint, args.task))


def play_course(task: str, env, act, json_path: str | None) -> int:
    """The steering course in ``env`` (built with ``course_overrides()``): per-segment tracking."""
    from warp_humanoid.analysis.course import course_report, run_course_warp
    from warp_humanoid.analysis.metrics import json_clean
    from warp_humanoid.cli.results_table import print_course

    metrics = course_report(run_course_warp(env, act), task, "warp")
    print_course(metrics)
    if json_path:
        Path(json_path).write_text(json.dumps(json_clean(metrics), indent=2, allow_nan=False) + "\n")
    return 0


@tool_main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_rollout_arguments(ap, "--checkpoint", "model_*.pt from train.py, or an exported .onnx", num_envs=4,
                          duration=DURATION)
    add_output_argument(ap, "--export", "dir", metavar="DIR", help="write DIR/policy.onnx and DIR/policy.pt (needs a .pt checkpoint)")
    ap.add_argument("--training-physics-dt", type=float, metavar="DT", help="with --export: the physics step [s] "
                    "the checkpoint was trained at, for a checkpoint without its run's config.json (default: read "
                    "from that file; unknown without it)")
    add_output_argument(ap, "--json", "file", metavar="FILE", help="write the full gait metrics as JSON")
    add_output_argument(ap, "--plots", "dir", metavar="DIR", help="write the gait figures (PNG)")
    add_output_argument(ap, "--video", "file", metavar="FILE.mp4", help="record world 0 with MuJoCo's offscreen renderer")
    ap.add_argument("--viewer", action="store_true", help="replay world 0 in the interactive MuJoCo viewer")
    ap.add_argument("--terrain", metavar="NAME", help="play on this terrain preset of envs/terrain.py (training, "
                    "slope_up_10deg, ...; default: the flat plane), in Warp")
    ap.add_argument("--drive", choices=("keyboard", "course"), help="steering tasks, .onnx in C MuJoCo: drive "
                    "in real time by arrow keys / WASD (cli/drive.py), or run the scripted 30 s course")
    args = parse_rollout_command_line(ap, argv)
    if args.video:
        from warp_humanoid.analysis.video import prefer_headless_gl

        prefer_headless_gl()  # before validate imports mujoco
    validate(args)
    configure_warp_output(args.verbose, args.device)
    if args.drive:
        from warp_humanoid.cli import drive

        if not str(args.checkpoint).endswith(".onnx"):
            ap.error("--drive runs an exported .onnx policy in C MuJoCo")
        if args.drive == "keyboard":
            drive.drive_keyboard(args.checkpoint, args.duration if args.duration != DURATION else 600.0, args.video)
        else:
            metrics = drive.drive_course(args.checkpoint, args.num_envs)
            if args.json:
                Path(args.json).write_text(json.dumps(metrics, indent=2) + "\n")
        return 0

    from warp_humanoid.analysis.metrics import gait_metrics, json_clean
    from warp_humanoid.deploy.policy_io import export_policy, policy_env
    from warp_humanoid.analysis.rollout import record_rollout
    from warp_humanoid.analysis.summary import print_summary

    from warp_humanoid.envs.commands import course_overrides
    from warp_humanoid.envs.registry import make_task_config, schedule_tasks
    from warp_humanoid.envs.terrain import terrain_preset

    if args.schedule is None and (choices := schedule_tasks(args.task)):
        # one summary needs one schedule in every world: play the task's first (its default)
        first = make_task_config(args.task).command_schedule
        args.schedule = next((n for n in choices if make_task_config(n).command_schedule == first), choices[0])
        print(f"[play] task {args.task!r} draws one of {len(choices)} command schedules per episode; playing "
              f"{args.schedule!r} in every world (--schedule picks another: {', '.join(choices)})")
    course = plays_the_course(args)
    if course:
        print(f"[play] task {args.task!r} draws random commands per world; playing the 30 s steering course in "
              "every world (--schedule TASK plays a paper schedule; --drive course runs it in C MuJoCo)")
    with Progress("[play]", "building the environment"):
        ground = {} if args.terrain is None else {"terrain": terrain_preset(args.terrain)}
        env, act, runner = policy_env(args.task, args.checkpoint, args.num_envs, args.duration, args.device,
                                      args.schedule, min_episode_s=20.0,
                                      overrides={**(course_overrides() if course else {}), **ground})
    if args.export:
        out = export_policy(runner, env, args.task, args.export, training_physics_dt=args.training_physics_dt,
                            training_integrator=args.training_integrator, trained=args.trained_config)
        print(f"[play] exported {out['onnx']} and {out['torchscript']} (max |Δa| onnx {out['onnx_max_error']:.1e}, "
              f"torchscript {out['jit_max_error']:.1e})")
        step = args.training_physics_dt
        print(f"[play] training physics step in the metadata: " + (f"{step:g} s" if step is not None else
              "unknown (no config.json next to the checkpoint; --training-physics-dt names it)")
              + f", integrator {args.training_integrator or 'unknown'}")
    if course:
        return play_course(args.task, env, act, args.json)
    frames = [] if (args.video or args.viewer) else None
    with rollout_progress("[play]", env, args.duration):
        rollout = record_rollout(env, act, args.duration, qpos_frames=frames)
    metrics = gait_metrics(rollout, env.cfg.reward, steady_after=min(3.0, args.duration / 2))
    print_summary(args.task, metrics)
    if args.json:
        Path(args.json).write_text(json.dumps(json_clean(metrics), indent=2, allow_nan=False) + "\n")
    if args.plots:
        from warp_humanoid.analysis.plots import plot_rollout
        for p in plot_rollout(rollout, env.cfg.reward, args.plots, title=args.task):
            print(f"[play] wrote {p}")
    if args.video:
        from warp_humanoid.analysis.video import write_video
        write_video(env.sim.mjm, frames, env.control_dt, args.video)
        print(f"[play] wrote {args.video}")
    if args.viewer:
        from warp_humanoid.analysis.video import replay_in_viewer
        replay_in_viewer(env.sim.mjm, frames, env.control_dt)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
