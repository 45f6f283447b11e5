"""Gymnasium 1.x interface of the batched Warp environment.

Every registered task is a Gymnasium id ``WarpHumanoid/<task>-v0``::

    import gymnasium, warp_humanoid  # registers the ids
    envs = gymnasium.make_vec("WarpHumanoid/sym6-v0", num_envs=64, device="cpu")  # WarpHumanoidVectorEnv
    env = gymnasium.make("WarpHumanoid/sym6-v0", device="cpu")                    # WarpHumanoidEnv

Extra keyword arguments: ``device`` ("cpu", "cuda[:N]", None = GPU if available), ``render_mode``
(None or "rgb_array"), ``render_width`` / ``render_height``, ``render_worlds`` (vector env),
``verbose`` (show Warp's per-module load lines; hidden by default, as in the command-line tools,
and so is Warp's no-CUDA-driver warning with ``device="cpu"``), and any ``EnvConfig`` field as an
override (e.g. ``episode_length_s=5.0``, ``clock=False``). ``spec.max_episode_steps`` is the task's
episode limit in control steps (20 s / 25 ms = 800), so ``gymnasium.make``'s time limit agrees
with the env's own truncation (pass ``max_episode_steps`` with an ``episode_length_s`` override);
``gymnasium.make_vec(..., max_episode_steps=n)`` sets the episode length to n control steps
(an ``episode_length_s`` override wins over it).

Spaces: observation ``Box(-inf, inf, (num_obs,), float32)`` (the ``policy`` group of Table 1:
50 / 56 entries for legs / wbc with clock), action ``Box(-1, 1, (num_actions,), float32)``
(normalised motor targets of Eq. 7; the env clips). NumPy float32 in and out.

Autoreset: the Warp env resets ended worlds inside ``step`` (``AutoresetMode.SAME_STEP``): the
returned observation of an ended world is the first one of its new episode, and the last
observation of the old episode is ``infos["final_obs"][i]`` (``infos["_final_obs"]`` masks the
ended worlds; ``infos["final_info"]`` holds that step's termination cause flags). ``terminated``
= a Sect. 3.5 failure (or a non-finite state), ``truncated`` = the time limit
(``extras["time_outs"]``).

Commands (tasks with a command generator, ``EnvConfig.commands``: ``wbc_omni``, ``legs_omni``):
``reset(options={"command": (v_x, v_y, yaw_rate)})`` starts the episodes with that command
held (shape (3,) or (N, 3); m/s, m/s, rad/s, heading frame), ``set_command(command)`` holds a
new one from the next step on, until the world's next reset (then the generator draws again),
``set_command((v_x, v_y), heading=psi_target)`` (and ``options={"command": (v_x, v_y),
"heading": psi_target}``) holds (v_x, v_y) and a target heading [rad, world z, counter-clockwise]
whose yaw-rate command the env computes every step (the generator's heading mode,
``HumanoidVecEnv.set_command``), and ``info["command"]`` ((N, 3) float32; (3,) in the single env) reports the command of the
returned observation, from ``reset`` and every ``step``.

Step info (every step, every task): ``command`` (v_x, v_y [m/s], yaw rate [rad/s] of the returned
observation), ``gait_phase`` (the gait clock's phase in [0, 1)) and ``reward_terms`` ({term name:
its weighted reward of this step}, the terms of ``rewards.REWARD_TERMS`` that sum to the reward);
arrays over the worlds in the vector env, scalars in the single env.

Seeding: the reset noise comes from Warp's counter-based RNG keyed by ``EnvConfig.seed``.
``reset(seed=s)`` sets that key to ``s`` (0 <= s < 2**31), restarts its counter and re-captures
the control-step graph (so in-step auto-resets use it too): the state equals that of a new env
built with ``seed=s``. ``reset()`` without a seed starts new episodes continuing the RNG stream.
On the Warp CPU device stepping is deterministic.
"""

from __future__ import annotations

import functools
from typing import Any, Optional, Sequence

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from warp_humanoid.envs.gym_registration import MAX_SEED, NAMESPACE, VERSION, gym_id, register_gymnasium_envs  # noqa: F401


