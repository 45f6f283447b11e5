"""What a larger physics timestep does to the closed loops and the dynamics.

    python scripts/timestep_study.py                      # 1, 2.5 and 5 ms, T_s = 25 ms each
    python scripts/timestep_study.py --timesteps 0.001,0.002 --json

Per timestep, in C MuJoCo (double precision; mujoco_warp matches it, tests/robot/test_model.py):

* ``gap_motion_mm``: worst connect-constraint gap with the pelvis fixed and all motors following
  2 Hz sinusoids over 80 % of their range (the loop-gap test of the model, 2 s);
* ``gap_stand_mm`` / ``fall_time_s``: the free robot with a = 0 (init pose as PD target) until it
  tips past the pi/4 termination or 3 s: worst gap, and when it tips (None: it did not);
* ``pitch_err_deg`` / ``z_err_mm``: pelvis pitch and height after 1 s of that standing run
  against the smallest timestep's run (how far the trajectory moves; None if it fell before 1 s);

and in the Warp environment on its device (``--device``, default CPU), 64 worlds, 40 control steps
of uniform random actions (falls and resets included): ``env_gap_mm`` worst gap and
``env_nonfinite`` non-finite resets. Physics cost per control step scales with the number of
substeps (25 / decimation); timing it is ``scripts/benchmark.py``'s job on a GPU.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from warp_humanoid.cli.errors import add_debug_option, tool_main
from warp_humanoid.cli.output import add_verbose_option, configure_warp_output


def _pitch(quat: np.ndarray) -> float:
    w, x, y, z = quat
    return math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))


def c_mujoco_checks(dt: float) -> dict:
    import mujoco

    from warp_humanoid.robot.mjcf import connect_gaps, load_model

    out = {}
    m = load_model("legs", fixed_base=True)
    m.opt.timestep = dt
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    mid, amp = (lo + hi) / 2, 0.4 * (hi - lo)
    phase = np.where(np.arange(m.nu) < 6, 0.0, np.pi)
    worst = 0.0
    for k in range(int(round(2.0 / dt))):
        t = k * dt
        d.ctrl[:] = mid + amp * np.sin(2 * np.pi * 2.0 * t + phase) * min(1.0, t / 0.25)
        mujoco.mj_step(m, d)
        worst = max(worst, float(np.linalg.norm(connect_gaps(m, d), axis=1).max()))
    out["gap_motion_mm"] = 1e3 * worst

    m = load_model("legs")
    m.opt.timestep = dt
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    worst, fall, at_1s = 0.0, None, None
    for k in range(int(round(3.0 / dt))):
        mujoco.mj_step(m, d)
        worst = max(worst, float(np.linalg.norm(connect_gaps(m, d), axis=1).max()))
        t = (k + 1) * dt
        if at_1s is None and t >= 1.0 - 1e-9:
            at_1s = (math.degrees(_pitch(d.qpos[3:7])), float(d.qpos[2]))
        if abs(_pitch(d.qpos[3:7])) > math.pi / 4:
            fall = t
            break
    out["gap_stand_mm"] = 1e3 * worst
    out["fall_time_s"] = fall
    out["_at_1s"] = at_1s
    return out


def env_checks(dt: float, device: str, num_envs: int = 64, steps: int = 40) -> dict:
    import torch
    import warp as wp

    from warp_humanoid import make_env
    from warp_humanoid.robot.mjcf import connect_gaps

    from warp_humanoid.envs import timestep_overrides

    overrides = timestep_overrides(dt)
    env = make_env("sym6", num_envs, device, **overrides)
    import mujoco

    mjm, mjd = env.sim.mjm, mujoco.MjData(env.sim.mjm)
    gen = torch.Generator(device=env.device).manual_seed(0)
    worst, nonfinite = 0.0, 0
    for _ in range(steps):
        a = torch.rand(num_envs, env.num_actions, device=env.device, generator=gen) * 2 - 1
        _, _, _, extras = env.step(a)
        nonfinite += int(extras["log"]["nonfinite_resets"].item())
        qpos = env.sim.d.qpos.numpy()
        for w in range(num_envs):
            mjd.qpos[:] = qpos[w]
            mujoco.mj_kinematics(mjm, mjd)
            worst = max(worst, float(np.linalg.norm(connect_gaps(mjm, mjd), axis=1).max()))
    wp.synchronize()
    return {"decimation": overrides["decimation"], "env_gap_mm": 1e3 * worst, "env_nonfinite": nonfinite}


@tool_main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--timesteps", default="0.001,0.0025,0.005", help="comma-separated physics steps [s]")
    ap.add_argument("--device", default="cpu", help="device of the Warp environment check")
    ap.add_argument("--json", action="store_true")
    add_verbose_option(ap)
    add_debug_option(ap)
    args = ap.parse_args(argv)
    try:
        dts = [float(x) for x in args.timesteps.split(",")]
    except ValueError:
        ap.error(f"--timesteps must be comma-separated numbers, got {args.timesteps!r}")
    from warp_humanoid.envs import timestep_overrides

    for dt in dts:
        try:
            timestep_overrides(dt)
        except ValueError as e:
            ap.error(str(e))
    import warp as wp

    from warp_humanoid.cli.validate import check_device

    check_device(args.device)
    wp.config.quiet = True
    configure_warp_output(args.verbose, args.device)
    rows, ref = [], None
    for dt in sorted(dts):
        row = {"timestep_s": dt, **c_mujoco_checks(dt), **env_checks(dt, args.device)}
        at_1s = row.pop("_at_1s")  # None: it fell before 1 s
        if ref is None:
            ref = (at_1s, dt)
        row["reference_timestep_s"] = ref[1]
        ok = at_1s is not None and ref[0] is not None
        row["pitch_err_deg"] = abs(at_1s[0] - ref[0][0]) if ok else None
        row["z_err_mm"] = 1e3 * abs(at_1s[1] - ref[0][1]) if ok else None
        rows.append(row)
        if args.json:
            print(json.dumps(row), flush=True)
    if not args.json:
        keys = list(rows[0])
        print(" | ".join(keys))
        for r in rows:
            print(" | ".join(f"{r[k]:.4g}" if isinstance(r[k], float) else str(r[k]) for k in keys))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
