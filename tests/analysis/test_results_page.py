"""docs/results.md is what scripts/render_results.py renders from the committed JSON."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from warp_humanoid.analysis.results_page import OUTPUT, ROOT, TABLES, TEMPLATE, render_results


def test_committed_page_is_current():
    committed = (ROOT / OUTPUT).read_text()
    assert committed == render_results(ROOT), "docs/results.md is stale: run python scripts/render_results.py"


def test_every_table_is_placed_once():
    text = (ROOT / TEMPLATE).read_text()
    for name in TABLES:
        assert text.count("{{" + name + "}}") == 1, name


def _copy_inputs(tmp_path: Path) -> Path:
    for rel in ("docs/data", "policies"):
        shutil.copytree(ROOT / rel, tmp_path / rel, ignore=shutil.ignore_patterns("*.pt", "*.onnx", "*.png"))
    (tmp_path / TEMPLATE).write_text((ROOT / TEMPLATE).read_text())
    return tmp_path


def _rewrite_json(root: Path, rel: str, change) -> None:
    """Apply ``change`` (a function that edits the parsed data in place) to the JSON file ``rel``."""
    path = root / rel
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def test_missing_metrics_key_names_file_and_key(tmp_path):
    root = _copy_inputs(tmp_path)
    _rewrite_json(root, "policies/wbc6/metrics.json", lambda m: m["pelvis"].pop("yaw_rms_deg"))
    with pytest.raises(ValueError, match=r"policies/wbc6/metrics.json has no key 'pelvis.yaw_rms_deg'"):
        render_results(root)


def test_missing_data_file_is_named(tmp_path):
    root = _copy_inputs(tmp_path)
    (root / "docs/data/fig23_kinematics.json").unlink()
    with pytest.raises(ValueError, match="missing data file docs/data/fig23_kinematics.json"):
        render_results(root)


def test_unknown_placeholder_is_refused(tmp_path):
    root = _copy_inputs(tmp_path)
    (root / TEMPLATE).write_text("{{no_such_table}}\n")
    with pytest.raises(ValueError, match="unknown table 'no_such_table'"):
        render_results(root)


def test_renderer_imports_neither_warp_nor_torch():
    import subprocess
    import sys
    code = ("import sys; import warp_humanoid.analysis.results_page as r; r.render_results(); "
            "assert 'warp' not in sys.modules and 'torch' not in sys.modules, sorted(m for m in sys.modules if m in ('warp', 'torch'))")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def _physics_cell(root: Path, label: str, engine: str) -> list[str]:
    """The cells of one row of the physics-rate table."""
    from warp_humanoid.analysis.results_page import _Data, table_physics_rate
    for line in table_physics_rate(_Data(root)).splitlines():
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        if cells[0] == label and cells[1].startswith(engine):
            return cells
    raise AssertionError(f"no row {label} / {engine}")


def _edit(path: Path, edit) -> None:
    m = json.loads(path.read_text())
    edit(m)
    path.write_text(json.dumps(m))


def _meets_all(m: dict, pelvis_deg: float = 3.0) -> None:
    """An evaluation that meets every physics-rate target (pelvis at ``pelvis_deg``)."""
    pr = m["physics_rate"]
    m["velocity"]["segments"][0]["mean_vx"] = m["velocity"]["segments"][0]["cmd"] + 0.14
    pr["torque"]["limit_step_fraction"] = 0.01
    m["pelvis"]["roll_rms_deg"] = m["pelvis"]["pitch_rms_deg"] = pelvis_deg
    pr["contact"]["touchdown_frequency_hz"] = {"left": 2.05, "right": 1.95}
    m["gait"]["clock_agreement"] = {"left": 0.85, "right": 0.9}
    pr["contact"]["stance_touchdowns"] = {"left": 0, "right": 0}
    pr["contact"]["aerial_fraction"] = 0.01


def test_physics_rate_targets_at_their_bounds_and_beyond(tmp_path):
    root = _copy_inputs(tmp_path)
    path = root / "policies/sym10/metrics_mujoco.json"
    _edit(path, _meets_all)
    assert _physics_cell(root, "`sym10`", "C MuJoCo")[-1] == "all 7"

    def miss(m):
        m["physics_rate"]["torque"]["limit_step_fraction"] = 0.011
        m["pelvis"]["pitch_rms_deg"] = 3.01
        m["physics_rate"]["contact"]["touchdown_frequency_hz"]["right"] = 4.0
        m["physics_rate"]["contact"]["stance_touchdowns"]["right"] = 1
        m["physics_rate"]["contact"]["aerial_fraction"] = 0.0
    _edit(path, miss)
    cells = _physics_cell(root, "`sym10`", "C MuJoCo")
    assert cells[-1] == "2 of 7 (missed: limit, pelvis, 2 Hz, stance touchdowns, aerial)"
    assert cells[2] == "1.1 %" and cells[7] == "0 / 1"


def test_envelope_hits_column_reads_step_fraction_and_marks_missing(tmp_path):
    """The envelope column shows physics_rate.torque.envelope_hits.step_fraction, next to the
    limit column and independent of it; a dash where the evaluation recorded no envelope hits."""
    root = _copy_inputs(tmp_path)
    path = root / "policies/sym10/metrics_mujoco.json"

    def hits(m):
        m["physics_rate"]["torque"]["limit_step_fraction"] = 0.05
        m["physics_rate"]["torque"]["envelope_hits"] = {"step_fraction": 0.1234, "max_ratio": 1.5, "motors": {}}
    _edit(path, hits)
    cells = _physics_cell(root, "`sym10`", "C MuJoCo")
    assert cells[2:4] == ["5.0 %", "12.3 %"], cells
    _edit(path, lambda m: m["physics_rate"]["torque"].update(envelope_hits=None))
    assert _physics_cell(root, "`sym10`", "C MuJoCo")[3] == "—"
    _edit(path, lambda m: m["physics_rate"]["torque"].pop("envelope_hits"))
    assert _physics_cell(root, "`sym10`", "C MuJoCo")[3] == "—"


def test_motor_envelope_table_is_generated_from_the_envelopes():
    from warp_humanoid.analysis.results_page import _Data, table_motor_envelopes
    from warp_humanoid.robot.motors import ASSUMED_ENVELOPES, TorqueSpeedEnvelope
    lines = table_motor_envelopes(_Data(ROOT), {"knee_motor": TorqueSpeedEnvelope(250.0, 7.5, 15.0)}).splitlines()
    assert lines[2] == "| `knee_motor` | 250 | 7.5 | 15 |", lines
    page = (ROOT / OUTPUT).read_text()
    for joint, e in ASSUMED_ENVELOPES.items():
        assert f"| `{joint}` | {e.peak_torque:g} | {e.knee_speed:g} | {e.no_load_speed:g} |" in page, joint


def test_standing_drift_is_a_velocity_target(tmp_path):
    root = _copy_inputs(tmp_path)
    rel = "policies/wbc_varying/metrics_mujoco_wbc_varying_b.json"

    def drift(v):
        def edit(m):
            _meets_all(m, pelvis_deg=2.0)
            for s in m["velocity"]["segments"]:
                s["mean_vx"] = s["cmd"] + (v if abs(s["cmd"]) < 1e-6 else 0.0)
        return edit
    _edit(root / rel, drift(0.03))
    assert _physics_cell(root, "`wbc_varying` on b", "C MuJoCo")[-1] == "all 6"
    _edit(root / rel, drift(0.031))
    assert _physics_cell(root, "`wbc_varying` on b", "C MuJoCo")[-1] == "5 of 6 (missed: velocity)"


def test_evaluation_without_physics_rate_is_marked(tmp_path):
    root = _copy_inputs(tmp_path)
    _edit(root / "policies/sym6/metrics.json", lambda m: m.pop("physics_rate", None))
    cells = _physics_cell(root, "`sym6`", "MuJoCo-Warp")
    assert cells[-1] == "not recorded at 1 ms" and cells[2] == cells[3] == "—"


def test_robustness_table_reads_both_engines_and_refuses_mismatched_rows(tmp_path):
    """The robustness table shows each engine's survival of every test perturbation, and refuses
    two engines' files whose perturbations differ."""
    root = _copy_inputs(tmp_path)
    warp = root / "policies/wbc_varying/robustness_warp.json"
    _edit(warp, lambda m: m["rows"]["kp_-30"].update(survival=0.25))
    page = render_results(root)
    row = next(line for line in page.splitlines() if line.startswith("| `kp_-30`"))
    assert row.split(" | ")[1] == "25 %", row  # the Warp cell changed, the C MuJoCo one did not
    mujoco = json.loads((root / "policies/wbc_varying/robustness_mujoco.json").read_text())
    assert row.split(" | ")[5] == f"{100 * mujoco['rows']['kp_-30']['survival']:.0f} %", row
    _edit(warp, lambda m: m["rows"].pop("latency_30ms"))
    with pytest.raises(ValueError, match=r"robustness_mujoco.json has the perturbations .*, not "):
        render_results(root)