@functools.lru_cache(maxsize=None)
def _final_obs_env_class():
    """HumanoidVecEnv that also keeps the last observation of every world it resets.

    The env overwrites an ended world's observation row with the new episode's inside its
    (graph-captured) control step; this subclass copies the rows of the worlds about to be reset
    into ``final_policy`` first, inside the same step, so the copy is captured too."""
    import warp as wp

    from warp_humanoid.envs.vec_env import HumanoidVecEnv

    @wp.kernel
    def keep_rows(mask: wp.array(dtype=wp.bool), src: wp.array2d(dtype=float), dst: wp.array2d(dtype=float)):
        w, i = wp.tid()
        if mask[w]:
            dst[w, i] = src[w, i]

    class FinalObsVecEnv(HumanoidVecEnv):
        def _allocate(self, N: int, M: int) -> None:
            super()._allocate(N, M)
            self.final_policy = wp.zeros((N, self.num_obs), dtype=float)

        def _reset_masked(self, judge: bool = True) -> None:
            wp.launch(keep_rows, self.final_policy.shape, inputs=[self._reset_mask, self._obs_policy],
                      outputs=[self.final_policy])
            super()._reset_masked(judge=judge)

        def set_seed(self, seed: int) -> None:
            """New key of the reset-noise RNG; re-captures the control-step graph (the key is a
            launch argument baked into the graph)."""
            if seed == self.cfg.seed:
                return
            self.cfg.seed = int(seed)
            if self._cmd_params is not None:   # the command stream is keyed by the seed too
                from warp_humanoid.envs.commands import command_seed

                self._cmd_params.seed = command_seed(self.cfg.seed)
            if self.randomizer is not None:    # and so are the randomization streams
                self.randomizer.set_seed(self.cfg.seed)
            self.terrain.seed = self.cfg.seed  # and the curriculum's random rows
            if self._graph.captured:
                self._graph.graph = None
                self._graph.capture()

    return FinalObsVecEnv


def make_warp_env(task: str, num_envs: int, device: Optional[str] = None, verbose: bool = False, **overrides):
    """The Warp env behind the Gymnasium classes (``make_env`` plus the final-observation copy);
    Warp's output as quiet as the tools' unless ``verbose``."""
    from warp_humanoid.envs.make import resolve_device
    from warp_humanoid.envs.registry import make_task_config
    from warp_humanoid.envs.warp_log import quiet_warp

    quiet_warp(verbose, device)

    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
    cfg = make_task_config(task, num_envs=int(num_envs), **overrides)
    return _final_obs_env_class()(cfg, resolve_device(device))


def episode_seconds(task: str, max_episode_steps: int) -> float:
    """The ``episode_length_s`` of ``max_episode_steps`` control steps of ``task``."""
    from warp_humanoid.envs.registry import make_task_config

    if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)) \
            or max_episode_steps < 1:
        raise ValueError(f"max_episode_steps must be an int >= 1, got {max_episode_steps!r}")
    return float(max_episode_steps) * make_task_config(task).reward.control_dt


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be an int in [0, 2**31 - 1] (the Warp RNG key) or None, got {seed!r}")
    return int(seed)


class MujocoFrameRenderer:
    """RGB frames of Warp worlds through C MuJoCo's offscreen renderer: qpos copied into a C
    MjData, ``mj_forward``, the model's ``track`` camera (free camera if absent)."""

    def __init__(self, mjm, width: int, height: int):
        import mujoco

        self._mujoco = mujoco
        self.mjm, self.d = mjm, mujoco.MjData(mjm)
        try:
            self.renderer = mujoco.Renderer(mjm, height=height, width=width)
        except Exception as e:  # no display and no MUJOCO_GL=egl/osmesa, or no GL library
            raise RuntimeError(f"MuJoCo could not create an OpenGL context ({type(e).__name__}: {e}). Headless, "
                               "set MUJOCO_GL=egl (or osmesa) before mujoco is imported.") from e
        cam = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_CAMERA, "track")
        self.camera = "track" if cam >= 0 else -1

    def frame(self, qpos: np.ndarray) -> np.ndarray:
        self.d.qpos[:] = qpos
        self._mujoco.mj_forward(self.mjm, self.d)
        self.renderer.update_scene(self.d, camera=self.camera)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()


