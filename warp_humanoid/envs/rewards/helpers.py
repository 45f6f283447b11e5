"""Kernel-backed evaluation helpers (plots, analysis): the Fig. 8 foot weights, the Eq. (12)
shoulder references and the velocity tracking functions (Fig. 15a), computed by the same @wp.func
code the reward kernel uses."""

from __future__ import annotations

from typing import Optional

import numpy as np
import warp as wp

from warp_humanoid.envs.rewards.config import RewardConfig
from warp_humanoid.envs.rewards.helper_kernels import foot_weights_kernel, shoulder_ref_kernel, tracking_values_kernel


def _host_f32(x, k: Optional[int] = None) -> np.ndarray:
    a = x.numpy() if isinstance(x, wp.array) else np.asarray(x)
    a = np.asarray(a, dtype=np.float32).reshape(-1)
    if k is not None and a.size == 1:
        a = np.full(k, a[0], dtype=np.float32)
    return a


def foot_cycle_weights(t, cfg: RewardConfig, device: Optional[wp.DeviceLike] = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 8 weights at times ``t`` [s] (array-like or warp array, K values).

    Returns ``(w_stance, w_swing)``, each (K, 2) with columns (left, right); w_stance = 1 - w_swing.
    """
    th = _host_f32(t)
    dev = wp.get_device(device)
    tw = wp.array(th, dtype=wp.float32, device=dev)
    out = wp.zeros((th.size, 2), dtype=wp.float32, device=dev)
    wp.launch(foot_weights_kernel, th.size, inputs=[tw, cfg.period, cfg.ramp_width, out], device=dev)
    w_swing = out.numpy()
    return 1.0 - w_swing, w_swing


def shoulder_reference(t, v_cmd, cfg: RewardConfig, device: Optional[wp.DeviceLike] = None
                       ) -> np.ndarray:
    """Eq. (12) shoulder pitch references [rad] at times ``t`` [s] for commands ``v_cmd`` [m/s]
    (scalar or K values). Returns (K, 2): (left, right) = (-theta_ref, +theta_ref) for v_cmd >= 0,
    the opposite for v_cmd < 0."""
    th = _host_f32(t)
    vh = _host_f32(v_cmd, th.size)
    if vh.shape != th.shape:
        raise ValueError(f"t has {th.size} values but v_cmd has {vh.size}")
    dev = wp.get_device(device)
    out = wp.zeros((th.size, 2), dtype=wp.float32, device=dev)
    wp.launch(shoulder_ref_kernel, th.size,
              inputs=[wp.array(th, dtype=wp.float32, device=dev), wp.array(vh, dtype=wp.float32, device=dev),
                      cfg.period, cfg.wbc_ramp_periods, out], device=dev)
    return out.numpy()


def velocity_tracking_values(vx, v_cmd: float, cfg: RewardConfig,
                             device: Optional[wp.DeviceLike] = None) -> np.ndarray:
    """Unweighted velocity tracking reward of ``cfg.tracking`` at forward velocities ``vx`` [m/s]
    (K values) for one command ``v_cmd`` [m/s]: the curves of Fig. 15(a). Returns (K,)."""
    vh = _host_f32(vx)
    if not np.isfinite(v_cmd) or not np.all(np.isfinite(vh)):
        raise ValueError("vx and v_cmd must be finite")
    dev = wp.get_device(device)
    out = wp.zeros(vh.size, dtype=wp.float32, device=dev)
    wp.launch(tracking_values_kernel, vh.size,
              inputs=[wp.array(vh, dtype=wp.float32, device=dev), float(v_cmd), cfg.tracking_code,
                      cfg.ratio_min_command, out], device=dev)
    return out.numpy()