def test_terrain_table_judges_each_report_by_the_terrain_targets(tmp_path):
    """One policy's report on the 10 deg up-slope: its row shows the 2 / 4 / 6 km/h errors and the
    loop gap, and meets the slope's targets only while the 4 km/h segment is within 0.2 m/s."""
    from warp_humanoid.analysis.results_page import TERRAIN_DIR, _Data, table_terrain

    segs = [{"cmd": c / 3.6, "mean_vx": c / 3.6 + e} for c, e in ((0, 0.01), (2, -0.05), (4, -0.15), (6, -0.4))]
    report = {"terrain": "slope_up_10deg", "engine": "mujoco", "survival": 1.0, "velocity": segs,
              "gait_metrics": {"num_worlds": 8}, "pelvis_tilt_deg": {"roll_rms_deg": 1.23, "pitch_rms_deg": 2.5},
              "loop_residual_m": {"whole_rollout": 8e-4}}
    path = tmp_path / TERRAIN_DIR / "p" / "slope_up_10deg.json"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(report))
    (row,) = table_terrain(_Data(tmp_path)).splitlines()[2:]
    assert row == ("| `p` | slope_up_10deg | heightfield | C MuJoCo | 8 | 100 % | 0.05 / 0.15 / 0.40 | 1.2 / 2.5 | 0.80 "
                   "| yes |")
    boxes = tmp_path / TERRAIN_DIR / "p" / "slope_up_10deg_boxes.json"
    segs[2]["mean_vx"] -= 0.1
    boxes.write_text(json.dumps({**report, "geometry": "boxes"}))
    rows = table_terrain(_Data(tmp_path)).splitlines()[2:]
    assert [r.split(" | ")[2] for r in rows] == ["heightfield", "boxes"]     # the preset's ground first
    assert rows[0].endswith("| yes |") and rows[1].endswith("| **no** |")
    # the MuJoCo-Warp file of the same terrain, then the control (no target), after the test terrains
    (tmp_path / TERRAIN_DIR / "p" / "slope_up_10deg_warp.json").write_text(json.dumps({**report, "engine": "warp"}))
    (tmp_path / TERRAIN_DIR / "p" / "flat_heightfield.json").write_text(json.dumps({**report, "terrain": "flat"}))
    rows = table_terrain(_Data(tmp_path)).splitlines()[2:]
    assert [tuple(r.split(" | ")[1:4]) for r in rows] == [
        ("slope_up_10deg", "heightfield", "C MuJoCo"), ("slope_up_10deg", "heightfield", "MuJoCo-Warp"),
        ("slope_up_10deg", "boxes", "C MuJoCo"), ("flat_heightfield", "heightfield", "C MuJoCo")]
    assert rows[1].endswith("| 0.05 / 0.25 / 0.40 | 1.2 / 2.5 | 0.80 | **no** |") and rows[3].endswith("| — |")
    (tmp_path / TERRAIN_DIR / "p" / "slope_up_10deg_warp.json").write_text(json.dumps(report))   # a C MuJoCo file
    with pytest.raises(ValueError, match=r"slope_up_10deg_warp.json is a mujoco evaluation, but its name says"):
        table_terrain(_Data(tmp_path))


