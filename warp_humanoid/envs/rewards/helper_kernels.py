"""Warp kernels of the evaluation helpers (``helpers.py``): the Fig. 8 foot weights, the Eq. (12)
shoulder references and the velocity tracking functions (Fig. 15a), one thread per sample, built
from the same @wp.func code as the reward kernel. Apart from ``kernels.py`` so that an evaluation
(gait metrics of a C MuJoCo rollout) loads Warp but not mujoco_warp, whose import alone takes
seconds in every evaluation process."""

from __future__ import annotations

import warp as wp

from warp_humanoid.envs.rewards.funcs import shoulder_reference, shoulder_sign_left, swing_weight, velocity_tracking

wp.set_module_options({"enable_backward": False})


@wp.kernel
def foot_weights_kernel(t: wp.array(dtype=float), period: float, ramp_width: float,
                        w_swing: wp.array2d(dtype=float)):
    k = wp.tid()
    phase = t[k] / period
    w_swing[k, 0] = swing_weight(phase, ramp_width)
    w_swing[k, 1] = swing_weight(phase + 0.5, ramp_width)


@wp.kernel
def tracking_values_kernel(vx: wp.array(dtype=float), cmd: float, mode: wp.int32, ratio_min_cmd: float,
                           out: wp.array(dtype=float)):
    k = wp.tid()
    out[k] = velocity_tracking(mode, vx[k], cmd, ratio_min_cmd)


@wp.kernel
def shoulder_ref_kernel(t: wp.array(dtype=float), cmd: wp.array(dtype=float), period: float,
                        ramp_periods: float, ref: wp.array2d(dtype=float)):
    k = wp.tid()
    r = shoulder_reference(t[k], cmd[k], period, ramp_periods)
    s = shoulder_sign_left(cmd[k])
    ref[k, 0] = s * r
    ref[k, 1] = -s * r
