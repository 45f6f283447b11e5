"""Fit the knee and ankle linkage dimensions so that our kinematics table reproduces Table 4.

The paper publishes no linkage dimensions, only the resulting angle table (Table 4). We start
from a hand-drawn nominal design (cranks of 3-4 cm, rods along the thigh/shank) and solve a small
regularised least-squares problem with Levenberg-Marquardt: residuals are the Table 4 motor-angle
entries computed by the Warp IK kernels (``wp_knee_motor_angle``, ``wp_ankle_motor_angle``), whose
Jacobian with respect to the link dimensions comes from ``wp.Tape`` (reverse mode, one row per
residual), plus a weak pull towards the nominal design that keeps the solution plausible.

    python scripts/fit_linkages.py            # fit, report, write assets/linkage_fit.json
    python scripts/fit_linkages.py --check    # report only (fails if the file is stale)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import warp as wp

from warp_humanoid.cli.errors import add_debug_option, tool_main
from warp_humanoid.cli.validate import add_output_argument

from warp_humanoid.robot.kinematics_warp import wp_ankle_cos_npq, wp_ankle_motor_angle, wp_knee_motor_angle
from warp_humanoid.robot.spec import LINKAGE_FIT_FILE, table4

# Nominal design [m] (right leg). Knee, thigh frame at the knee axis: A, C0, D0 as (x, z).
KNEE_NOMINAL = np.array([-0.015, 0.300, -0.034, 0.271, -0.038, -0.032])
# Ankle rods, shank frame at the u-joint: N (x, y, z), crank P0 - N as (x, z), Q (x, y, z).
UPPER_NOMINAL = np.array([-0.010, 0.040, 0.250, -0.030, 0.0177, -0.045, 0.045, -0.020])
LOWER_NOMINAL = np.array([-0.010, -0.040, 0.150, -0.030, 0.0177, -0.045, -0.045, -0.020])
REGULARISATION = 0.3  # rad of residual per m of deviation from the nominal design
DEAD_POINT_MARGIN = 0.92  # keep |cos(NP, NQ)| of Eq. (6) below this over the whole joint box
MARGIN_WEIGHT = 3.0

T4 = table4()
KNEE_Q = np.array([T4["knee_pitch"][k] for k in ("initial", "upper")])
ANKLE_TH0 = T4["ankle_pitch"]["initial"]
TH_LIM = (T4["ankle_pitch"]["lower"], T4["ankle_pitch"]["upper"])
PH_LIM = (T4["ankle_roll"]["lower"], T4["ankle_roll"]["upper"])
# Evaluation points: knee (initial, upper); ankle (initial, then the 4 corners of the box).
ANKLE_PTS = np.array([[ANKLE_TH0, 0.0]] + [[t, p] for t in TH_LIM for p in PH_LIM])
# Grid over the ankle joint box where both rods must stay clear of a dead point.
MARGIN_PTS = np.array([[t, p] for t in np.linspace(*TH_LIM, 9) for p in np.linspace(*PH_LIM, 5)])
N_MARGIN = 2 * len(MARGIN_PTS)


@wp.kernel
def margin_kernel(params: wp.array(dtype=float), pts: wp.array(dtype=wp.vec2), out: wp.array(dtype=float)):
    """cos(NP, NQ) of the upper (first half) and lower rod over the ankle joint grid."""
    i = wp.tid()
    npts = pts.shape[0]
    base = 6
    j = i
    if i >= npts:
        base = 14
        j = i - npts
    n = wp.vec3(params[base + 0], params[base + 1], params[base + 2])
    p = n + wp.vec3(params[base + 3], 0.0, params[base + 4])
    q = wp.vec3(params[base + 5], params[base + 6], params[base + 7])
    out[i] = wp_ankle_cos_npq(pts[j][0], pts[j][1], n, q, wp.length(p - n), wp.length(q - p))


@wp.kernel
def table_kernel(params: wp.array(dtype=float), knee_q: wp.array(dtype=float), ankle_pts: wp.array(dtype=wp.vec2),
                 out: wp.array(dtype=float)):
    """out = [knee Δα at knee_q (2), upper Δα at ankle_pts (5), lower Δα at ankle_pts (5)]."""
    i = wp.tid()
    if i < 2:
        a = wp.vec3(params[0], 0.0, params[1])
        c = wp.vec3(params[2], 0.0, params[3])
        d = wp.vec3(params[4], 0.0, params[5])
        out[i] = wp_knee_motor_angle(knee_q[i], a, c, d)
    else:
        j = i - 2
        base = 6
        if j >= 5:
            j = j - 5
            base = 14
        n = wp.vec3(params[base + 0], params[base + 1], params[base + 2])
        p = n + wp.vec3(params[base + 3], 0.0, params[base + 4])
        q = wp.vec3(params[base + 5], params[base + 6], params[base + 7])
        out[i] = wp_ankle_motor_angle(ankle_pts[j][0], ankle_pts[j][1], n, p, q)


def evaluate(params: np.ndarray, with_jacobian: bool):
    """The 12 table values and (optionally) their Jacobian w.r.t. the 22 parameters, via wp.Tape."""
    p = wp.array(params.astype(np.float64).astype(np.float32), dtype=float, requires_grad=True)
    kq = wp.array(KNEE_Q.astype(np.float32), dtype=float)
    ap = wp.array(ANKLE_PTS.astype(np.float32), dtype=wp.vec2)
    mp = wp.array(MARGIN_PTS.astype(np.float32), dtype=wp.vec2)
    out = wp.zeros(12 + N_MARGIN, dtype=float, requires_grad=True)
    tape = wp.Tape()
    with tape:
        wp.launch(table_kernel, dim=12, inputs=[p, kq, ap, out[:12]])
        wp.launch(margin_kernel, dim=N_MARGIN, inputs=[p, mp, out[12:]])
    vals = out.numpy().astype(np.float64)
    if not with_jacobian:
        return vals, None
    jac = np.zeros((vals.size, params.size))
    for r in range(vals.size):
        seed = np.zeros(vals.size, dtype=np.float32)
        seed[r] = 1.0
        tape.backward(grads={out: wp.array(seed, dtype=float)})
        jac[r] = p.grad.numpy()
        tape.zero()
    return vals, jac


def predicted_table(vals: np.ndarray) -> dict[str, tuple[float, float, float]]:
    """(initial, lower, upper) of each motor from the evaluation points (corners give the range)."""
    up, lo = vals[2:7], vals[7:12]
    return {"knee_motor": (vals[0], 0.0, vals[1]),
            "ankle_upper_motor": (up[0], up[1:].min(), up[1:].max()),
            "ankle_lower_motor": (lo[0], lo[1:].min(), lo[1:].max())}


def residuals(params: np.ndarray, nominal: np.ndarray, with_jacobian: bool = True):
    vals, jac = evaluate(params, with_jacobian)
    pred = predicted_table(vals)
    res, rows = [], []
    knee_t = T4["knee_motor"]
    res += [vals[0] - knee_t["initial"], vals[1] - knee_t["upper"]]
    rows += [0, 1]
    for name, off in (("ankle_upper_motor", 2), ("ankle_lower_motor", 7)):
        t = T4[name]
        block = vals[off + 1:off + 5]
        res += [vals[off] - t["initial"], block.min() - t["lower"], block.max() - t["upper"]]
        rows += [off, off + 1 + int(np.argmin(block)), off + 1 + int(np.argmax(block))]
    cosines = vals[12:]
    over = np.abs(cosines) - DEAD_POINT_MARGIN
    active = over > 0
    res = np.array(res + list(MARGIN_WEIGHT * np.maximum(over, 0.0)) + list(REGULARISATION * (params - nominal)))
    if not with_jacobian:
        return res, pred
    jm = MARGIN_WEIGHT * jac[12:] * (np.sign(cosines) * active)[:, None]
    J = np.vstack([jac[rows], jm, REGULARISATION * np.eye(params.size)])
    return res, J


def levenberg_marquardt(x0: np.ndarray, iters: int = 200) -> np.ndarray:
    x, lam = x0.copy(), 1e-3
    r, J = residuals(x, x0)
    for _ in range(iters):
        H = J.T @ J
        step = np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-12), -J.T @ r)
        x_new = x + step
        r_new, J_new = residuals(x_new, x0)
        if np.all(np.isfinite(r_new)) and r_new @ r_new < r @ r:
            x, r, J, lam = x_new, r_new, J_new, lam * 0.3
            if np.linalg.norm(step) < 1e-10:
                break
        else:
            lam *= 10.0
    return x


def to_geometry(x: np.ndarray) -> dict:
    def rod(v):
        n = v[0:3]
        return {"n_point": n.tolist(), "p_point": np.round(n + np.array([v[3], 0.0, v[4]]), 5).tolist(), "q_point": v[5:8].tolist()}
    return {"knee": {"a_point": x[0:2].tolist(), "c_point": x[2:4].tolist(), "d_point": x[4:6].tolist(), "y": 0.0},
            "ankle_upper": rod(x[6:14]), "ankle_lower": rod(x[14:22])}


@tool_main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="report the committed fit; fail if refitting changes it")
    add_output_argument(ap, "--out", "file", type=Path, help="fit file to write (default: the committed one, rewritten); an "
                    "existing other file is replaced only with --overwrite")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    add_debug_option(ap)
    args = ap.parse_args(argv)
    from warp_humanoid.cli.validate import check_output_file, check_readable_file

    if args.check:
        args.out = check_readable_file(args.out or LINKAGE_FIT_FILE, "--out", "fit file")
    elif args.out is None:
        args.out = LINKAGE_FIT_FILE  # the committed fit is this tool's to regenerate
    else:
        check_output_file(args.out, "--out", args.overwrite)
    wp.config.quiet = True
    wp.init()
    with wp.ScopedDevice("cpu"):
        x0 = np.concatenate([KNEE_NOMINAL, UPPER_NOMINAL, LOWER_NOMINAL])
        x = levenberg_marquardt(x0)
        # round to 0.01 mm: the MJCF and the docs carry these numbers
        x = np.round(x, 5)
        _, pred = residuals(x, x0, with_jacobian=False)
    report = {}
    for name, (i, lo, hi) in pred.items():
        t = T4[name]
        report[name] = {"initial": i, "lower": lo, "upper": hi,
                        "error": max(abs(i - t["initial"]), abs(lo - t["lower"]), abs(hi - t["upper"]))}
    worst = float(np.abs(evaluate(x, False)[0][12:]).max())
    print(f"worst |cos(NP, NQ)| over the ankle joint box: {worst:.3f} (dead point at 1)")
    result = {"geometry": to_geometry(x), "fit": report, "worst_dead_point_cosine": worst,
              "max_error_rad": max(v["error"] for v in report.values()),
              "note": "written by scripts/fit_linkages.py; Table 4 motor entries from the corner evaluations"}
    for name, r in report.items():
        print(f"{name:18s} initial {r['initial']:+.4f} lower {r['lower']:+.4f} upper {r['upper']:+.4f}  max err {r['error']:.4f}")
    print(f"max |error| vs Table 4: {result['max_error_rad']:.4f} rad")
    if args.check:
        old = json.loads(args.out.read_text())
        same = np.allclose(np.concatenate([np.ravel(v) for g in old["geometry"].values() for v in g.values()]),
                           np.concatenate([np.ravel(v) for g in result["geometry"].values() for v in g.values()]), atol=2e-5)
        print("committed fit is", "up to date" if same else "STALE")
        return 0 if same else 1
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
