"""warp_humanoid: RL locomotion for a humanoid with simulated kinematic loop closures.

``import warp_humanoid`` registers the task table (``tasks/``) and its Gymnasium ids
``WarpHumanoid/<task>-v0``, and imports neither Warp nor torch. ``make_env(task, num_envs,
device=None, **overrides)`` builds the RSL-RL environment (Warp loads then).

Subpackages by role: ``robot`` (spec, names, MJCF, kinematics), ``envs`` (config, simulation,
observations, rewards, VecEnv, Gymnasium), ``rl`` (presets, PPO, runner, symmetry, warm starts),
``deploy`` (export, policy loading, sim-to-sim), ``analysis`` (rollouts, metrics, figures) and
``cli`` (the command-line tools).
"""

from warp_humanoid.registration import register_builtin_tasks

register_builtin_tasks()


def __getattr__(name):
    if name in ("make_env", "resolve_device"):
        from warp_humanoid.envs import make

        return getattr(make, name)
    raise AttributeError(f"module 'warp_humanoid' has no attribute {name!r}")


__all__ = ["make_env", "register_builtin_tasks", "resolve_device"]
