"""Physics-rate recording inside a control step: what happens between two control samples.

A control step holds the Eq. (7) targets for ``decimation`` physics substeps (25 x 1 ms). A
saturated actuator or a short lift-off inside a stance can start and end between two control
samples, and MuJoCo clamps the actuator force to ``forcerange``, so ``actuator_force`` never
exceeds the limit. After every substep :class:`SubstepRecorder` updates, per world:

* ``peak_ratio`` (N, M): the largest |unclamped PD torque| / limit of each motor over the
  substeps of this control step. The unclamped torque is what the position actuator computes
  before the ``forcerange`` clamp: the PD law of Eq. (8),
  ``kp (target - q) - kd qd = gain ctrl + b0 + b1 length + b2 velocity`` (``gainprm[0]``,
  ``biasprm[0:3]``, ctrl clipped to ``ctrlrange`` as MuJoCo does), from that substep's
  ``actuator_length`` / ``actuator_velocity``; the limit is the forcerange bound of its sign [N m];
* ``clamped`` (N, M) int32: 1 if the clamp was active (unclamped torque outside forcerange) at
  any substep;
* ``envelope_ratio`` (N, M): the largest |unclamped PD torque| / tau_max(|actuator_velocity|) of
  each motor over the substeps, against its assumed torque-speed envelope
  (``robot.motors.envelopes_for`` of the actuator names; inf where tau_max = 0 and the torque is
  not, 0 where both are, as ``TorqueSpeedEnvelope.ratio``);
* ``contact`` (N, S, 2) int32: per substep, 1 where a sole sphere of the foot (left, right)
  carries a positive normal force (``mjw.contact_force``, as the env's ``foot_contact``);
* ``loop_residual`` (N,): the largest loop-closure gap |p1 - p2| [m] of the ``connect``
  equality constraints over the substeps (anchors from ``eq_data``, body frames of the substep).

The NumPy twins in ``analysis/physics_rate.py`` (``PDParameters``, ``unclamped_pd_torque``,
``loop_residual``, ``MujocoSubstepRecorder``) and ``robot/motors.py`` (``envelope_ratio``) define
the same quantities for C MuJoCo.

Everything is written in place into preallocated arrays (CUDA-graph safe); :meth:`begin` resets
them at the start of each control step. The full recorder is off unless an evaluation turns it
on (``HumanoidVecEnv.set_substep_recording``). A task with a nonzero ``torque_limit`` weight
trains with a ``torque_only`` recorder (one kernel per substep: ``peak_ratio``, ``clamped``,
``envelope_ratio``), whose ``peak_ratio`` that reward term reads, so the penalty sees the
torque peaks between control samples; other tasks launch none of these kernels. The
actuator gains, ctrlrange and forcerange are read from the device model at every launch (one
row, or one per world where domain randomisation draws them); the loop anchors from the host
model (not randomised).
"""

from __future__ import annotations

import mujoco_warp as mjw
import numpy as np
import warp as wp
from mujoco_warp._src.types import vec10

from warp_humanoid.envs.sim import Simulation
from warp_humanoid.robot.loop_closures import connect_equalities
from warp_humanoid.robot.motors import envelopes_for
from warp_humanoid.robot.servos import PDParameters


@wp.kernel
def _begin_kernel(peak: wp.array2d(dtype=float), clamped: wp.array2d(dtype=wp.int32),
                  contact: wp.array3d(dtype=wp.int32), residual: wp.array(dtype=float),
                  envelope: wp.array2d(dtype=float)):
    w = wp.tid()
    for j in range(peak.shape[1]):
        peak[w, j] = 0.0
        clamped[w, j] = 0
        envelope[w, j] = 0.0
    for s in range(contact.shape[1]):
        contact[w, s, 0] = 0
        contact[w, s, 1] = 0
    residual[w] = 0.0


