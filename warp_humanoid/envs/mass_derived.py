"""Derived mass fields of a per-world model (``body_subtreemass``, ``dof_invweight0``,
``body_invweight0``), recomputed for the masked worlds as ``mj_setConst`` computes them at the
current ``qpos`` (``qpos0`` right after ``reset_data``).

The inverse weights are diagonals of ``M^{-1}`` and of ``J M^{-1} J'`` (J: a body's 6 x nv
Jacobian at its inertial frame, translation rows about the root's subtree COM). Instead of one
mass-matrix solve per right-hand side over all worlds (nv + 6 (nbody - 1) solves, each several
launches), four kernels do it, each returning at once for an unmasked world:

1. ``subtreemass_kernel`` (world, body): masses summed over each subtree (``com_pos`` needs them);
2. ``factor_mass_kernel`` (world): ``M = L' D L`` from the CSR ``d.M`` that ``crb`` wrote, in a
   dense per-world copy, eliminating along the dof tree (``dof_parentid``) as MuJoCo's
   ``mj_factorI`` does, so there is no fill-in beyond each dof's ancestors;
3. ``inverse_mass_kernel`` (world, dof): column ``c`` of ``M^{-1}`` from the factor;
4. ``inverse_weights_kernel`` (world, body): the body's ``body_invweight0`` from its Jacobian
   (its ancestor dofs only) and ``M^{-1}``, and ``dof_invweight0`` of the body's own dofs, with
   the joint-type averaging and the near-zero fallback of ``mj_setConst``.

Kinematics, ``com_pos`` and ``crb`` run on every world (a few launches; the next physics step
recomputes them anyway). On a 2-core CPU (Warp CPU device, 2026-12-21), ``recompute_derived`` of
64 ``wbc_varying_robust`` worlds takes 7.9 ms with all worlds masked and 2.0 ms with 2 masked,
against 67 ms with one mass-matrix solve per right-hand side; ``scripts/benchmark.py --device cpu --task
wbc_varying_robust --num-envs 64 --steps 20 --timestep 0.0025 --json`` gives a ``step_reset_ms``
of 2.1-2.8 ms against 36-48 ms with those solves (``wbc_varying``: 1.0-1.8 ms).
"""

from __future__ import annotations

import mujoco
import mujoco_warp as mjw
import warp as wp
from mujoco_warp._src import smooth as _smooth

wp.set_module_options({"enable_backward": False})

_FREE = wp.constant(int(mujoco.mjtJoint.mjJNT_FREE))
_BALL = wp.constant(int(mujoco.mjtJoint.mjJNT_BALL))
_MINVAL = wp.constant(float(mujoco.mjMINVAL))


@wp.kernel
def subtreemass_kernel(mask: wp.array(dtype=wp.bool), body_subtreenum: wp.array(dtype=int),
                       body_mass: wp.array2d(dtype=float), body_subtreemass: wp.array2d(dtype=float)):
    """Mass of each body and its descendants (the contiguous range [b, b + subtreenum[b])), kg."""
    w, b = wp.tid()
    if not mask[w]:
        return
    s = float(0.0)
    for j in range(b, b + body_subtreenum[b]):
        s += body_mass[w, j]
    body_subtreemass[w, b] = s


