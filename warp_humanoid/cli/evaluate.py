"""Measure a policy with the paper's gait metrics and write them as JSON (and figures).

    python scripts/evaluate.py --task sym6 --policy policies/sym6/policy.onnx
    python scripts/evaluate.py --task sym6 --policy logs/sym6/<stamp>/model_99.pt --out m.json --plots figs/
    python scripts/evaluate.py --task sym6 --policy policies/sym6/policy.onnx --engine mujoco   # sim-to-sim check
    python scripts/evaluate.py --task sym6 --policy policies/sym6/policy.onnx --engine mujoco --physics-dt 0.0025
    python scripts/evaluate.py --task sym10_limits --policy /tmp/x/policy.onnx --engine mujoco --physics-dt training
    python scripts/evaluate.py --task wbc_omni --policy policies/wbc_omni/policy.onnx --course combined --engine mujoco
    python scripts/evaluate.py --task wbc_omni --policy policies/wbc_omni/policy.onnx --course random --draws 8
    python scripts/evaluate.py --task wbc_deploy --policy /tmp/wbc_deploy/policy.onnx --report /tmp/wbc_deploy_report

Runs the policy deterministically (mean actions) for ``--duration`` simulated seconds (>= 20 s by
default) in ``--num-envs`` worlds; metrics are computed in steady state (after 3 s), see
``warp_humanoid/analysis/metrics.py``. Works on the Warp CPU device (``--device cpu``) as on CUDA.
A robust task's policy is measured on the nominal model in both engines (its randomization,
latency, pushes and noise off); ``--perturb`` / ``--robustness`` apply the test perturbations.
``--engine mujoco`` runs an ONNX policy in C MuJoCo instead (``warp_humanoid/deploy/sim2sim.py``:
``--num-envs`` independent instances one after the other, double precision, same metrics).
Both engines also record every physics substep (``physics_rate`` in the JSON: limit hits of the
unclamped PD torque, debounced touchdowns, aerial phase, loop residual; ``analysis/physics_rate.py``).
``--physics-dt DT`` runs the physics at DT seconds in either engine, with the decimation that keeps
the 25 ms control period (``envs/config.py timestep_overrides``); ``--physics-dt training`` at the
step the policy was trained at (the ONNX metadata's ``training_physics_dt``, a checkpoint's run
``config.json``). The default is the model's 1 ms (C MuJoCo: the metadata's ``physics_dt``). The
JSON's top-level ``physics_dt`` is the step the rollout ran at. ``--integrator implicitfast`` (or
``training``: the policy's training integrator) steps the gait evaluation or the course with that
integrator in either engine instead of the model's Euler, the default and the robot-independent
judge; the JSON's ``integrator`` names the one it ran.
A steering task (a command generator) runs a course instead (``analysis/course.py``), in either
engine: ``--course`` (or none) the scripted 30 s one, ``--course combined`` the 33 s one of combined
commands with a heading segment, ``--course top_speed`` the 25 s diagnostic that commands v_x past
the training range (does the policy lack the speed or undershoot its range's edge?; in C MuJoCo it
also takes a task that follows a schedule, through its v_x command), ``--course
random`` ``--draws`` commands per world drawn from the task's ranges (seed ``--seed``; the same draws
in both engines), 4 s each.
``--report DIR`` writes the sign-off page ``DIR/report.md`` with its figures and JSONs
(``analysis/report.py``): schedules a-d, the scripted, combined and random courses (a steering
task) and the robustness set (``--perturb`` keeps one), judged by the task's targets, at 1 ms and
the training step, in both engines for an ONNX policy (Warp for a checkpoint); ``--num-envs`` and
``--duration`` size every item (default: each its own length; the random course draws 8 commands).
Every input is checked before the environment is built; an existing ``--out`` file or PNGs in
``--plots`` are replaced only with ``--overwrite``; a refusal is one line and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from warp_humanoid.cli.errors import UserError, tool_main
from warp_humanoid.cli.validate import add_output_argument
from warp_humanoid.cli.output import Progress, configure_warp_output, rollout_progress
from warp_humanoid.envs.terrain import GEOMETRIES
from warp_humanoid.cli.rollout_options import (add_rollout_arguments, check_rollout_arguments,
                                               parse_rollout_command_line)



DEFAULT_DURATION = 20.0
"""Simulated seconds of a rollout without ``--duration`` (a report's items: each its own length)."""

DEFAULT_DRAWS = 8
"""``--draws`` of ``--course random`` when not given."""

COURSES = ("scripted", "combined", "top_speed", "random")
"""The values of ``--course``: the courses of ``commands.FIXED_COURSES`` by name, and ``--draws``
random commands per world (``commands.random_courses``)."""


def _course(ap, args) -> int:
    """--course: a steering course in the chosen engine, metrics as JSON (analysis/course.py)."""
    from warp_humanoid.analysis.course import course_report, run_course_mujoco, run_course_warp, task_random_courses
    from warp_humanoid.analysis.metrics import json_clean
    from warp_humanoid.cli.results_table import print_course
    from warp_humanoid.envs.commands import FIXED_COURSES, RANDOM_SEGMENT_S, course_duration, course_overrides
    from warp_humanoid.envs.integrator import DEFAULT_INTEGRATOR

    name, draws = args.course or "scripted", args.draws or DEFAULT_DRAWS
    if name == "random":
        course = task_random_courses(args.task, args.num_envs, draws, args.seed)
    else:
        course = FIXED_COURSES[name]
    if args.engine == "mujoco":
        with Progress("[evaluate]", f"C MuJoCo {name} course of {course_duration(course):g} s x {args.num_envs} "
                      "instances"):
            rec = run_course_mujoco(args.policy, args.num_envs, course=course, physics_dt=args.physics_dt,
                                    integrator=args.integrator)
    else:
        from warp_humanoid.deploy.policy_io import policy_env
        from warp_humanoid.envs.config import physics_overrides

        with Progress("[evaluate]", "building the environment"):
            env, act, _ = policy_env(args.task, args.policy, args.num_envs, course_duration(course), args.device,
                                     overrides={**course_overrides(course),
                                                **physics_overrides(args.physics_dt, args.integrator)})
        with Progress("[evaluate]", f"Warp {name} course of {course_duration(course):g} s x {args.num_envs} worlds"):
            rec = run_course_warp(env, act, course)
    metrics = course_report(rec, args.task, args.engine, course, name)
    metrics["policy"], metrics["integrator"] = str(args.policy), args.integrator or DEFAULT_INTEGRATOR
    if name == "random":
        metrics["random"] = {"draws": draws, "seed": args.seed, "segment_s": RANDOM_SEGMENT_S}
    print_course(metrics)
    text = json.dumps(json_clean(metrics), indent=2, allow_nan=False)
    if args.out:
        Path(args.out).write_text(text + "\n")
        print(f"[evaluate] wrote {args.out}")
    return 0


def check_course_arguments(args) -> None:
    """``--course`` / ``--draws``: a known course, of a task with a command generator, alone
    (UserError otherwise)."""
    from warp_humanoid.cli.validate import check_at_least
    from warp_humanoid.envs.registry import make_task_config

    if args.draws is not None and args.course != "random":
        raise UserError(f"--draws {args.draws} counts the commands of --course random; pass --course random or "
                        "drop --draws")
    if args.course is None:
        return
    if args.course not in COURSES:
        raise UserError(f"--course {args.course!r} is not a course; it is one of {', '.join(COURSES)}")
    if make_task_config(args.task).commands is None and not (args.course == "top_speed" and args.engine == "mujoco"):
        raise UserError(f"--course needs a steering task (a command generator: wbc_omni, legs_omni); task "
                        f"{args.task!r} follows its command schedule (its v_x command runs --course top_speed "
                        "with --engine mujoco)")
    for flag, given in (("--schedule", args.schedule is not None), ("--perturb", args.perturb is not None),
                        ("--robustness", args.robustness), ("--plots", args.plots is not None)):
        if given:
            raise UserError(f"--course runs a steering course and writes its metrics; {flag} is for the gait "
                            "evaluation, drop one of them")
    check_at_least(args.draws, "--draws", 1)
    if args.course == "random":
        check_at_least(args.seed, "--seed", 0)


def runs_the_course(args) -> bool:
    """``--course``, or a steering task (a command generator) without ``--schedule``."""
    from warp_humanoid.envs.registry import make_task_config

    return args.course or (args.schedule is None and make_task_config(args.task).commands is not None)


def measurement_problems(args) -> list[str]:
    """What is wrong with the choice of measurement (all of it, so one refusal names every problem):
    an unknown ``--perturb``, a missing ``--schedule`` of a task that draws one per episode (but
    ``--report`` runs each of its schedules)."""
    from warp_humanoid.analysis.robustness import PERTURBATION
    from warp_humanoid.envs.registry import schedule_tasks

    problems = []
    if args.perturb is not None and args.perturb not in PERTURBATION:
        problems.append(f"--perturb {args.perturb!r} is not a test perturbation; known: {', '.join(PERTURBATION)}")
    if not (runs_the_course(args) or args.report) and args.schedule is None and (choices := schedule_tasks(args.task)):
        problems.append(f"task {args.task!r} draws one of several command schedules per episode, so the per-segment "
                        f"metrics need one fixed schedule: pass --schedule, one of {', '.join(choices)}")
    return problems


def validate(args) -> None:
    """Every input, before any environment is built or rollout runs (UserError otherwise);
    ``args.physics_dt`` becomes the step in seconds (or None: the engine's default)."""
    from warp_humanoid.cli.validate import (check_at_least, check_integrator_option, check_output_dir,
                                            check_output_file, check_physics_dt, check_policy)

    check_rollout_arguments(args, warp_device=args.engine == "warp")
    check_at_least(args.steady_after, "--steady-after", 0)
    check_course_arguments(args)
    if problems := measurement_problems(args):
        raise UserError("; and ".join(problems))
    policy = check_policy(args.policy, args.task, "--policy", onnx_only=args.engine == "mujoco")
    args.physics_dt = check_physics_dt(args.physics_dt, policy, args.task)
    args.integrator = check_integrator_option(args.integrator, policy)
    if args.integrator is not None:
        for flag, given in (("--perturb", args.perturb is not None),
                            ("--robustness", args.robustness), ("--terrain", args.terrain is not None),
                            ("--report", args.report is not None)):
            if given:
                raise UserError(f"--integrator switches the integrator of a gait evaluation or a course; {flag} "
                                "runs on the model's Euler, drop one of them")
    clash = [f for f, v in (("--physics-dt", args.physics_dt), ("--schedule", args.schedule), ("--out", args.out),
                            ("--plots", args.plots), ("--course", args.course), ("--terrain", args.terrain),
                            ("--robustness", args.robustness or None),
                            ("--engine mujoco", args.engine == "mujoco" or None)) if v is not None]
    if args.report and clash:
        raise UserError(f"--report runs its own schedules, courses, robustness set, physics steps and engines; drop "
                        f"{', '.join(clash)}")
    if args.terrain is not None:
        from warp_humanoid.envs.terrain import terrain_preset

        try:
            terrain_preset(args.terrain)
        except ValueError as e:
            raise UserError(f"--terrain: {e}") from None
    elif args.terrain_geometry is not None:
        raise UserError("--terrain-geometry needs --terrain NAME")
    check_output_file(args.out, "--out", args.overwrite)  # last: the output checks create missing parents
    check_output_dir(args.plots, "--plots", args.overwrite, writes=("*.png",))
    check_output_dir(args.report, "--report", args.overwrite, writes=("report.md", "*.png", "*.json"))


@tool_main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_rollout_arguments(ap, "--policy", "model_*.pt checkpoint or exported .onnx", num_envs=16, duration=None)
    ap.add_argument("--steady-after", type=float, default=3.0, help="start of the steady-state window [s]")
    ap.add_argument("--course", nargs="?", const="scripted", metavar="{" + ",".join(COURSES) + "}",
                    help="run a steering course (envs/commands.py; the scripted 30 s one, the default of tasks with "
                    "a command generator; combined: 33 s of combined commands with a heading segment; top_speed: "
                    "25 s straight ahead up to 10 km/h and past the v_x range, a diagnostic; random: "
                    "--draws commands per world from the task's ranges, 4 s each, seeded by --seed): tracking "
                    "error per axis and segment, falls")
    ap.add_argument("--draws", type=int, help=f"--course random: commands per world (default {DEFAULT_DRAWS})")
    ap.add_argument("--engine", choices=("warp", "mujoco"), default="warp",
                    help="simulator: the batched Warp env, or C MuJoCo (sim-to-sim, .onnx policies only)")
    ap.add_argument("--physics-dt", metavar="DT", help="physics step [s] in either engine, dividing the 25 ms "
                    "control period (e.g. 0.0005, 0.001, 0.0025), or 'training': the policy's training step "
                    "(default: the model's, 1 ms)")
    ap.add_argument("--integrator", metavar="NAME", help="gait evaluation or course: step either engine with 'euler' (the "
                    "model's, the default) or 'implicitfast', or 'training': the policy's training integrator")
    add_output_argument(ap, "--out", "file", help="write the metrics as JSON (the terminal gets a summary or table)")
    add_output_argument(ap, "--plots", "dir", metavar="DIR", help="write the figures (PNG)")
    ap.add_argument("--perturb", metavar="NAME", help="run one fixed test perturbation "
                    "(analysis/robustness.py: friction_0.3, mass_-20, latency_30ms, push_lateral_0.8, ...) and write "
                    "its robustness row")
    ap.add_argument("--robustness", action="store_true", help="run every test perturbation (a table)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the perturbations' draws (pushes, noise) and of "
                    "--course random's commands")
    ap.add_argument("--terrain", metavar="NAME", help="run on a fixed test terrain (envs/terrain.py: slope_up_10deg, "
                    "slope_down_10deg, steps_up_6cm, steps_down_6cm, rough_3cm; flat_heightfield, their layout at height 0, "
                    "the control): survival, speed, tilt, loop residual")
    ap.add_argument("--terrain-geometry", choices=GEOMETRIES, help="with --terrain: build its ground as boxes or as "
                    "one heightfield (default: the preset's, TerrainConfig.geometry)")
    add_output_argument(ap, "--report", "dir", metavar="DIR", help="write the sign-off page DIR/report.md (analysis/report.py)")
    args = parse_rollout_command_line(ap, argv)
    validate(args)
    configure_warp_output(args.verbose, args.device)
    if args.report:
        return _report(ap, args)
    args.duration = DEFAULT_DURATION if args.duration is None else args.duration

    from warp_humanoid.analysis.metrics import gait_metrics, json_clean, segment_targets, targets_sym6
    from warp_humanoid.analysis.targets import gait_checks, task_targets
    from warp_humanoid.analysis.summary import print_summary

    from warp_humanoid.envs.integrator import DEFAULT_INTEGRATOR
    from warp_humanoid.envs.registry import make_task_config, schedule_overrides

    if runs_the_course(args):
        return _course(ap, args)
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
                                     physics_rate=True, physics_dt=args.physics_dt, integrator=args.integrator)
        reward_cfg = cfg.reward
    else:  # torch and the MuJoCo-Warp environment are imported only here (seconds per C MuJoCo evaluation)
        from warp_humanoid.analysis.rollout import record_rollout
        from warp_humanoid.deploy.policy_io import policy_env
        from warp_humanoid.envs.config import physics_overrides

        with Progress("[evaluate]", "building the environment"):
            env, act, _ = policy_env(args.task, args.policy, args.num_envs, args.duration, args.device, args.schedule,
                                     overrides=physics_overrides(args.physics_dt, args.integrator))
        with rollout_progress("[evaluate]", env, args.duration):
            rollout = record_rollout(env, act, args.duration, physics_rate=True)
        reward_cfg = env.cfg.reward
    metrics = gait_metrics(rollout, reward_cfg, steady_after=args.steady_after)
    metrics["task"], metrics["policy"] = args.task, str(args.policy)
    metrics["engine"], metrics["physics_dt"] = args.engine, rollout.physics.physics_dt
    metrics["integrator"] = args.integrator or DEFAULT_INTEGRATOR
    metrics["targets"] = {"sym6": targets_sym6(metrics), "segments_0.15": segment_targets(metrics, 0.15)}
    gait = task_targets(args.task).gait
    if gait is not None:  # the task's own bar (its row of the task table)
        metrics["targets"]["task"] = {k: c.to_dict() for k, c in gait_checks(metrics, gait).items()}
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
                                  args.schedule, args.device, args.steady_after, args.physics_dt,
                                  args.terrain_geometry)
    text = json.dumps(json_clean(report), indent=2, allow_nan=False)
    if args.out:
        Path(args.out).write_text(text + "\n")
        print(f"[evaluate] wrote {args.out}")
    else:
        print(text)
    return 0