@wp.kernel
def _actuator_kernel(act_ids: wp.array(dtype=wp.int32), gainprm: wp.array2d(dtype=vec10),
                     biasprm: wp.array2d(dtype=vec10), ctrlrange: wp.array2d(dtype=wp.vec2),
                     forcerange: wp.array2d(dtype=wp.vec2), ctrl: wp.array2d(dtype=float),
                     length: wp.array2d(dtype=float), velocity: wp.array2d(dtype=float),
                     torque_speed: wp.array(dtype=wp.vec3),
                     peak: wp.array2d(dtype=float), clamped: wp.array2d(dtype=wp.int32),
                     envelope: wp.array2d(dtype=float)):
    w, j = wp.tid()
    i = act_ids[j]
    g = gainprm[w % gainprm.shape[0], i]       # a model field holds one row, or one per world
    b = biasprm[w % biasprm.shape[0], i]
    cr = ctrlrange[w % ctrlrange.shape[0], i]
    fr = forcerange[w % forcerange.shape[0], i]
    u = wp.clamp(ctrl[w, i], cr[0], cr[1])
    f = g[0] * u + b[0] + b[1] * length[w, i] + b[2] * velocity[w, i]
    ratio = float(0.0)
    if f >= 0.0:
        ratio = f / fr[1]
    else:
        ratio = f / fr[0]
    peak[w, j] = wp.max(peak[w, j], ratio)
    if f > fr[1] or f < fr[0]:
        clamped[w, j] = 1
    # torque-speed envelope (peak torque, knee speed, no-load speed) at |actuator velocity|
    e = torque_speed[j]
    fall = (e[2] - wp.abs(velocity[w, i])) / (e[2] - e[1])
    avail = e[0] * wp.clamp(fall, 0.0, 1.0)
    tau = wp.abs(f)
    r = float(0.0)
    if tau != 0.0:
        if avail > 0.0:
            r = tau / avail
        else:
            r = wp.inf
    envelope[w, j] = wp.max(envelope[w, j], r)


@wp.kernel
def _loop_kernel(body1: wp.array(dtype=wp.int32), body2: wp.array(dtype=wp.int32),
                 anchor1: wp.array(dtype=wp.vec3), anchor2: wp.array(dtype=wp.vec3),
                 xpos: wp.array2d(dtype=wp.vec3), xmat: wp.array2d(dtype=wp.mat33),
                 residual: wp.array(dtype=float)):
    w = wp.tid()
    worst = residual[w]
    for e in range(body1.shape[0]):
        b1 = body1[e]
        b2 = body2[e]
        p1 = xpos[w, b1] + xmat[w, b1] * anchor1[e]
        p2 = xpos[w, b2] + xmat[w, b2] * anchor2[e]
        worst = wp.max(worst, wp.length(p1 - p2))
    residual[w] = worst


@wp.kernel
def _contact_kernel(substep: int, nacon: wp.array(dtype=int), naconmax: int, contact_worldid: wp.array(dtype=int),
                    contact_geom: wp.array(dtype=wp.vec2i), contact_force: wp.array(dtype=wp.spatial_vector),
                    geom_foot: wp.array(dtype=wp.int32), contact: wp.array3d(dtype=wp.int32)):
    c = wp.tid()
    if c >= wp.min(nacon[0], naconmax):
        return
    w = contact_worldid[c]
    if w < 0:
        return
    g = contact_geom[c]
    side = geom_foot[g[0]]
    if side < 0:
        side = geom_foot[g[1]]
    if side >= 0 and wp.spatial_top(contact_force[c])[0] > 0.0:
        contact[w, substep, side] = 1