class WarpHumanoidVectorEnv(VectorEnv):
    """``gymnasium.vector.VectorEnv`` over ``num_envs`` Warp worlds of one task (see module docstring).

    ``warp_env`` is the underlying :class:`~warp_humanoid.envs.vec_env.HumanoidVecEnv` (state in
    ``warp_env.sim.d``). ``render()`` returns a tuple of frames, one per world of ``render_worlds``
    (default: world 0 only; "all" for every world, as Gymnasium's vector video wrappers expect)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": ["rgb_array"], "render_fps": 40}

    def __init__(self, num_envs: int = 1, task: str = "sym6", device: Optional[str] = None,
                 render_mode: Optional[str] = None, render_width: int = 640, render_height: int = 480,
                 render_worlds: Sequence[int] | str = (0,), verbose: bool = False,
                 max_episode_steps: Optional[int] = None, **overrides: Any):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if max_episode_steps is not None and "episode_length_s" not in overrides:
            overrides["episode_length_s"] = episode_seconds(task, max_episode_steps)
        self.warp_env = env = make_warp_env(task, num_envs, device, verbose, **overrides)
        self.task = task
        self.num_envs = env.num_envs
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (env.num_obs,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (env.num_actions,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / env.control_dt}
        self.render_mode = render_mode
        self._render_size = (int(render_width), int(render_height))
        if render_worlds == "all":
            render_worlds = range(self.num_envs)
        self.render_worlds = tuple(int(w) for w in render_worlds)
        if not all(0 <= w < self.num_envs for w in self.render_worlds):
            raise ValueError(f"render_worlds {self.render_worlds} out of range for {self.num_envs} worlds")
        self._renderer: Optional[MujocoFrameRenderer] = None
        import torch

        self._torch = torch

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None) -> tuple[np.ndarray, dict]:
        """New episodes for every world (or for ``options["reset_mask"]``, a bool (N,) array);
        ``seed`` re-keys the reset noise; ``options["command"]`` holds a command (module
        docstring). Returns (obs (N, num_obs), info: {} or, with a command generator, {"command"})."""
        if isinstance(seed, (list, tuple, np.ndarray)):
            raise ValueError(f"seed must be one int for all worlds (or None), got {seed!r}: the worlds share "
                             "one counter-based RNG stream")
        if seed is not None:
            seed = _check_seed(seed)
        super().reset(seed=seed)
        env = self.warp_env
        options = dict(options or {})
        command = options.pop("command", None)
        heading = options.pop("heading", None)
        if heading is not None and command is None:
            raise ValueError("options['heading'] needs options['command'] = (v_x, v_y)")
        mask = options.get("reset_mask")
        if seed is not None:
            if mask is not None:
                raise ValueError("pass either seed or options['reset_mask'], not both")
            env.set_seed(seed)
            obs = env.reset()
        else:
            if mask is None:
                mask = np.ones(self.num_envs, dtype=bool)
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},), got "
                                 f"{mask.dtype} {mask.shape}")
            obs = env.reset_worlds(self._torch.as_tensor(mask, device=env.device))
        if command is not None:
            self.set_command(command, mask, heading)
            obs = env.observe_state()
        return obs["policy"].cpu().numpy(), self._command_info()

    def set_command(self, command, worlds: Optional[np.ndarray] = None, heading=None) -> None:
        """Hold ``command`` (v_x [m/s], v_y [m/s], yaw rate [rad/s]; (3,) or (N, 3)) in ``worlds``
        (bool (N,), None: all) from the next step until their next reset; the generator tasks only.
        With ``heading`` (target heading [rad]; a number or (N,)), ``command`` is (v_x, v_y) and the
        yaw rate follows the heading (module docstring)."""
        env = self.warp_env
        sel = None if worlds is None else self._torch.as_tensor(np.asarray(worlds, dtype=bool), device=env.device)
        env.set_command(np.asarray(command, dtype=np.float32), sel,
                        None if heading is None else np.asarray(heading, dtype=np.float32))

    def _command_info(self) -> dict[str, Any]:
        env = self.warp_env
        if env.cfg.commands is None:
            return {}
        return {"command": env.command.cpu().numpy().astype(np.float32).copy()}

    def _step_info(self) -> dict[str, Any]:
        """The command, gait phase and weighted reward terms of the step (module docstring)."""
        env = self.warp_env
        return {"command": env.command.cpu().numpy().astype(np.float32).copy(),
                "gait_phase": env.gait_phase.cpu().numpy().astype(np.float32),
                "reward_terms": {k: v.cpu().numpy().astype(np.float32).copy() for k, v in env.reward_terms.items()}}

    def step(self, actions: np.ndarray):
        """actions (N, num_actions) in [-1, 1] -> (obs, rewards, terminated, truncated, infos)."""
        env = self.warp_env
        a = np.asarray(actions, dtype=np.float32)
        if a.shape != (self.num_envs, env.num_actions):
            raise ValueError(f"actions must have shape ({self.num_envs}, {env.num_actions}), got {a.shape}")
        obs, rew, dones, extras = env.step(self._torch.as_tensor(a, device=env.device))
        done = dones.cpu().numpy().astype(bool)
        truncated = extras["time_outs"].cpu().numpy().astype(bool)
        terminated = done & ~truncated
        infos: dict[str, Any] = self._step_info()
        if done.any():
            final = env.final_policy.numpy()
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = final[i].copy()
            causes = {c: v.cpu().numpy().astype(bool) for c, v in env.termination_causes.items()}
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"] = {**causes, **{f"_{c}": done.copy() for c in causes}}
            infos["_final_info"] = done.copy()
        return (obs["policy"].cpu().numpy(), rew.cpu().numpy().astype(np.float32), terminated, truncated, infos)

    def render(self) -> Optional[tuple[np.ndarray, ...]]:
        """(H, W, 3) uint8 frames of ``render_worlds`` (None without ``render_mode``)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        if self._renderer is None:
            self._renderer = MujocoFrameRenderer(self.warp_env.sim.mjm, *self._render_size)
        qpos = self.warp_env.sim.d.qpos.numpy()
        return tuple(self._renderer.frame(qpos[w].astype(np.float64)) for w in self.render_worlds)

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.warp_env.close()


