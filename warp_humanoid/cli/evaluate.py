"""Measure a policy with the paper's gait metrics and write them as JSON (and figures).

    python scripts/evaluate.py --task sym6 --policy policies/sym6/policy.onnx
    python scripts/evaluate.py --task sym6 --policy logs/sym6/<stamp>/model_99.pt --out m.json --plots figs/
    python scripts/evaluate.py --task sym6 --policy policies/sym6/policy.onnx --engine mujoco   # sim-to-sim check

Runs the policy deterministically (mean actions) for ``--duration`` simulated seconds (>= 20 s by
default) in ``--num-envs`` worlds; metrics are computed in steady state (after 3 s), see
``warp_humanoid/analysis/metrics.py``. Works on the Warp CPU device (``--device cpu``) as on CUDA.
A robust task's policy is measured on the nominal model in both engines (its randomization,
latency, pushes and noise off); ``--perturb`` / ``--robustness`` apply the test perturbations.
``--engine mujoco`` runs an ONNX policy in C MuJoCo instead (``warp_humanoid/deploy/sim2sim.py``:
``--num-envs`` independent instances one after the other, double precision, same metrics).
Both engines also record every physics substep (``physics_rate`` in the JSON: limit hits of the
unclamped PD torque, debounced touchdowns, aerial phase, loop residual; ``analysis/physics_rate.py``).
Every input is checked before the environment is built; an existing ``--out`` file or PNGs in
``--plots`` are replaced only with ``--overwrite``; a refusal is one line and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from warp_humanoid.cli.errors import tool_main
from warp_humanoid.cli.output import Progress, rollout_progress
from warp_humanoid.cli.rollout_options import (add_rollout_arguments, check_rollout_arguments,
                                               parse_rollout_command_line)



def _course(ap, args) -> int:
    """--course: the steering course in the chosen engine, metrics as JSON (analysis/course.py)."""
    from warp_humanoid.analysis.course import course_report, run_course_mujoco, run_course_warp
    from warp_humanoid.analysis.metrics import json_clean
    from warp_humanoid.cli.drive import print_course
    from warp_humanoid.envs.commands import COURSE_DURATION, course_overrides

    if args.engine == "mujoco":
        if not str(args.policy).endswith(".onnx"):
            ap.error("--engine mujoco runs exported .onnx policies")
        rec = run_course_mujoco(args.policy, args.num_envs)
    else:
        from warp_humanoid.deploy.policy_io import policy_env

        with Progress("[evaluate]", "building the environment"):
            env, act, _ = policy_env(args.task, args.policy, args.num_envs, COURSE_DURATION, args.device,
                                     overrides=course_overrides())
        rec = run_course_warp(env, act)
    metrics = course_report(rec, args.task, args.engine)
    print_course(metrics)
    text = json.dumps(json_clean(metrics), indent=2, allow_nan=False)
    if args.out:
        Path(args.out).write_text(text + "\n")
        print(f"[evaluate] wrote {args.out}")
    return 0


def validate(args) -> None:
    """Every input, before any environment is built or rollout runs (UserError otherwise)."""
    from warp_humanoid.cli.validate import check_at_least, check_output_dir, check_output_file, check_policy

    check_rollout_arguments(args, warp_device=args.engine == "warp")
    check_at_least(args.steady_after, "--steady-after", 0)
    check_policy(args.policy, args.task, "--policy", onnx_only=args.engine == "mujoco")
    check_output_file(args.out, "--out", args.overwrite)
    check_output_dir(args.plots, "--plots", args.overwrite, writes=("*.png",))
    if args.terrain is not None:
        from warp_humanoid.cli.errors import UserError
        from warp_humanoid.envs.terrain import terrain_preset

        try:
            terrain_preset(args.terrain)
        except ValueError as e:
            raise UserError(f"--terrain: {e}") from None


@tool_main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_rollout_arguments(ap, "--policy", "model_*.pt checkpoint or exported .onnx", num_envs=16, duration=20.0)
    ap.add_argument("--steady-after", type=float, default=3.0, help="start of the steady-state window [s]")
    ap.add_argument("--course", action="store_true", help="run the scripted 30 s steering course (envs/commands.py; "
                    "the default of tasks with a command generator): tracking error per axis and segment")
    ap.add_argument("--engine", choices=("warp", "mujoco"), default="warp",
                    help="simulator: the batched Warp env, or C MuJoCo (sim-to-sim, .onnx policies only)")
    ap.add_argument("--out", help="metrics JSON (default: print it)")
    ap.add_argument("--plots", metavar="DIR", help="write the figures (PNG)")
    ap.add_argument("--perturb", metavar="NAME", help="run one fixed test perturbation "
                    "(analysis/robustness.py: friction_0.3, mass_-20, latency_30ms, push_lateral_0.8, ...) and write "
                    "its robustness row")
    ap.add_argument("--robustness", action="store_true", help="run every test perturbation (a table)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the perturbations' draws (pushes, noise)")
    ap.add_argument("--terrain", metavar="NAME", help="run on a fixed test terrain (envs/terrain.py: slope_up_10deg, "
                    "slope_down_10deg, steps_up_6cm, steps_down_6cm, rough_3cm): survival, speed, tilt, loop residual")
    args = parse_rollout_command_line(ap, argv)
    validate(args)

    from warp_humanoid.analysis.metrics import gait_metrics, json_clean, segment_targets, targets_sym6
    from warp_humanoid.deploy.policy_io import policy_env
    from warp_humanoid.analysis.rollout import record_rollout
    from warp_humanoid.analysis.summary import print_summary

    from warp_humanoid.envs.registry import make_task_config, schedule_overrides, schedule_tasks

    if args.course or (args.schedule is None and make_task_config(args.task).commands is not None):
        return _course(ap, args)
    if args.schedule is None and (choices := schedule_tasks(args.task)):
        ap.error(f"task {args.task!r} draws one of several command schedules per episode, so the per-segment "
                 f"metrics need one fixed schedule: pass --schedule, one of {', '.join(choices)}")
    if args.perturb is not None or args.robustness:
        return _robustness(ap, args)
    if args.terrain is not None:
        return _terrain(ap, args)
    if args.engine == "mujoco":
        from warp_humanoid.deploy.sim2sim import rollout_mujoco

        if not str(args.policy).endswith(".onnx"):
            ap.error("--engine mujoco runs exported .onnx policies")
        cfg = make_task_config(args.task, **schedule_overrides(args.schedule))
        with Progress("[evaluate]", f"C MuJoCo rollout of {args.duration:g} s x {args.num_envs} instances"):
            rollout = rollout_mujoco(args.policy, args.duration, args.num_envs, cfg.command_schedule, task=args.task,
                                     physics_rate=True)
        reward_cfg = cfg.reward
    else:
        with Progress("[evaluate]", "building the environment"):
            env, act, _ = policy_env(args.task, args.policy, args.num_envs, args.duration, args.device, args.schedule)
        with rollout_progress("[evaluate]", env, args.duration):
            rollout = record_rollout(env, act, args.duration, physics_rate=True)
        reward_cfg = env.cfg.reward
    metrics = gait_metrics(rollout, reward_cfg, steady_after=args.steady_after)
    metrics["task"], metrics["policy"] = args.task, str(args.policy)
    metrics["targets"] = {"sym6": targets_sym6(metrics), "segments_0.15": segment_targets(metrics, 0.15)}
    print_summary(args.task, metrics)
    text = json.dumps(json_clean(metrics), indent=2, allow_nan=False)
    if args.out:
        Path(args.out).write_text(text + "\n")
        print(f"[evaluate] wrote {args.out}")
    if args.plots:
        from warp_humanoid.analysis.plots import plot_rollout
        for p in plot_rollout(rollout, reward_cfg, args.plots, title=args.task):
            print(f"[evaluate] wrote {p}")
    return 0


def _terrain(ap, args) -> int:
    """--terrain: the policy on one test terrain, its report as JSON (analysis/terrain_eval.py)."""
    from warp_humanoid.analysis.metrics import json_clean
    from warp_humanoid.analysis.terrain_eval import evaluate_terrain

    with Progress("[evaluate]", f"{args.engine} rollout on {args.terrain}"):
        report = evaluate_terrain(args.task, args.policy, args.terrain, args.engine, args.num_envs, args.duration,
                                  args.schedule, args.device, args.steady_after)
    text = json.dumps(json_clean(report), indent=2, allow_nan=False)
    if args.out:
        Path(args.out).write_text(text + "\n")
        print(f"[evaluate] wrote {args.out}")
    else:
        print(text)
    return 0


def _robustness(ap, args) -> int:
    """--perturb / --robustness: the robustness rows as JSON (analysis/robustness.py)."""
    from warp_humanoid.analysis.robustness import PERTURBATION, PERTURBATIONS, robustness_table
    from warp_humanoid.analysis.metrics import json_clean

    if args.perturb is not None and args.perturb not in PERTURBATION:
        ap.error(f"unknown perturbation {args.perturb!r}; known: {', '.join(PERTURBATION)}")
    if args.engine == "mujoco" and not str(args.policy).endswith(".onnx"):
        ap.error("--engine mujoco runs exported .onnx policies")
    names = [p.name for p in PERTURBATIONS] if args.robustness else [args.perturb]
    table = robustness_table(args.task, args.policy, names, args.engine, args.num_envs, args.duration, args.schedule,
                             args.device, args.seed)
    text = json.dumps(json_clean(table), indent=2, allow_nan=False)
    if args.out:
        Path(args.out).write_text(text + "\n")
        print(f"[evaluate] wrote {args.out}")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
