"""Tasks, training (RSL-RL PPO), resume, play/export and their errors, on the Warp CPU device."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import tasks
from warp_humanoid import make_env
from warp_humanoid.envs.registry import make_task_config, task_names
from warp_humanoid.deploy.policy_io import export_policy, load_policy
from warp_humanoid.analysis.rollout import torch_policy
from warp_humanoid.rl.presets import get_preset
from warp_humanoid.rl.runner import Runner, train_config

ROOT = Path(__file__).resolve().parents[2]
TASK_TABLE = {"sym6", "sym6_noclock", "sym10_exp2", "sym10_exp05", "sym10_min", "sym10", "wbc6", "wbc10",
              "wbc_varying_a", "wbc_varying_b", "wbc_varying_c", "wbc_varying_d", "wbc_varying"}


def run_script(*args, check=True) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    if check and r.returncode != 0:
        raise AssertionError(f"{args} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return r


def test_task_table_is_registered_with_descriptions(script, capsys):
    assert TASK_TABLE <= set(task_names())
    capsys.readouterr()
    assert script("train").main(["--list-tasks"]) == 0
    out = capsys.readouterr().out
    for name in TASK_TABLE:
        line = next(l for l in out.splitlines() if l.split()[0] == name)
        assert len(line.split()) > 3  # name + a one-line description


@pytest.mark.parametrize("task", sorted(TASK_TABLE))
def test_every_task_builds_and_steps(task):
    env = make_env(task, 2, "cpu")
    spec = {s.name: s for s in tasks.SCENARIOS}[task]
    assert env.cfg.variant == spec.variant and env.cfg.reward.tracking == spec.tracking
    assert env.num_obs == {("legs", True): 50, ("legs", False): 48, ("wbc", True): 56, ("wbc", False): 54}[
        (spec.variant, spec.clock)]
    obs, rew, done, extras = env.step(torch.zeros(2, env.num_actions))
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    firsts = [sched[0][1] for sched in (spec.schedule, *spec.alt_schedules)]
    cmd = obs["policy"][0, env.policy_layout["vx_cmd"]].item()
    assert min(abs(cmd - v) for v in firsts) < 1e-6, (cmd, firsts)


def test_wbc_varying_draws_a_schedule_per_episode():
    env = make_env("wbc_varying", 64, "cpu")
    env.reset()
    choice = env._ix.cmd_choice.numpy()
    assert set(choice) == {0, 1, 2, 3}  # 64 draws cover the four schedules
    # schedule a starts at 6 km/h, the others at 0 km/h: the command observation follows the draw
    cmd = env.get_observations()["policy"][:, env.policy_layout["vx_cmd"]].numpy()[:, 0]
    np.testing.assert_allclose(cmd, np.where(choice == 0, 6 / 3.6, 0.0), atol=1e-6)


def test_a_multi_schedule_task_is_measured_on_each_of_its_schedules(script_error):
    """wbc_varying's schedules are those of wbc_varying_a..d; evaluate.py asks for one of them
    instead of failing in the per-segment metrics, and a one-schedule task has none."""
    from warp_humanoid.envs.registry import make_task_config, schedule_tasks

    names = schedule_tasks("wbc_varying")
    assert names == tuple(f"wbc_varying_{x}" for x in "abcd") and schedule_tasks("sym6") == ()
    assert {make_task_config(n).command_schedule for n in names} == set(make_task_config("wbc_varying")
                                                                        .command_schedules)
    err = script_error("evaluate", "--task", "wbc_varying", "--policy", ROOT / "policies/wbc_varying/policy.onnx")
    assert "pass --schedule, one of wbc_varying_a, wbc_varying_b" in err


def test_play_of_a_multi_schedule_task_plays_its_first_schedule_and_says_so(script, capsys):
    """play.py's one gait summary needs one schedule in every world: without --schedule it plays
    the task's default (wbc_varying: schedule a) and names it, instead of failing after the run."""
    rc = script("play").main(["--task", "wbc_varying", "--checkpoint", str(ROOT / "policies/wbc_varying/policy.onnx"),
                              "--num-envs", "1", "--duration", "1", "--device", "cpu"])
    out = capsys.readouterr().out
    assert rc in (0, None)
    assert "playing 'wbc_varying_a' in every world (--schedule picks another: wbc_varying_a, wbc_varying_b" in out


