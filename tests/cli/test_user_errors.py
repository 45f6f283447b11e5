"""Every refused input of every tool, in this process (each tool's ``main``): exit status 2, one line
``error: ...`` naming the bad argument or file, no traceback, nothing created or overwritten.
All checks run before any environment is built, so each case takes milliseconds to a second."""

from __future__ import annotations

import importlib
import os
from pathlib import Path

import pytest

from script_module import script_module

ROOT = Path(__file__).resolve().parents[2]
SYM6_ONNX = ROOT / "policies/sym6/policy.onnx"
SYM6_PT = ROOT / "policies/sym6/checkpoint.pt"
WBC6_PT = ROOT / "policies/wbc6/checkpoint.pt"
OMNI_ONNX = ROOT / "policies/wbc_omni/policy.onnx"
ROBUST_PT = ROOT / "policies/wbc_varying_robust/checkpoint.pt"

try:
    import torch

    HAS_GPU = torch.cuda.is_available()
except ImportError:  # pragma: no cover
    HAS_GPU = False

# (tool, argv, text the message must contain); {bad} a corrupt .onnx, {badpt} a corrupt .pt, {file} an
# existing file, {dir} an existing directory, {empty} a directory without checkpoints, {tmp} the case's directory
CASES = [
    ("train", ["--task", "nope"], "--task 'nope'"),
    ("train", ["--task", "sym6", "--num-envs", "0", "--device", "cpu"], "--num-envs 0"),
    ("train", ["--task", "sym6", "--max-iterations", "0", "--device", "cpu"], "--max-iterations 0"),
    ("train", ["--task", "sym6", "--device", "cuda"], "--device 'cuda'"),
    ("train", ["--task", "sym6", "--device", "tpu"], "--device"),
    ("train", ["--task", "sym6", "--device", "cpu", "--resume", "{tmp}/missing.pt"], "--resume '"),
    ("train", ["--task", "sym6", "--device", "cpu", "--resume", "{badpt}"], "bad.pt"),
    ("train", ["--task", "sym6", "--device", "cpu", "--resume", str(WBC6_PT)], "wbc6/checkpoint.pt"),
    ("train", ["--task", "sym6", "--device", "cpu", "--resume", "{empty}"], "--resume '"),
    ("train", ["--task", "sym6", "--device", "cpu", "--init-from", "{tmp}/missing.pt"], "--init-from '"),
    ("train", ["--task", "sym6", "--device", "cpu", "--ppo", "nonsense=1"], "--ppo nonsense=1: 'nonsense' is not"),
    ("train", ["--task", "sym6", "--device", "cpu", "--reward", "w_nonexistent=1"], "--reward w_nonexistent=1"),
    ("train", ["--task", "sym6", "--device", "cpu", "--log-dir", "{file}"], "--log-dir '"),
    ("play", ["--task", "nope", "--checkpoint", str(SYM6_ONNX)], "--task 'nope'"),
    ("play", ["--task", "sym6", "--checkpoint", "{tmp}/missing.onnx"], "missing.onnx"),
    ("play", ["--task", "sym6", "--checkpoint", "{bad}"], "bad.onnx"),
    ("play", ["--task", "wbc6", "--checkpoint", str(SYM6_ONNX)], "--checkpoint '"),
    ("play", ["--task", "sym6", "--checkpoint", str(SYM6_ONNX), "--num-envs", "0"], "--num-envs 0"),
    ("play", ["--task", "sym6", "--checkpoint", str(SYM6_ONNX), "--duration", "0"], "--duration 0"),
    ("play", ["--task", "sym6", "--checkpoint", str(SYM6_ONNX), "--terrain", "moon"], "--terrain: "),
    ("play", ["--task", "wbc_omni", "--checkpoint", str(OMNI_ONNX), "--terrain", "training", "--drive", "course"],
     "--terrain plays in Warp"),
    ("play", ["--task", "sym6", "--checkpoint", str(SYM6_ONNX), "--device", "cuda"], "--device 'cuda'"),
    ("play", ["--task", "sym6", "--checkpoint", str(SYM6_ONNX), "--export", "{tmp}/x"], "--export needs a .pt"),
    ("play", ["--task", "sym6", "--checkpoint", str(SYM6_PT), "--export", "{file}"], "--export '"),
    ("play", ["--task", "sym6", "--checkpoint", str(SYM6_ONNX), "--plots", "{file}"], "--plots '"),
    ("play", ["--task", "sym6", "--checkpoint", str(SYM6_ONNX), "--json", "{dir}"], "--json '"),
    ("play", ["--task", "sym6", "--checkpoint", str(SYM6_ONNX), "--json", "{file}"], "--overwrite"),
    ("play", ["--task", "sym6", "--checkpoint", str(SYM6_ONNX), "--schedule", "nope"], "--schedule 'nope'"),
    ("evaluate", ["--task", "nope", "--policy", str(SYM6_ONNX)], "--task 'nope'"),
    ("evaluate", ["--task", "sym6", "--policy", "{tmp}/missing.onnx"], "missing.onnx"),
    ("evaluate", ["--task", "sym6", "--policy", "{bad}"], "bad.onnx"),
    ("evaluate", ["--task", "sym6", "--policy", "{badpt}"], "bad.pt"),
    ("evaluate", ["--task", "wbc6", "--policy", str(SYM6_ONNX)], "--policy '"),
    ("evaluate", ["--task", "wbc6", "--policy", str(SYM6_PT)], "sym6/checkpoint.pt"),
    ("evaluate", ["--task", "sym6", "--policy", str(SYM6_ONNX), "--num-envs", "0"], "--num-envs 0"),
    ("evaluate", ["--task", "sym6", "--policy", str(SYM6_ONNX), "--device", "cuda"], "--device 'cuda'"),
    ("evaluate", ["--task", "sym6", "--policy", str(SYM6_ONNX), "--out", "{dir}"], "--out '"),
    ("evaluate", ["--task", "sym6", "--policy", str(SYM6_ONNX), "--out", "{file}"], "--overwrite"),
    ("evaluate", ["--task", "sym6", "--policy", str(SYM6_ONNX), "--out", "{file}/m.json"], "--out '"),
    ("evaluate", ["--task", "sym6", "--policy", str(SYM6_ONNX), "--plots", "{file}"], "--plots '"),
    ("evaluate", ["--task", "sym6", "--policy", str(SYM6_PT), "--engine", "mujoco"], "--policy '"),
    ("evaluate", ["--task", "wbc_omni", "--policy", str(OMNI_ONNX), "--course", "zigzag"], "--course 'zigzag'"),
    ("evaluate", ["--task", "wbc_omni", "--policy", str(OMNI_ONNX), "--draws", "4"], "--draws 4"),
    ("evaluate", ["--task", "wbc_omni", "--policy", str(OMNI_ONNX), "--course", "combined", "--draws", "4"],
     "--course random"),
    ("evaluate", ["--task", "wbc_omni", "--policy", str(OMNI_ONNX), "--course", "random", "--draws", "0"], "--draws 0"),
    ("evaluate", ["--task", "wbc_omni", "--policy", str(OMNI_ONNX), "--course", "random", "--seed", "-1"], "--seed -1"),
    ("evaluate", ["--task", "sym6", "--policy", str(SYM6_ONNX), "--course", "combined"], "--course needs a steering"),
    ("evaluate", ["--task", "sym6", "--policy", str(SYM6_ONNX), "--course", "top_speed"], "with --engine mujoco"),
    ("evaluate", ["--task", "wbc_omni", "--policy", str(OMNI_ONNX), "--course", "--schedule", "wbc_varying_c"],
     "--schedule"),
    ("evaluate", ["--task", "wbc_omni", "--policy", str(OMNI_ONNX), "--course", "random", "--perturb", "mass_-20"],
     "--perturb"),
    ("compare", ["--figure", "velocity", "--out", "{tmp}/c.png", "--run", f"a=nope:{SYM6_ONNX}"], "--run a: task"),
    ("compare", ["--figure", "velocity", "--out", "{tmp}/c.png", "--run", "a=sym6:{tmp}/missing.onnx"], "missing.onnx"),
    ("compare", ["--figure", "velocity", "--out", "{tmp}/c.png", "--run", "a=sym6:{bad}"], "bad.onnx"),
    ("compare", ["--figure", "velocity", "--out", "{dir}", "--run", f"a=sym6:{SYM6_ONNX}"], "--out '"),
    ("compare", ["--figure", "velocity", "--out", "{tmp}/c.png", "--run", f"a=sym6:{SYM6_ONNX}", "--num-envs", "0"],
     "--num-envs 0"),
    ("benchmark", ["--task", "nope"], "--task 'nope'"),
    ("benchmark", ["--device", "cuda"], "--device 'cuda'"),
    ("benchmark", ["--policy", "{bad}", "--device", "cpu"], "bad.onnx"),
    ("benchmark", ["--num-envs", "0"], "--num-envs"),
    ("benchmark", ["--contact-steps", "0"], "--contact-steps"),
    ("benchmark", ["--device", "cpu", "--env", "broadphase=sap"], "--env: EnvConfig.broadphase 'sap'"),
    ("benchmark", ["--device", "cpu", "--kernel-profile", "5"], "--kernel-profile needs a CUDA device"),
    ("benchmark", ["--kernel-profile", "-1"], "--kernel-profile must be >= 0"),
    ("reproduce", ["--task", "nope"], "--task 'nope'"),
    ("reproduce", ["--task", "sym6", "--skip-train", "--run-dir", "{empty}", "--out", "{tmp}/o"], "--run-dir '"),
    ("reproduce", ["--task", "sym6", "--eval-envs", "0"], "--eval-envs 0"),
    ("reproduce", ["--task", "sym6", "--out", "{file}"], "--out '"),
    ("transplant", ["--from", "{tmp}/missing.pt", "--out", "{tmp}/w.pt"], "--from '"),
    ("transplant", ["--from", "{badpt}", "--out", "{tmp}/w.pt"], "bad.pt"),
    ("transplant", ["--from", str(SYM6_PT), "--out", "{dir}"], "--out '"),
    ("transplant", ["--from", str(SYM6_PT), "--wbc-task", "nope", "--out", "{tmp}/w.pt"], "--wbc-task 'nope'"),
    ("transplant", ["--from", str(ROBUST_PT), "--from-task", "wbc_varying_robust", "--out", "{tmp}/w.pt"],
     "--from-task needs --to-task"),
    ("transplant", ["--from", str(ROBUST_PT), "--from-task", "wbc_varying_robust", "--to-task", "wbc_deploy",
                    "--to-legs", "--out", "{tmp}/w.pt"], "cannot be combined with --to-legs"),
    ("transplant", ["--from", str(ROBUST_PT), "--from-task", "nope", "--to-task", "wbc_deploy", "--out", "{tmp}/w.pt"],
     "--from-task 'nope'"),
    ("transplant", ["--from", str(SYM6_PT), "--from-task", "sym6", "--to-task", "wbc_deploy", "--out", "{tmp}/w.pt"],
     "--from-task/--to-task: task 'sym6' is of model variant 'legs'"),
    ("transplant", ["--from", str(ROBUST_PT), "--from-task", "wbc_deploy", "--to-task", "wbc_varying_robust",
                    "--out", "{tmp}/w.pt"], "lacks 3 column(s) of the source: command[0]"),
    ("transplant", ["--from", str(SYM6_PT), "--from-task", "wbc_varying_robust", "--to-task", "wbc_deploy",
                    "--out", "{tmp}/w.pt"], "--from: checkpoint has 50 policy observations"),
    ("kinematics_table", ["--side", "x"], "--side"),
    ("plot_training", ["--run", "{tmp}/nodir", "--out", "{tmp}/p.png"], "nodir"),
    ("plot_training", ["--run", "{dir}", "--out", "{dir}"], "--out '"),
    ("plot_tracking_functions", ["--out", "{dir}"], "--out '"),
    ("plot_tracking_functions", ["--out", "{file}"], "--overwrite"),
    ("plot_tracking_functions", ["--out", "{tmp}/f.png", "--cmd-kmh", "-1"], "--cmd-kmh"),
    ("fit_linkages", ["--out", "{file}"], "--out '"),
    ("fit_linkages", ["--check", "--out", "{tmp}/missing.json"], "missing.json"),
    ("timestep_study", ["--device", "cuda"], "--device 'cuda'"),
    ("timestep_study", ["--timesteps", "abc"], "--timesteps"),
    ("render_results", ["--bogus"], "--bogus"),
    ("deploy_example", ["--policy", "{tmp}/missing.onnx"], "missing.onnx"),
    ("deploy_example", ["--policy", "{bad}"], "bad.onnx"),
    ("deploy_example", ["--policy", str(SYM6_PT)], "--policy '"),
    ("deploy_example", ["--policy", str(SYM6_ONNX), "--steps", "0"], "--steps"),
]

