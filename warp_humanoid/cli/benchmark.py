"""Throughput of the simulation core and of the full environment, in one run.

    python scripts/benchmark.py --device cuda --num-envs 4096 --steps 200
    python scripts/benchmark.py --device cpu --num-envs 16 --steps 20 --json
    python scripts/benchmark.py --device cuda --num-envs 1024,4096,8192,16384 --compare-humanoid --json
    python scripts/benchmark.py --device cuda --num-envs 4096 --train-split 3 --task wbc_varying
    python scripts/benchmark.py --device cuda --num-envs 4096 --task wbc_terrain --env size_safety_factor=1.0

With several world counts, one row (one JSON line with ``--json``) per count: where the GPU
saturates, and the environment's memory per world. ``--compare-humanoid`` adds the raw physics
rate of mujoco_warp's own test humanoid (``test_data/humanoid/humanoid.xml``) at the same world
count: what our loop closures cost.

* physics rate: ``mujoco_warp.step`` alone on a separate Simulation of the same size (one
  captured CUDA graph of ``decimation`` steps on CUDA), physics steps/s = nworld x steps/s;
* env rate: ``env.step`` with uniform random actions in [-1, 1] (observations, rewards,
  terminations and resets included), control steps/s = nworld x steps/s;
* ratio = env_steps/s x decimation / physics_steps/s (1.0 = the env adds no overhead);
* same_state_*: env steps and bare physics blocks timed alternately on the same worlds, so that
  both see the same states (random actions make robots fall and hit joint limits, which costs
  the solver more than the standing init pose does): the environment's own overhead.
* step_*_ms: the control step's device work split into physics, our kernels and the reset,
  each part timed on its own (where the overhead goes).
* contacts_per_world_*, nefc_*: what the contact pool and the constraint rows hold per world
  (mean, peak) against ``nconmax`` / ``njmax``, the sizes mujoco_warp launches its kernels over
  (``--env nconmax=... njmax=...`` or ``size_safety_factor`` change them); untimed.
* solver_iters_*: constraint-solver iterations of the last physics step of each control step,
  the mean over worlds and the largest world's (mujoco_warp iterates every world's kernels until
  the last world converges, so the largest is what the step pays), and loop_residual_max_m, the
  largest loop-closure gap meanwhile (what a coarser step or a solver cap costs); untimed.
* policy_* (with ``--policy``): the same-state timing and the constraint use with a trained
  policy's deterministic actions instead of random ones, i.e. on the states a training visits once the robot walks;
  policy_ratio divides by the init-pose physics rate (the ratio's definition above), and
  policy_same_state_ratio by the bare physics on those states. Policy inference is not timed.
* kernel_ms_per_step (with ``--kernel-profile N``, CUDA only): GPU milliseconds per control step of
  each kernel (and copy / memset), from Warp's activity timing of N control steps run eagerly
  (no graph), largest first, the ones past the largest 20 summed as ``other``; which kernels a
  terrain or a randomization adds. Kernel time only: launch overhead is what the graph removes.
* iter_*_s (with ``--train-split``): seconds per PPO iteration of the ``fast`` preset by part;
  sync_free_iter_*_s the same with ``warp_humanoid.rl.ppo.SyncFreePPO`` as the algorithm, and on
  CUDA cuda_graph_iter_*_s with ``GraphedPPO``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from warp_humanoid.cli.errors import UserError, add_debug_option, tool_main, user_input
from warp_humanoid.cli.output import add_verbose_option



def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default=None, help="'cpu', 'cuda' or 'cuda:N' (default: CUDA if available)")
    ap.add_argument("--num-envs", default="1024", help="world count, or a comma-separated list of them")
    ap.add_argument("--steps", type=int, default=100, help="timed control steps (after 2 warm-up steps)")
    ap.add_argument("--task", default="sym6")
    ap.add_argument("--compare-humanoid", action="store_true",
                    help="also time mujoco_warp's test humanoid (raw physics) at each world count")
    ap.add_argument("--timestep", type=float, default=None,
                    help="physics timestep override [s] (decimation = 25 ms / timestep), e.g. 0.0025")
    ap.add_argument("--env", nargs="+", default=[], metavar="KEY=VALUE",
                    help="override top-level fields of the task's EnvConfig as train --env does, e.g. "
                         "--env size_safety_factor=1.0 integrator=implicitfast")
    ap.add_argument("--train-split", type=int, default=0, metavar="ITERS",
                    help="also time ITERS PPO iterations of the fast preset at each world count, split into "
                         "env.step, policy inference, rollout storage and the PPO update; then again with "
                         "the sync-free PPO update (sync_free_* keys) and, on CUDA, the CUDA-graph one (cuda_graph_*)")
    ap.add_argument("--policy", metavar="FILE",
                    help="checkpoint (.pt) or .onnx of --task: also time env.step driven by its deterministic "
                         "actions (policy_* keys). Prefer a .pt: with an .onnx the CPU env.step ran 1.5x slower "
                         "(2-core CPU, 16 worlds), probably onnxruntime's worker threads competing for the cores")
    ap.add_argument("--contact-steps", type=int, default=200, metavar="N",
                    help="control steps over which the contact and constraint-row use is taken (default 200: 5 s "
                         "of walking at 25 ms; untimed)")
    ap.add_argument("--kernel-profile", type=int, default=0, metavar="N",
                    help="also time N eager control steps per kernel with Warp's CUDA activity timing "
                         "(kernel_ms_per_step; CUDA only)")
    ap.add_argument("--json", action="store_true", help="print one JSON line per world count instead of a table")
    add_verbose_option(ap)
    add_debug_option(ap)
    args = ap.parse_args(argv)
    try:
        args.num_envs = [int(n) for n in str(args.num_envs).split(",")]
    except ValueError:
        ap.error(f"--num-envs must be an int or a comma-separated list of ints, got {args.num_envs!r}")
    if min(args.num_envs) < 1 or args.steps < 1 or args.contact_steps < 1:
        ap.error("--num-envs, --steps and --contact-steps must be >= 1")
    if args.kernel_profile < 0:
        ap.error(f"--kernel-profile must be >= 0 control steps, got {args.kernel_profile}")
    from warp_humanoid.cli.run_config import ENV_FIELDS_SET_ELSEWHERE
    from warp_humanoid.envs.config import EnvConfig
    from warp_humanoid.cli.overrides import parse_overrides

    try:
        args.env = parse_overrides(EnvConfig, args.env, "--env", "env", ENV_FIELDS_SET_ELSEWHERE)
    except ValueError as e:
        ap.error(str(e))
    return args


def _sync(device) -> None:
    import warp as wp

    wp.synchronize_device(device)


def physics_rate(sim, decimation: int, steps: int) -> float:
    """Physics steps per second over all worlds (mjw.step only; graph-captured on CUDA)."""
    import warp as wp

    from warp_humanoid.envs.sim import ControlStepGraph

    key = sim.mjm.key("init")
    import numpy as np

    sim.d.qpos.assign(np.tile(key.qpos, (sim.num_envs, 1)).astype(np.float32))
    sim.d.ctrl.assign(np.tile(key.ctrl, (sim.num_envs, 1)).astype(np.float32))
    block = ControlStepGraph(lambda: sim.step(decimation), sim.device, enabled=True)
    block.warmup()
    block.capture()
    block()
    _sync(sim.device)
    t0 = time.perf_counter()
    for _ in range(steps):
        block()
    _sync(sim.device)
    return sim.num_envs * steps * decimation / (time.perf_counter() - t0)


def humanoid_physics_rate(num_envs: int, device, decimation: int, steps: int, prune_kernels: bool = True) -> float:
    """Raw physics rate of mujoco_warp's test humanoid (no loops), same method as ours
    (``prune_kernels``: ``EnvConfig.prune_kernels``, envs/kernel_pruning.py)."""
    import os

    import mujoco
    import mujoco_warp as mjw
    import warp as wp

    from warp_humanoid.envs.kernel_pruning import select_kernels
    from warp_humanoid.envs.sim import ControlStepGraph

    path = os.path.join(os.path.dirname(mjw.__file__), "test_data", "humanoid", "humanoid.xml")
    mjm = mujoco.MjModel.from_xml_path(path)
    mjd = mujoco.MjData(mjm)
    mujoco.mj_forward(mjm, mjd)
    select_kernels(mjm, prune_kernels)
    with wp.ScopedDevice(device):
        m = mjw.put_model(mjm)
        # its line search hits the iteration cap now and then (a warning, not an error): keep it quiet
        m.opt.warn_overflow = m.opt.warn_overflow & ~int(mjw.OverflowType.LS_ITERATIONS)
        d = mjw.put_data(mjm, mjd, nworld=num_envs, nconmax=24, njmax=128)

    def run():
        for _ in range(decimation):
            mjw.step(m, d)
    block = ControlStepGraph(run, device, enabled=True)
    block.warmup()
    block.capture()
    block()
    _sync(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        block()
    _sync(device)
    return num_envs * steps * decimation / (time.perf_counter() - t0)


def gpu_used_bytes(device) -> int | None:
    if not device.is_cuda:
        return None
    import torch
    import warp as wp

    wp.synchronize_device(device)
    free, total = torch.cuda.mem_get_info(device.ordinal)
    return total - free


def random_actions(env, gen):
    """Actions uniform in [-1, 1] for every world of ``env`` ((N, num_actions) on its device), from
    the torch generator ``gen``: what the benchmark's timings without a policy step with."""
    import torch

    return torch.rand(env.num_envs, env.num_actions, device=env.device, generator=gen) * 2.0 - 1.0