def test_termination_reward_only_on_failures():
    env = make_env("sym6", 3, "cpu")
    env.reset()
    buf = torch.zeros(3, dtype=torch.int64)
    buf[2] = env.max_episode_length - 1            # world 2 times out
    env.episode_length_buf = buf
    qpos = env.sim.d.qpos.numpy()
    qpos[1, 1] = 1.5                                # world 1 leaves the corridor |y| > 1 m
    env.sim.d.qpos.assign(qpos)
    _, rew, done, extras = env.step(torch.zeros(3, 12))
    term = env.reward_terms["termination"].numpy()
    assert done.tolist() == [0, 1, 1] and extras["time_outs"].tolist() == [False, False, True]
    np.testing.assert_allclose(term, [0.0, tasks.TERMINATION_REWARD, 0.0])
    others = sum(env.reward_terms[k] for k in env.reward_terms if k != "termination")
    torch.testing.assert_close(rew, others + env.reward_terms["termination"])


def test_leg_overlap_reward_only_where_the_leg_boxes_overlap():
    """w_leg_overlap (0 in Table 2) is paid on the steps where the Sect. 2.4 box test fires."""
    rc = dataclasses.replace(make_task_config("sym6").reward, w_leg_overlap=-0.3)
    env = make_env("sym6", 3, "cpu", reward=rc)
    env.reset()
    qpos = env.sim.d.qpos.numpy()
    qpos[1, [8, 23]] = [-0.12, 0.12]                # world 1: both hips rolled inwards, feet cross
    env.sim.d.qpos.assign(qpos)
    _, rew, _, extras = env.step(torch.zeros(3, 12))
    assert env.leg_overlap.tolist() == [0, 1, 0]
    np.testing.assert_allclose(env.reward_terms["leg_overlap"].numpy(), [0.0, -0.3, 0.0])
    assert float(extras["log"]["Episode_Reward/leg_overlap"]) == pytest.approx(-0.1)
    others = sum(env.reward_terms[k] for k in env.reward_terms if k != "leg_overlap")
    torch.testing.assert_close(rew, others + env.reward_terms["leg_overlap"])
    assert make_task_config("sym6").reward.w_leg_overlap == 0.0, "the paper's tasks do not pay it"


SHORT_ROLLOUT = ("num_steps_per_env=32",)
"""The paper preset's rollout cut from 256 to 32 steps per world: 8 worlds x 32 steps still split
into its 32 mini-batches."""


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """scripts/train.py as a user types it (paper preset on CPU, its 256-step rollouts shortened to
    32 to keep the suite fast), then --resume one iteration with the sync-free PPO update (a
    checkpoint of RSL-RL's PPO continued by SyncFreePPO)."""
    d = tmp_path_factory.mktemp("run")
    run_script(ROOT / "scripts/train.py", "--task", "sym6", "--num-envs", "8", "--max-iterations", "2",
               "--device", "cpu", "--log-dir", d, "--ppo", *SHORT_ROLLOUT)
    resumed = d / "resumed"
    r = run_script(ROOT / "scripts/train.py", "--task", "sym6", "--num-envs", "8", "--max-iterations", "1",
                   "--device", "cpu", "--log-dir", resumed, "--resume", d / "model_1.pt",
                   "--ppo", "ppo_update=sync_free", *SHORT_ROLLOUT)
    return d, resumed, r.stdout


def test_train_writes_checkpoints_config_and_tensorboard(trained_run):
    d, _, _ = trained_run
    assert (d / "model_0.pt").is_file() and (d / "model_1.pt").is_file()
    assert list(d.glob("events.out.tfevents.*"))
    cfg = json.loads((d / "config.json").read_text())
    assert cfg["task"] == "sym6" and cfg["train_cfg"]["algorithm"]["gamma"] == 0.95  # paper preset on CPU
    assert not list(d.glob("*.tmp"))  # atomic saves leave no temporaries
    timing = json.loads((d / "timing.json").read_text())
    phases = timing["phases_s"]
    assert list(phases) == ["import torch", "imports", "set-up", "import simulation", "environment", "runner",
                            "training"]
    assert all(v > 0 for v in phases.values())
    build = timing["environment_build_s"]  # the environment phase split by HumanoidVecEnv
    assert list(build) == ["step_modules_preload", "simulation", "buffers", "warmup", "reset", "graph_capture"]
    assert 0 < sum(build.values()) <= phases["environment"] + 0.01
    # each value is rounded to 1 ms, so their sum may exceed the rounded total by a few ms
    assert sum(phases.values()) - 0.01 <= timing["since_script_start_s"] < sum(phases.values()) + 1.0