SCRIPTS_ONLY = {"render_results", "deploy_example"}
"""Tools that live in scripts/ (not warp_humanoid.cli)."""


def tool_main(name: str):
    if name in SCRIPTS_ONLY:
        return script_module(name).main
    return importlib.import_module(f"warp_humanoid.cli.{name}").main


def listing(*dirs: Path) -> dict[str, tuple[float, int]]:
    """Every path under ``dirs`` with its modification time and size."""
    out = {}
    for d in dirs:
        for p in d.rglob("*"):
            st = p.stat()
            out[str(p)] = (st.st_mtime_ns, st.st_size)
    return out


@pytest.mark.parametrize("tool, argv, names", CASES, ids=[f"{t}-{' '.join(a)[:60]}" for t, a, _ in CASES])
def test_a_refused_input_is_one_line_with_status_2_and_no_side_effect(tool, argv, names, tmp_path, monkeypatch,
                                                                        capsys):
    if "cuda" in argv and HAS_GPU:
        pytest.skip("a GPU is available")
    case = tmp_path / "case"
    (case / "dir").mkdir(parents=True)
    (case / "empty").mkdir()
    (case / "file").write_text("an existing file\n")
    (case / "bad.onnx").write_bytes(b"not a protobuf \x00\xff")
    (case / "bad.pt").write_bytes(b"truncated pickle")
    fill = {"tmp": str(case), "bad": str(case / "bad.onnx"), "badpt": str(case / "bad.pt"), "file": str(case / "file"),
            "dir": str(case / "dir"), "empty": str(case / "empty")}
    argv = [a.format(**fill) for a in argv]
    names = names.format(**fill)
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)  # default outputs (logs/, policies/<task>) would land here
    main = tool_main(tool)
    before = listing(tmp_path)
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    out, err = capsys.readouterr()
    assert exit_.value.code == 2, (exit_.value.code, err)
    assert "Traceback" not in out + err
    lines = [line for line in err.splitlines() if line.strip()]
    if not lines[0].startswith("usage:"):  # argparse's usage errors: the usage, then one 'prog: error:' line
        assert len(lines) == 1, err
    assert "error: " in lines[-1] and names in lines[-1], (names, err)
    assert listing(tmp_path) == before, "a refused run created or changed files"