def env_rate(env, steps: int) -> float:
    """Control steps per second over all worlds (full env.step with random actions)."""
    import torch

    gen = torch.Generator(device=env.device).manual_seed(0)
    for _ in range(2):
        env.step(random_actions(env, gen))
    _sync(env.wp_device)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(random_actions(env, gen))
    _sync(env.wp_device)
    rate = env.num_envs * steps / (time.perf_counter() - t0)
    env.check_overflow()
    return rate


def same_state_rates(env, steps: int, act=None) -> tuple[float, float]:
    """(env control steps/s, physics steps/s) timed alternately on the SAME worlds: each env.step
    (random actions, or ``act(policy observation)``, with resets) is followed by one replay of a
    graph of ``decimation`` bare mujoco_warp steps on the env's own data. Both then see the same
    state distribution (with random actions: falling robots, active joint limits), so their ratio
    is the environment's own overhead, which the init-pose physics rate above does not isolate.
    Only env.step and the physics are timed, not ``act``."""
    import torch

    from warp_humanoid.envs.sim import ControlStepGraph

    gen = torch.Generator(device=env.device).manual_seed(1)
    phys = ControlStepGraph(lambda: env.sim.step(env.cfg.decimation), env.wp_device, enabled=True)
    phys.warmup()
    phys.capture()
    obs = env.get_observations()["policy"]
    t_env = t_phys = 0.0
    for k in range(steps + 2):
        a = random_actions(env, gen) if act is None else act(obs)
        _sync(env.wp_device)
        t0 = time.perf_counter()
        obs = env.step(a)[0]["policy"]
        _sync(env.wp_device)
        t1 = time.perf_counter()
        phys()
        _sync(env.wp_device)
        t2 = time.perf_counter()
        if k >= 2:
            t_env, t_phys = t_env + t1 - t0, t_phys + t2 - t1
    env.check_overflow()
    n = env.num_envs * steps
    return n / t_env, n * env.cfg.decimation / t_phys


