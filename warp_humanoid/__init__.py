"""warp_humanoid: RL locomotion for a humanoid with simulated kinematic loop closures.

``make_env(task, num_envs, device=None, **overrides)`` builds the RSL-RL environment; it is
imported lazily so that ``import warp_humanoid.names`` stays light.
"""


def __getattr__(name):
    if name in ("make_env", "resolve_device"):
        from . import make

        return getattr(make, name)
    raise AttributeError(f"module 'warp_humanoid' has no attribute {name!r}")


__all__ = ["make_env", "resolve_device"]