def test_resume_continues_at_the_next_iteration(trained_run):
    d, resumed, out = trained_run
    assert (resumed / "model_2.pt").is_file() and not (resumed / "model_0.pt").exists()
    ck = torch.load(resumed / "model_2.pt", weights_only=False)
    assert ck["iter"] == 2
    before = torch.load(d / "model_1.pt", weights_only=False)
    # the optimizer state was carried over (Adam step counts grow), not re-initialised
    steps_before = next(iter(before["optimizer_state_dict"]["state"].values()))["step"]
    steps_after = next(iter(ck["optimizer_state_dict"]["state"].values()))["step"]
    assert steps_after > steps_before
    cfg = json.loads((resumed / "config.json").read_text())
    assert cfg["train_cfg"]["algorithm"]["class_name"] == "warp_humanoid.rl.ppo:SyncFreePPO"
    assert cfg["preset"]["ppo_update"] == "sync_free" and "PPO update 'sync_free'" in out
    assert isinstance(ck["optimizer_state_dict"]["param_groups"][0]["lr"], float)  # loads into either class


def test_init_from_starts_a_new_run_from_the_weights(trained_run, tmp_path, script_error):
    """--init-from: the weights of the checkpoint (here marked by a shift of the first actor layer),
    but iteration 0 and a fresh optimizer (Adam step counts start again), recorded in config.json;
    combined with --resume it is refused."""
    d, _, _ = trained_run
    src = torch.load(d / "model_1.pt", weights_only=False)
    src["actor_state_dict"]["mlp.0.weight"] += 0.5
    marked = tmp_path / "marked.pt"
    torch.save(src, marked)
    out = tmp_path / "run"
    r = run_script(ROOT / "scripts/train.py", "--task", "sym6", "--num-envs", "8", "--max-iterations", "1",
                   "--device", "cpu", "--log-dir", out, "--init-from", marked, "--action-std-scale", "0.5",
                   "--ppo", *SHORT_ROLLOUT)
    ck, first = torch.load(out / "model_0.pt", weights_only=False), torch.load(d / "model_0.pt", weights_only=False)
    step = lambda c: next(iter(c["optimizer_state_dict"]["state"].values()))["step"]
    assert ck["iter"] == 0 and step(ck) == step(first) < step(src)
    # sym6 commands one speed: v_cmd (the last policy column) was constant, so it starts with zero
    # weights (warp_humanoid/rl/warm_start.py); every other column keeps the marked weights
    assert json.loads((out / "init_from.json").read_text())["constant_inputs_neutralised"]["actor"] == ["vx_cmd[0]"]
    w = ck["actor_state_dict"]["mlp.0.weight"]
    assert (w[:, :-1] - src["actor_state_dict"]["mlp.0.weight"][:, :-1]).abs().max() < 0.05  # one small PPO step away
    assert (w[:, :-1] - first["actor_state_dict"]["mlp.0.weight"][:, :-1]).abs().min() > 0.4  # not a fresh init
    assert w[:, -1].abs().max() < 0.05
    assert json.loads((out / "config.json").read_text())["init_from"] == str(marked)
    # --action-std-scale halved the learned std before the (tiny-step) update
    std_src = src["actor_state_dict"]["distribution.std_param"]
    assert "action std x 0.5" in r.stdout
    assert torch.allclose(ck["actor_state_dict"]["distribution.std_param"], 0.5 * std_src, atol=2e-3)
    assert "not allowed with argument" in script_error("train", "--task", "sym6", "--resume", "a.pt",
                                                       "--init-from", "b.pt")


def test_scale_action_std_for_both_parameterisations_and_bad_input(tmp_path, script_error):
    from rsl_rl.modules import GaussianDistribution

    from warp_humanoid.rl.runner import scale_action_std

    for std_type in ("scalar", "log"):
        actor = torch.nn.Module()
        actor.distribution = GaussianDistribution(3, init_std=0.4, std_type=std_type)
        assert torch.allclose(scale_action_std(actor, 0.25), torch.full((3,), 0.1))
        actor.distribution.update(torch.zeros(1, 3))
        assert torch.allclose(actor.distribution.std, torch.full((1, 3), 0.1))
        for bad in (0.0, -1.0, float("nan"), float("inf")):
            with pytest.raises(ValueError, match="finite number > 0"):
                scale_action_std(actor, bad)
    with pytest.raises(ValueError, match="no Gaussian action distribution"):
        scale_action_std(torch.nn.Linear(2, 2), 0.5)
    err = script_error("train", "--task", "sym6", "--device", "cpu", "--action-std-scale", "0.5")
    assert "needs --resume or --init-from" in err
    err = script_error("train", "--task", "sym6", "--device", "cpu", "--ppo", "ppo_update=cuda_graph")
    assert "ppo_update 'cuda_graph' needs a CUDA device" in err and "'cpu'" in err