class WarpHumanoidEnv(gymnasium.Env):
    """Single ``gymnasium.Env``: one Warp world (a :class:`WarpHumanoidVectorEnv` of 1).

    ``step`` returns the terminal observation when the episode ends (Gymnasium's single-env
    convention); the Warp world has already started its next episode, so call ``reset()`` (which
    starts yet another, properly seeded one) before stepping on."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 40}

    def __init__(self, task: str = "sym6", device: Optional[str] = None, render_mode: Optional[str] = None,
                 render_width: int = 640, render_height: int = 480, verbose: bool = False, **overrides: Any):
        self._vec = WarpHumanoidVectorEnv(1, task, device, render_mode, render_width, render_height, (0,),
                                          verbose, **overrides)
        self.observation_space = self._vec.single_observation_space
        self.action_space = self._vec.single_action_space
        self.metadata = {**type(self).metadata, "render_fps": self._vec.metadata["render_fps"]}
        self.render_mode = render_mode

    @property
    def warp_env(self):
        return self._vec.warp_env

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if options and "reset_mask" in options:
            raise ValueError("options['reset_mask'] is for the vector env")
        obs, info = self._vec.reset(seed=seed, options=options)
        return obs[0], {k: v[0] for k, v in info.items()}

    def set_command(self, command, heading: Optional[float] = None) -> None:
        """Hold ``command`` (v_x [m/s], v_y [m/s], yaw rate [rad/s]) until the next reset; with
        ``heading`` (target heading [rad]) ``command`` is (v_x, v_y) and the yaw rate follows it."""
        c = np.asarray(command, dtype=np.float32)
        if heading is None and c.shape != (3,):
            raise ValueError(f"command must be (v_x, v_y, yaw_rate), shape (3,), got {c.shape}")
        if heading is not None and (c.shape != (2,) or np.ndim(heading) != 0):
            raise ValueError(f"with a heading, command must be (v_x, v_y), shape (2,), and heading one number, got "
                             f"{c.shape} and {heading!r}")
        self._vec.set_command(c, None, heading)

    def step(self, action: np.ndarray):
        a = np.asarray(action, dtype=np.float32)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        obs, rew, term, trunc, infos = self._vec.step(a[None])
        info: dict[str, Any] = {"command": infos["command"][0], "gait_phase": float(infos["gait_phase"][0]),
                                "reward_terms": {k: float(v[0]) for k, v in infos["reward_terms"].items()}}
        if term[0] or trunc[0]:
            obs = infos["final_obs"]
            info.update({k: bool(v[0]) for k, v in infos["final_info"].items() if not k.startswith("_")})
        return obs[0], float(rew[0]), bool(term[0]), bool(trunc[0]), info

    def render(self) -> Optional[np.ndarray]:
        frames = self._vec.render()
        return None if frames is None else frames[0]

    def close(self) -> None:
        self._vec.close()
        super().close()


register_gymnasium_envs()

__all__ = ["NAMESPACE", "gym_id", "register_gymnasium_envs", "make_warp_env", "MujocoFrameRenderer",
           "WarpHumanoidVectorEnv", "WarpHumanoidEnv"]
