"""Load a policy (RSL-RL checkpoint or exported ONNX) for an environment, and export one.

Both paths check that the policy fits the environment (observation and action sizes) and say so
clearly when it does not, instead of failing deep inside torch or onnxruntime.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from warp_humanoid.deploy.export import deployment_metadata, export_onnx, export_torchscript
from warp_humanoid.analysis.rollout import PolicyFn, onnx_policy, torch_policy
from warp_humanoid.rl.checkpoint import check_checkpoint_matches, read_checkpoint
from warp_humanoid.rl.presets import get_preset
from warp_humanoid.rl.runner import Runner, train_config


def _runner_for(env, device: str) -> Runner:
    preset = get_preset("paper")
    preset.num_mini_batches = 1  # any batch geometry works for inference; this one divides every num_envs
    return Runner(env, train_config(preset, env.num_envs), log_dir=None, device=device)


def load_policy(path: str | Path, env, task: str) -> tuple[PolicyFn, Runner | None]:
    """Deterministic action function for ``env`` from a ``.pt`` checkpoint or an ``.onnx`` export."""
    path = str(path)
    if path.endswith(".onnx"):
        from warp_humanoid.deploy.sim2sim import read_policy_metadata

        read_policy_metadata(path)  # a missing, corrupt or foreign file: an error naming it, not protobuf's
        act, meta = onnx_policy(path)
        if (meta["num_obs"], meta["num_actions"]) != (env.num_obs, env.num_actions):
            raise ValueError(f"policy {path!r} expects {meta['num_obs']} observations and {meta['num_actions']} "
                             f"actions (task {meta['task']!r}), but task {task!r} has {env.num_obs} and "
                             f"{env.num_actions}: it belongs to another task")
        return act, None
    ckpt = read_checkpoint(path)
    check_checkpoint_matches(ckpt, path, env.num_obs, env.num_actions, task)
    runner = _runner_for(env, env.device)
    runner.load(path, map_location=env.device)
    return torch_policy(runner.get_inference_policy(env.device)), runner


def nominal_overrides(task: str) -> dict:
    """EnvConfig overrides that evaluate ``task`` on its nominal model and ground: a robust task's
    randomization block with every term nominal (no model or gain draws, latency, pushes or
    observation noise), the code path of ``analysis/robustness.py``'s nominal row and the model C
    MuJoCo evaluates on; a terrain task on the flat plane (``sim2sim.TASK_TERRAIN``: its targets but
    the terrain tests' are flat-ground targets; ``overrides`` of :func:`policy_env` name a terrain);
    nothing for a task with neither. Perturbed evaluations: ``evaluate.py --robustness``."""
    from warp_humanoid.envs.randomization import NO_RANDOMIZATION
    from warp_humanoid.envs.registry import make_task_config

    cfg = make_task_config(task)
    return {**({} if cfg.randomization is None else {"randomization": NO_RANDOMIZATION}),
            **({} if cfg.terrain is None else {"terrain": None})}


def policy_env(task: str, policy: str | Path, num_envs: int, duration_s: float, device: str | None = None,
               schedule: str | None = None, min_episode_s: float = 0.0, overrides: dict | None = None):
    """(env, act, runner) for recording ``duration_s`` of ``policy`` on ``task``: episodes last
    max(``min_episode_s``, duration_s + 1 s) so the time limit never cuts the rollout;
    ``schedule`` replaces the task's command schedule(s) by that task's (e.g. wbc_varying_d);
    ``overrides``: further EnvConfig fields (e.g. ``envs.commands.course_overrides()``), applied last;
    a task with randomization runs on its nominal model (``nominal_overrides``);
    ``runner`` is None for an ``.onnx`` policy."""
    from warp_humanoid.envs.registry import schedule_overrides
    from warp_humanoid.envs.make import make_env

    kw = {"episode_length_s": max(min_episode_s, duration_s + 1.0), **nominal_overrides(task),
          **schedule_overrides(schedule), **(overrides or {})}
    env = make_env(task, num_envs=num_envs, device=device, **kw)
    act, runner = load_policy(policy, env, task)
    return env, act, runner


def export_policy(runner: Runner, env, task: str, out_dir: str | Path, check_tol: float = 1e-5,
                  training_physics_dt: float | None = None,
                  training_integrator: str | None = None, trained=None) -> dict[str, Path]:
    """Write ``policy.onnx`` (dynamic batch, normaliser, metadata) and ``policy.pt`` (TorchScript)
    and check that both reproduce the torch policy's actions on 64 seeded random inputs, to
    ``check_tol`` times the largest action magnitude (at least 1): float32 rounding of the
    different matrix kernels scales with the outputs (an unseeded draw once gave 1.05e-5 absolute).
    ``training_physics_dt`` [s]: the step the checkpoint was trained at, for the metadata
    (``rl.checkpoint.run_physics_dt``; None: unknown); ``training_integrator`` its integrator
    (``rl.checkpoint.run_integrator``; None: unknown). The metadata's command ranges, heading law
    (gain, yaw-rate clamp), randomization and training terrain are those of ``trained``, the
    EnvConfig the run trained with (``rl.checkpoint.run_trained_config``), or of the registered task
    ``task`` where it is None."""
    from tensordict import TensorDict

    from warp_humanoid.deploy.export import OnnxPolicy

    from warp_humanoid.envs.registry import make_task_config

    out_dir = Path(out_dir)
    policy = runner.get_inference_policy("cpu")
    if trained is None:   # the task as it trains (env may be an evaluation's: nominal model, one schedule)
        trained = make_task_config(task)
    meta = deployment_metadata(task, env.cfg.variant, env.control_dt, env.cfg.reward.period, env.cfg.clock,
                               env.cfg.observation, training_physics_dt, trained.command_ranges, trained.randomization,
                               training_integrator, commands=trained.commands, terrain=trained.terrain)
    onnx_path = export_onnx(policy, out_dir / "policy.onnx", meta)
    jit_path = export_torchscript(policy, out_dir / "policy.pt")
    obs = torch.randn(64, env.num_obs, generator=torch.Generator().manual_seed(0)) * 2.0
    with torch.inference_mode():
        ref = policy(TensorDict({"policy": obs}, batch_size=[64])).numpy()
    err_onnx = float(np.abs(OnnxPolicy(onnx_path)(obs.numpy()) - ref).max())
    err_jit = float(np.abs(torch.jit.load(str(jit_path))(obs).detach().numpy() - ref).max())
    tol = check_tol * max(1.0, float(np.abs(ref).max()))
    if max(err_onnx, err_jit) > tol:
        raise RuntimeError(f"exported policies disagree with torch: onnx {err_onnx:.2e}, torchscript {err_jit:.2e} "
                           f"(allowed {tol:.2e})")
    runner.get_inference_policy(env.device)  # move the actor back
    return {"onnx": onnx_path, "torchscript": jit_path, "onnx_max_error": err_onnx, "jit_max_error": err_jit}