def test_export_onnx_and_torchscript_reproduce_torch_policy(trained_run, tmp_path):
    import onnxruntime as ort
    from tensordict import TensorDict

    d, _, _ = trained_run
    env = make_env("sym6", 4, "cpu")
    _, runner = load_policy(d / "model_1.pt", env, "sym6")
    out = export_policy(runner, env, "sym6", tmp_path)
    policy = runner.get_inference_policy("cpu")
    obs = torch.randn(17, env.num_obs) * 3.0  # a batch size the export never saw: dynamic batch axis
    with torch.inference_mode():
        ref = policy(TensorDict({"policy": obs}, batch_size=[17])).numpy()
    sess = ort.InferenceSession(str(out["onnx"]), providers=["CPUExecutionProvider"])
    got = sess.run(None, {sess.get_inputs()[0].name: obs.numpy()})[0]
    assert np.abs(got - ref).max() < 1e-5
    jit = torch.jit.load(str(out["torchscript"]))
    assert np.abs(jit(obs).detach().numpy() - ref).max() < 1e-5
    from warp_humanoid.deploy.export import read_onnx_metadata
    meta = read_onnx_metadata(out["onnx"])
    lo, hi = env.ctrl_lower, env.ctrl_upper
    np.testing.assert_allclose(meta["action_offset"], (hi + lo) / 2, atol=1e-6)
    assert meta["num_obs"] == 50 and meta["motor_names"][0] == "l_hip_yaw" and meta["kp"][0] == 100.0


def test_play_script_exports_and_summarises(trained_run, tmp_path):
    d, _, _ = trained_run
    r = run_script(ROOT / "scripts/play.py", "--task", "sym6", "--checkpoint", d / "model_1.pt", "--num-envs", "2",
                   "--duration", "1", "--device", "cpu", "--export", tmp_path / "exp")
    assert (tmp_path / "exp/policy.onnx").is_file() and (tmp_path / "exp/policy.pt").is_file()
    assert "survival" in r.stdout


def test_evaluate_script_writes_metrics(trained_run, tmp_path):
    d, _, _ = trained_run
    out = tmp_path / "m.json"
    run_script(ROOT / "scripts/evaluate.py", "--task", "sym6", "--policy", d / "model_1.pt", "--num-envs", "2",
               "--duration", "2", "--steady-after", "0.5", "--device", "cpu", "--out", out)
    m = json.loads(out.read_text())
    assert {"velocity", "gait", "symmetry", "pelvis", "torque", "survival", "targets"} <= set(m)
    assert 0.0 <= m["survival"] <= 1.0 and m["num_worlds"] == 2


def test_bad_task_and_checkpoints_give_clear_errors(trained_run, tmp_path, script_error):
    d, _, _ = trained_run
    err = script_error("train", "--task", "nope", "--device", "cpu")
    assert err.startswith("error: --task 'nope' is not a registered task; known: ") and "sym6" in err
    env = make_env("wbc6", 2, "cpu")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_policy(tmp_path / "missing.pt", env, "wbc6")
    bad = tmp_path / "corrupt.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="could not be read"):
        load_policy(bad, env, "wbc6")
    with pytest.raises(ValueError, match="belongs to another task"):
        load_policy(d / "model_1.pt", env, "wbc6")  # sym6 (50 obs, 12 actions) into wbc6 (56, 14)