def constraint_use(env, steps: int, act=None) -> dict:
    """What the contact pool and the constraint rows hold over ``steps`` control steps (random
    actions, or ``act(policy observation)``; untimed, one host read per step), against their sizes
    (``nconmax`` / ``njmax``, which mujoco_warp's kernels are launched over): contacts per world
    (the pool's mean and peak fill, divided by the world count) and constraint rows per world
    (mean and largest). Loop closures, active joint limits and 4 pyramidal rows per contact. And the
    solver iterations of each control step's last physics step: their mean over worlds and steps,
    and the mean over steps of the largest world's (``solver_iters_mean`` / ``solver_iters_max``);
    and what those settings cost in accuracy, the largest loop-closure gap of any world at any
    physics step (``loop_residual_max_m`` [m], the physics-rate record's)."""
    import numpy as np
    import torch

    gen = torch.Generator(device=env.device).manual_seed(3)
    obs = env.get_observations()["policy"]
    nacon, nefc, niter, gap = [], [], [], 0.0
    recording = env.substep_recorder is not None
    env.set_substep_recording(True)
    for _ in range(steps):
        a = random_actions(env, gen) if act is None else act(obs)
        obs = env.step(a)[0]["policy"]
        nacon.append(int(env.sim.d.nacon.numpy()[0]))
        nefc.append(env.sim.d.nefc.numpy().copy())
        niter.append(env.sim.d.solver_niter.numpy().copy())
        gap = max(gap, float(env.substep_recorder.loop_residual.numpy().max()))
    env.set_substep_recording(recording)
    env.check_overflow()
    nacon, nefc = np.asarray(nacon, dtype=np.float64) / env.num_envs, np.asarray(nefc)
    niter = np.asarray(niter, dtype=np.float64)
    return {"contacts_per_world_mean": float(nacon.mean()), "contacts_per_world_peak": float(nacon.max()),
            "nefc_mean": float(nefc.mean()), "nefc_max": int(nefc.max()),
            "solver_iters_mean": float(niter.mean()), "solver_iters_max": float(niter.max(axis=1).mean()),
            "loop_residual_max_m": gap}


