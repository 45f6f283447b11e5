"""Domain randomization, sensor noise, actuation latency and pushes: one typed env config block.

Beyond the paper (its Sect. 6 names these as the next step). ``EnvConfig.randomization`` is None
in the paper's tasks (nothing of this module runs, the step is the paper's) and a
:class:`RandomizationConfig` in the robust tasks. Every term is drawn per world at every reset of
that world, from an RNG stream of its own (Warp's counter-based RNG, seed derived from
``EnvConfig.seed`` and the term's index in :data:`TERMS`), on the device and written in place into
preallocated per-world model arrays (``envs/randomization_kernels.py``): no host synchronisation,
no re-capture of the control-step graph. A range ``(lo, hi)`` is drawn uniformly; ``lo == hi``
fixes the value (what the robustness evaluation uses, ``analysis/robustness.py``).

This module imports neither Warp nor torch.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional

from warp_humanoid.envs.fields import refuse_unknown_fields

Range = tuple[float, float]

TERMS = ("friction", "mass_scale", "com_offset", "payload", "armature_scale", "damping_scale", "kp_scale", "kd_scale",
         "torque_scale", "encoder_offset", "latency", "push", "obs_noise")
"""Names of the RNG streams, one per term (stream seed = f(EnvConfig.seed, index in this tuple))."""

NOISE_ENTRIES = ("euler", "gravity", "ang_vel", "motor_q", "motor_qd", "height_scan")
"""Observation-layout entries that a sensor measures (IMU orientation and gyro, joint encoders,
the height scan's range sensor): the ones ``obs_noise`` may name. Other entries get no noise."""

PRIVILEGED = ("friction", "mass_scale_mean", "payload", "com_offset_x", "com_offset_y", "com_offset_z",
              "kp_scale_mean", "kd_scale_mean", "torque_scale_mean", "latency_s")
"""Columns of the critic's ``randomization`` entry: the drawn parameters of the world (privileged)."""


@dataclass(frozen=True)
class RandomizationConfig:
    """Per-world draws at reset; SI units; scales are dimensionless factors on the model's nominal value.

    Model terms are written into ``mujoco_warp`` per-world model fields (``put_model`` batch sizes),
    and the derived mass fields (``body_subtreemass``, ``body_invweight0``, ``dof_invweight0``) are
    recomputed for the reset worlds after the draw, as ``mj_setConst`` does in C MuJoCo."""

    friction: Range = (0.4, 1.25)
    """Sliding friction coefficient [1] of the floor and the sole spheres (one draw per world; the
    contact takes the larger of the two geoms', so the draw is the contact's)."""
    mass_scale: Range = (0.85, 1.15)
    """Scale [1] of each link's mass and rotational inertia (one draw per link per world)."""
    com_offset: float = 0.03
    """Half-width [m] of a uniform offset of the pelvis centre of mass, per axis, pelvis frame."""
    payload: Range = (0.0, 0.0)
    """Point mass [kg] added at the pelvis centre of mass (inertia about it unchanged)."""
    armature_scale: Range = (0.8, 1.2)
    """Scale [1] of every hinge dof's armature (one draw per dof per world)."""
    damping_scale: Range = (0.8, 1.2)
    """Scale [1] of every hinge dof's viscous damping (one draw per dof per world)."""
    kp_scale: Range = (0.8, 1.2)
    """Scale [1] of each motor's PD stiffness Kp: ``gainprm[0]`` and ``-biasprm[1]`` together
    (mujoco_warp assumes they are equal for position actuators). One draw per motor per world."""
    kd_scale: Range = (0.8, 1.2)
    """Scale [1] of each motor's PD damping Kd (``-biasprm[2]``). One draw per motor per world."""
    torque_scale: Range = (0.9, 1.1)
    """Scale [1] of each motor's torque limit (``forcerange``, motor strength). Per motor per world."""
    encoder_offset: float = 0.01
    """Half-width [rad] of a constant joint-offset error of each motor encoder: the policy reads
    q + b and the PD drives q + b to the target (so the joint settles at target - b)."""
    latency_s: Range = (0.0, 0.02)
    """Actuation delay [s]: the Eq. (7) target of control step n acts from physics step
    n * decimation + k on, k = round(latency / timestep) drawn per world (0-20 ms); at most one
    control period unless ``allow_long_latency``."""
    allow_long_latency: bool = False
    """Accept a latency beyond the control period (the robustness evaluation's 30 ms test)."""
    push_interval_s: float = 4.0
    """Time [s] between pushes of a world (0: no pushes); the first at ``push_first_s``."""
    push_first_s: float = 0.0
    """Episode time [s] of the first push; 0 means ``push_interval_s``."""
    push_speed: Range = (0.0, 0.5)
    """Magnitude [m/s] of the horizontal pelvis velocity impulse (direction uniform in the plane)."""
    push_lateral: bool = False
    """Push along world y only (sign drawn), as the robustness evaluation's lateral push."""
    push_phase_stagger: int = 0
    """If > 0: world w is pushed ``(w % n) / n`` of a gait period (``reward.period``) after the
    push time (the evaluation's push at n phases of the gait cycle); 0: no stagger."""
    obs_noise: Mapping[str, float] = dataclasses.field(default_factory=lambda: {
        "euler": 0.02, "gravity": 0.02, "ang_vel": 0.1, "motor_q": 0.01, "motor_qd": 0.5})
    """Half-width of uniform observation noise per layout entry (its unit: rad, 1, rad/s, rad,
    rad/s), drawn every control step, added to the policy row only (the critic's copy stays clean).
    Entries absent from the task's layout are ignored; names outside ``NOISE_ENTRIES`` are refused."""

    def __post_init__(self) -> None:
        for name in ("friction", "mass_scale", "payload", "armature_scale", "damping_scale", "kp_scale", "kd_scale",
                     "torque_scale", "latency_s", "push_speed"):
            v = getattr(self, name)
            try:
                lo, hi = (float(x) for x in v)
            except (TypeError, ValueError):
                raise ValueError(f"RandomizationConfig.{name} must be a (min, max) pair, got {v!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError(f"RandomizationConfig.{name} must be finite, got {v!r}")
            if lo > hi:
                raise ValueError(f"RandomizationConfig.{name}: min {lo} > max {hi}")
            if lo < 0:
                raise ValueError(f"RandomizationConfig.{name} must be >= 0, got min {lo}")
            if name in ("friction", "mass_scale", "kp_scale", "torque_scale") and lo <= 0:
                raise ValueError(f"RandomizationConfig.{name} must be > 0 (a scale or a friction coefficient), "
                                 f"got min {lo}")
            object.__setattr__(self, name, (lo, hi))
        for name in ("com_offset", "encoder_offset", "push_interval_s", "push_first_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"RandomizationConfig.{name} must be a finite number >= 0, got {v!r}")
        if isinstance(self.push_phase_stagger, bool) or not isinstance(self.push_phase_stagger, int) \
                or self.push_phase_stagger < 0:
            raise ValueError(f"RandomizationConfig.push_phase_stagger must be an int >= 0, got {self.push_phase_stagger!r}")
        noise = dict(self.obs_noise)
        for k, v in noise.items():
            if k not in NOISE_ENTRIES:
                raise ValueError(f"RandomizationConfig.obs_noise names {k!r}; allowed: {', '.join(NOISE_ENTRIES)}")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"RandomizationConfig.obs_noise[{k!r}] must be a finite number >= 0, got {v!r}")
        object.__setattr__(self, "obs_noise", {k: float(noise[k]) for k in NOISE_ENTRIES if k in noise})

    # ------------------------------------------------------------------ derived
    def latency_steps(self, timestep: float) -> tuple[int, int]:
        """(min, max) latency in physics steps of ``timestep`` [s]."""
        return tuple(int(round(x / timestep)) for x in self.latency_s)  # type: ignore[return-value]

    def check_against(self, timestep: float, decimation: int) -> None:
        """Refuse a latency beyond the control period (``decimation`` physics steps) unless
        ``allow_long_latency`` (the evaluation's 30 ms test)."""
        k = self.latency_steps(timestep)[1]
        if k > decimation and not self.allow_long_latency:
            raise ValueError(f"RandomizationConfig.latency_s max {self.latency_s[1]} s is beyond the control period "
                             f"{decimation * timestep} s")

    @property
    def pushes(self) -> bool:
        return self.push_interval_s > 0 and self.push_speed[1] > 0

    @property
    def randomizes_mass(self) -> bool:
        """Whether a draw changes masses or inertias (and so needs the derived mass fields recomputed)."""
        return (self.mass_scale != (1.0, 1.0) or self.com_offset > 0 or self.payload != (0.0, 0.0)
                or self.armature_scale != (1.0, 1.0))

    def to_dict(self) -> dict[str, Any]:
        return {f.name: (dict(v) if isinstance(v := getattr(self, f.name), Mapping) else v)
                for f in dataclasses.fields(self)}

    @classmethod
    def of(cls, value: "RandomizationConfig | Mapping[str, Any] | None") -> Optional["RandomizationConfig"]:
        """None, a RandomizationConfig, or its dict (as config.json stores it) -> validated config."""
        if value is None or isinstance(value, RandomizationConfig):
            return value
        if not isinstance(value, Mapping):
            raise ValueError(f"EnvConfig.randomization must be None, a RandomizationConfig or a dict, got {value!r}")
        refuse_unknown_fields(cls, value, "randomization")
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in value.items()})


