"""Figures that compare several rollouts, as the paper's Sect. 5 does: the velocity tracking of
the four tracking functions (Fig. 15b), motor torques at 6 vs 10 km/h (Fig. 17), pelvis and hip
yaw with and without whole-body coordination (Fig. 19), and hip, knee and ankle pitch walking
forwards vs backwards (Fig. 23).

Each function takes ``runs``: label -> :class:`~warp_humanoid.analysis.metrics.Rollout`, and draws the
world of each rollout that lived longest, over its alive samples. Knee and ankle pitch are JOINT
angles, recovered from the recorded motor angles by our forward kinematics (the paper plots
joint angles; the policy commands motors).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warp_humanoid.robot.kinematics import LegKinematics
from warp_humanoid.analysis.metrics import Rollout
from warp_humanoid.robot.names import LEG_MOTORS

SIDE_OFFSET = {"l": 0, "r": 6}
"""First motor column of each leg in ``Rollout.motor_q`` (names.motor_names order)."""


def _longest_lived(r: Rollout) -> tuple[int, np.ndarray]:
    w = int(np.argmax(r.alive.sum(axis=0)))
    return w, r.alive[:, w]


def joint_pitch_angles(r: Rollout, world: int, side: str = "l") -> dict[str, np.ndarray]:
    """Hip, knee and ankle pitch joint angles [rad] of one leg over the rollout. Hip pitch is a
    motor (serial joint); knee and ankle pitch come from forward kinematics of the knee and
    ankle motor angles. Samples the linkage cannot reach (a falling robot pressed past a limit)
    are NaN."""
    off = SIDE_OFFSET[side]
    leg = LegKinematics(side=side)
    motors = r.motor_q[:, world, off + 3: off + 6]
    joints = np.full((len(r.t), 3), np.nan)
    for k, m in enumerate(motors):
        if np.all(np.isfinite(m)):
            try:
                joints[k] = leg.forward(m)
            except ValueError:
                pass
    return {"hip_pitch": r.motor_q[:, world, off + 2], "knee_pitch": joints[:, 0], "ankle_pitch": joints[:, 1]}


def _figure(rows: int, h: float = 2.6):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(rows, 1, figsize=(8, h * rows), squeeze=False, sharex=True)
    return plt, fig, ax[:, 0]


def _save(plt, fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _last_cycles(t: np.ndarray, live: np.ndarray, period: float, cycles: int) -> np.ndarray:
    """Mask of the last ``cycles`` gait periods of a world's alive samples."""
    if not live.any():
        return live
    end = t[live][-1]
    return live & (t >= end - cycles * period)


def plot_velocity_comparison(runs: dict[str, Rollout], out: str | Path, title: str = "") -> Path:
    """v_x of every run and each run's command (Fig. 15b / Fig. 21)."""
    plt, fig, ax = _figure(1, 3.2)
    drawn_cmds = set()
    for label, r in runs.items():
        w, live = _longest_lived(r)
        line, = ax[0].plot(r.t[live], r.vx[live, w], label=label)
        cmd = tuple(np.round(r.vx_cmd[live, w], 4))
        if cmd not in drawn_cmds:
            drawn_cmds.add(cmd)
            ax[0].plot(r.t[live], r.vx_cmd[live, w], "--", color="k", lw=0.8,
                       label="$v_x^{cmd}$" if len(drawn_cmds) == 1 else None)
    ax[0].set(xlabel="t [s]", ylabel="forward velocity [m/s]", title=title or "velocity tracking")
    ax[0].legend(fontsize=8)
    return _save(plt, fig, Path(out))


def plot_torque_comparison(runs: dict[str, Rollout], out: str | Path, period: float = 0.5, cycles: int = 2,
                           side: str = "l", title: str = "") -> Path:
    """One panel per leg motor: its torque over the last ``cycles`` gait periods of every run,
    against the torque limit (Fig. 17); time is relative to the window start."""
    plt, fig, ax = _figure(len(LEG_MOTORS), 1.6)
    off = SIDE_OFFSET[side]
    for label, r in runs.items():
        w, live = _longest_lived(r)
        sel = _last_cycles(r.t, live, period, cycles)
        if not sel.any():
            continue
        t = r.t[sel] - r.t[sel][0]
        for j in range(len(LEG_MOTORS)):
            ax[j].plot(t, r.motor_tau[sel, w, off + j], label=label)
    first = next(iter(runs.values()))
    for j, name in enumerate(LEG_MOTORS):
        lim = first.torque_limit[off + j]
        for s in (-1, 1):
            ax[j].axhline(s * lim, color="r", lw=0.6, ls=":")
        ax[j].set_ylabel(f"{side}_{name}\n[N m]", fontsize=7)
    ax[0].legend(fontsize=7, ncol=len(runs))
    ax[0].set_title(title or f"motor torques, last {cycles} gait cycles (dotted: limits)")
    ax[-1].set_xlabel("t [s]")
    return _save(plt, fig, Path(out))


def plot_yaw_comparison(runs: dict[str, Rollout], out: str | Path, title: str = "") -> Path:
    """Pelvis yaw and left hip yaw of every run (Fig. 19: with vs without whole-body coordination)."""
    plt, fig, ax = _figure(2)
    for label, r in runs.items():
        w, live = _longest_lived(r)
        ax[0].plot(r.t[live], np.degrees(r.pelvis_euler[live, w, 2]), label=label)
        ax[1].plot(r.t[live], np.degrees(r.motor_q[live, w, 0]), label=label)
    ax[0].set(ylabel="pelvis yaw [deg]", title=title or "pelvis and hip yaw")
    ax[1].set(ylabel="left hip yaw [deg]", xlabel="t [s]")
    ax[0].legend(fontsize=8)
    return _save(plt, fig, Path(out))


def plot_pitch_comparison(runs: dict[str, Rollout], out: str | Path, period: float = 0.5, cycles: int = 2,
                          side: str = "l", title: str = "") -> Path:
    """Hip, knee and ankle pitch joint angles of one leg over the last ``cycles`` gait periods of
    every run (Fig. 23: forwards vs backwards)."""
    plt, fig, ax = _figure(3)
    for label, r in runs.items():
        w, live = _longest_lived(r)
        sel = _last_cycles(r.t, live, period, cycles)
        if not sel.any():
            continue
        angles = joint_pitch_angles(r, w, side)
        t = r.t[sel] - r.t[sel][0]
        for a, key in zip(ax, ("hip_pitch", "knee_pitch", "ankle_pitch")):
            a.plot(t, np.degrees(angles[key][sel]), label=label)
    for a, key in zip(ax, ("hip_pitch", "knee_pitch", "ankle_pitch")):
        a.set_ylabel(f"{side} {key.replace('_', ' ')} [deg]", fontsize=8)
    ax[0].legend(fontsize=8)
    ax[0].set_title(title or f"joint pitch angles, last {cycles} gait cycles")
    ax[-1].set_xlabel("t [s]")
    return _save(plt, fig, Path(out))


FIGURES = {"velocity": plot_velocity_comparison, "torques": plot_torque_comparison,
           "yaw": plot_yaw_comparison, "pitch": plot_pitch_comparison}
"""Figure name -> function(runs, out_path); the names ``scripts/compare.py --figure`` accepts."""
