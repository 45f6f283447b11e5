"""Small things a user reads: no no-CUDA-driver warning on a --device cpu run, and the dispatcher's
and train's --help without reStructuredText's double backticks."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_a_cpu_run_prints_no_cuda_driver_warning(tmp_path):
    """A fresh interpreter (Warp initialises once per process): plot_tracking_functions runs on
    the Warp CPU device."""
    r = subprocess.run([sys.executable, "-m", "warp_humanoid.cli.main", "plot-tracking-functions", "--out",
                        str(tmp_path / "f.png")], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "CUDA driver" not in r.stdout + r.stderr, r.stderr


def test_the_driver_warning_is_dropped_and_other_stderr_kept(capfd, monkeypatch):
    import os

    import warp as wp

    from warp_humanoid.envs import warp_log

    def init():  # what Warp's native init writes to file descriptor 2
        os.write(2, b"Warp CUDA warning: Could not find or load the NVIDIA CUDA driver. GPU execution will not "
                    b"be available.\nsomething else\n")

    monkeypatch.setattr(wp, "init", init)
    monkeypatch.setattr(sys.modules["warp._src.context"], "runtime", None)
    capfd.readouterr()
    warp_log.init_warp_without_driver_warning()
    err = capfd.readouterr().err
    assert "CUDA driver" not in err and "something else" in err


@pytest.mark.parametrize("argv", [["--help"], ["train", "--help"]])
def test_help_has_no_double_backticks(argv, capsys):
    from warp_humanoid.cli.main import main

    try:
        main(argv)
    except SystemExit:
        pass
    out = capsys.readouterr().out
    assert "usage" in out.lower() and "``" not in out, out
