"""A short human-readable gait summary of the metrics dict (play and evaluate print it)."""

from __future__ import annotations


def _f(v, fmt="{:.3f}") -> str:
    return "n/a" if v is None else fmt.format(v)


def physics_rate_line(p: dict) -> str:
    """One line of the physics-rate metrics (``analysis/physics_rate.py``): limit hits, the
    largest peak |unclamped PD torque| / limit, debounced and raw touchdown rates, touchdowns
    inside stance, aerial phase and loop residual."""
    t, c = p["torque"], p["contact"]
    peaks = [(v["peak_ratio"], k) for k, v in t["motors"].items() if v["peak_ratio"] is not None]
    worst = max(peaks) if peaks else (None, "-")
    per_foot = lambda d, fmt: "/".join(_f(d[f], fmt) for f in ("left", "right"))
    return (f"  physics rate ({p['physics_dt'] * 1e3:g} ms): motor at its limit in "
            f"{_f(t['limit_step_fraction'], '{:.1%}')} of control steps, peak |PD torque|/limit "
            f"{_f(worst[0], '{:.2f}')} ({worst[1]}); touchdowns L/R {per_foot(c['touchdown_frequency_hz'], '{:.2f}')} Hz "
            f"({per_foot(c['touchdown_frequency_unmerged_hz'], '{:.2f}')} Hz unmerged), "
            f"{per_foot(c['stance_touchdowns'], '{:d}')} inside stance; aerial {_f(c['aerial_fraction'], '{:.1%}')}, "
            f"mean flight {_f(c['mean_flight_s'], '{:.3f}')} s; loop residual {_f(p['loop_residual_m'], '{:.2e}')} m")


def print_summary(task: str, m: dict) -> None:
    g, p = m["gait"], m["pelvis"]
    print(f"[{task}] {m['num_worlds']} worlds, {m['duration_s']:.1f} s, survival {m['survival']:.0%}, "
          f"mean time alive {_f(m.get('mean_time_alive_s'), '{:.2f}')} s")
    for s in m["velocity"]["segments"]:
        print(f"  command {s['cmd']:+.3f} m/s [{s['start']:.1f}-{s['end']:.1f} s]: mean v_x {_f(s['mean_vx'])}, "
              f"rmse {_f(s['rmse'])}, rise time {_f(s['rise_time'], '{:.2f}')} s")
    for foot in ("left", "right"):
        print(f"  {foot:5s} foot: {_f(g['frequency_hz'][foot], '{:.2f}')} Hz, clock agreement "
              f"{_f(g['clock_agreement'][foot], '{:.0%}')}, stride {_f(g['stride_length'][foot])} m, "
              f"duty factor {_f(g['duty_factor'][foot], '{:.2f}')}")
    print(f"  aerial phase: {g['aerial_phase']} ({_f(g['aerial_fraction'], '{:.1%}')} of the time)")
    sym = [(k, v) for k, v in m["symmetry"].items() if isinstance(v, dict) and "mean_abs_dmu" in v
           and v["mean_abs_dmu"] is not None and v["mean_abs_dsigma"] is not None]  # None: no steady-state data
    worst = max((max(v["mean_abs_dmu"], v["mean_abs_dsigma"]), k) for k, v in sym) if sym else (None, "-")
    print(f"  symmetry: worst |Δμ|/|Δσ| {_f(worst[0])} rad ({worst[1]}), hip pitch phase lag "
          f"{_f(m['symmetry']['hip_pitch_phase_lag']['fraction_of_period'], '{:.2f}')} T")
    print(f"  pelvis RMS roll/pitch/yaw {_f(p['roll_rms_deg'], '{:.2f}')}/{_f(p['pitch_rms_deg'], '{:.2f}')}/"
          f"{_f(p['yaw_rms_deg'], '{:.2f}')} deg; torques within limits: {m['torque']['within_limits']}; "
          f"leg overlap events: {m['overlap_events']}")
    if "physics_rate" in m:
        print(physics_rate_line(m["physics_rate"]))
    if "wbc" in m:
        w = m["wbc"]
        print(f"  shoulders: tracking RMSE L/R {_f(w['shoulder_rmse_rad']['left'])}/{_f(w['shoulder_rmse_rad']['right'])} "
              f"rad, arm-leg anti-phase {_f(w['arm_leg_antiphase'], '{:+.2f}')}")
