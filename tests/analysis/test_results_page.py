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


def test_missing_metrics_key_names_file_and_key(tmp_path):
    root = _copy_inputs(tmp_path)
    path = root / "policies/wbc6/metrics.json"
    m = json.loads(path.read_text())
    del m["pelvis"]["yaw_rms_deg"]
    path.write_text(json.dumps(m))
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
