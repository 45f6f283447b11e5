"""Warp kernels of the masked reset: init keyframe + noise, zeroed action history and episode
counters (after mujoco_warp ``reset_data``), and the reset-noise RNG counter."""

from __future__ import annotations

import warp as wp

wp.set_module_options({"enable_backward": False})  # never differentiated: no adjoint code, half the compile time


@wp.kernel
def reset_init_kernel(mask: wp.array(dtype=wp.bool), key_qpos: wp.array(dtype=float), key_ctrl: wp.array(dtype=float),
                      hip_qadr: wp.array(dtype=wp.int32), hip_act: wp.array(dtype=wp.int32), noise_hip: float,
                      noise_yaw: float, pelvis_qadr: int, seed: int, rng_counter: wp.array(dtype=wp.int32),
                      num_schedules: int, scale_lo: float, scale_hi: float, origin: wp.array(dtype=wp.vec3),
                      qpos: wp.array2d(dtype=float), ctrl: wp.array2d(dtype=float), act: wp.array2d(dtype=float),
                      act1: wp.array2d(dtype=float), act2: wp.array2d(dtype=float), ep_steps: wp.array(dtype=wp.int32),
                      ep_len_buf: wp.array(dtype=wp.int32), ep_sum: wp.array2d(dtype=float),
                      cmd_choice: wp.array(dtype=wp.int32), cmd_scale: wp.array(dtype=float)):
    """Masked worlds (already cleared by mujoco_warp reset_data): init keyframe qpos and ctrl,
    uniform noise on the hip joints (PD targets follow) and the pelvis heading, zero action
    history, episode counters and episode reward sums; draw the episode's command schedule and its
    factor, uniform in [scale_lo, scale_hi] (``EnvConfig.schedule_scale``; drawn last, so the
    other draws do not depend on it).
    The pelvis is moved by the world's spawn point ``origin`` (x, y and the ground height there
    [m]; zero without a terrain)."""
    w = wp.tid()
    if not mask[w]:
        return
    nw = qpos.shape[0]
    rng = wp.rand_init(seed, rng_counter[0] * nw + w)
    for i in range(qpos.shape[1]):
        qpos[w, i] = key_qpos[i]
    for i in range(3):
        qpos[w, pelvis_qadr + i] = key_qpos[pelvis_qadr + i] + origin[w][i]
    for i in range(ctrl.shape[1]):
        ctrl[w, i] = key_ctrl[i]
    for j in range(hip_qadr.shape[0]):
        q = key_qpos[hip_qadr[j]] + noise_hip * (2.0 * wp.randf(rng) - 1.0)
        qpos[w, hip_qadr[j]] = q
        ctrl[w, hip_act[j]] = q
    # heading noise: q = Rz(psi) * q_key, quaternions (w, x, y, z)
    psi = noise_yaw * (2.0 * wp.randf(rng) - 1.0)
    cw = wp.cos(0.5 * psi)
    sz = wp.sin(0.5 * psi)
    a = pelvis_qadr + 3
    qw = key_qpos[a]
    qx = key_qpos[a + 1]
    qy = key_qpos[a + 2]
    qz = key_qpos[a + 3]
    qpos[w, a] = cw * qw - sz * qz
    qpos[w, a + 1] = cw * qx - sz * qy
    qpos[w, a + 2] = cw * qy + sz * qx
    qpos[w, a + 3] = cw * qz + sz * qw
    for i in range(act.shape[1]):
        act[w, i] = 0.0
        act1[w, i] = 0.0
        act2[w, i] = 0.0
    ep_steps[w] = 0
    ep_len_buf[w] = 0
    for k in range(ep_sum.shape[1]):
        ep_sum[w, k] = 0.0
    # command schedule of the new episode, uniform over the configured ones
    cmd_choice[w] = 0
    if num_schedules > 1:
        cmd_choice[w] = wp.min(int(wp.randf(rng) * float(num_schedules)), num_schedules - 1)
    cmd_scale[w] = scale_lo + wp.randf(rng) * (scale_hi - scale_lo)


@wp.kernel
def advance_rng_kernel(rng_counter: wp.array(dtype=wp.int32)):
    rng_counter[0] = rng_counter[0] + 1