NO_RANDOMIZATION = dict(friction=(1.0, 1.0), mass_scale=(1.0, 1.0), com_offset=0.0, payload=(0.0, 0.0),
                        armature_scale=(1.0, 1.0), damping_scale=(1.0, 1.0), kp_scale=(1.0, 1.0),
                        kd_scale=(1.0, 1.0), torque_scale=(1.0, 1.0), encoder_offset=0.0, latency_s=(0.0, 0.0),
                        push_interval_s=0.0, push_speed=(0.0, 0.0), obs_noise={})
"""Fields of a RandomizationConfig that draws nothing (the base of one fixed test perturbation)."""


def randomization_columns(layout, cfg: RandomizationConfig) -> tuple[dict[str, slice], slice, int]:
    """(entry -> policy columns that get noise, policy columns of the motor angles that read the
    encoder offset, first critic column of the drawn parameters or -1) of an ``ObservationLayout``."""
    policy = layout.policy_slices()
    noise = {name: policy[name] for name, half in cfg.obs_noise.items() if name in policy and half > 0}
    critic = layout.critic_slices()
    priv = critic["randomization"].start if "randomization" in critic else -1
    return noise, policy["motor_q"], priv


def stream_seed(seed: int, term: str) -> int:
    """Seed of term ``term``'s RNG stream for env seed ``seed`` (a fixed odd-multiplier mix, < 2^31)."""
    return (int(seed) * 1000003 + 7919 * (TERMS.index(term) + 1) + 12345) % 2147483647


__all__ = ["RandomizationConfig", "TERMS", "NOISE_ENTRIES", "PRIVILEGED", "NO_RANDOMIZATION", "randomization_columns", "stream_seed"]
