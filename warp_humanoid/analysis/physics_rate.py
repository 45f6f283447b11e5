"""Gait and actuator metrics at the physics rate (every substep), in NumPy.

The control-rate metrics (``analysis/metrics.py``) sample once per control step (T_s = 25 ms,
25 substeps of 1 ms). Torques and contacts change in between: an actuator can saturate and a
foot can lift off and touch down again between two samples, and MuJoCo clamps the actuator force
to ``forcerange``, so a sampled ``actuator_force`` never exceeds its limit. The rollouts
therefore record, inside every control step (Warp: ``envs/substep_recorder.py``, C MuJoCo:
:class:`MujocoSubstepRecorder`), a :class:`PhysicsRateRecord`; :func:`physics_rate_metrics`
turns it into:

* ``torque``: the fraction of control steps in which any motor was at its force limit (the
  unclamped PD torque of Eq. (8) outside ``forcerange`` at any substep), and per motor the peak
  |unclamped PD torque| / limit and the fraction of control steps it was clamped; and
  ``envelope_hits``: the same counted against the assumed torque-speed envelope of
  ``robot.motors`` (|unclamped PD torque| > tau_max(|qd|) at any substep), where the record has it;
* ``contact``: touchdowns per foot after merging contact gaps shorter than
  :data:`DEBOUNCE_S` (frequency = 1 / mean interval between successive touchdowns, Hz; also
  without merging, which shows contact chatter), and touchdowns inside a stance: those after a
  lift-off shorter than :data:`SHORT_LIFTOFF_S`;
* ``aerial``: the fraction of time with neither foot in (merged) contact and the mean duration of
  a flight (a no-contact run with contact on both sides);
* ``loop_residual_m``: the largest loop-closure gap of the ``connect`` equalities [m].

Samples: the steady live control steps of ``metrics`` (``valid``), each with all its substeps;
``whole_rollout`` repeats the torque and loop figures over every live control step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, Sequence

import mujoco
import numpy as np

from warp_humanoid.robot.loop_closures import LoopAnchors, connect_equalities, loop_gaps
from warp_humanoid.robot.motors import envelope_ratio, envelopes_for
from warp_humanoid.robot.servos import PDParameters, limit_ratio, substep_torque_extremes, unclamped_pd_torque

DEBOUNCE_S = 0.020
"""Contact gaps shorter than this [s] are merged (20 ms, 20 substeps of 1 ms)."""
SHORT_LIFTOFF_S = 0.100
"""A touchdown after a lift-off shorter than this [s] lies inside a stance: the swing of the
2 Hz Fig. 8 clock lasts about T/2 = 250 ms."""
FEET = ("left", "right")


# ----------------------------------------------------------------------------- the recording

@dataclass
class PhysicsRateRecord:
    """Per control step k of world w, over its S substeps of ``physics_dt``: ``peak_ratio``
    (K, W, M) largest |unclamped PD torque| / limit, ``clamped`` (K, W, M) forcerange clamp active
    at some substep, ``contact`` (K, W, S, 2) sole contact (left, right) at each substep,
    ``loop_residual`` (K, W) largest loop-closure gap [m]; optional ``envelope_ratio`` (K, W, M)
    largest |unclamped PD torque| / torque-speed envelope (``robot.motors``). Converted and
    shape-checked on construction (ValueError)."""

    physics_dt: float
    peak_ratio: np.ndarray
    clamped: np.ndarray
    contact: np.ndarray
    loop_residual: np.ndarray
    envelope_ratio: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        self.physics_dt = float(self.physics_dt)
        self.peak_ratio = np.asarray(self.peak_ratio, dtype=np.float64)
        self.clamped = np.asarray(self.clamped, dtype=bool)
        self.contact = np.asarray(self.contact, dtype=bool)
        self.loop_residual = np.asarray(self.loop_residual, dtype=np.float64)
        if self.envelope_ratio is not None:
            self.envelope_ratio = np.asarray(self.envelope_ratio, dtype=np.float64)
        if not (math.isfinite(self.physics_dt) and self.physics_dt > 0):
            raise ValueError(f"physics_dt must be a finite step > 0 [s], got {self.physics_dt!r}")
        if self.peak_ratio.ndim != 3:
            raise ValueError(f"peak_ratio must have shape (K, W, M), got {self.peak_ratio.shape}")
        k, w, _ = self.peak_ratio.shape
        if self.contact.ndim != 4 or self.contact.shape[:2] != (k, w) or self.contact.shape[3] != 2:
            raise ValueError(f"contact must have shape ({k}, {w}, S, 2), got {self.contact.shape}")
        for name, shape in (("clamped", self.peak_ratio.shape), ("loop_residual", (k, w)),
                            ("envelope_ratio", self.peak_ratio.shape)):
            if getattr(self, name) is not None and getattr(self, name).shape != shape:
                raise ValueError(f"PhysicsRateRecord.{name} has shape {getattr(self, name).shape}, expected {shape}")

    @property
    def substeps(self) -> int:
        return int(self.contact.shape[2])


class MujocoSubstepRecorder:
    """The C MuJoCo twin of ``envs.substep_recorder.SubstepRecorder`` for one instance: call
    :meth:`record` after every ``mj_step`` of a control step, then :meth:`finish`. The actuators
    are named by motor (``l_hip_yaw``, ...), which selects their assumed torque-speed envelope;
    ``last_envelope_ratio`` (M,) is the finished step's largest ratio to it."""

    def __init__(self, mjm: mujoco.MjModel, act_ids: Sequence[int], substeps: int) -> None:
        self.mjm, self.act_ids, self.substeps = mjm, np.asarray(act_ids, dtype=np.int64), int(substeps)
        self.pd = PDParameters.from_model(mjm, self.act_ids)
        self.envelopes = envelopes_for([mjm.actuator(int(i)).name for i in self.act_ids])
        self.anchors = LoopAnchors.from_model(mjm, connect_equalities(mjm))
        S, M, B = self.substeps, self.act_ids.size, self.anchors.bodies.size
        self._ctrl, self._length, self._speed = np.zeros((S, M)), np.zeros((S, M)), np.zeros((S, M))
        self._xpos, self._xmat = np.zeros((S, B, 3)), np.zeros((S, B, 9))
        self.last_envelope_ratio = np.zeros(M)
        self._contact = np.zeros((S, 2), dtype=bool)

    def record(self, d: mujoco.MjData, substep: int, foot_contact: np.ndarray) -> None:
        """Substep ``substep`` that ``mj_step`` just computed (its actuator lengths/velocities and
        body frames are those of the step's forward pass); ``foot_contact``: (2,) bool. Only copies:
        :meth:`finish` evaluates the PD law and the loop gaps of all substeps at once."""
        a, b = self.act_ids, self.anchors.bodies
        d.ctrl.take(a, out=self._ctrl[substep])
        d.actuator_length.take(a, out=self._length[substep])
        d.actuator_velocity.take(a, out=self._speed[substep])
        d.xpos.take(b, axis=0, out=self._xpos[substep])
        d.xmat.take(b, axis=0, out=self._xmat[substep])
        self._contact[substep] = foot_contact

    def finish(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """(peak ratio (M,), clamped (M,), contact (S, 2), loop residual [m]) of the control step
        whose ``substeps`` substeps were recorded."""
        torque = unclamped_pd_torque(self.pd, self._ctrl, self._length, self._speed)
        peak, clamped = substep_torque_extremes(self.pd, torque)
        self.last_envelope_ratio = envelope_ratio(self.envelopes, torque, self._speed).max(axis=0)
        residual = float(loop_gaps(self.anchors, self._xpos, self._xmat).max()) if self.anchors.bodies.size else 0.0
        return peak, clamped, self._contact.copy(), residual


# ----------------------------------------------------------------------------- contact events

def true_runs(x: np.ndarray) -> np.ndarray:
    """(R, 2) [start, stop) sample indices of the maximal True runs of a 1-D bool signal."""
    e = np.diff(np.concatenate([[0], x.astype(np.int8), [0]]))
    return np.stack([np.flatnonzero(e == 1), np.flatnonzero(e == -1)], axis=1)


def merge_short_gaps(contact: np.ndarray, min_gap: int) -> np.ndarray:
    """1-D contact signal with every no-contact gap of fewer than ``min_gap`` samples between two
    contacts filled (gaps at the ends of the signal are kept)."""
    out = contact.copy()
    runs = true_runs(~contact)
    for a, b in runs:
        if a > 0 and b < contact.size and b - a < min_gap:
            out[a:b] = True
    return out


@dataclass
class FootEvents:
    """Touchdowns of one foot in one contiguous window: sample indices of the rising edges
    (a contact at the window start is none) and the length [samples] of the lift-off before each."""

    touchdowns: np.ndarray
    gaps: np.ndarray


def foot_events(contact: np.ndarray) -> FootEvents:
    """Rising edges of a 1-D contact signal and the no-contact gap before each (-1 for the
    first contact of the window: its lift-off lies outside)."""
    runs = true_runs(contact)
    gaps = np.concatenate([[-1], runs[1:, 0] - runs[:-1, 1]]) if len(runs) else np.zeros(0, np.int64)
    keep = runs[:, 0] > 0                    # a run starting the window has no touchdown
    return FootEvents(runs[keep, 0], gaps[keep].astype(np.int64))


def contact_metrics(contact: np.ndarray, valid: np.ndarray, dt: float) -> dict:
    """Touchdowns and aerial phase from per-substep contact (T, W, 2) over the valid substeps
    (T, W), substep ``dt`` [s]; see the module docstring."""
    debounce = int(round(DEBOUNCE_S / dt))
    short = SHORT_LIFTOFF_S / dt
    raw_iv, iv, n_td, n_stance = ([[], []] for _ in range(4))
    flights, aerial_samples, valid_samples = [], 0, 0
    for w in range(contact.shape[1]):
        for a, b in true_runs(valid[:, w]):
            merged = [merge_short_gaps(contact[a:b, w, f], debounce) for f in (0, 1)]
            for f in (0, 1):
                ev = foot_events(merged[f])
                iv[f].extend(np.diff(ev.touchdowns) * dt)
                n_td[f].append(ev.touchdowns.size)
                n_stance[f].append(int(np.sum((ev.gaps >= 0) & (ev.gaps < short))))
                raw_iv[f].extend(np.diff(foot_events(contact[a:b, w, f]).touchdowns) * dt)
            air = ~(merged[0] | merged[1])
            aerial_samples += int(air.sum())
            valid_samples += b - a
            runs = true_runs(air)
            flights.extend(((r1 - r0) * dt for r0, r1 in runs if r0 > 0 and r1 < b - a))
    seconds = valid_samples * dt
    freq = lambda x: 1.0 / float(np.mean(x)) if len(x) else None
    return {
        "debounce_s": DEBOUNCE_S, "short_liftoff_s": SHORT_LIFTOFF_S,
        "touchdown_frequency_hz": dict(zip(FEET, [freq(iv[f]) for f in (0, 1)])),
        "touchdown_frequency_unmerged_hz": dict(zip(FEET, [freq(raw_iv[f]) for f in (0, 1)])),
        "num_touchdowns": dict(zip(FEET, [int(sum(n_td[f])) for f in (0, 1)])),
        "stance_touchdowns": dict(zip(FEET, [int(sum(n_stance[f])) for f in (0, 1)])),
        "stance_touchdown_rate_hz": dict(zip(FEET, [sum(n_stance[f]) / seconds if seconds else None
                                                   for f in (0, 1)])),
        "aerial_fraction": aerial_samples / valid_samples if valid_samples else None,
        "num_flights": len(flights),
        "mean_flight_s": float(np.mean(flights)) if flights else None,
    }


# ----------------------------------------------------------------------------- torque and loops

def torque_limit_metrics(rec: PhysicsRateRecord, valid: np.ndarray, motor_names: Sequence[str]) -> dict:
    """Limit hits over the control steps ``valid`` (K, W): fraction of them with any motor
    clamped, and per motor the peak ratio and clamped fraction; ``envelope_hits`` likewise against
    the torque-speed envelope (:func:`envelope_hits`)."""
    ratio, clamped = rec.peak_ratio[valid], rec.clamped[valid]       # (N, M)
    n = ratio.shape[0]
    motors = {name: {"peak_ratio": float(ratio[:, i].max()) if n else None,
                     "clamped_fraction": float(clamped[:, i].mean()) if n else None}
              for i, name in enumerate(motor_names)}
    return {"limit_step_fraction": float(clamped.any(axis=1).mean()) if n else None,
            "max_peak_ratio": float(ratio.max()) if n else None, "motors": motors,
            "envelope_hits": envelope_hits(rec, valid, motor_names)}


def envelope_hits(rec: PhysicsRateRecord, valid: np.ndarray, motor_names: Sequence[str]) -> Optional[dict]:
    """Hits of the torque-speed envelope over the control steps ``valid`` (K, W): the fraction of
    them with any motor beyond it (ratio > 1 at some substep), the largest ratio, and per motor the
    fraction of steps beyond it; None where the record has no envelope ratios."""
    if rec.envelope_ratio is None:
        return None
    ratio = rec.envelope_ratio[valid]                                 # (N, M)
    n = ratio.shape[0]
    hit = ratio > 1.0
    return {"step_fraction": float(hit.any(axis=1).mean()) if n else None,
            "max_ratio": float(ratio.max()) if n else None,
            "motors": {name: float(hit[:, i].mean()) if n else None for i, name in enumerate(motor_names)}}


def physics_rate_metrics(rec: PhysicsRateRecord, live: np.ndarray, steady: np.ndarray,
                         motor_names: Sequence[str]) -> dict[str, Any]:
    """All physics-rate metrics of a rollout: ``live`` (K, W) and ``steady`` (K,) are the control
    step selections of ``metrics.gait_metrics``; see the module docstring for the keys."""
    if live.shape != rec.loop_residual.shape or steady.shape != live.shape[:1]:
        raise ValueError(f"live {live.shape} / steady {steady.shape} do not match the record's "
                         f"(K, W) = {rec.loop_residual.shape}")
    if len(motor_names) != rec.peak_ratio.shape[2]:
        raise ValueError(f"{len(motor_names)} motor names for {rec.peak_ratio.shape[2]} recorded motors")
    valid = live & steady[:, None]
    k, w, s, _ = rec.contact.shape
    contact = rec.contact.transpose(0, 2, 1, 3).reshape(k * s, w, 2)   # time-major substeps
    valid_sub = np.repeat(valid, s, axis=0)
    res = rec.loop_residual
    whole = torque_limit_metrics(rec, live, motor_names)
    return {
        "physics_dt": rec.physics_dt, "substeps_per_control_step": s,
        "torque": torque_limit_metrics(rec, valid, motor_names),
        "contact": contact_metrics(contact, valid_sub, rec.physics_dt),
        "loop_residual_m": float(res[valid].max()) if valid.any() else None,
        "whole_rollout": {"limit_step_fraction": whole["limit_step_fraction"],
                          "max_peak_ratio": whole["max_peak_ratio"],
                          "loop_residual_m": float(res[live].max()) if live.any() else None},
    }


__all__ = ["DEBOUNCE_S", "SHORT_LIFTOFF_S", "PDParameters", "unclamped_pd_torque", "limit_ratio",
           "substep_torque_extremes", "loop_gaps", "connect_equalities", "PhysicsRateRecord",
           "MujocoSubstepRecorder", "true_runs", "merge_short_gaps", "FootEvents", "foot_events", "contact_metrics",
           "torque_limit_metrics", "envelope_hits", "physics_rate_metrics"]
