"""The cold-start compile in worker processes (``warp_humanoid.envs.precompile``), on the CPU."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import warp as wp

from warp_humanoid.envs import precompile as pc
from warp_humanoid.envs.registry import make_task_config


@wp.kernel
def _write_one(out: wp.array(dtype=wp.int32)):
    out[wp.tid()] = 1


def test_recording_records_the_module_and_runs_no_kernel():
    """Under the recorder a launch notes (module, device, block_dim) and writes nothing; a
    ``capture_while`` body runs once (its host loop would wait on a condition no kernel writes);
    afterwards launches run again."""
    with wp.ScopedDevice("cpu"):
        out = wp.zeros(4, dtype=wp.int32)
        cond = wp.ones(1, dtype=wp.int32)
        calls = []
        with pc.recording_module_loads() as records:
            wp.launch(_write_one, 4, outputs=[out])
            wp.capture_while(cond, lambda: calls.append(1))
        assert [(m.name, str(d)) for m, d, _ in records] == [(_write_one.module.name, "cpu")]
        assert calls == [1]
        np.testing.assert_array_equal(out.numpy(), 0)
        wp.launch(_write_one, 4, outputs=[out])
        np.testing.assert_array_equal(out.numpy(), 1)


def test_suggested_block_size_is_a_recorded_load_on_cuda():
    """On CUDA Warp's ``get_suggested_block_size`` loads the kernel's module and raises when the
    recording ``load`` returns None (mujoco_warp calls it in every step), so the recorder notes
    that load (default block size) and returns positive numbers; on the CPU Warp's own answer
    stands, (1, 1), and nothing is recorded. Afterwards Warp's function is back."""
    fake_cuda = SimpleNamespace(is_cuda=True, sm_count=132)
    records, asked = [], []
    got = pc.suggested_block_size_unloaded(_write_one, fake_cuda, records, lambda k, d: asked.append(d))
    assert got == (_write_one.module.options["block_dim"], 132)
    assert records == [(_write_one.module, fake_cuda, None)] and asked == []
    warp_own = wp.get_suggested_block_size
    with wp.ScopedDevice("cpu"), pc.recording_module_loads() as records:
        assert wp.get_suggested_block_size is not warp_own
        assert wp.get_suggested_block_size(_write_one, "cpu") == (1, 1)
        assert records == []
    assert wp.get_suggested_block_size is warp_own


@pytest.mark.skipif(not wp.is_cuda_available(), reason="needs a CUDA GPU")
def test_recording_the_environment_on_cuda():
    """The recording that a worker does runs through a CUDA environment's build, reset and step
    (Warp's CUDA-only paths included) and finds the broadphase module twice: once for its launch,
    once for the occupancy query."""
    cfg = make_task_config("wbc_varying", num_envs=64)
    items = pc.record_env_modules(cfg, "cuda:0")
    names = [m.name for m, _ in items]
    assert len(items) >= 50
    assert sum("_nxn_broadphase" in n for n in names) >= 2, names


def test_stamp_names_what_decides_the_modules():
    base = make_task_config("wbc_varying", num_envs=64)
    same = make_task_config("wbc_varying", num_envs=64, seed=7)
    other = make_task_config("wbc_varying", num_envs=64, nconmax=20)
    assert pc.stamp_path(base, "cpu") == pc.stamp_path(same, "cpu")    # the seed decides no kernel
    assert pc.stamp_path(base, "cpu") != pc.stamp_path(other, "cpu")
    assert pc.stamp_path(base, "cpu").parent == pc.Path(wp.config.kernel_cache_dir) / pc._STAMP_DIR
    assert pc.precompile_env_modules(base, "cpu") is None              # CUDA only
    with pytest.raises(ValueError, match="workers must be an int >= 1"):
        pc.compile_in_workers(base, "cpu", 0)


_COLD_START = """
import json, os, sys
import torch, warp as wp
from warp_humanoid import make_env
from warp_humanoid.envs.precompile import compile_in_workers
from warp_humanoid.envs.registry import make_task_config
wp.config.quiet = True
wp.init()   # sets wp.config.kernel_cache_dir (None before)
summary = compile_in_workers(make_task_config("wbc_varying", num_envs=4), "cpu", 2)
assert wp.config.kernel_cache_dir.startswith(os.environ["WARP_CACHE_PATH"])
before = set(os.listdir(wp.config.kernel_cache_dir))
env = make_env("wbc_varying", 4, "cpu")
env.reset()
env.step(torch.zeros(env.num_envs, env.num_actions))
print(json.dumps({"summary": summary, "new": sorted(set(os.listdir(wp.config.kernel_cache_dir)) - before)}))
"""


def test_workers_compile_every_module_the_environment_launches(tmp_path):
    """With an empty kernel cache (``WARP_CACHE_PATH`` of a fresh directory), two workers compile
    the modules; then building the environment, a reset and a step in another process add nothing
    to the cache: the recording missed no module. (About 30 s on the 2-core CI machine.)"""
    env = dict(os.environ, WARP_CACHE_PATH=str(tmp_path / "cache"))
    done = subprocess.run([sys.executable, "-c", _COLD_START], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    summary = result["summary"]
    assert summary["errors"] == []
    assert summary["recorded"] >= 40 and summary["modules"] == summary["recorded"]
    assert result["new"] == [], f"compiled after the workers: {result['new']}"


def test_workers_past_the_timeout_are_killed_and_reported():
    """A worker that does not finish (here: 0.2 s is too short to import Warp) is killed, and
    the summary reports it instead of the caller waiting on it."""
    cfg = make_task_config("wbc_varying", num_envs=4)
    summary = pc.compile_in_workers(cfg, "cpu", 2, timeout_s=0.2)
    assert summary["modules"] == 0 and len(summary["errors"]) == 2
    assert all("killed after the timeout" in e for e in summary["errors"])
    with pytest.raises(ValueError, match="timeout_s must be > 0"):
        pc.compile_in_workers(cfg, "cpu", 1, timeout_s=0)
