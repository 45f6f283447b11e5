"""What the keyboard drive prints, read from drive_keyboard in this process with scripted keys (the
drive runs in real time, so each case lasts about a second): no-viewer note, status lines with the
command next to the measurement, one hint per unknown key, falls with their reset, the summary
(also after Ctrl-C); and --video with --drive, as a command (MuJoCo's GL backend is chosen at import)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from warp_humanoid.cli.drive import drive_keyboard
from warp_humanoid.cli.drive_status import gait_frequency

ROOT = Path(__file__).resolve().parents[2]
OMNI = str(ROOT / "policies/wbc_omni/policy.onnx")


def scripted(*batches):
    """A ``keys`` callable returning one batch per call, then nothing; a batch that is an
    exception is raised."""
    pending = list(batches)

    def keys():
        batch = pending.pop(0) if pending else []
        if isinstance(batch, BaseException):
            raise batch
        return batch

    return keys


def test_status_lines_hints_and_summary(capsys):
    frames = drive_keyboard(OMNI, duration_s=1.0, keys=scripted(["up", "x", "x"], ["z"]))
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert len(frames) == 40
    assert any(line.startswith("[drive] no viewer (no display)") for line in lines), out
    status = [line for line in lines if line.startswith("[drive] t ")]
    assert len(status) == 4, out  # every 0.25 s of the 1 s drive
    assert "| command v_x +0.10 v_y +0.00 m/s, yaw rate +0.00 rad/s | measured v_x " in status[-1]
    assert " Hz | alive" in status[-1]
    assert sum("'x' does nothing" in line for line in lines) == 1 and sum("'z' does nothing" in line for line in lines) == 1
    assert lines[-1].startswith("[drive] ended after 1.0 s: 0 falls, 1 command change; mean |error| v_x "), out
    assert "\x1b[" not in out  # not a terminal: plain lines


def test_ctrl_c_ends_with_a_summary(capsys):
    drive_keyboard(OMNI, duration_s=5.0, keys=scripted(*([[]] * 10), KeyboardInterrupt()))
    out = capsys.readouterr().out
    assert out.splitlines()[-1].startswith("[drive] stopped by Ctrl-C after 0.2 s: 0 falls, 0 command changes"), out


def test_a_fall_is_reported_and_reset(capsys, monkeypatch):
    from warp_humanoid.deploy.sim2sim import MujocoEpisode

    real, fell = MujocoEpisode.termination, []

    def termination(self):
        if self.steps == 8 and not fell:
            fell.append(self.time)
            return "pitch"
        return real(self)

    monkeypatch.setattr(MujocoEpisode, "termination", termination)
    drive_keyboard(OMNI, duration_s=0.5, keys=scripted())
    out = capsys.readouterr().out
    assert "[drive] FALLEN (pitch) at t = 0.20 s: reset to standing" in out, out
    assert "1 fall (pitch x1)" in out.splitlines()[-1]


def test_gait_frequency_of_a_2_hz_contact_pattern():
    dt = 0.025
    t = np.arange(120) * dt
    left = (t % 0.5) < 0.25
    assert gait_frequency(np.stack([left, ~left], axis=1), dt) == pytest.approx(2.0)
    assert gait_frequency(np.ones((40, 2), dtype=bool), dt) is None


def test_video_with_the_keyboard_drive(tmp_path):
    """Without a display play picks MuJoCo's headless GL backend itself (no MUJOCO_GL needed)."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    video = tmp_path / "new" / "drive.mp4"
    r = subprocess.run([sys.executable, "-m", "warp_humanoid.cli.main", "play", "--task", "wbc_omni", "--checkpoint",
                        OMNI, "--drive", "keyboard", "--duration", "1", "--video", str(video)], cwd=ROOT, env=env,
                       stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=300)
    if r.returncode == 2 and "offscreen renderer cannot run here" in r.stderr:
        pytest.skip(f"no headless OpenGL backend for MuJoCo here: {r.stderr.strip()[-200:]}")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "no keys (stdin is no terminal)" in r.stdout and f"[drive] wrote {video}" in r.stdout
    assert video.stat().st_size > 1000


def test_video_is_refused_before_the_drive_without_a_renderer(script_error, monkeypatch, tmp_path):
    import warp_humanoid.analysis.video as video

    monkeypatch.setattr(video, "offscreen_rendering_problem", lambda: "FatalError: no OpenGL")
    err = script_error("play", "--task", "wbc_omni", "--checkpoint", OMNI, "--drive", "keyboard", "--video",
                       tmp_path / "d.mp4")
    assert err.startswith("error: --video: MuJoCo's offscreen renderer cannot run here (FatalError: no OpenGL)")