def step_split(env, steps: int) -> dict:
    """Seconds per control step of each part of ``env.step``'s device work, each part captured
    as its own graph and replayed in order with a device sync around it (so the parts add up):
    ``physics`` (Eq. 7 targets + the ``decimation`` substeps), ``kernels`` (observations,
    contacts, leg overlap, rewards, terminations), ``reset`` (masked reset_data, scrub,
    re-initialisation, kinematics and observations of the reset worlds). Random actions, as in
    the env rate. What ``env.step`` adds beyond these (writing the actions, torch views) is the
    env rate's remainder."""
    import torch

    from warp_humanoid.envs.sim import ControlStepGraph

    graphs = {}
    for name, part in env.control_step_parts().items():
        g = ControlStepGraph(part, env.wp_device, enabled=True)
        g.warmup()
        g.capture()
        graphs[name] = g
    gen = torch.Generator(device=env.device).manual_seed(2)
    spent = dict.fromkeys(graphs, 0.0)
    for k in range(steps + 2):
        env._t_actions_in.copy_(random_actions(env, gen))
        for name, g in graphs.items():
            _sync(env.wp_device)
            t0 = time.perf_counter()
            g()
            _sync(env.wp_device)
            if k >= 2:
                spent[name] += time.perf_counter() - t0
    env.check_overflow()
    return {f"step_{name}_ms": 1e3 * v / steps for name, v in spent.items()}


KERNEL_TABLE_TOP = 20
"""Kernels listed by name in ``kernel_ms_per_step``; the rest are summed as ``other``."""


def kernel_table(results, steps: int, top: int = KERNEL_TABLE_TOP) -> dict[str, float]:
    """Milliseconds per control step by activity name from Warp's timing ``results`` (objects with
    ``name`` and ``elapsed`` [ms], ``wp.timing_end``'s) over ``steps`` control steps: summed per
    name (Warp's "forward kernel " prefix dropped), largest first, all past the ``top`` largest as
    ``other``."""
    total: dict[str, float] = {}
    for r in results:
        name = r.name.removeprefix("forward kernel ")
        total[name] = total.get(name, 0.0) + float(r.elapsed) / steps
    ranked = sorted(total.items(), key=lambda kv: -kv[1])
    table = dict(ranked[:top])
    if len(ranked) > top:
        table["other"] = sum(v for _, v in ranked[top:])
    return table


def kernel_profile(env, steps: int, top: int = KERNEL_TABLE_TOP) -> dict:
    """Per-kernel GPU time of ``steps`` control steps (:func:`kernel_table` with ``top``), the three
    parts of ``env.control_step_parts`` run eagerly under random actions after one untimed step;
    with the total of all timed activities per step."""
    import torch
    import warp as wp

    gen = torch.Generator(device=env.device).manual_seed(3)
    parts = env.control_step_parts().values()
    for k in range(steps + 1):
        env._t_actions_in.copy_(random_actions(env, gen))
        if k == 1:
            wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_KERNEL_BUILTIN | wp.TIMING_MEMCPY | wp.TIMING_MEMSET)
        with wp.ScopedDevice(env.wp_device):
            for part in parts:
                part()
    results = wp.timing_end()
    env.check_overflow()
    table = kernel_table(results, steps, top)
    return {"kernel_ms_per_step": table, "kernel_total_ms_per_step": sum(table.values())}


