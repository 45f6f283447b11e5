"""The physics integrator a task steps with: one set of names for both engines.

The committed MJCF says ``Euler`` (``robot/mjcf.py``), which integrates the actuator damping
explicitly: at the ``fast`` recipe's 2.5 ms step the ankle servos sit at kd dt / I ~ 1.9, next to
its stability limit 2, and ring at the step rate (``docs/performance.md``, design findings).
``implicitfast`` integrates the velocity-dependent forces (the PD's damping among them)
implicitly at about the same cost per step; mujoco_warp 4.0 and C MuJoCo both run it.
"""

from __future__ import annotations

import mujoco

INTEGRATORS: dict[str, int] = {"euler": int(mujoco.mjtIntegrator.mjINT_EULER),
                               "implicitfast": int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)}
"""Allowed ``EnvConfig.integrator`` names -> MuJoCo's ``mjtIntegrator`` value."""
DEFAULT_INTEGRATOR = "euler"
"""The model's own integrator (the MJCF's), the robot-independent evaluation's."""


def check_integrator(name: object, what: str = "EnvConfig.integrator") -> str:
    """``name`` if it is one of :data:`INTEGRATORS`, else a one-line ValueError listing them."""
    if not isinstance(name, str) or name not in INTEGRATORS:
        raise ValueError(f"{what} {name!r} is not an integrator; allowed: {', '.join(INTEGRATORS)}")
    return name


def set_integrator(m: mujoco.MjModel, name: str) -> mujoco.MjModel:
    """Set ``m.opt.integrator`` to the integrator ``name`` (checked) and return ``m``; call before
    ``mujoco_warp.put_model`` (and before kernel pruning, which reads it)."""
    m.opt.integrator = INTEGRATORS[check_integrator(name, "integrator")]
    return m


def integrator_name(m: mujoco.MjModel) -> str:
    """The name of ``m``'s integrator in :data:`INTEGRATORS` (ValueError for another)."""
    for name, value in INTEGRATORS.items():
        if int(m.opt.integrator) == value:
            return name
    raise ValueError(f"model integrator {int(m.opt.integrator)} is none of {', '.join(INTEGRATORS)}")


__all__ = ["INTEGRATORS", "DEFAULT_INTEGRATOR", "check_integrator", "set_integrator", "integrator_name"]
