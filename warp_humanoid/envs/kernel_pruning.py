"""Drop from mujoco_warp's Warp modules the kernels that a model never launches, before they compile.

Warp compiles a module whole, at the first launch of any of its kernels, so every kernel of
``mujoco_warp._src.smooth`` / ``forward`` / ``solver`` / ``passive`` is compiled although a model
without flex, tendons, fluid, sleep, ... never launches a third of them. :data:`RULES` names,
for one kernel each, the model condition under which mujoco_warp never launches it, read off its
launch site (the gate that guards the ``wp.launch``, or a launch dimension that is zero).
A kernel whose gate could not be established from the source has no rule and always compiles.
A zero-size launch returns before Warp touches the kernel's module, so a removed kernel with a
zero launch dimension is fine; a removed kernel launched with work raises (Warp finds no
symbol for it): a wrong rule fails loudly, never silently.

:func:`prune_unused_kernels` removes a model's unused kernels before the modules load;
:func:`keep_all_kernels` puts every one back. A kernel that some model of the process needed is
put back (its module recompiles with it) and never removed again, so mixing models in one
process costs at most a recompile. Keys absent from the installed mujoco_warp are skipped.
Removal changes the module hashes, so every tool of the project prunes the same way
(``EnvConfig.prune_kernels``) and shares one kernel cache.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import mujoco
import numpy as np

_PREFIX = "mujoco_warp._src."


@dataclasses.dataclass(frozen=True)
class KernelRule:
    """One kernel mujoco_warp never launches for a model where ``unused(mjm)`` holds."""

    module: str
    """Warp module name (``mujoco_warp._src.<file>``)."""
    key: str
    """Kernel key in that module."""
    unused: Callable[[mujoco.MjModel], bool]
    """True when mujoco_warp never launches the kernel (with work) for ``mjm``."""
    why: str
    """The launch site's gate."""


def _no_flex(mjm: mujoco.MjModel) -> bool:
    return mjm.nflex == 0


def _no_tendon(mjm: mujoco.MjModel) -> bool:
    return mjm.ntendon == 0


def _not_rk4(mjm: mujoco.MjModel) -> bool:
    return mjm.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4


def _not_implicit(mjm: mujoco.MjModel) -> bool:
    return mjm.opt.integrator != mujoco.mjtIntegrator.mjINT_IMPLICIT


def _not_implicit_or_fast(mjm: mujoco.MjModel) -> bool:
    return mjm.opt.integrator not in (mujoco.mjtIntegrator.mjINT_IMPLICIT, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)


def _not_discrete(mjm: mujoco.MjModel) -> bool:
    return mjm.opt.integrator != mujoco.mjtIntegrator.mjINT_DISCRETE


def _no_plasticity(mjm: mujoco.MjModel) -> bool:
    return int(getattr(mjm, "nplastic", 0)) == 0


def _no_plastic_rod(mjm: mujoco.MjModel) -> bool:
    return _no_plasticity(mjm) or _no_flex(mjm)


def _no_noslip(mjm: mujoco.MjModel) -> bool:
    return mjm.opt.noslip_iterations == 0


def _no_fluid(mjm: mujoco.MjModel) -> bool:
    return not (np.any(mjm.opt.wind) or mjm.opt.density > 0 or mjm.opt.viscosity > 0)


def _no_sleep(mjm: mujoco.MjModel) -> bool:
    return not (int(mjm.opt.enableflags) & int(mujoco.mjtEnableBit.mjENBL_SLEEP))


def _no_body_transmission(mjm: mujoco.MjModel) -> bool:
    return not np.any(mjm.actuator_trntype == mujoco.mjtTrn.mjTRN_BODY)


def _sensor_types_absent(*types: mujoco.mjtSensor) -> Callable[[mujoco.MjModel], bool]:
    wanted = [int(t) for t in types]
    return lambda mjm: not np.isin(mjm.sensor_type, wanted).any()