def test_ppo_improves_sym6_on_a_tiny_configuration():
    """5 PPO iterations (32 worlds x 24 steps) raise the deterministic 1.5 s return measurably.
    CPU runs are deterministic, so this is a fixed check, not a flaky one."""
    torch.manual_seed(0)
    env = make_env("sym6", 32, "cpu", seed=0)
    preset = get_preset("fast24")
    preset.num_steps_per_env, preset.num_mini_batches, preset.init_std = 24, 4, 0.5
    runner = Runner(env, train_config(preset, 32), log_dir=None, device="cpu")

    def deterministic_return(steps=60):
        act = torch_policy(runner.get_inference_policy("cpu"))
        runner.alg.train_mode()
        obs, total, alive = env.reset(), torch.zeros(32), torch.ones(32)
        for _ in range(steps):
            obs, r, d, _ = env.step(act(obs["policy"]))
            total += r * alive
            alive *= 1.0 - d.float()
        return float(total.mean())

    before = deterministic_return()
    runner.learn(5)
    after = deterministic_return()
    assert after > before + 2.0, (before, after)


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_stop_signal_saves_a_final_checkpoint(tmp_path, sig):
    """Ctrl-C, ``kill`` and ``timeout`` save the last iteration's state and exit 128 + signum. The
    child starts with SIGINT ignored, as a background job of a shell script does (``nohup ... &``,
    ``timeout -s INT ... &``): train.py must re-arm it."""
    import signal
    import time

    proc = subprocess.Popen([sys.executable, str(ROOT / "scripts/train.py"), "--task", "sym6", "--num-envs", "4",
                             "--max-iterations", "1000", "--device", "cpu", "--log-dir", str(tmp_path)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        deadline = time.time() + 300
        while not (tmp_path / "model_0.pt").exists():  # the first periodic checkpoint: training is under way
            assert proc.poll() is None and time.time() < deadline, proc.communicate()
            time.sleep(0.5)
        proc.send_signal(getattr(signal, sig))
        out, err = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert proc.returncode == 128 + getattr(signal, sig), err[-2000:]
    saved = Path(out.split(f"interrupted ({sig}): saved ")[1].split()[0])  # the last completed iteration's state
    ck = torch.load(saved, weights_only=False)
    assert saved.parent == tmp_path and saved.name == f"model_{ck['iter']}.pt" and "actor_state_dict" in ck


def test_play_records_a_video(trained_run, tmp_path):
    pytest.importorskip("imageio_ffmpeg", reason="video export needs the [video] extra")
    d, _, _ = trained_run
    video = tmp_path / "run.mp4"
    env = dict(__import__("os").environ, MUJOCO_GL="egl")
    r = subprocess.run([sys.executable, str(ROOT / "scripts/play.py"), "--task", "sym6", "--checkpoint",
                        str(d / "model_1.pt"), "--num-envs", "1", "--duration", "0.5", "--device", "cpu",
                        "--video", str(video)], cwd=ROOT, capture_output=True, text=True, env=env, timeout=300)
    if r.returncode != 0 and ("EGL" in r.stderr or "gladLoadGL" in r.stderr or "OpenGL" in r.stderr):
        pytest.skip(f"no headless OpenGL here: {r.stderr.strip().splitlines()[-1]}")
    assert r.returncode == 0, r.stderr[-2000:]
    assert video.stat().st_size > 1000


def test_preset_overrides_parse_types_and_reject_unknown_fields():
    from warp_humanoid.cli.overrides import apply_overrides

    p = apply_overrides(get_preset("fast"), ["init_std=0.25", "num_mini_batches=8", "hidden_dims=128,128",
                                             "symmetry=false"], "--ppo", "ppo")
    assert (p.init_std, p.num_mini_batches, p.hidden_dims, p.symmetry) == (0.25, 8, (128, 128), False)
    assert get_preset("fast").init_std == 0.5  # the preset itself is untouched
    with pytest.raises(ValueError, match=r"^--ppo init_std: 'abc' is not a float$"):
        apply_overrides(p, ["init_std=abc"], "--ppo", "ppo")
    with pytest.raises(ValueError, match=r"^--ppo init_sd=0.3: 'init_sd' is not a ppo field; known: activation, clip_param, "):
        apply_overrides(p, ["init_sd=0.3"], "--ppo", "ppo")
    with pytest.raises(ValueError, match=r"^--ppo num_mini_batches: 'eight' is not an int$"):
        apply_overrides(p, ["num_mini_batches=eight"], "--ppo", "ppo")
    with pytest.raises(ValueError, match=r"^--ppo hidden_dims: '128,x' is not comma-separated ints$"):
        apply_overrides(p, ["hidden_dims=128,x"], "--ppo", "ppo")
    with pytest.raises(ValueError, match=r"^--ppo symmetry: 'yes' is not a bool"):
        apply_overrides(p, ["symmetry=yes"], "--ppo", "ppo")
    with pytest.raises(ValueError, match="expected KEY=VALUE"):
        apply_overrides(p, ["init_std"], "--ppo", "ppo")


def test_presets_set_agent_fields_and_the_fast_recipe_its_env_overrides():
    """The agent preset holds no environment setting; the fast recipe's 2.5 ms physics and two
    reward weights reach the EnvConfig through its typed EnvOverrides."""
    from warp_humanoid.envs.config import EnvOverrides
    from warp_humanoid.envs.registry import task_recipe
    from warp_humanoid.rl.presets import PPOPreset

    agent_fields = {f.name for f in dataclasses.fields(PPOPreset)}
    assert not agent_fields & {"reward", "physics_dt", "timestep"}
    fast, paper = task_recipe("sym6", "fast"), task_recipe("sym6", "paper")
    assert fast.env == EnvOverrides(timestep=0.0025, reward={"w_orientation": -0.5, "w_leg_overlap": -0.2})
    assert paper.env == EnvOverrides() and task_recipe("sym6", "fast24").env == EnvOverrides()
    cfg = fast.env.apply(make_task_config("sym6"))
    assert (cfg.timestep, cfg.decimation, cfg.reward.w_orientation, cfg.reward.w_leg_overlap) == (0.0025, 10, -0.5, -0.2)
    assert cfg.reward.w_termination == make_task_config("sym6").reward.w_termination  # the rest is the task's
    later = fast.env.merged(EnvOverrides(reward={"w_orientation": -0.1}))
    assert later.reward == {"w_orientation": -0.1, "w_leg_overlap": -0.2} and later.timestep == 0.0025
    with pytest.raises(ValueError, match=r"^'w_foo' is not a reward field; known: apex_gain, "):
        EnvOverrides(reward={"w_foo": 1.0})
    with pytest.raises(ValueError, match=r"^'reward' is not an env field; known: "):
        EnvOverrides(fields={"reward": None})
    with pytest.raises(ValueError, match="unknown preset 'slow'"):
        task_recipe("sym6", "slow")


def test_a_task_entry_holds_its_env_and_agent_config(script_error, monkeypatch):
    """A registered task may bring its own training recipes; ``--preset`` picks among the task's."""
    from warp_humanoid.cli.run_config import resolve_run_config
    from warp_humanoid.cli.train import parse_args
    from warp_humanoid.envs import registry
    from warp_humanoid.envs.config import EnvConfig, EnvOverrides
    from warp_humanoid.envs.registry import register_task, task_spec
    from warp_humanoid.rl.presets import PAPER, TrainingRecipe

    monkeypatch.setattr(registry, "_TASKS", dict(registry._TASKS))  # the test task leaves with the test

    tiny = TrainingRecipe(dataclasses.replace(PAPER, num_envs=4, num_mini_batches=4),
                          EnvOverrides(fields={"episode_length_s": 5.0}, reward={"w_alive": 1.0}))
    register_task("test_agent", lambda: EnvConfig(variant="wbc"), "test task", agent=lambda: {"tiny": tiny},
                  overwrite=True)
    assert task_spec("test_agent").presets == ("tiny",) and task_spec("sym6").presets == ("paper", "fast", "fast24")
    run = resolve_run_config(parse_args(["--task", "test_agent", "--preset", "tiny"]), "cpu")
    assert (run.num_envs, run.env_cfg.variant, run.env_cfg.episode_length_s, run.env_cfg.reward.w_alive) == (
        4, "wbc", 5.0, 1.0)
    err = script_error("train", "--task", "test_agent", "--device", "cpu")  # CPU default 'paper' is not its
    assert "error: unknown preset 'paper' for task 'test_agent'; allowed: tiny" in err


def test_command_line_overrides_resolve_onto_typed_fields(script_error):
    """``--ppo``, ``--env``, ``--reward`` and ``--timestep`` land in the run config in their order
    (recipe first, command line wins), and each bad one is refused before the env build, in one line."""
    from warp_humanoid.cli.run_config import resolve_run_config
    from warp_humanoid.cli.train import parse_args

    def resolve(*argv):
        return resolve_run_config(parse_args(["--task", "sym6", "--device", "cpu", *argv]), "cpu")

    run = resolve("--preset", "fast", "--reward", "w_orientation=-0.3", "tracking=absmod", "--env",
                  "init_noise_hip=0.05", "capture_graph=false", "--ppo", "init_std=0.3", "--num-envs", "8")
    r = run.env_cfg.reward
    assert (r.w_orientation, r.w_leg_overlap, r.tracking) == (-0.3, -0.2, "absmod")
    assert (run.env_cfg.init_noise_hip, run.env_cfg.capture_graph, run.env_cfg.timestep) == (0.05, False, 0.0025)
    assert run.preset.init_std == 0.3 and run.train_cfg["actor"]["distribution_cfg"]["init_std"] == 0.3
    assert run.num_envs == run.env_cfg.num_envs == 8 and run.preset.ppo_update == "rsl_rl"  # auto on a CPU
    assert resolve("--preset", "fast", "--timestep", "0.001").env_cfg.decimation == 25
    assert resolve().preset_name == "paper" and resolve().env_cfg.timestep is None
    for argv, message in (
            (("--reward", "w_foo=1"), "error: --reward w_foo=1: 'w_foo' is not a reward field; known: "),
            (("--reward", "tracking=fast"), "error: --reward: unknown tracking function"),
            (("--ppo", "init_std=abc"), "error: --ppo init_std: 'abc' is not a float"),
            (("--env", "seed=3"), "error: --env seed: set it with --seed"),
            (("--env", "command_schedule=0,1"), "error: --env command_schedule: a tuple of tuples cannot be set"),
            (("--env", "variant=arms"), "error: --env: unknown variant 'arms'"),
            (("--timestep", "0.003"), "error: --timestep timestep 0.003 s must divide"),
            (("--num-envs", "0"), "error: --num-envs 0 is too small; it must be >= 1"),
            (("--preset", "fast", "--num-envs", "3"), "is not divisible by num_mini_batches")):
        err = script_error("train", "--task", "sym6", "--device", "cpu", *argv)
        assert message in err and len(err.strip().splitlines()) == 1, (argv, err)


def test_auto_ppo_update_is_the_cuda_graph_one_only_on_one_cuda_device():
    from warp_humanoid.rl.runner import resolve_ppo_update

    assert get_preset("fast").ppo_update == "auto" and get_preset("paper").ppo_update == "rsl_rl"
    assert resolve_ppo_update("auto", "cuda:0") == "cuda_graph"
    assert resolve_ppo_update("auto", "cuda:1", multi_gpu=True) == "rsl_rl"  # no captured all-reduce
    assert resolve_ppo_update("auto", "cpu") == "rsl_rl"
    assert resolve_ppo_update("sync_free", "cuda:0") == "sync_free"  # an explicit choice stays
    assert resolve_ppo_update("cuda_graph", "cuda:0") == "cuda_graph"
    with pytest.raises(ValueError, match="'cuda_graph' needs a CUDA device, got 'cpu'"):
        resolve_ppo_update("cuda_graph", "cpu")
    with pytest.raises(ValueError, match="does not capture the multi-GPU gradient all-reduce"):
        resolve_ppo_update("cuda_graph", "cuda:0", multi_gpu=True)
    with pytest.raises(ValueError, match="not one of: rsl_rl, sync_free, cuda_graph, auto"):
        resolve_ppo_update("graph", "cuda:0")
    assert train_config(get_preset("fast"), 4096)["algorithm"]["class_name"] == "PPO"  # device defaults to cpu
    assert train_config(get_preset("fast"), 4096, "cuda")["algorithm"]["class_name"].endswith(":GraphedPPO")


def test_reproduce_exports_and_evaluates_the_newest_checkpoint(trained_run, tmp_path, script, script_error):
    """reproduce.py's main in this process; it runs play.py and evaluate.py as subprocesses."""
    d, _, _ = trained_run
    rep = script("reproduce")
    assert rep.latest_checkpoint(d).name == "model_1.pt"  # numeric, not lexical, order
    assert rep.latest_checkpoint(tmp_path) is None
    out = tmp_path / "out"
    assert rep.main(["--task", "sym6", "--skip-train", "--run-dir", str(d), "--out", str(out), "--device", "cpu",
                     "--eval-envs", "2", "--eval-duration", "1.5"]) == 0
    assert (out / "policy.onnx").is_file() and (out / "policy.pt").is_file()
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["task"] == "sym6" and metrics["num_worlds"] == 2 and "targets" in metrics
    assert (out / "checkpoint.txt").read_text().strip().endswith("model_1.pt")
    assert list(out.glob("*.png"))
    (tmp_path / "empty").mkdir()
    assert "holds no model_*.pt" in script_error("reproduce", "--task", "sym6", "--skip-train", "--run-dir",
                                                 tmp_path / "empty", "--out", tmp_path / "out2", "--device", "cpu")


def test_compare_script_draws_two_policies(trained_run, tmp_path, script_error):
    d, _, _ = trained_run
    out = tmp_path / "cmp.png"
    r = run_script(ROOT / "scripts/compare.py", "--figure", "velocity", "--out", out, "--duration", "1",
                   "--device", "cpu", "--run", f"a=sym6:{d / 'model_0.pt'}", "--run", f"b=sym6:{d / 'model_1.pt'}")
    assert out.read_bytes()[:4] == b"\x89PNG" and "[compare] wrote" in r.stdout
    assert "no such policy file" in script_error("compare", "--figure", "velocity", "--out", out, "--device",
                                            "cpu", "--run", f"a=sym6:{tmp_path / 'missing.pt'}")


COMMITTED = {  # task -> (evaluated schedule or None, duration [s], checked segment, its v_x command [m/s])
    "sym6": (None, 4.0, 0, 6 / 3.6),
    "sym6_noclock": (None, 4.0, 0, 6 / 3.6),  # Fig. 11's ablation: walks, but not the clocked 2 Hz gait
    "wbc6": (None, 4.0, 0, 6 / 3.6),
    "sym10": (None, 4.0, 0, 10 / 3.6),
    "wbc10": (None, 4.0, 0, 10 / 3.6),
    "wbc_varying": ("wbc_varying_d", 8.0, 1, -2 / 3.6),  # the single policy, backwards (schedule d)
    "wbc_varying_a": (None, 4.0, 0, 6 / 3.6),  # 6 km/h from standing
    "wbc_varying_b": (None, 7.0, 1, 2 / 3.6),  # 0 km/h for 5 s, then 2 km/h
    "wbc_varying_c": (None, 6.0, 1, 2 / 3.6),  # 0 km/h for 4 s, then 2 km/h
    "wbc_varying_d": (None, 8.0, 1, -2 / 3.6),  # 0 km/h for 4 s, then backwards at 2 km/h
    "sym10_exp2": (None, 4.0, 0, 10 / 3.6),  # Fig. 15b's three other tracking functions
    "sym10_exp05": (None, 4.0, 0, 10 / 3.6),
    "sym10_min": (None, 4.0, 0, 10 / 3.6),
}
SPEED_TOLERANCE = {"sym10_exp2": 0.45, "sym10_exp05": 0.45, "sym10_min": 0.45}
"""|mean v_x - command| allowed in the short run [m/s], default 0.3: the Fig. 15b policies had 188
iterations at 10 km/h and settle at 2.46-2.62 m/s (policies/sym10_exp2/README.md)."""


@pytest.mark.parametrize("task", sorted(COMMITTED))
def test_committed_policy_walks_in_a_short_evaluation(tmp_path, task, script):
    """evaluate.py (in this process) on a committed ONNX policy, 4-8 s on the Warp CPU device: it
    must stay up and move at about the command of one segment (full 20 s numbers:
    policies/<task>/README.md)."""
    policy = ROOT / "policies" / task / "policy.onnx"
    if not policy.is_file():
        pytest.skip(f"no committed {task} policy")
    schedule, duration, seg, v_cmd = COMMITTED[task]
    out = tmp_path / "m.json"
    argv = ["--task", task, "--policy", policy, "--num-envs", "2", "--duration", duration, "--steady-after", 2,
            "--device", "cpu", "--out", out, *(("--schedule", schedule) if schedule else ())]
    assert script("evaluate").main([str(a) for a in argv]) == 0
    m = json.loads(out.read_text())
    for key in ("velocity", "gait", "symmetry", "pelvis", "torque", "survival", "targets"):
        assert key in m
    assert m["survival"] == 1.0 and m["mean_time_alive_s"] == pytest.approx(duration, abs=0.03)
    assert m["velocity"]["segments"][seg]["cmd"] == pytest.approx(v_cmd)
    assert abs(m["velocity"]["segments"][seg]["mean_vx"] - v_cmd) < SPEED_TOLERANCE.get(task, 0.3)
    assert m["gait"]["num_touchdowns"]["left"] >= 3 and m["torque"]["within_limits"] is True
    if task.startswith("wbc") and v_cmd > 0:  # forwards, the arms swing against the legs (Eq. 12)
        assert m["wbc"]["arm_leg_antiphase"] > 0.5
    elif task.startswith("wbc"):  # backwards Eq. (12)'s reference flips sign; the arms follow it
        assert max(m["wbc"]["shoulder_rmse_rad"].values()) < 0.1


def test_warp_humanoid_dispatcher_runs_train_and_refuses_unknown_tools(capsys):
    """``warp-humanoid train ...`` ([project.scripts]) is ``scripts/train.py ...``."""
    from warp_humanoid.cli.main import main

    assert main(["train", "--list-tasks"]) == 0
    assert "sym6 " in capsys.readouterr().out
    assert main(["trian"]) == 2
    assert "error: unknown tool 'trian'; known: train, " in capsys.readouterr().err


def test_play_of_a_steering_task_refuses_what_the_course_cannot_record(script_error):
    err = script_error("play", "--task", "wbc_omni", "--checkpoint", ROOT / "policies/wbc_varying/policy.onnx",
                       "--video", "x.mp4", "--device", "cpu")
    assert err.count("\n") == 1 and "--video: task 'wbc_omni' draws random commands" in err
    assert "--schedule TASK" in err


def test_play_of_a_steering_task_runs_the_course_in_warp(script, capsys, tmp_path):
    """Random per-world commands have no one gait summary: play drives every world through the course."""
    from warp_humanoid.envs.commands import COURSE

    out_json = tmp_path / "course.json"
    rc = script("play").main(["--task", "wbc_omni", "--checkpoint", str(ROOT / "policies/wbc_omni/policy.onnx"),
                              "--num-envs", "1", "--device", "cpu", "--json", str(out_json)])
    assert rc in (0, None)
    assert "playing the 30 s steering course in every world" in capsys.readouterr().out
    m = json.loads(out_json.read_text())
    assert m["engine"] == "warp" and m["task"] == "wbc_omni" and m["num_worlds"] == 1
    assert [s["name"] for s in m["segments"]] == [s.name for s in COURSE]
    assert m["survival"] == 1.0  # the committed policy walks the whole course