class SubstepRecorder:
    """Per-substep extremes of one control step of ``sim``'s worlds (see the module docstring).

    ``act_ids``: the motors' actuator ids (column order of ``peak_ratio``), named by motor
    (``l_hip_yaw``, ...), which selects their torque-speed envelope; ``geom_foot``:
    int32 (ngeom,) foot index (0 left, 1 right) of each sole geom, -1 elsewhere; ``substeps``:
    physics substeps per control step; ``torque_only``: record the actuator arrays only (no
    contacts, no loop residual)."""

    def __init__(self, sim: Simulation, act_ids: np.ndarray, geom_foot: np.ndarray, substeps: int,
                 torque_only: bool = False) -> None:
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ValueError(f"substeps must be an int >= 1, got {substeps!r}")
        mjm, N, M = sim.mjm, sim.num_envs, len(act_ids)
        self.sim, self.num_motors, self.substeps, self.torque_only = sim, M, substeps, bool(torque_only)
        PDParameters.from_model(mjm, act_ids)     # checks that the motors are PD position servos
        envelopes = envelopes_for([mjm.actuator(int(i)).name for i in act_ids])
        eq = connect_equalities(mjm)
        b1, b2 = mjm.eq_obj1id[eq].astype(np.int32), mjm.eq_obj2id[eq].astype(np.int32)
        a1, a2 = mjm.eq_data[eq, 0:3], mjm.eq_data[eq, 3:6]
        with wp.ScopedDevice(sim.device):
            self._act_ids = wp.array(np.asarray(act_ids, dtype=np.int32), dtype=wp.int32)
            self._torque_speed = wp.array(np.array([[e.peak_torque, e.knee_speed, e.no_load_speed] for e in envelopes],
                                                   dtype=np.float32).reshape(M, 3), dtype=wp.vec3)
            self._body1, self._body2 = wp.array(b1, dtype=wp.int32), wp.array(b2, dtype=wp.int32)
            self._anchor1 = wp.array(a1.astype(np.float32), dtype=wp.vec3)
            self._anchor2 = wp.array(a2.astype(np.float32), dtype=wp.vec3)
            self._geom_foot = wp.array(np.asarray(geom_foot, dtype=np.int32), dtype=wp.int32)
            self._contact_ids = wp.array(np.arange(sim.naconmax, dtype=np.int32), dtype=wp.int32)
            self._contact_force = wp.zeros(sim.naconmax, dtype=wp.spatial_vector)
            self.peak_ratio = wp.zeros((N, M), dtype=float)
            self.clamped = wp.zeros((N, M), dtype=wp.int32)
            self.envelope_ratio = wp.zeros((N, M), dtype=float)
            self.contact = wp.zeros((N, substeps, 2), dtype=wp.int32)
            self.loop_residual = wp.zeros(N, dtype=float)
        wp.load_module(module=__name__, device=sim.device)   # loaded before any graph capture

    def begin(self) -> None:
        """Reset the record at the start of a control step (device only)."""
        wp.launch(_begin_kernel, self.sim.num_envs,
                  outputs=[self.peak_ratio, self.clamped, self.contact, self.loop_residual, self.envelope_ratio],
                  device=self.sim.device)

    def record(self, substep: int) -> None:
        """Fold the state ``mjw.step`` just computed, substep ``substep`` of the control step, into
        the record (device only)."""
        if not 0 <= substep < self.substeps:
            raise ValueError(f"substep must be in [0, {self.substeps}), got {substep}")
        sim, d, dev = self.sim, self.sim.d, self.sim.device
        wp.launch(_actuator_kernel, (sim.num_envs, self.num_motors),
                  inputs=[self._act_ids, sim.m.actuator_gainprm, sim.m.actuator_biasprm, sim.m.actuator_ctrlrange,
                          sim.m.actuator_forcerange, d.ctrl, d.actuator_length, d.actuator_velocity,
                          self._torque_speed],
                  outputs=[self.peak_ratio, self.clamped, self.envelope_ratio], device=dev)
        if self.torque_only:
            return
        wp.launch(_loop_kernel, sim.num_envs,
                  inputs=[self._body1, self._body2, self._anchor1, self._anchor2, d.xpos, d.xmat],
                  outputs=[self.loop_residual], device=dev)
        mjw.contact_force(sim.m, d, self._contact_ids, False, self._contact_force)
        wp.launch(_contact_kernel, sim.naconmax,
                  inputs=[int(substep), d.nacon, sim.naconmax, d.contact.worldid, d.contact.geom,
                          self._contact_force, self._geom_foot],
                  outputs=[self.contact], device=dev)


__all__ = ["SubstepRecorder"]