def test_debug_shows_the_traceback_of_a_refused_input(script):
    from warp_humanoid.cli.errors import UserError

    with pytest.raises(UserError, match="--task 'nope'"):
        script("train").main(["--task", "nope", "--debug"])
    os.environ.pop("WARP_HUMANOID_DEBUG", None)


def test_the_debug_environment_variable_shows_it_too(script, monkeypatch):
    from warp_humanoid.cli.errors import UserError

    monkeypatch.setenv("WARP_HUMANOID_DEBUG", "1")
    with pytest.raises(UserError):
        script("evaluate").main(["--task", "nope", "--policy", str(SYM6_ONNX)])


def test_a_programming_error_keeps_its_traceback(monkeypatch):
    from warp_humanoid.cli import errors

    @errors.tool_main
    def broken(argv=None) -> int:
        raise KeyError("a bug, not an input")

    with pytest.raises(KeyError):
        broken([])


def test_resume_of_a_run_directory_picks_its_newest_checkpoint(tmp_path):
    from warp_humanoid.cli.validate import resolve_checkpoint

    for it in (2, 10, 9):
        (tmp_path / f"model_{it}.pt").write_bytes(b"")
    assert resolve_checkpoint(tmp_path, "--resume").name == "model_10.pt"  # numeric, not lexical, order
    assert resolve_checkpoint(tmp_path / "model_2.pt", "--resume").name == "model_2.pt"


def test_an_existing_output_is_replaced_only_with_overwrite(tmp_path):
    from warp_humanoid.cli.errors import UserError
    from warp_humanoid.cli.validate import check_output_dir, check_output_file

    f = tmp_path / "m.json"
    check_output_file(f, "--out")  # new: fine
    f.write_text("{}")
    with pytest.raises(UserError, match="--overwrite"):
        check_output_file(f, "--out")
    check_output_file(f, "--out", overwrite=True)
    (tmp_path / "exp").mkdir()
    check_output_dir(tmp_path / "exp", "--export", writes=("policy.onnx",))  # empty directory: fine
    (tmp_path / "exp" / "policy.onnx").write_text("")
    with pytest.raises(UserError, match="already holds policy.onnx"):
        check_output_dir(tmp_path / "exp", "--export", writes=("policy.onnx",))
