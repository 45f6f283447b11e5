"""Gait metrics of recorded rollouts: what Sect. 5 of the paper measures, in NumPy.

An evaluation script runs a policy deterministically in W worlds for K control steps
(T_s = ``RewardConfig.control_dt``) and stores per-step arrays in a :class:`Rollout`;
:func:`gait_metrics` turns it into a JSON-serialisable dict, :func:`targets_sym6` and
:func:`segment_targets` check it against the paper's claims.

Frames and signs (Sect. 2.1, ``robot_spec``): world x forward, y left, z up. Hip yaw is about +z
and hip/shoulder pitch about +y for BOTH legs/arms, so a *negative* hip or shoulder pitch swings
the limb *forward*, a positive left hip yaw turns the left toe outwards and a negative right hip
yaw turns the right toe outwards.

What the paper claims and where this module measures it:

* 2 Hz foot cycle following Fig. 8 (Sects. 3.4.2, 5.2): ``gait.frequency_hz``,
  ``gait.clock_agreement``;
* stride length 0.833 m at 6 km/h, 1.389 m at 10 km/h, aerial phase at 10 km/h (Sect. 5.3):
  ``gait.stride_length``, ``gait.aerial_fraction``;
* left/right gait symmetry, equal moving-window means and standard deviations and a T/2 phase
  shift (Sect. 3.4.3, Algorithm 1, Fig. 14): ``symmetry``;
* pelvis roll/pitch/yaw below 2 degrees, toe-out of 2-3 degrees (Sect. 5.2): ``pelvis``;
* torques within limits (Fig. 17), no leg-leg collision (Sect. 5.2): ``torque``,
  ``overlap_events``; sampled at the control rate, where MuJoCo's forcerange clamp hides
  saturation: ``physics_rate`` (``analysis/physics_rate.py``, rollouts that record every
  substep) counts the control steps with the unclamped PD torque of Eq. (8) beyond its limit,
  and the touchdowns and aerial phase at 1 ms;
* shoulder tracking of Eq. (12), contralateral arm swing and smaller pelvis yaw with whole-body
  coordination (Sect. 5.4, Figs. 18-19): ``wbc``, ``pelvis.pelvis_yaw_amplitude_deg``;
* velocity tracking of constant and piecewise commands (Figs. 13a, 15, 21): ``velocity``.

Sample selection: a world counts from step 0 until the step on which it terminated (``alive``
False, or a non-finite recorded value), exclusive; later samples are excluded even if ``alive``
turns True again (a reset world). "Steady" samples are those with ``t >= steady_after`` and, in
every command segment after the first, at least ``settle_s`` (1 s) after the segment start.
Torque peaks and overlap events use every live sample, not only steady ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Optional

import numpy as np

from warp_humanoid.analysis.physics_rate import PhysicsRateRecord, physics_rate_metrics
from warp_humanoid.robot.names import LEG_MOTORS, MIRROR_SIGN, SHOULDER_MOTORS, SIDES
from warp_humanoid.envs.rewards import RewardConfig, foot_cycle_weights, shoulder_reference

SPEED_6KMH = 6.0 / 3.6
"""6 km/h in m/s, the command of the sym6 scenario (Sect. 5.2)."""

FEET = ("left", "right")
NUM_LEG = len(LEG_MOTORS)
L_HIP_PITCH = LEG_MOTORS.index("hip_pitch")
R_HIP_PITCH = NUM_LEG + L_HIP_PITCH
L_HIP_YAW = LEG_MOTORS.index("hip_yaw")
R_HIP_YAW = NUM_LEG + L_HIP_YAW
L_SHOULDER, R_SHOULDER = 2 * NUM_LEG, 2 * NUM_LEG + 1

CMD_TOL = 1e-6
"""Two commands closer than this [m/s] are the same command."""
WEIGHT_TOL = 1e-3
"""Fig. 8 weights within this of 0.5 count as "both 0.5" (the helper works in float32)."""
DEBOUNCE_STEPS = 2
"""A contact change must hold this many control steps to count (touchdown debouncing)."""
AERIAL_THRESHOLD = 0.02
"""``aerial_phase`` is True when more than this fraction of steady samples has no foot down."""


# ----------------------------------------------------------------------------- the recording

@dataclass
class Rollout:
    """Per-step recording of W worlds over K control steps (SI units, world frame).

    Motor columns follow ``names.motor_names``: 0-5 left leg (hip_yaw, hip_roll, hip_pitch,
    knee_motor, ankle_upper_motor, ankle_lower_motor), 6-11 right leg, 12/13 left/right shoulder
    pitch (``wbc`` only). Foot axes are (left, right). Arrays are converted to float64 / bool and
    shape-checked on construction (``ValueError`` on mismatch). ``physics``: the physics-rate
    record of the same steps (``analysis/physics_rate.py``), None when the rollout did not record it.
    """

    t: np.ndarray             # (K,) episode time [s], uniform steps of T_s
    vx: np.ndarray            # (K, W) pelvis forward velocity, world x [m/s]
    vx_cmd: np.ndarray        # (K, W) forward velocity command [m/s]
    pelvis_euler: np.ndarray  # (K, W, 3) Cardan X1Y2Z3 roll, pitch, yaw [rad]
    motor_q: np.ndarray       # (K, W, M) motor angles [rad]
    motor_tau: np.ndarray     # (K, W, M) motor torques [N m]
    torque_limit: np.ndarray  # (M,) torque limits [N m], > 0
    foot_fn: np.ndarray       # (K, W, 2) normal contact force per foot [N]
    foot_pos: np.ndarray      # (K, W, 2, 3) foot world position [m]
    contact: np.ndarray       # (K, W, 2) bool foot-ground contact
    overlap: np.ndarray       # (K, W) bool leg-leg bounding-box overlap
    alive: np.ndarray         # (K, W) bool, False from the step a world terminated on
    robot_weight: float       # G = m g [N]
    wbc: bool                 # whole-body-coordination variant (shoulder motors present)
    physics: Optional[PhysicsRateRecord] = None

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "physics":
                continue
            if f.name in ("contact", "overlap", "alive"):
                setattr(self, f.name, np.asarray(v, dtype=bool))
            elif f.name == "robot_weight":
                self.robot_weight = float(v)
            elif f.name == "wbc":
                self.wbc = bool(v)
            else:
                setattr(self, f.name, np.asarray(v, dtype=np.float64))
        self.validate()

    @property
    def num_steps(self) -> int:
        return int(self.t.shape[0])

    @property
    def num_worlds(self) -> int:
        return int(self.vx.shape[1])

    @property
    def num_motors(self) -> int:
        return int(self.motor_q.shape[2])

    def validate(self) -> None:
        """Raise ``ValueError`` if the arrays do not have the documented shapes."""
        if self.t.ndim != 1 or self.t.shape[0] < 2:
            raise ValueError(f"t must have shape (K,) with K >= 2, got {self.t.shape}")
        if self.vx.ndim != 2:
            raise ValueError(f"vx must have shape (K, W), got {self.vx.shape}")
        k, w = self.vx.shape
        m = self.motor_q.shape[-1] if self.motor_q.ndim == 3 else -1
        expected = {
            "vx": (len(self.t), w), "vx_cmd": (k, w), "pelvis_euler": (k, w, 3), "motor_q": (k, w, m),
            "motor_tau": (k, w, m), "torque_limit": (m,), "foot_fn": (k, w, 2), "foot_pos": (k, w, 2, 3),
            "contact": (k, w, 2), "overlap": (k, w), "alive": (k, w),
        }
        for name, shape in expected.items():
            got = getattr(self, name).shape
            if got != shape:
                raise ValueError(f"Rollout.{name} has shape {got}, expected {shape} "
                                 f"(K={len(self.t)} steps, W={w} worlds, M={m} motors)")
        if w < 1:
            raise ValueError("Rollout has no worlds")
        need = 2 * NUM_LEG + (2 if self.wbc else 0)
        if m < need:
            raise ValueError(f"Rollout has {m} motors, needs >= {need} (wbc={self.wbc})")
        if not np.all(np.diff(self.t) > 0):
            raise ValueError("Rollout.t must be strictly increasing")
        if not (math.isfinite(self.robot_weight) and self.robot_weight > 0):
            raise ValueError(f"robot_weight must be a finite G > 0 [N], got {self.robot_weight!r}")
        if not np.all(np.isfinite(self.torque_limit) & (self.torque_limit > 0)):
            raise ValueError("torque_limit must be finite and > 0")
        if self.physics is not None and self.physics.peak_ratio.shape != (k, w, m):
            raise ValueError(f"Rollout.physics records {self.physics.peak_ratio.shape[:2]} steps x worlds of "
                             f"{self.physics.peak_ratio.shape[2]} motors, expected ({k}, {w}) of {m}")


# ----------------------------------------------------------------------------- sample selection

@dataclass
class Segment:
    """A maximal run of constant command, samples [k0, k1), times [start, end)."""

    k0: int
    k1: int
    cmd: float
    prev_cmd: float  # command of the previous segment; 0 for the first
    start: float
    end: float


def sample_period(t: np.ndarray, cfg: RewardConfig) -> float:
    """T_s of the recording [s]; must be uniform and equal to ``cfg.control_dt`` (the symmetry
    window n = round(T / T_s) and the Fig. 8 clock assume it)."""
    d = np.diff(t)
    if np.max(np.abs(d - cfg.control_dt)) > 1e-3 * cfg.control_dt:
        raise ValueError(f"Rollout.t steps range over [{d.min():.6g}, {d.max():.6g}] s; expected uniform "
                         f"steps of RewardConfig.control_dt = {cfg.control_dt} s")
    return float(cfg.control_dt)


def live_mask(r: Rollout) -> np.ndarray:
    """(K, W) samples of worlds not yet terminated: ``alive`` and every recorded value finite,
    as a prefix in time (once out, a world stays out)."""
    finite = (np.isfinite(r.vx) & np.isfinite(r.vx_cmd)
              & np.isfinite(r.pelvis_euler).all(-1) & np.isfinite(r.motor_q).all(-1)
              & np.isfinite(r.motor_tau).all(-1) & np.isfinite(r.foot_fn).all(-1)
              & np.isfinite(r.foot_pos).all((-1, -2)))
    return np.logical_and.accumulate(r.alive & finite, axis=0)


def common_command(vx_cmd: np.ndarray, live: np.ndarray) -> np.ndarray:
    """(K,) command shared by the live worlds at each step; ``ValueError`` if they differ. A step
    with no world alive keeps the previous step's command (a fallen world's record is frozen at its
    fall, so it would open a segment the schedule never had)."""
    first = np.argmax(live, axis=1)  # first live world per step (0 if none)
    cmd = vx_cmd[np.arange(vx_cmd.shape[0]), first].copy()
    for k in np.flatnonzero(~live.any(axis=1)):
        if k > 0:
            cmd[k] = cmd[k - 1]
    bad = live & (np.abs(vx_cmd - cmd[:, None]) > CMD_TOL)
    if bad.any():
        k = int(np.argmax(bad.any(axis=1)))
        raise ValueError(f"vx_cmd differs across worlds at step {k}; per-segment velocity metrics "
                         "need one command schedule for all worlds")
    return cmd


def command_segments(t: np.ndarray, cmd: np.ndarray, dt: float) -> list[Segment]:
    """Maximal runs of constant command; the last segment ends at t[-1] + T_s."""
    change = np.flatnonzero(np.abs(np.diff(cmd)) > CMD_TOL) + 1
    bounds = [0, *change.tolist(), len(t)]
    segs = []
    for i, (k0, k1) in enumerate(zip(bounds[:-1], bounds[1:])):
        end = float(t[k1]) if k1 < len(t) else float(t[-1] + dt)
        segs.append(Segment(k0, k1, float(cmd[k0]), float(cmd[bounds[i - 1]]) if i else 0.0,
                            float(t[k0]), end))
    return segs


def steady_time_mask(t: np.ndarray, segments: list[Segment], steady_after: float,
                     settle_s: float) -> np.ndarray:
    """(K,) steady samples: t >= steady_after, and >= settle_s after the start of every segment
    but the first (the response to a command change is a transient)."""
    m = t >= steady_after - 1e-9
    for s in segments[1:]:
        m[s.k0:s.k1] &= t[s.k0:s.k1] >= s.start + settle_s - 1e-9
    return m


# ----------------------------------------------------------------------------- small statistics

def _mean(x: np.ndarray) -> Optional[float]:
    return float(np.mean(x)) if x.size else None


def _rms(x: np.ndarray) -> Optional[float]:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else None


def _max_abs(x: np.ndarray) -> Optional[float]:
    return float(np.max(np.abs(x))) if x.size else None


def _demean_per_world(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(K, W) x minus its per-world mean over ``mask``; 0 outside ``mask``."""
    n = mask.sum(axis=0)
    mu = np.where(mask, x, 0.0).sum(axis=0) / np.maximum(n, 1)
    return np.where(mask, x - mu, 0.0)