_no_subtree_vel_sensor = _sensor_types_absent(mujoco.mjtSensor.mjSENS_SUBTREELINVEL, mujoco.mjtSensor.mjSENS_SUBTREEANGMOM)
# mujoco_warp's sensor_rne_postconstraint (io.py); Option.run_rne_postconstraint, the other
# way in, is a mujoco_warp option that stays False here (nothing in this package sets it).
_no_rne_postconstraint_sensor = _sensor_types_absent(
    mujoco.mjtSensor.mjSENS_ACCELEROMETER, mujoco.mjtSensor.mjSENS_FORCE, mujoco.mjtSensor.mjSENS_TORQUE,
    mujoco.mjtSensor.mjSENS_FRAMELINACC, mujoco.mjtSensor.mjSENS_FRAMEANGACC)


def _never(mjm: mujoco.MjModel) -> bool:
    return True


def _rules(module: str, unused: Callable[[mujoco.MjModel], bool], why: str, *keys: str) -> list[KernelRule]:
    return [KernelRule(_PREFIX + module, key, unused, why) for key in keys]


RULES: tuple[KernelRule, ...] = tuple(
    # smooth
    _rules("smooth", _no_flex, "flex(): launch dims nflexnode/nflexvert/nflexedge/nflexface, 0 without flex",
           "_flex_nodes", "_flex_vertices", "_flex_edges", "_flex_face_kinematics")
    + _rules("smooth", _no_flex, "flex(): under `if m.nflexrodedge > 0` (rods are flex)", "_flex_rod_ref")
    + _rules("smooth", _no_tendon, "tendon(): returns at `if not m.ntendon`", "_spatial_tendon_wrap")
    + _rules("smooth", _no_tendon, "tendon_bias(): dim (nworld, ntendon); rne_postconstraint(): `if m.ntendon > 0`",
             "_tendon_dot")
    + _rules("smooth", _no_rne_postconstraint_sensor,
             "rne_postconstraint(): called only for accelerometer/force/torque/framelinacc/frameangacc sensors "
             "(or Option.run_rne_postconstraint)", "_cfrc_ext", "_count_equality_constraints")
    + _rules("smooth", _no_subtree_vel_sensor, "subtree_vel(): called by sensor_vel only `if m.sensor_subtree_vel`",
             "_subtree_vel_forward", "_subtree_momentum", "_subtree_momentum_world")
    + _rules("smooth", _no_body_transmission, "transmission(): `if m.nacttrnbody` (actuators with trntype body)",
             "_transmission_body_moment_scale")
    # forward
    + _rules("forward", _not_rk4, "rungekutta4(): step() calls it only for integrator RK4",
             "_rk_accumulate_velocity_acceleration", "_rk_accumulate_activation_velocity", "_rk_correct_velocity")
    + _rules("forward", _not_implicit_or_fast,
             "implicit_free_body() / the implicitfast branch of implicit(): integrator implicit or implicitfast only",
             "_implicit_free_body", "_implicit_free_body_reset_m")
    + _rules("forward", _not_implicit, "implicit_qlu(): integrator implicit only", "_map_m2d")
    + _rules("forward", _no_plasticity, "_advance(): `if m.nplastic > 0 and ...`",
             "_next_plastic_joint", "_next_plastic_tendon", "_next_plastic_flex_stretch", "_next_plastic_flex_bend",
             "_next_plastic_flex_interp")
    + _rules("forward", _no_plastic_rod, "_advance(): `if m.nplastic > 0 and m.nflexrodedge > 0`", "_next_rod_twist")
    + _rules("forward", _no_tendon, "fwd_actuation(): `if m.ntendon`", "_tendon_actuator_force_clamp")
    + _rules("forward", _no_tendon, "fwd_velocity(): dim (nworld, ntendon)", "_tendon_velocity")
    # solver
    + _rules("solver", _not_discrete, "init_context() / _solve(): `if m.opt.integrator == DISCRETE`",
             "_add_qfrc_smooth_eff")
    + _rules("solver", _no_flex, "_update_gradient(): `if m.nflexrodedge > 0 and ...` (rods are flex)",
             "_add_rod_twist_metric_dense")
    + _rules("solver", _no_noslip, "noslip(): called only `if m.opt.noslip_iterations > 0`", "_noslip_state")
    + _rules("solver", _no_sleep,
             "solve_compact() / smooth_solve_compact() / compact_d_full: only with the sleep enable flag",
             "_init_compact_inertia", "_gather_M_sparse", "_gather_rhs_compact", "_scatter_solution",
             "_gather_J_dense", "_gather_dof_vecs_compact", "_scatter_dof_vecs", "_mul_m_sparse_compact")
    + _rules("solver", _never, "no launch site in mujoco_warp", "_gather_J_sparse")
    # passive
    + _rules("passive", _no_fluid, "passive(): _fluid() only `if m.has_fluid` (wind, density or viscosity)",
             "_fluid_force")
    + _rules("passive", _no_flex, "eval_rod_chains(): `if m.nflexrodhinge > 0` / `m.nflex > 0` (rods are flex)",
             "_eval_rod_chains")
    + _rules("passive", _no_flex, "flex_hessian(): returns at `if m.nflex == 0`", "_flex_hessian_clear")
    + _rules("passive", _no_flex, "build_efm_contact(): `if m.has_flex_passive` (needs nflex > 0)",
             "_eff_contact_build")
)

