"""Throughput of the simulation core and of the full environment, in one run.

    python scripts/benchmark.py --device cuda --num-envs 4096 --steps 200
    python scripts/benchmark.py --device cpu --num-envs 16 --steps 20 --json

* physics rate: ``mujoco_warp.step`` alone on a separate Simulation of the same size (one
  captured CUDA graph of ``decimation`` steps on CUDA), physics steps/s = nworld x steps/s;
* env rate: ``env.step`` with uniform random actions in [-1, 1] (observations, rewards,
  terminations and resets included), control steps/s = nworld x steps/s;
* ratio = env_steps/s x decimation / physics_steps/s (1.0 = the env adds no overhead).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default=None, help="'cpu', 'cuda' or 'cuda:N' (default: CUDA if available)")
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=100, help="timed control steps (after 2 warm-up steps)")
    ap.add_argument("--task", default="sym6")
    ap.add_argument("--json", action="store_true", help="print one JSON line instead of a table")
    args = ap.parse_args(argv)
    if args.num_envs < 1 or args.steps < 1:
        ap.error("--num-envs and --steps must be >= 1")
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


def env_rate(env, steps: int) -> float:
    """Control steps per second over all worlds (full env.step with random actions)."""
    import torch

    gen = torch.Generator(device=env.device).manual_seed(0)

    def actions():
        return torch.rand(env.num_envs, env.num_actions, device=env.device, generator=gen) * 2.0 - 1.0

    for _ in range(2):
        env.step(actions())
    _sync(env.wp_device)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(actions())
    _sync(env.wp_device)
    rate = env.num_envs * steps / (time.perf_counter() - t0)
    env.check_overflow()
    return rate


def main(argv=None) -> int:
    args = parse_args(argv)
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    import tasks  # noqa: F401  (registers the task table)
    from warp_humanoid import make_env
    from warp_humanoid.envs.sim import Simulation

    env = make_env(args.task, args.num_envs, args.device)
    sim = Simulation(env.cfg.variant, args.num_envs, env.wp_device, env.sim.nconmax, env.sim.njmax)
    phys = physics_rate(sim, env.cfg.decimation, args.steps)
    sim.check_overflow()
    rate = env_rate(env, args.steps)
    out = {
        "task": args.task, "device": str(env.wp_device), "device_name": env.wp_device.name,
        "num_envs": args.num_envs, "steps": args.steps, "decimation": env.cfg.decimation,
        "physics_steps_per_s": phys, "env_steps_per_s": rate, "ratio": rate * env.cfg.decimation / phys,
        "nconmax": env.sim.nconmax, "naconmax": env.sim.naconmax, "njmax": env.sim.njmax,
        "graph_captured": bool(env._graph.captured),
    }
    if env.wp_device.is_cuda:
        import torch

        free, total = torch.cuda.mem_get_info(env.wp_device.ordinal)
        out["gpu_memory_used_gib"] = (total - free) / 2**30
        out["gpu_memory_total_gib"] = total / 2**30
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:22s} {v:.4g}" if isinstance(v, float) else f"{k:22s} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