def train_split(env, iterations: int, ppo_update: str = "rsl_rl") -> dict:
    """Seconds per PPO iteration of the ``fast`` preset on ``env`` (its update run by the class that
    ``ppo_update`` names, ``warp_humanoid.rl.ppo.PPO_UPDATES``), by part, timed with a device
    sync around each part (so the parts add up; RSL-RL's own loop overlaps them a little):
    ``env`` (env.step: physics + our kernels), ``act`` (policy inference and sampling),
    ``store`` (rollout storage), ``update`` (returns + PPO epochs). RSL-RL's logger is off here
    (no log directory), so its per-step bookkeeping is not included."""
    import contextlib
    import io

    import torch

    from warp_humanoid.rl.presets import FAST
    from warp_humanoid.rl.runner import Runner, train_config

    cfg = train_config(dataclasses.replace(FAST, ppo_update=ppo_update), env.num_envs, env.device)
    with contextlib.redirect_stdout(io.StringIO()):  # RSL-RL prints the networks; keep --json output parseable
        runner = Runner(env, cfg, log_dir=None, device=env.device)
    alg, T = runner.alg, cfg["num_steps_per_env"]
    parts = {"env": 0.0, "act": 0.0, "store": 0.0, "update": 0.0}
    obs = env.get_observations()
    for it in range(iterations + 1):  # the first iteration warms up (allocations, cuBLAS) and is not counted
        spent = dict.fromkeys(parts, 0.0)

        def timed(key, fn, *a):
            _sync(env.wp_device)
            t0 = time.perf_counter()
            out = fn(*a)
            _sync(env.wp_device)
            spent[key] += time.perf_counter() - t0
            return out

        with torch.inference_mode():
            for _ in range(T):
                actions = timed("act", alg.act, obs)
                obs, rew, dones, extras = timed("env", env.step, actions)
                timed("store", alg.process_env_step, obs, rew, dones, extras)
        def update():
            with torch.inference_mode():
                alg.compute_returns(obs)
            return alg.update()
        timed("update", update)
        if it:
            for k in parts:
                parts[k] += spent[k] / iterations
    total = sum(parts.values())
    out = {f"iter_{k}_s": v for k, v in parts.items()}
    out["iter_total_s"] = total
    out["train_steps_per_s"] = env.num_envs * T / total
    return out