@wp.kernel
def factor_mass_kernel(mask: wp.array(dtype=wp.bool), dof_parentid: wp.array(dtype=int),
                       M_rownnz: wp.array(dtype=int), M_rowadr: wp.array(dtype=int), M_colind: wp.array(dtype=int),
                       M: wp.array2d(dtype=float), L: wp.array3d(dtype=float), inv_d: wp.array2d(dtype=float)):
    """``M = L' D L`` of a masked world: ``L[w, i, j]`` (j a strict ancestor of dof i) unit lower
    triangular, ``inv_d[w, i] = 1 / D_ii``. Only ancestor entries are read or written; entries
    that ``d.M`` does not store are zero."""
    w = wp.tid()
    if not mask[w]:
        return
    nv = inv_d.shape[1]
    for i in range(nv):
        j = i
        while j >= 0:
            L[w, i, j] = 0.0
            j = dof_parentid[j]
        for k in range(M_rowadr[i], M_rowadr[i] + M_rownnz[i]):
            L[w, i, M_colind[k]] = M[w, k]
    for kk in range(nv):
        k = nv - 1 - kk
        i = dof_parentid[k]
        while i >= 0:
            t = L[w, k, i] / L[w, k, k]
            j = i
            while j >= 0:
                L[w, i, j] = L[w, i, j] - t * L[w, k, j]
                j = dof_parentid[j]
            L[w, k, i] = t
            i = dof_parentid[i]
    for i in range(nv):
        inv_d[w, i] = 1.0 / L[w, i, i]


@wp.kernel
def inverse_mass_kernel(mask: wp.array(dtype=wp.bool), dof_parentid: wp.array(dtype=int),
                        L: wp.array3d(dtype=float), inv_d: wp.array2d(dtype=float), minv: wp.array3d(dtype=float)):
    """Row (= column) ``c`` of ``M^{-1}`` of a masked world: ``x = L^{-1} D^{-1} L'^{-1} e_c``,
    computed in place in ``minv[w, c]``."""
    w, c = wp.tid()
    if not mask[w]:
        return
    nv = inv_d.shape[1]
    for i in range(nv):
        minv[w, c, i] = 0.0
    minv[w, c, c] = 1.0
    for ii in range(nv):
        i = nv - 1 - ii
        xi = minv[w, c, i]
        if xi != 0.0:
            j = dof_parentid[i]
            while j >= 0:
                minv[w, c, j] = minv[w, c, j] - L[w, i, j] * xi
                j = dof_parentid[j]
    for i in range(nv):
        minv[w, c, i] = minv[w, c, i] * inv_d[w, i]
    for i in range(nv):
        s = minv[w, c, i]
        j = dof_parentid[i]
        while j >= 0:
            s -= L[w, i, j] * minv[w, c, j]
            j = dof_parentid[j]
        minv[w, c, i] = s


@wp.func
def _last_dof(b: int, body_parentid: wp.array(dtype=int), body_dofadr: wp.array(dtype=int),
              body_dofnum: wp.array(dtype=int)) -> int:
    """Last dof that moves body b (that of its nearest ancestor-or-self with dofs), -1: none."""
    while b > 0 and body_dofnum[b] == 0:
        b = body_parentid[b]
    if b == 0:
        return -1
    return body_dofadr[b] + body_dofnum[b] - 1


