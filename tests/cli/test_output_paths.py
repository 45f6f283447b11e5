"""One behaviour for every output flag of every tool (cli/validate.py's output rule): a missing
parent directory is created by the check, before any work; a parent that cannot be created (a file
in the way) is refused in one line, exit status 2, before any work.

The output flags are read from the tools' own argparse parsers, so a new flag is covered as soon as
it is declared with ``add_output_argument``; a flag that looks like an output but is not declared so
fails ``test_every_output_like_flag_is_declared``."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pytest

from warp_humanoid.cli.main import TOOLS

ROOT = Path(__file__).resolve().parents[2]
SYM6_ONNX = str(ROOT / "policies/sym6/policy.onnx")
SYM6_PT = str(ROOT / "policies/sym6/checkpoint.pt")

# the smallest valid command line of each tool, apart from the output flag under test; {tmp}: the case's directory
BASE_ARGV = {
    "train": ["--task", "sym6", "--device", "cpu"],
    "sweep": ["--task", "sym6", "--timesteps", "1000", "--device", "cpu"],
    "play": ["--task", "sym6", "--checkpoint", SYM6_PT, "--device", "cpu"],
    "evaluate": ["--task", "sym6", "--policy", SYM6_ONNX, "--device", "cpu"],
    "benchmark": [],
    "compare": ["--figure", "velocity", "--run", f"a=sym6:{SYM6_ONNX}", "--device", "cpu"],
    "reproduce": ["--task", "sym6", "--device", "cpu"],
    "transplant": ["--from", SYM6_PT],
    "kinematics_table": [],
    "plot_training": ["--run", "{tmp}"],
    "plot_tracking_functions": [],
    "fit_linkages": [],
    "timestep_study": [],
    "profile_start": [],
}
OUTPUT_LIKE_DESTS = {"out", "json", "video", "plots", "export", "log_dir", "run_dir"}
OUTPUT_LIKE_METAVARS = {"DIR", "FILE", "PATH", "FILE.mp4"}
NOT_OUTPUTS = {("profile_start", "--cache")}  # a kernel cache to read and keep, not a result


class _Parsed(Exception):
    def __init__(self, parser):
        self.parser = parser


def tool_parser(script, tool: str) -> argparse.ArgumentParser:
    """The argparse parser a tool's ``main`` builds (caught at its ``parse_args``)."""
    def catch(self, args=None, namespace=None):
        raise _Parsed(self)

    mp = pytest.MonkeyPatch()
    mp.setattr(argparse.ArgumentParser, "parse_args", catch)
    try:
        with pytest.raises(_Parsed) as parsed:
            script(tool).main(BASE_ARGV[tool])
    finally:
        mp.undo()
    return parsed.value.parser


def output_flags(script) -> list[tuple[str, str, str]]:
    """(tool, flag, kind) of every declared output flag of every tool."""
    found = []
    for tool in sorted(set(TOOLS.values())):
        for action in tool_parser(script, tool)._actions:
            if getattr(action, "output_kind", None):
                found.append((tool, action.option_strings[-1], action.output_kind))
    return found


def test_every_tool_has_a_base_command_line():
    assert set(TOOLS.values()) <= set(BASE_ARGV)


def test_every_output_like_flag_is_declared(script):
    undeclared = []
    for tool in sorted(set(TOOLS.values())):
        for action in tool_parser(script, tool)._actions:
            if not action.option_strings or action.nargs == 0 or (tool, action.option_strings[-1]) in NOT_OUTPUTS:
                continue
            writes = action.metavar in OUTPUT_LIKE_METAVARS and "write" in (action.help or "")
            if (action.dest in OUTPUT_LIKE_DESTS or writes) and not getattr(action, "output_kind", None):
                undeclared.append(f"{tool} {action.option_strings[-1]}")
    assert not undeclared, f"declare these with validate.add_output_argument: {undeclared}"


def test_the_tools_have_output_flags(script):
    flags = {(t, f) for t, f, _ in output_flags(script)}
    assert {("evaluate", "--out"), ("play", "--json"), ("play", "--plots"), ("train", "--log-dir"),
            ("transplant", "--out")} <= flags


def _argv(tool: str, flag: str, path: Path, tmp: Path) -> list[str]:
    return [a.replace("{tmp}", str(tmp)) for a in BASE_ARGV[tool]] + [flag, str(path)]


class _Checked(Exception):
    pass


def test_a_missing_parent_is_created_before_any_work(script, tmp_path, monkeypatch):
    """Each output flag with a missing parent: the tool's check creates the parents and accepts it
    (the patched check stops the tool right after it, before any work)."""
    import warp_humanoid.cli.validate as validate

    flags = output_flags(script)
    for i, (tool, flag, kind) in enumerate(flags):
        case = tmp_path / f"case{i}"
        case.mkdir()
        target = case / "no" / "such" / ("out.png" if kind == "file" else "out")

        def stop_after(real):
            def check(path, *a, **kw):
                real(path, *a, **kw)
                if path is not None and Path(path) == target:
                    raise _Checked
            return check

        for name in ("check_output_file", "check_output_dir"):
            monkeypatch.setattr(validate, name, stop_after(getattr(validate, name)))
        with pytest.raises(_Checked):
            script(tool).main(_argv(tool, flag, target, case))
        monkeypatch.undo()
        assert target.parent.is_dir(), f"{tool} {flag}: {target.parent} not created"


def test_a_file_in_the_way_is_refused_before_any_work(script, script_error, tmp_path):
    for i, (tool, flag, kind) in enumerate(output_flags(script)):
        case = tmp_path / f"case{i}"
        case.mkdir()
        (case / "blocker").write_text("")
        target = case / "blocker" / "sub" / ("out.png" if kind == "file" else "out")
        err = script_error(tool, *_argv(tool, flag, target, case))
        assert err.startswith(f"error: {flag} ") and "cannot be created" in err and err.count("\n") == 1, \
            f"{tool} {flag}: {err!r}"


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root may write anywhere")
def test_an_unwritable_parent_is_refused(tmp_path):
    from warp_humanoid.cli.errors import UserError
    from warp_humanoid.cli.validate import check_output_file

    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(UserError, match="not writable"):
            check_output_file(locked / "a" / "b.json", "--out")
    finally:
        locked.chmod(0o700)