def measure(task: str, num_envs: int, device, steps: int, compare_humanoid: bool, split_iters: int = 0,
            timestep: float | None = None, policy: str | None = None, env_fields: dict | None = None,
            contact_steps: int = 200, profile_steps: int = 0) -> dict:
    """One row: physics and env rates (and the humanoid's) at ``num_envs`` worlds; ``env_fields``:
    EnvConfig overrides (``--env``), applied after ``timestep``; ``contact_steps``: the window of
    :func:`constraint_use`; ``profile_steps``: those of :func:`kernel_profile` (0: none)."""
    import gc

    import warp as wp

    from warp_humanoid import make_env
    from warp_humanoid.envs.sim import Simulation

    before = gpu_used_bytes(wp.get_device(device)) if device is not None else None
    from warp_humanoid.envs import timestep_overrides

    overrides = {**({} if timestep is None else timestep_overrides(timestep)), **(env_fields or {})}
    env = make_env(task, num_envs, device, **overrides)
    after = gpu_used_bytes(env.wp_device)
    sim = Simulation(env.cfg.variant, num_envs, env.wp_device, env.sim.nconmax, env.sim.njmax,
                     timestep=env.cfg.timestep, prune_kernels=env.cfg.prune_kernels, terrain=env.cfg.terrain,
                     integrator=env.cfg.integrator, broadphase=env.cfg.broadphase,
                     solver_iterations=env.cfg.solver_iterations)
    phys = physics_rate(sim, env.cfg.decimation, steps)
    sim.check_overflow()
    rate = env_rate(env, steps)
    out = {
        "task": task, "env_overrides": {k: str(v) for k, v in (env_fields or {}).items()},
        "device": str(env.wp_device), "device_name": env.wp_device.name,
        "num_envs": num_envs, "steps": steps, "decimation": env.cfg.decimation, "timestep": env.sim.timestep,
        "physics_steps_per_s": phys, "env_steps_per_s": rate, "ratio": rate * env.cfg.decimation / phys,
        "nconmax": env.sim.nconmax, "naconmax": env.sim.naconmax, "njmax": env.sim.njmax,
        "graph_captured": bool(env._graph.captured),
    }
    env_ss, phys_ss = same_state_rates(env, steps)
    out["same_state_env_steps_per_s"] = env_ss
    out["same_state_physics_steps_per_s"] = phys_ss
    out["same_state_ratio"] = env_ss * env.cfg.decimation / phys_ss
    out.update(step_split(env, steps))
    out.update(constraint_use(env, contact_steps))
    if policy:
        from warp_humanoid.deploy.policy_io import load_policy

        act, _ = load_policy(policy, env, task)
        env.reset()
        env_p, phys_p = same_state_rates(env, steps, act)
        out.update({"policy": str(policy), "policy_env_steps_per_s": env_p,
                    "policy_ratio": env_p * env.cfg.decimation / phys, "policy_physics_steps_per_s": phys_p,
                    "policy_same_state_ratio": env_p * env.cfg.decimation / phys_p})
        out.update({f"policy_{k}": v for k, v in constraint_use(env, contact_steps, act).items()})
    if profile_steps:
        out.update(kernel_profile(env, profile_steps))
    if compare_humanoid:
        hum = humanoid_physics_rate(num_envs, env.wp_device, env.cfg.decimation, steps, env.cfg.prune_kernels)
        out["humanoid_physics_steps_per_s"] = hum
        out["physics_vs_humanoid"] = phys / hum
    if split_iters:
        out.update(train_split(env, split_iters))
        for update in ("sync_free", "cuda_graph") if env.wp_device.is_cuda else ("sync_free",):
            try:
                out.update({f"{update}_{k}": v for k, v in train_split(env, split_iters, update).items()})
            except Exception as e:  # keep the other measurements; the row says why this one is missing
                out[f"{update}_error"] = f"{type(e).__name__}: {e}"
                print(f"benchmark: ppo_update={update} failed: {e}", file=sys.stderr)
    if env.wp_device.is_cuda:
        import torch

        free, total = torch.cuda.mem_get_info(env.wp_device.ordinal)
        out["gpu_memory_used_gib"] = (total - free) / 2**30
        out["gpu_memory_total_gib"] = total / 2**30
        if before is not None and after is not None:
            out["env_memory_per_world_kib"] = (after - before) / num_envs / 1024
    del env, sim
    gc.collect()
    return out


@tool_main
def main(argv=None) -> int:
    args = parse_args(argv)
    from warp_humanoid.cli.output import configure_warp_output
    from warp_humanoid.cli.validate import check_device, check_policy, check_task
    from warp_humanoid.envs.registry import make_task_config

    configure_warp_output(args.verbose, args.device)
    check_task(args.task)
    with user_input("--env: "):  # the overridden config validates before any world is built
        make_task_config(args.task, **args.env)
    device = check_device(args.device)
    if args.kernel_profile and not device.startswith("cuda"):
        raise UserError(f"--kernel-profile needs a CUDA device (Warp's activity timing is CUDA-only), got --device {device}")
    if args.policy is not None:
        check_policy(args.policy, args.task)
    if device.startswith("cuda"):
        import warp as wp

        wp.set_mempool_release_threshold(device, 0)  # freed worlds go back, so per-count memory deltas are real
    for n in args.num_envs:
        out = measure(args.task, n, device, args.steps, args.compare_humanoid, args.train_split, args.timestep,
                      args.policy, args.env, args.contact_steps, args.kernel_profile)
        if args.json:
            print(json.dumps(out), flush=True)
        else:
            for k, v in out.items():
                print(f"{k:28s} {v:.4g}" if isinstance(v, float) else f"{k:28s} {v}")
            print(flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