_removed: dict[tuple[str, str], list] = {}
"""(module, key) -> the kernel objects taken out of that module (strong references)."""
_needed: set[tuple[str, str]] = set()
"""Kernels some model of this process needed: never removed again."""


def _module(name: str):
    import mujoco_warp  # noqa: F401  (its kernels register at import)
    import warp._src.context as context

    return context.get_module(name)


def _remove(module, key: str) -> list:
    kernels = [k for k in module._get_live_kernels() if k.key == key]
    for k in kernels:
        module._live_kernels.discard(k)
    module.kernels.pop(key, None)
    module.mark_modified()
    return kernels


def _restore(module, key: str, kernels: list) -> None:
    for k in kernels:
        module._live_kernels.add(k)
    if kernels:
        module.kernels[key] = kernels[-1]
    module.mark_modified()


def matched_rules() -> list[KernelRule]:
    """The rules whose kernel exists in the installed mujoco_warp (present or removed here)."""
    out = []
    for rule in RULES:
        if (rule.module, rule.key) in _removed or rule.key in _module(rule.module).kernels:
            out.append(rule)
    return out


def unused_kernels(mjm: mujoco.MjModel) -> list[str]:
    """``module:key`` of every matched rule that says unused for ``mjm`` (no compiling)."""
    return [f"{r.module}:{r.key}" for r in matched_rules() if r.unused(mjm)]


def prune_unused_kernels(mjm: mujoco.MjModel) -> list[str]:
    """Remove from mujoco_warp's modules the kernels that ``mjm`` never launches; put back the
    removed ones it needs. Call before its first mujoco_warp launch. Returns the removed
    kernels (``module:key``), now absent from their modules."""
    for rule in matched_rules():
        ident = (rule.module, rule.key)
        module = _module(rule.module)
        if rule.unused(mjm) and ident not in _needed:
            if ident not in _removed:
                _removed[ident] = _remove(module, rule.key)
        else:
            _needed.add(ident)
            if ident in _removed:
                _restore(module, rule.key, _removed.pop(ident))
    return sorted(f"{m}:{k}" for m, k in _removed)


def keep_all_kernels() -> list[str]:
    """Put every removed kernel back (for a model built without pruning); returns them."""
    back = sorted(f"{m}:{k}" for m, k in _removed)
    for rule in matched_rules():
        ident = (rule.module, rule.key)
        _needed.add(ident)
        if ident in _removed:
            _restore(_module(rule.module), rule.key, _removed.pop(ident))
    return back


def select_kernels(mjm: mujoco.MjModel, prune: bool) -> list[str]:
    """:func:`prune_unused_kernels` when ``prune``, else :func:`keep_all_kernels`; returns the removed."""
    if prune:
        return prune_unused_kernels(mjm)
    keep_all_kernels()
    return []


__all__ = ["KernelRule", "RULES", "matched_rules", "unused_kernels", "prune_unused_kernels", "keep_all_kernels",
           "select_kernels"]
