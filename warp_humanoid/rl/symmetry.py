"""Left-right mirror symmetry of states, observations and actions, for PPO data augmentation.

Beyond the paper: RSL-RL's ``Symmetry`` extension (Mittal et al., ICRA 2024) appends a mirrored
copy of every mini-batch sample, so each update learns from both sides of the gait. The mirror is
the reflection M = diag(1, -1, 1) of the world's y axis (Sect. 2.1 frames) combined with a shift
of the gait clock by half a period T/2: the mirrored robot's left foot does what the original
right foot did half a cycle earlier (Fig. 8), so cos(2 pi t/T) and sin(2 pi t/T) change sign.

Which entry of the observation mirrors how is declared in ``envs/observation_layout.py`` (the
one definition of the layout); the joint signs that its ``twin_joints`` entries need are read
from the model, not typed in: a hinge twin (``l_X``, ``r_X``) with world axes
a_l, a_r at ``qpos0`` keeps its angle under the mirror when a_r = -M a_l and flips it when
a_r = M a_l (pitch axes keep, roll and yaw axes flip; ``names.MIRROR_SIGN`` states the same for
the motors). Under M a body rotation R becomes M R M: Cardan angles (roll, pitch, yaw) become
(-roll, pitch, -yaw), a quaternion (w, x, y, z) becomes (w, -x, y, -z), a body-frame angular
velocity (wx, wy, wz) becomes (-wx, wy, -wz) and a world-frame vector (x, y, z) becomes (x, -y, z).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import mujoco
import numpy as np
import torch

from warp_humanoid.envs.observation_layout import observation_layout, twin
from warp_humanoid.robot.mjcf import load_model
from warp_humanoid.robot.names import MIRROR_SIGN, motor_names

MIRROR_Y = np.diag([1.0, -1.0, 1.0])


@dataclass(frozen=True)
class MirrorMap:
    """``mirrored[..., i] = sign[i] * x[..., perm[i]]``; applying it twice is the identity."""

    perm: np.ndarray
    sign: np.ndarray
    _on_device: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    """(device, dtype) -> torch copies of ``perm`` and ``sign``, made once, not per mini-batch."""

    def apply(self, x):
        """Mirror the last axis of a NumPy array or torch tensor."""
        if isinstance(x, torch.Tensor):
            key = (x.device, x.dtype)
            if key not in self._on_device:
                self._on_device[key] = (torch.as_tensor(self.perm, device=x.device),
                                        torch.as_tensor(self.sign, dtype=x.dtype, device=x.device))
            perm, sign = self._on_device[key]
            return x[..., perm] * sign
        return np.asarray(x)[..., self.perm] * self.sign


def hinge_mirror_signs(mjm: mujoco.MjModel) -> dict[str, float]:
    """Joint name -> +1 (the twin's angle equals this one's in the mirrored posture) or -1 (it is
    negated), from the joint axes in the world frame at ``qpos0``. Raises if a sided hinge has no
    twin or the two axes are not mirror images up to sign."""
    d = mujoco.MjData(mjm)
    mujoco.mj_kinematics(mjm, d)
    axes = {mjm.joint(j).name: d.xaxis[j].copy() for j in range(mjm.njnt)
            if mjm.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE}
    signs = {}
    for name, a in axes.items():
        other = twin(name)
        if other not in axes:
            raise ValueError(f"hinge {name!r} has no twin {other!r} in the model")
        c = float(axes[other] @ (MIRROR_Y @ a))
        if abs(abs(c) - 1.0) > 1e-6:
            raise ValueError(f"axes of {name!r} and {other!r} are not mirror images (|a_r . M a_l| = {abs(c):.6f})")
        signs[name] = -float(np.sign(c))
    return signs


def _check_reward_signs(motors: list[str], signs: list[float]) -> None:
    """The symmetry reward and metrics pair joints with ``names.MIRROR_SIGN``; a model whose axes
    mirror otherwise would be rewarded for an asymmetric gait, so refuse it."""
    for name, s in zip(motors, signs):
        stated = MIRROR_SIGN[name.split("_", 1)[1]]
        if s != stated:
            raise ValueError(f"motor {name!r} mirrors with sign {s:+.0f} by its MJCF axis, but "
                             f"names.MIRROR_SIGN states {stated:+.0f}; fix the axis or the table")


def _pairs_map(names: list[str], signs: dict[str, float]) -> tuple[list[int], list[float]]:
    index = {n: i for i, n in enumerate(names)}
    return [index[twin(n)] for n in names], [signs[n] for n in names]


@dataclass(frozen=True)
class MirrorMaps:
    """Mirror maps of one model variant: actions, the two observation groups, qpos and qvel."""

    action: MirrorMap
    policy: MirrorMap
    critic: MirrorMap
    qpos: MirrorMap
    qvel: MirrorMap


@lru_cache(maxsize=None)
def mirror_maps(variant: str, clock: bool, observation: str = "paper") -> MirrorMaps:
    """Build the maps of ``variant`` ("legs"/"wbc") with or without the clock observation, for the
    policy entries ``observation`` (``observation_layout.OBSERVATIONS``; the omnidirectional
    command mirrors to (v_x, -v_y, -yaw rate))."""
    mjm = load_model(variant)
    signs = hinge_mirror_signs(mjm)
    motors = list(motor_names(variant))
    m_perm, m_sign = _pairs_map(motors, signs)
    _check_reward_signs(motors, m_sign)
    _check_ctrl_ranges(mjm, motors, m_perm, m_sign)
    action = MirrorMap(np.asarray(m_perm), np.asarray(m_sign))

    layout = observation_layout(motors, clock, observation)
    policy = MirrorMap(*map(np.asarray, layout.mirror("policy", signs)))
    critic = MirrorMap(*map(np.asarray, layout.mirror("critic", signs)))

    qpos_perm, qpos_sign, qvel_perm, qvel_sign = [], [], [], []
    for j in range(mjm.njnt):
        qa, da = int(mjm.jnt_qposadr[j]), int(mjm.jnt_dofadr[j])
        if mjm.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            qpos_perm += list(range(qa, qa + 7))
            qpos_sign += [1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0]
            qvel_perm += list(range(da, da + 6))
            qvel_sign += [1.0, -1.0, 1.0, -1.0, 1.0, -1.0]
        elif mjm.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            other = mjm.joint(twin(mjm.joint(j).name)).id
            qpos_perm.append(int(mjm.jnt_qposadr[other]))
            qvel_perm.append(int(mjm.jnt_dofadr[other]))
            qpos_sign.append(signs[mjm.joint(j).name])
            qvel_sign.append(signs[mjm.joint(j).name])
        else:
            raise ValueError(f"joint {mjm.joint(j).name!r}: only free and hinge joints can be mirrored")
    if len(qpos_perm) != mjm.nq or len(qvel_perm) != mjm.nv:  # joints are stored in address order
        raise RuntimeError("mirror maps do not cover qpos/qvel")
    return MirrorMaps(action, policy, critic, MirrorMap(np.asarray(qpos_perm), np.asarray(qpos_sign)),
                      MirrorMap(np.asarray(qvel_perm), np.asarray(qvel_sign)))


def _check_ctrl_ranges(mjm: mujoco.MjModel, motors: list[str], perm: list[int], sign: list[float]) -> None:
    """A normalised action mirrors with the motor's sign only if Eq. (7)'s range mirrors too."""
    lo, hi = mjm.actuator_ctrlrange[:, 0], mjm.actuator_ctrlrange[:, 1]
    for i, (j, s) in enumerate(zip(perm, sign)):
        lo_m, hi_m = (lo[i], hi[i]) if s > 0 else (-hi[i], -lo[i])
        if not (np.isclose(lo_m, lo[j], atol=1e-9) and np.isclose(hi_m, hi[j], atol=1e-9)):
            raise ValueError(f"motor {motors[i]!r}: its range [{lo[i]}, {hi[i]}] does not mirror onto "
                             f"{motors[j]!r}'s [{lo[j]}, {hi[j]}]; mirrored actions would be wrong")


def augment(env, obs=None, actions=None):
    """RSL-RL ``data_augmentation_func``: each batch followed by its mirror image.

    ``obs`` is a TensorDict with groups ``policy`` and ``critic`` (batch B), ``actions`` a (B, M)
    tensor; either may be None. Returns (obs of batch 2B or None, actions (2B, M) or None)."""
    maps = mirror_maps(env.cfg.variant, bool(env.cfg.clock), getattr(env.cfg, "observation", "paper"))
    out_obs = out_act = None
    if obs is not None:
        mirrored = obs.clone()
        mirrored["policy"] = maps.policy.apply(obs["policy"])
        mirrored["critic"] = maps.critic.apply(obs["critic"])
        out_obs = torch.cat([obs, mirrored], dim=0)
    if actions is not None:
        out_act = torch.cat([actions, maps.action.apply(actions)], dim=0)
    return out_obs, out_act


AUGMENT_FUNC = "warp_humanoid.rl.symmetry:augment"
"""How train configs name :func:`augment` (a string, so ``config.json`` stays plain JSON)."""

__all__ = ["MirrorMap", "MirrorMaps", "mirror_maps", "hinge_mirror_signs", "twin", "augment", "AUGMENT_FUNC"]