def _correlation(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> Optional[float]:
    """Pearson correlation of (K, W) signals pooled over worlds, each mean-removed per world."""
    a, b = _demean_per_world(a, mask), _demean_per_world(b, mask)
    den = math.sqrt(float(np.sum(a * a)) * float(np.sum(b * b)))
    return float(np.sum(a * b)) / den if den > 0 else None


# ----------------------------------------------------------------------------- velocity

def rise_time(t: np.ndarray, vbar: np.ndarray, seg: Segment) -> Optional[float]:
    """Time [s] from the segment start until the world-mean v_x first reaches 90 % of the step
    prev_cmd -> cmd; None if it never does within the segment or the step is zero."""
    step = seg.cmd - seg.prev_cmd
    if abs(step) <= CMD_TOL:
        return None
    target = seg.prev_cmd + 0.9 * step
    v = vbar[seg.k0:seg.k1]
    reached = np.isfinite(v) & ((v - target) * np.sign(step) >= 0.0)
    if not reached.any():
        return None
    return float(t[seg.k0 + int(np.argmax(reached))] - seg.start)


def velocity_metrics(r: Rollout, segments: list[Segment], steady: np.ndarray,
                     live: np.ndarray) -> dict:
    """Per-segment tracking (Figs. 13a, 15b, 21): error statistics over steady live samples
    pooled over worlds, and the rise time of the world-mean velocity."""
    n_live = live.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        vbar = np.where(n_live > 0, np.where(live, r.vx, 0.0).sum(axis=1) / n_live, np.nan)
    out = []
    for s in segments:
        sel = live[s.k0:s.k1] & steady[s.k0:s.k1, None]
        v = r.vx[s.k0:s.k1][sel]
        e = v - s.cmd
        out.append({"cmd": s.cmd, "start": s.start, "end": s.end, "num_samples": int(v.size),
                    "mean_error": _mean(e), "rmse": _rms(e), "mean_vx": _mean(v),
                    "rise_time": rise_time(r.t, vbar, s)})
    return {"segments": out}


# ----------------------------------------------------------------------------- gait

def touchdowns(contact: np.ndarray, live: np.ndarray, hold: int = DEBOUNCE_STEPS) -> np.ndarray:
    """(K, W, 2) touchdown events: rising edges of the debounced contact state.

    Debouncing is a hysteresis in time: the state switches to contact only after ``hold``
    consecutive contact samples and back to swing only after ``hold`` consecutive no-contact
    samples, so a touchdown is a contact run of >= hold steps after a no-contact run of >= hold
    steps; one-step blips in either direction are ignored. The event is placed on the first
    sample of the contact run. The state starts as the raw contact of step 0.
    """
    k_steps = contact.shape[0]
    c = contact & live[..., None]
    state = c[0].copy()
    on_run = c[0].astype(np.int64)
    off_run = (~c[0]).astype(np.int64)
    events = np.zeros_like(c)
    for k in range(1, k_steps):
        on_run = np.where(c[k], on_run + 1, 0)
        off_run = np.where(c[k], 0, off_run + 1)
        rise = ~state & (on_run >= hold) & live[k][..., None]
        state = np.where(rise, True, np.where(state & (off_run >= hold), False, state))
        if rise.any():
            events[k - hold + 1] |= rise
    return events


def touchdown_intervals(events: np.ndarray, pos: np.ndarray, t: np.ndarray, valid: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Durations [s] and horizontal (x, y) distances [m] between successive touchdowns of one
    foot, per world, where both touchdowns lie in the same contiguous run of ``valid`` samples.

    ``events``/``valid``: (K, W) bool, ``pos``: (K, W, 3) foot position. Returns two (N,) arrays
    pooled over worlds."""
    first = np.ones((1, valid.shape[1]), dtype=bool)
    run_id = np.cumsum(np.concatenate([first, valid[1:] != valid[:-1]]), axis=0)
    durations, distances = [np.zeros(0)], [np.zeros(0)]
    for w in range(events.shape[1]):
        ks = np.flatnonzero(events[:, w] & valid[:, w])
        if ks.size < 2:
            continue
        same = run_id[ks[1:], w] == run_id[ks[:-1], w]
        a, b = ks[:-1][same], ks[1:][same]
        durations.append(t[b] - t[a])
        distances.append(np.linalg.norm(pos[b, w, :2] - pos[a, w, :2], axis=-1))
    return np.concatenate(durations), np.concatenate(distances)


def clock_agreement(contact: np.ndarray, w_stance: np.ndarray, valid: np.ndarray) -> list[Optional[float]]:
    """Per foot, the fraction of ``valid`` samples whose contact state matches the Fig. 8 phase
    (stance when w_stance > 0.5, swing when w_swing > 0.5); samples with both weights 0.5
    (the switch instants) are excluded."""
    out = []
    for f in (0, 1):
        stance = w_stance[:, f] > 0.5 + WEIGHT_TOL
        swing = w_stance[:, f] < 0.5 - WEIGHT_TOL
        sel = valid & (stance | swing)[:, None]
        agree = contact[..., f] == stance[:, None]
        out.append(float(agree[sel].mean()) if sel.any() else None)
    return out


def gait_cycle_metrics(r: Rollout, cfg: RewardConfig, steady: np.ndarray, live: np.ndarray) -> dict:
    """Foot cycle (Fig. 8, 2 Hz), stride length, duty factor and aerial phase (Sects. 5.2-5.3).

    Frequency = 1 / mean interval between successive debounced touchdowns of a foot, stride =
    mean horizontal distance between them (pooled over worlds; paper: 0.833 m at 6 km/h, 1.389 m
    at 10 km/h, i.e. v T). Clock agreement, duty factor and aerial fraction use the raw
    ``contact`` state. All over steady live samples."""
    valid = live & steady[:, None]
    events = touchdowns(r.contact, live)
    w_stance, _ = foot_cycle_weights(r.t, cfg)  # the default Warp device: a GPU build may lack the CPU compiler
    freq, stride, n_td = [], [], []
    for f in (0, 1):
        dur, dist = touchdown_intervals(events[..., f], r.foot_pos[:, :, f], r.t, valid)
        freq.append(1.0 / float(np.mean(dur)) if dur.size else None)
        stride.append(_mean(dist))
        n_td.append(int((events[..., f] & valid).sum()))
    c = r.contact[valid]  # (N, 2)
    fn = r.foot_fn[valid] / r.robot_weight
    aerial = _mean((~c.any(axis=1)).astype(float))
    return {
        "frequency_hz": dict(zip(FEET, freq)),
        "num_touchdowns": dict(zip(FEET, n_td)),
        "clock_agreement": dict(zip(FEET, clock_agreement(r.contact, w_stance.astype(np.float64), valid))),
        "stride_length": dict(zip(FEET, stride)),
        "duty_factor": dict(zip(FEET, [_mean(c[:, f].astype(float)) for f in (0, 1)])),
        "fn_max_over_weight": dict(zip(FEET, [_max_abs(fn[:, f]) for f in (0, 1)])),
        "aerial_fraction": aerial,
        "aerial_phase": None if aerial is None else bool(aerial > AERIAL_THRESHOLD),
    }


# ----------------------------------------------------------------------------- symmetry

def moving_window_stats(q: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Algorithm 1 over the recording: mean and (population) standard deviation of the last n
    samples, for every step k >= n-1 and column; (K, ...) arrays, entries k < n-1 are meaningless.

    Computed from cumulative sums of the per-column-centred signal (float64)."""
    x = q - q.mean(axis=0, keepdims=True)
    zeros = np.zeros((1,) + x.shape[1:])
    s1 = np.concatenate([zeros, np.cumsum(x, axis=0)])
    s2 = np.concatenate([zeros, np.cumsum(x * x, axis=0)])
    mu = np.zeros_like(x)
    var = np.zeros_like(x)
    mu[n - 1:] = (s1[n:] - s1[:-n]) / n
    var[n - 1:] = (s2[n:] - s2[:-n]) / n - mu[n - 1:] ** 2
    return mu + q.mean(axis=0, keepdims=True), np.sqrt(np.maximum(var, 0.0))


def hip_pitch_phase_lag(ql: np.ndarray, qr: np.ndarray, valid: np.ndarray, n: int
                        ) -> Optional[int]:
    """Lag m in [0, n) control steps maximising the mean of l(k) r(k+m) over valid sample
    pairs (both signals mean-removed per world): the right hip pitch lags the left by m steps.
    A symmetric gait gives m = n/2 (T/2)."""
    a, b = _demean_per_world(ql, valid), _demean_per_world(qr, valid)
    k = ql.shape[0]
    corr = np.full(n, -np.inf)
    for m in range(min(n, k)):
        both = valid[:k - m] & valid[m:]
        if both.any():
            corr[m] = float(np.sum(np.where(both, a[:k - m] * b[m:], 0.0))) / both.sum()
    return int(np.argmax(corr)) if np.isfinite(corr).any() else None


def symmetry_metrics(r: Rollout, cfg: RewardConfig, steady: np.ndarray, live: np.ndarray) -> dict:
    """Gait symmetry as the Table 2 penalty sees it (Sect. 3.4.3, Algorithm 1): for each joint
    pair the steady mean over time and worlds of |dmu| = |mu_L - s mu_R| and |dsigma| =
    |sigma_L - sigma_R| over a moving window of n = round(T/T_s) steps (s = -1 for hip yaw and
    hip roll), plus the left-right hip pitch phase lag (paper: T/2)."""
    n = cfg.window_size
    valid = live & steady[:, None]
    valid[:n - 1] = False
    out: dict[str, Any] = {"window_steps": n}
    for i, name in enumerate(LEG_MOTORS):  # pair by pair: keeps the temporaries at (K, W, 2)
        q = np.where(live[..., None], r.motor_q[..., [i, NUM_LEG + i]], 0.0)
        mu, sigma = moving_window_stats(q, n)
        s = MIRROR_SIGN[name]
        dmu = mu[..., 0] - s * mu[..., 1]
        dsig = sigma[..., 0] - sigma[..., 1]
        out[name] = {"mean_abs_dmu": _mean(np.abs(dmu[valid])),
                     "mean_abs_dsigma": _mean(np.abs(dsig[valid]))}
    lag = hip_pitch_phase_lag(r.motor_q[..., L_HIP_PITCH], r.motor_q[..., R_HIP_PITCH],
                              live & steady[:, None], n)
    lag_s = None if lag is None else lag * cfg.control_dt
    out["hip_pitch_phase_lag"] = {"s": lag_s,
                                  "fraction_of_period": None if lag_s is None else lag_s / cfg.period}
    return out


# ----------------------------------------------------------------------------- pelvis

def yaw_amplitudes(yaw: np.ndarray, valid: np.ndarray, n: int) -> tuple[Optional[float], Optional[float]]:
    """(whole, per-cycle) pelvis yaw amplitude [rad]: half peak-to-peak over all valid samples of a
    world, and the mean half peak-to-peak over every n-step (one gait period) window of valid
    samples (insensitive to slow heading drift); both averaged over worlds."""
    has = valid.any(axis=0)
    if not has.any():
        return None, None
    hi = np.where(valid, yaw, -np.inf).max(axis=0)
    lo = np.where(valid, yaw, np.inf).min(axis=0)
    whole = float(np.mean(0.5 * (hi - lo)[has]))
    if yaw.shape[0] < n:
        return whole, None
    win = np.lib.stride_tricks.sliding_window_view
    full = win(valid, n, axis=0).all(axis=-1)  # (K-n+1, W)
    if not full.any():
        return whole, None
    yw = win(yaw, n, axis=0)
    amp = 0.5 * (yw.max(axis=-1) - yw.min(axis=-1))
    per_world = [amp[full[:, w], w].mean() for w in range(yaw.shape[1]) if full[:, w].any()]
    return whole, float(np.mean(per_world))


def pelvis_metrics(r: Rollout, cfg: RewardConfig, steady: np.ndarray, live: np.ndarray) -> dict:
    """Pelvis orientation (paper: roll, pitch, yaw all < 2 deg in stable walking, Sect. 5.2),
    Fig. 19 yaw amplitude, and the hip-yaw toe-out angle (paper: about 2-3 deg)."""
    valid = live & steady[:, None]
    e = np.degrees(r.pelvis_euler[valid])  # (N, 3)
    out: dict[str, Any] = {}
    for i, name in enumerate(("roll", "pitch", "yaw")):
        out[f"{name}_rms_deg"] = _rms(e[:, i])
        out[f"{name}_max_abs_deg"] = _max_abs(e[:, i])
    yaw = np.where(live, r.pelvis_euler[..., 2], 0.0)
    whole, cycle = yaw_amplitudes(yaw, valid, cfg.window_size)
    out["pelvis_yaw_amplitude_deg"] = None if whole is None else math.degrees(whole)
    out["pelvis_yaw_cycle_amplitude_deg"] = None if cycle is None else math.degrees(cycle)
    toe_out = 0.5 * (r.motor_q[..., L_HIP_YAW] - r.motor_q[..., R_HIP_YAW])
    out["hip_yaw_toe_out_deg"] = None if not valid.any() else math.degrees(float(toe_out[valid].mean()))
    return out


# ----------------------------------------------------------------------------- torque, overlap

def motor_labels(m: int) -> list[str]:
    """Motor names in column order (``names.motor_names`` order for the 12 legs + 2 shoulders)."""
    names = [f"{s}_{j}" for s in SIDES for j in LEG_MOTORS] + [f"{s}_{j}" for s in SIDES for j in SHOULDER_MOTORS]
    return names[:m] + [f"motor_{i}" for i in range(len(names), m)]


def torque_metrics(r: Rollout, live: np.ndarray) -> dict:
    """Per-motor peak |tau| over all live samples vs its limit (paper: within limits, Fig. 17)."""
    tau = np.abs(r.motor_tau[live])  # (N, M)
    out: dict[str, Any] = {"motors": {}}
    ok_all = True
    for i, name in enumerate(motor_labels(r.num_motors)):
        peak = float(tau[:, i].max()) if tau.size else None
        lim = float(r.torque_limit[i])
        ok = None if peak is None else bool(peak <= lim * (1.0 + 1e-6))
        ok_all = ok_all and bool(ok)
        out["motors"][name] = {"peak": peak, "limit": lim, "within_limits": ok}
    out["within_limits"] = ok_all
    return out


def overlap_events(overlap: np.ndarray, live: np.ndarray) -> tuple[int, Optional[float]]:
    """Rising edges of the leg-leg overlap flag over live samples, summed over worlds (an overlap
    on the first sample counts as one), and the fraction of live samples overlapping."""
    ov = overlap & live
    prev = np.concatenate([np.zeros_like(ov[:1]), ov[:-1]])
    n_live = int(live.sum())
    return int((ov & ~prev).sum()), (float(ov.sum()) / n_live if n_live else None)


# ----------------------------------------------------------------------------- whole-body coordination

def wbc_metrics(r: Rollout, cfg: RewardConfig, cmd: np.ndarray, steady: np.ndarray, live: np.ndarray,
                yaw_amplitude_deg: Optional[float]) -> dict:
    """Shoulder tracking of Eq. (12) and arm-leg coordination (Sect. 5.4, Fig. 18).

    ``arm_leg_antiphase`` is the correlation of left shoulder pitch with right hip pitch. Both
    pitch about +y (negative = limb forward), so the paper's contralateral gait (left hand
    foremost when the right foot is foremost) gives a value near +1; -1 would be ipsilateral
    (pacing) arm swing. ``arm_leg_antiphase_right_arm`` is the mirror pair (right shoulder,
    left hip pitch)."""
    valid = live & steady[:, None]
    ref = shoulder_reference(r.t, cmd, cfg).astype(np.float64)  # (K, 2)
    out: dict[str, Any] = {}
    rmse = {}
    for side, col, j in (("left", L_SHOULDER, 0), ("right", R_SHOULDER, 1)):
        err = r.motor_q[..., col] - ref[:, j:j + 1]
        rmse[side] = _rms(err[valid])
    out["shoulder_rmse_rad"] = rmse
    q = np.where(live[..., None], r.motor_q, 0.0)
    out["arm_leg_antiphase"] = _correlation(q[..., L_SHOULDER], q[..., R_HIP_PITCH], valid)
    out["arm_leg_antiphase_right_arm"] = _correlation(q[..., R_SHOULDER], q[..., L_HIP_PITCH], valid)
    out["pelvis_yaw_amplitude_deg"] = yaw_amplitude_deg
    return out


# ----------------------------------------------------------------------------- entry points

def json_clean(x: Any) -> Any:
    """Recursively turn NumPy scalars/arrays into Python floats/ints/bools/lists; NaN/inf -> None."""
    if isinstance(x, dict):
        return {str(k): json_clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_clean(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    return x


def gait_metrics(rollout: Rollout, reward_cfg: RewardConfig, steady_after: float = 3.0,
                 settle_s: float = 1.0) -> dict:
    """All metrics of a rollout as a JSON-serialisable dict (see the module docstring for the
    sample selection; ``None`` marks an undefined metric).

    Keys: ``velocity.segments[i]`` {cmd, start, end, num_samples, mean_error, rmse, mean_vx,
    rise_time}; ``gait`` {frequency_hz, num_touchdowns, clock_agreement, stride_length,
    duty_factor, fn_max_over_weight (per foot left/right), aerial_fraction, aerial_phase};
    ``symmetry`` {<pair>: {mean_abs_dmu, mean_abs_dsigma}, hip_pitch_phase_lag: {s,
    fraction_of_period}, window_steps}; ``pelvis`` {roll/pitch/yaw _rms_deg, _max_abs_deg,
    pelvis_yaw_amplitude_deg, pelvis_yaw_cycle_amplitude_deg, hip_yaw_toe_out_deg};
    ``torque`` {motors: {name: {peak, limit, within_limits}}, within_limits};
    ``overlap_events``, ``overlap_fraction``; ``wbc`` (wbc rollouts only) {shoulder_rmse_rad
    {left, right}, arm_leg_antiphase, arm_leg_antiphase_right_arm, pelvis_yaw_amplitude_deg};
    ``survival``, ``num_worlds``, ``duration_s``, ``steady_after_s``, ``terminated_worlds``,
    ``mean_time_alive_s`` (time before the termination, or the whole duration, averaged over worlds);
    ``physics_rate`` (rollouts with a physics-rate record only): ``physics_rate.physics_rate_metrics``.
    """
    r = rollout
    r.validate()
    dt = sample_period(r.t, reward_cfg)
    live = live_mask(r)
    cmd = common_command(r.vx_cmd, live)
    segments = command_segments(r.t, cmd, dt)
    steady = steady_time_mask(r.t, segments, steady_after, settle_s)

    pelvis = pelvis_metrics(r, reward_cfg, steady, live)
    events, fraction = overlap_events(r.overlap, live)
    out: dict[str, Any] = {
        "num_worlds": r.num_worlds,
        "duration_s": float(r.t[-1] - r.t[0] + dt),
        "steady_after_s": float(steady_after),
        "velocity": velocity_metrics(r, segments, steady, live),
        "gait": gait_cycle_metrics(r, reward_cfg, steady, live),
        "symmetry": symmetry_metrics(r, reward_cfg, steady, live),
        "pelvis": pelvis,
        "torque": torque_metrics(r, live),
        "overlap_events": events,
        "overlap_fraction": fraction,
        "survival": float(live[-1].mean()),
        "terminated_worlds": int((~live[-1]).sum()),
        "mean_time_alive_s": float(live.sum(axis=0).mean() * dt),
    }
    if r.wbc:
        out["wbc"] = wbc_metrics(r, reward_cfg, cmd, steady, live, pelvis["pelvis_yaw_amplitude_deg"])
    if r.physics is not None:
        out["physics_rate"] = physics_rate_metrics(r.physics, live, steady, motor_labels(r.num_motors))
    return json_clean(out)


def _get(d: dict, *path: str) -> Any:
    for p in path:
        if not isinstance(d, dict) or d.get(p) is None:
            return None
        d = d[p]
    return d


def _le(x: Optional[float], bound: float) -> bool:
    return x is not None and x <= bound


def targets_sym6(metrics: dict) -> dict[str, bool]:
    """The sym6 bar (Sect. 5.2, 6 km/h): steady |mean v_x - 1.667| <= 0.1 m/s (last segment);
    clock agreement >= 0.85 each foot; every |dmu|, |dsigma| <= 0.05 rad; pelvis roll, pitch, yaw
    RMS < 2 deg; no overlap events; all torques within limits; survival 1.0. ``all`` = every one."""
    segs = _get(metrics, "velocity", "segments") or []
    mean_vx = segs[-1].get("mean_vx") if segs else None
    clock = _get(metrics, "gait", "clock_agreement") or {}
    sym = metrics.get("symmetry", {})
    sym_vals = [_get(sym, p, k) for p in LEG_MOTORS for k in ("mean_abs_dmu", "mean_abs_dsigma")]
    pel = metrics.get("pelvis", {})
    out = {
        "velocity": mean_vx is not None and abs(mean_vx - SPEED_6KMH) <= 0.1,
        "clock_agreement": all(clock.get(f) is not None and clock[f] >= 0.85 for f in FEET),
        "symmetry": all(_le(v, 0.05) for v in sym_vals),
        "pelvis": all(pel.get(f"{a}_rms_deg") is not None and pel[f"{a}_rms_deg"] < 2.0
                      for a in ("roll", "pitch", "yaw")),
        "no_overlap": metrics.get("overlap_events") == 0,
        "torque": _get(metrics, "torque", "within_limits") is True,
        "survival": metrics.get("survival") == 1.0,
    }
    out["all"] = all(out.values())
    return out


def segment_targets(metrics: dict, tol: float) -> dict[str, bool]:
    """Velocity bar per command segment: ``segment_<i>`` is |mean_vx - cmd| <= tol [m/s]
    (False if the segment has no steady samples); ``all`` = every segment."""
    out = {}
    for i, s in enumerate(_get(metrics, "velocity", "segments") or []):
        out[f"segment_{i}"] = s.get("mean_vx") is not None and abs(s["mean_vx"] - s["cmd"]) <= tol
    out["all"] = bool(out) and all(out.values())
    return out
