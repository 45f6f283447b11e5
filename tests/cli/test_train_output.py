"""What a training prints, read from a tiny CPU training run in this process (sym6, 2 worlds,
8 steps per iteration): one compact line per iteration, no ANSI codes or model printout when
stdout is not a terminal, a summary at the end, --resume's loaded checkpoint and continued step
count, RSL-RL's block behind --verbose, and what Ctrl-C during the first collection saved."""

from __future__ import annotations

import signal

import pytest

TINY = ["--task", "sym6", "--num-envs", "2", "--device", "cpu", "--ppo", "num_steps_per_env=8",
        "num_mini_batches=1", "save_interval=1"]
STEPS_PER_ITERATION = 2 * 8


@pytest.fixture
def train(script, capsys):
    """``train(*argv) -> (status, stdout)``: train's main in this process, signal handlers restored."""
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def run(*argv):
        capsys.readouterr()
        try:
            status = script("train").main([*TINY, *map(str, argv)])
        finally:
            for s, h in handlers.items():
                signal.signal(s, h)
        return status, capsys.readouterr().out

    return run


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    return tmp_path_factory.mktemp("run")


def iteration_lines(out: str) -> list[str]:
    return [line for line in out.splitlines() if line.startswith("[train] it ")]


def test_one_compact_line_per_iteration_and_a_summary(train, first_run):
    status, out = train("--max-iterations", 2, "--log-dir", first_run, "--overwrite")
    assert status == 0, out
    lines = iteration_lines(out)
    assert len(lines) == 2, out
    assert lines[0].startswith("[train] it 0/1 | 16 steps | ") and "steps/s" in lines[0] and "reward" in lines[0]
    assert "ep len" in lines[0] and "ETA " in lines[0]
    assert "\x1b[" not in out, "ANSI escape codes on a stdout that is no terminal"
    assert "Learning iteration" not in out and "Actor Model" not in out and "MLPModel" not in out
    assert len(out.splitlines()) < 15, out
    last = out.splitlines()[-1]
    assert last.startswith("[train] finished: 32 steps; 2 checkpoints in ") and "model_0.pt, model_1.pt" in last
    assert "wall time " in last and ("best mean reward" in last or "no episode ended" in last)


def test_resume_names_its_checkpoint_and_continues_the_step_count(train, first_run, tmp_path):
    status, out = train("--max-iterations", 1, "--log-dir", tmp_path / "resumed", "--resume", first_run / "model_1.pt")
    assert status == 0, out
    assert f"[train] --resume: loaded {first_run / 'model_1.pt'} (iteration 1, 32 steps); continuing at iteration 2" \
        in out
    (line,) = iteration_lines(out)
    assert line.startswith(f"[train] it 2/2 | {3 * STEPS_PER_ITERATION} steps | "), line


def test_verbose_shows_rsl_rls_block_without_escape_codes(train, tmp_path):
    status, out = train("--max-iterations", 1, "--log-dir", tmp_path, "--verbose")
    assert status == 0, out
    assert "Learning iteration 0/1" in out and "Actor Model" in out
    assert "\x1b[" not in out and not iteration_lines(out)


def test_ctrl_c_during_the_first_collection_says_model_0_is_untrained(train, tmp_path, monkeypatch):
    from warp_humanoid.envs.vec_env import HumanoidVecEnv

    def interrupted(self, actions):
        raise KeyboardInterrupt

    monkeypatch.setattr(HumanoidVecEnv, "step", interrupted)
    status, out = train("--max-iterations", 2, "--log-dir", tmp_path)
    assert status == 128 + signal.SIGINT, out
    assert f"saved {tmp_path / 'model_0.pt'} (the untrained policy: interrupted before the first iteration ended)" \
        in out
    assert out.splitlines()[-1].startswith("[train] stopped: 0 steps; 1 checkpoint in "), out
    assert "first collection (8 steps) done" not in out, out
    assert (tmp_path / "model_0.pt").is_file()


def test_the_compact_line_shows_the_largest_reward_terms():
    from warp_humanoid.rl.train_log import compact_line

    line = compact_line(4, 10, 12_288, 2345.6, -1.5, 123.4,
                        {"velocity_tracking": 0.52, "power": -0.01, "alive": 0.0, "orientation": -0.2,
                         "termination": -0.6}, 75.0)
    assert line == ("[train] it 4/9 | 12,288 steps | 2,346 steps/s | reward -1.5 | ep len 123 | "
                    "termination -0.6 velocity_tracking +0.52 orientation -0.2 | ETA 0:01:15")


def test_the_compact_line_shows_a_curriculum_level_before_the_eta():
    from warp_humanoid.rl.train_log import compact_line

    line = compact_line(4, 10, 12_288, 2345.6, None, None, {}, 75.0, {"terrain_level": 2.3125})
    assert line == ("[train] it 4/9 | 12,288 steps | 2,346 steps/s | reward - | ep len - | "
                    "terrain_level 2.31 | ETA 0:01:15")


def test_resume_continues_the_terrain_curriculum_where_the_checkpoint_left_it(train, tmp_path):
    """A checkpoint keeps every world's terrain level (``infos``); --resume restarts the worlds at
    those levels, and the resumed run's checkpoints keep them (no episode ends in 8 steps here)."""
    import torch

    from warp_humanoid.rl.runner import CURRICULUM_KEY

    status, out = train("--max-iterations", 1, "--log-dir", tmp_path / "a", "--env", "terrain=training")
    assert status == 0, out
    ckpt = torch.load(tmp_path / "a" / "model_0.pt", weights_only=False)
    assert ckpt["infos"][CURRICULUM_KEY] == [0, 1]          # initial_levels of 2 worlds
    ckpt["infos"][CURRICULUM_KEY] = [4, 7]                   # as if the curriculum had moved them
    torch.save(ckpt, tmp_path / "a" / "model_0.pt")
    status, out = train("--max-iterations", 1, "--log-dir", tmp_path / "b", "--resume", tmp_path / "a" / "model_0.pt",
                        "--env", "terrain=training")
    assert status == 0, out
    assert "terrain levels restored (mean 5.50)" in out
    resumed = torch.load(tmp_path / "b" / "model_1.pt", weights_only=False)
    assert resumed["infos"][CURRICULUM_KEY] == [4, 7]
