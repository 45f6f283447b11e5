"""Figures in the style of the paper's Sect. 5 from one recorded rollout (world 0 unless noted):
velocity tracking (Figs. 13a, 15b, 21), normalised normal contact forces over six gait cycles
(Fig. 13b), left and right motor joint angles (Fig. 14), motor torques (Fig. 17) and, for ``wbc``,
shoulder pitch against the Eq. (12) reference; and the four velocity tracking functions (Fig. 15a),
which need no rollout."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warp_humanoid.analysis.metrics import Rollout
from warp_humanoid.robot.names import LEG_MOTORS


def _fig(rows=1, cols=1, h=3.0):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(rows, cols, figsize=(8, h * rows), squeeze=False)
    return plt, fig, ax


def _alive_world(r: Rollout) -> int:
    alive_steps = r.alive.sum(axis=0)
    return int(np.argmax(alive_steps))


def plot_rollout(r: Rollout, reward_cfg, out_dir: str | Path, title: str = "") -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    w = _alive_world(r)
    live = r.alive[:, w]
    t = r.t[live]
    paths = []

    plt, fig, ax = _fig()
    ax[0, 0].plot(t, r.vx[live, w], label="$v_x$")
    ax[0, 0].plot(t, r.vx_cmd[live, w], "--", label="$v_x^{cmd}$")
    ax[0, 0].set(xlabel="t [s]", ylabel="forward velocity [m/s]", title=f"{title}: velocity tracking")
    ax[0, 0].legend()
    paths.append(out / "velocity.png")
    fig.tight_layout(); fig.savefig(paths[-1], dpi=90); plt.close(fig)

    period = reward_cfg.period
    six = (t >= t[-1] - 6 * period)
    plt, fig, ax = _fig()
    for k, name in enumerate(("left", "right")):
        ax[0, 0].plot(t[six], r.foot_fn[live, w, k][six] / r.robot_weight, label=f"{name} foot")
    ax[0, 0].set(xlabel="t [s]", ylabel="$f_N / G$", title=f"{title}: normal contact force, six gait cycles")
    ax[0, 0].legend()
    paths.append(out / "contact_forces.png")
    fig.tight_layout(); fig.savefig(paths[-1], dpi=90); plt.close(fig)

    plt, fig, ax = _fig(2, 1)
    for side, off in (("left", 0), ("right", 6)):
        a = ax[0 if side == "left" else 1, 0]
        for j, name in enumerate(LEG_MOTORS):
            a.plot(t[six], r.motor_q[live, w, off + j][six], label=name)
        a.set(ylabel=f"{side} motor angle [rad]")
    ax[1, 0].set(xlabel="t [s]")
    ax[0, 0].legend(ncol=3, fontsize=7)
    ax[0, 0].set_title(f"{title}: motor joint angles")
    paths.append(out / "motor_angles.png")
    fig.tight_layout(); fig.savefig(paths[-1], dpi=90); plt.close(fig)

    plt, fig, ax = _fig()
    for j, name in enumerate(LEG_MOTORS):
        ax[0, 0].plot(t[six], r.motor_tau[live, w, j][six], label=name)
    ax[0, 0].set(xlabel="t [s]", ylabel="left motor torque [N m]", title=f"{title}: motor torques")
    ax[0, 0].legend(ncol=3, fontsize=7)
    paths.append(out / "motor_torques.png")
    fig.tight_layout(); fig.savefig(paths[-1], dpi=90); plt.close(fig)

    plt, fig, ax = _fig()
    ax[0, 0].plot(t, np.degrees(r.pelvis_euler[live, w, 2]), label="pelvis yaw")
    ax[0, 0].plot(t, np.degrees(r.motor_q[live, w, 0]), label="left hip yaw")
    ax[0, 0].set(xlabel="t [s]", ylabel="[deg]", title=f"{title}: pelvis and hip yaw")
    ax[0, 0].legend()
    paths.append(out / "yaw.png")
    fig.tight_layout(); fig.savefig(paths[-1], dpi=90); plt.close(fig)

    if r.wbc:
        from warp_humanoid.envs.rewards import shoulder_reference

        ref = shoulder_reference(t, r.vx_cmd[live, w], reward_cfg, device="cpu")
        plt, fig, ax = _fig()
        for k, name in enumerate(("left", "right")):
            ax[0, 0].plot(t[six], r.motor_q[live, w, 12 + k][six], label=f"{name} shoulder")
            ax[0, 0].plot(t[six], ref[six, k], "--", label=f"{name} reference (Eq. 12)")
        ax[0, 0].set(xlabel="t [s]", ylabel="shoulder pitch [rad]", title=f"{title}: whole-body coordination")
        ax[0, 0].legend(fontsize=7)
        paths.append(out / "shoulders.png")
        fig.tight_layout(); fig.savefig(paths[-1], dpi=90); plt.close(fig)
    return paths


def plot_tracking_functions(v_cmd: float, out: str | Path, vx_max: float | None = None,
                            device=None) -> Path:
    """Fig. 15(a): the unweighted velocity tracking reward of each of TRACKING_FUNCTIONS against
    the forward velocity v_x in [0, vx_max] [m/s] for one command ``v_cmd`` [m/s], evaluated by the
    reward kernel's own @wp.func (``velocity_tracking_values``)."""
    from warp_humanoid.envs.rewards import TRACKING_FUNCTIONS, RewardConfig, velocity_tracking_values

    if not (np.isfinite(v_cmd) and v_cmd > 0):
        raise ValueError(f"v_cmd must be a positive forward command [m/s], got {v_cmd!r}")
    vx_max = 1.25 * v_cmd if vx_max is None else vx_max
    if not (np.isfinite(vx_max) and vx_max > 0):
        raise ValueError(f"vx_max must be positive [m/s], got {vx_max!r}")
    vx = np.linspace(0.0, vx_max, 401)
    plt, fig, ax = _fig(h=3.5)
    for name in TRACKING_FUNCTIONS:
        ax[0, 0].plot(vx, velocity_tracking_values(vx, v_cmd, RewardConfig(tracking=name), device), label=name)
    ax[0, 0].axvline(v_cmd, color="k", ls="--", lw=0.8, label="$v_x^{cmd}$")
    ax[0, 0].set(xlabel="$v_x$ [m/s]", ylabel="tracking reward (unweighted)",
                 title=f"velocity tracking functions at $v_x^{{cmd}}$ = {v_cmd:.2f} m/s ({v_cmd * 3.6:.0f} km/h)")
    ax[0, 0].legend()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout(); fig.savefig(out, dpi=90); plt.close(fig)
    return out
