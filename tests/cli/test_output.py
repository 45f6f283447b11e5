"""What a run prints: no Warp module-load lines unless --verbose, and progress from the start.
Fresh interpreters (the output of a whole process is the subject)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MODULE_LOAD = "load on device"


def test_a_cpu_training_shows_progress_within_10_s_and_no_module_load_lines(tmp_path):
    cmd = [sys.executable, "-u", str(ROOT / "scripts/train.py"), "--task", "sym6", "--num-envs", "2",
           "--max-iterations", "1", "--device", "cpu", "--log-dir", str(tmp_path / "run"), "--ppo",
           "num_steps_per_env=8", "num_mini_batches=1"]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "WARP_HUMANOID_DEBUG": ""})
    first_progress, lines = None, []
    for line in proc.stdout:
        lines.append(line)
        if first_progress is None and line.startswith("[train]"):
            first_progress = time.monotonic() - t0
    assert proc.wait(timeout=600) == 0, "".join(lines)
    text = "".join(lines)
    assert first_progress is not None and first_progress < 10.0, (first_progress, text)
    assert text.startswith("[train] importing PyTorch")  # before the seconds of torch, Warp, mujoco_warp imports
    assert "building the environment" in text and "first collection" in text
    assert MODULE_LOAD not in text, text
    assert "Could not find git repository" not in text
    assert "[train] it 0/0 | 16 steps | " in text and "Learning iteration" not in text  # one line, not rsl_rl's block


def test_verbose_shows_the_module_load_lines(tmp_path):
    def run(*extra):
        r = subprocess.run([sys.executable, str(ROOT / "scripts/plot_tracking_functions.py"), "--out",
                            str(tmp_path / f"f{len(extra)}.png"), *extra], cwd=ROOT, capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
        return r.stdout + r.stderr

    assert MODULE_LOAD not in run()
    assert MODULE_LOAD in run("--verbose")