def _report(ap, args) -> int:
    """--report DIR: the sign-off page (analysis/report.py)."""
    from warp_humanoid.analysis.report import (ReportConfig, build_report, report_steps, training_integrator,
                                               training_step)
    from warp_humanoid.analysis.robustness import PERTURBATION, PERTURBATIONS

    if args.perturb is not None and args.perturb not in PERTURBATION:
        ap.error(f"unknown perturbation {args.perturb!r}; known: {', '.join(PERTURBATION)}")
    onnx = str(args.policy).endswith(".onnx")
    cfg = ReportConfig(args.task, str(args.policy), ("warp", "mujoco") if onnx else ("warp",),
                       report_steps(training_step(args.policy)), args.num_envs, args.duration, args.steady_after,
                       perturbations=(args.perturb,) if args.perturb else tuple(p.name for p in PERTURBATIONS),
                       draws=DEFAULT_DRAWS, device=args.device, seed=args.seed,
                       training_integrator=training_integrator(args.policy))
    build_report(cfg, args.report)
    return 0


def _robustness(ap, args) -> int:
    """--perturb / --robustness: the robustness rows as JSON (analysis/robustness.py)."""
    from warp_humanoid.analysis.robustness import PERTURBATIONS, robustness_table
    from warp_humanoid.analysis.metrics import json_clean

    if args.engine == "mujoco" and not str(args.policy).endswith(".onnx"):
        ap.error("--engine mujoco runs exported .onnx policies")
    from warp_humanoid.cli.results_table import print_robustness

    names = [p.name for p in PERTURBATIONS] if args.robustness else [args.perturb]
    table, rows = None, {}
    for i, name in enumerate(names, 1):  # one at a time, for a progress line per perturbation
        with Progress("[evaluate]", f"perturbation {name} ({i}/{len(names)}): {args.duration:g} s x "
                      f"{args.num_envs} worlds"):
            table = robustness_table(args.task, args.policy, [name], args.engine, args.num_envs, args.duration,
                                     args.schedule, args.device, args.seed, log=lambda line: None,
                                     physics_dt=args.physics_dt)
        rows.update(table["rows"])
    table["rows"] = rows
    print_robustness(table)
    if args.out:
        Path(args.out).write_text(json.dumps(json_clean(table), indent=2, allow_nan=False) + "\n")
        print(f"[evaluate] wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