def test_step_robustness_counts_the_targets_of_each_step(tmp_path):
    """One row per committed policy: the targets judged at 1 ms, at 0.5 ms and at the training step,
    each counted from its ``@<step>`` keys; a policy trained at 1 ms has no third step."""
    from warp_humanoid.analysis.results_page import STEP_ROBUSTNESS, _Data, table_step_robustness

    def c(met):
        return {"value": 0.0, "bound": 0.1, "sense": "<=", "met": met}

    rows = [{"task": "sym6", "targets": {"segments@1ms": c(True), "pelvis@1ms": c(True), "segments@0.5ms": c(False),
                                         "pelvis@0.5ms": c(True)}},
            {"task": "sym10_limits", "targets": {"segments@1ms": c(True), "segments@0.5ms": c(True),
                                                 "segments@2.5ms": c(False), "survival@2.5ms": c(False)}}]
    (tmp_path / STEP_ROBUSTNESS).parent.mkdir(parents=True)
    (tmp_path / STEP_ROBUSTNESS).write_text(json.dumps({"rows": rows}))
    lines = table_step_robustness(_Data(tmp_path)).splitlines()
    assert lines[2] == "| `sym10_limits` | 1/1 | 1/1 | 2.5ms: 0/2 | `segments@2.5ms`, `survival@2.5ms` |"
    assert lines[3] == "| `sym6` | 2/2 | 1/2 | 1 ms (above) | `segments@0.5ms` |"
    rows[0]["targets"].update({"segments@2.5ms": c(True), "segments@5ms": c(True)})   # a fourth step: refused
    (tmp_path / STEP_ROBUSTNESS).write_text(json.dumps({"rows": rows}))
    with pytest.raises(ValueError, match="sym6 is judged at 2.5ms, 5ms besides 1ms, 0.5ms"):
        table_step_robustness(_Data(tmp_path))