@wp.kernel
def inverse_weights_kernel(mask: wp.array(dtype=wp.bool), body_parentid: wp.array(dtype=int),
                           body_rootid: wp.array(dtype=int), body_weldid: wp.array(dtype=int),
                           body_dofadr: wp.array(dtype=int), body_dofnum: wp.array(dtype=int),
                           dof_parentid: wp.array(dtype=int), dof_jntid: wp.array(dtype=int),
                           jnt_type: wp.array(dtype=int), jnt_dofadr: wp.array(dtype=int),
                           subtree_com: wp.array2d(dtype=wp.vec3), xipos: wp.array2d(dtype=wp.vec3),
                           cdof: wp.array2d(dtype=wp.spatial_vector), minv: wp.array3d(dtype=float),
                           dof_invweight0: wp.array2d(dtype=float), body_invweight0: wp.array2d(dtype=wp.vec2)):
    """Of a masked world's body b: ``body_invweight0 = (tr(Jt M^-1 Jt') / 3, tr(Jr M^-1 Jr') / 3)``
    (Jt: translation rows at ``xipos`` about the root's subtree COM, Jr: rotation rows; one
    replaces the other where it is below mjMINVAL; world and static bodies get 0), and
    ``dof_invweight0`` of b's own dofs: ``M^-1_ii``, averaged over the 3 translational and the 3
    rotational dofs of a free joint and over the 3 dofs of a ball joint."""
    w, b = wp.tid()
    if not mask[w]:
        return
    for i in range(body_dofadr[b], body_dofadr[b] + body_dofnum[b]):
        jnt = dof_jntid[i]
        adr = jnt_dofadr[jnt]
        typ = jnt_type[jnt]
        v = minv[w, i, i]
        if typ == _FREE or typ == _BALL:
            a = adr
            if typ == _FREE and i >= adr + 3:
                a = adr + 3
            v = (minv[w, a, a] + minv[w, a + 1, a + 1] + minv[w, a + 2, a + 2]) / 3.0
        dof_invweight0[w, i] = v
    if b == 0 or body_weldid[b] == 0:
        body_invweight0[w, b] = wp.vec2(0.0, 0.0)
        return
    offset = xipos[w, b] - subtree_com[w, body_rootid[b]]
    tr_t = float(0.0)
    tr_r = float(0.0)
    last = _last_dof(b, body_parentid, body_dofadr, body_dofnum)
    i = last
    while i >= 0:
        ci = cdof[w, i]
        ang_i = wp.spatial_top(ci)
        lin_i = wp.spatial_bottom(ci) + wp.cross(ang_i, offset)
        j = last
        while j >= 0:
            cj = cdof[w, j]
            ang_j = wp.spatial_top(cj)
            lin_j = wp.spatial_bottom(cj) + wp.cross(ang_j, offset)
            mij = minv[w, i, j]
            tr_t += mij * wp.dot(lin_i, lin_j)
            tr_r += mij * wp.dot(ang_i, ang_j)
            j = dof_parentid[j]
        i = dof_parentid[i]
    inv_t = tr_t / 3.0
    inv_r = tr_r / 3.0
    if inv_t < _MINVAL and inv_r > _MINVAL:
        inv_t = inv_r
    elif inv_r < _MINVAL and inv_t > _MINVAL:
        inv_r = inv_t
    body_invweight0[w, b] = wp.vec2(inv_t, inv_r)


class MassDerived:
    """Scratch (``L``, ``1/D``, ``M^-1``: 2 nv^2 + nv floats per world) and launches of the
    recompute for one Simulation whose model carries the three fields per world."""

    def __init__(self, sim) -> None:
        self.sim = sim
        N, nv = sim.num_envs, sim.mjm.nv
        self._L = wp.zeros((N, nv, nv), dtype=float)
        self._inv_d = wp.zeros((N, nv), dtype=float)
        self._minv = wp.zeros((N, nv, nv), dtype=float)

    def recompute(self, mask: wp.array) -> None:
        """The three fields of the masked worlds from their model fields and current ``qpos``;
        every world's kinematics, COM quantities and mass matrix are recomputed from its state."""
        m, d, N, mjm = self.sim.m, self.sim.d, self.sim.num_envs, self.sim.mjm
        wp.launch(subtreemass_kernel, (N, mjm.nbody), inputs=[mask, m.body_subtreenum, m.body_mass],
                  outputs=[m.body_subtreemass])
        mjw.kinematics(m, d)
        mjw.com_pos(m, d)
        _smooth.crb(m, d)
        wp.launch(factor_mass_kernel, N, inputs=[mask, m.dof_parentid, m.M_rownnz, m.M_rowadr, m.M_colind, d.M],
                  outputs=[self._L, self._inv_d])
        wp.launch(inverse_mass_kernel, (N, mjm.nv), inputs=[mask, m.dof_parentid, self._L, self._inv_d],
                  outputs=[self._minv])
        wp.launch(inverse_weights_kernel, (N, mjm.nbody),
                  inputs=[mask, m.body_parentid, m.body_rootid, m.body_weldid, m.body_dofadr, m.body_dofnum,
                          m.dof_parentid, m.dof_jntid, m.jnt_type, m.jnt_dofadr, d.subtree_com, d.xipos, d.cdof,
                          self._minv],
                  outputs=[m.dof_invweight0, m.body_invweight0])


__all__ = ["MassDerived"]