def test_step_robustness_has_a_row_for_every_committed_policy():
    """The three-step table covers every policy in ``policies/`` (issue 44: every committed policy at
    1 ms, 0.5 ms and its training step), each at those three steps."""
    from warp_humanoid.analysis.results_page import STEP_ROBUSTNESS

    rows = {r["task"]: r for r in json.loads((ROOT / STEP_ROBUSTNESS).read_text())["rows"]}
    committed = {p.parent.name for p in (ROOT / "policies").glob("*/policy.onnx")}
    assert committed - set(rows) == set(), "no three-step row"
    for task in committed:
        steps = {k.rpartition("@")[2] for k in rows[task]["targets"]}
        assert {"1ms", "0.5ms"} < steps, (task, steps)


def test_robust_side_by_side_refuses_tables_of_different_perturbations(tmp_path):
    root = _copy_inputs(tmp_path)
    _rewrite_json(root, "policies/sym6_robust/robustness_mujoco_sym6_robust.json", lambda t: t["rows"].pop("kp_-30"))
    with pytest.raises(ValueError, match=r"robustness_mujoco_sym6_robust.json has the perturbations .*, not "):
        render_results(root)


def test_sweeps_table_marks_the_run_of_the_readmes_commit_when_two_sweeps_share_a_run_name(tmp_path):
    """A sweep continued from another keeps its run names: the README's commit (``+dirty`` aside)
    decides which sweep's row ``policies/<task>/`` came from, and only that row is marked (not the
    later sweep's committed baseline, the same policy evaluated again)."""
    import json

    from warp_humanoid.analysis.results_page import SWEEPS_DIR, _Data, table_sweeps

    def row(run, source, commit, rank):
        return {"rank": rank, "run": run, "task": "t", "steps": None if source == "committed" else 4e7,
                "commit": commit, "source": source, "targets_met": 1, "targets_total": 2, "score": 0.5,
                "targets": {"a": {"met": True}, "b": {"met": False}}}

    (tmp_path / SWEEPS_DIR).mkdir(parents=True)
    (tmp_path / SWEEPS_DIR / "first.json").write_text(json.dumps({"rows": [row("t_s2", "sweep", "aaa1111+dirty", 1)]}))
    (tmp_path / SWEEPS_DIR / "later.json").write_text(json.dumps(
        {"rows": [row("committed_t", "committed", None, 1), row("t_s2", "sweep", "bbb2222", 2)]}))
    (tmp_path / "policies" / "t").mkdir(parents=True)
    (tmp_path / "policies" / "t" / "README.md").write_text("Promoted: run `t_s2` ranked first; commit aaa1111.\n")
    def marks() -> dict:
        """(leaderboard, run) -> the committed cell of each table row."""
        return {(cells[0], cells[3]): cells[-1] for cells in
                ([c.strip() for c in line.strip("|").split("|")] for line in table_sweeps(_Data(tmp_path)).splitlines()[2:])}

    assert marks() == {("`first`", "`t_s2`"): "yes", ("`later`", "`committed_t`"): "**no**",
                     ("`later`", "`t_s2`"): "**no**"}
    (tmp_path / "policies" / "t" / "README.md").write_text("Committed by hand.\n")   # from no listed sweep
    assert marks()[("`later`", "`committed_t`")] == "yes" and marks()[("`first`", "`t_s2`")] == "**no**"
