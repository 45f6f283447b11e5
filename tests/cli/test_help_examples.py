"""The example command lines of the tools' help texts (their module docstrings, which ``--help``
prints): every path they name exists or is an output, and the cheap ones run."""

from __future__ import annotations

import ast
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SOURCES = sorted([*ROOT.glob("warp_humanoid/cli/*.py"), *ROOT.glob("scripts/*.py")])
OUTPUT_FLAGS = {"--out", "--export", "--json", "--plots", "--video", "--log-dir", "--run-dir", "--logdir"}
"""Flags whose value a command writes (need not exist beforehand)."""
PLACEHOLDER = re.compile(r"<[^>]+>|\.\.\.|[A-Z0-9_]+_CKPT|\bDIR\b")
"""Parts of an example that the reader fills in (``logs/sym6/<stamp>``, ``WBC6_CKPT``)."""


def docstring_examples(path: Path) -> list[str]:
    """The command lines of ``path``'s module docstring: lines starting with ``python scripts/``,
    ``warp-humanoid`` or ``torchrun``, backslash continuations joined, comments dropped."""
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    commands, current = [], ""
    for raw in doc.splitlines():
        line = raw.strip()
        if current:
            current += " " + line
        elif line.startswith(("python scripts/", "warp-humanoid ", "torchrun ")):
            current = line
        else:
            continue
        if current.endswith("\\"):
            current = current[:-1].rstrip()
            continue
        commands.append(current.split("  #")[0].split(" # ")[0].strip())
        current = ""
    return commands


EXAMPLES = [(p.relative_to(ROOT).as_posix(), cmd) for p in SOURCES for cmd in docstring_examples(p)]


def named_paths(cmd: str) -> list[tuple[str, bool]]:
    """(path, is_output) of every path-like argument of ``cmd``: a value of an output flag, a file
    under /tmp (written by another example), or an input that must exist."""
    words = shlex.split(cmd)
    out = []
    for i, w in enumerate(words):
        value = w.split("=", 1)[-1].split(":", 1)[-1].split("@")[0] if ("=" in w or ":" in w) else w
        if w.startswith("-") or "/" not in value or PLACEHOLDER.search(value) or value.startswith("cuda"):
            continue
        is_output = (i > 0 and words[i - 1] in OUTPUT_FLAGS) or value.startswith("/tmp/")
        out.append((value, is_output))
    return out


def test_every_tool_has_examples():
    tools = {p for p, _ in EXAMPLES}
    assert len(EXAMPLES) >= 20 and {"scripts/deploy_example.py", "warp_humanoid/cli/train.py"} <= tools


@pytest.mark.parametrize("source, cmd", EXAMPLES, ids=[c[:70] for _, c in EXAMPLES])
def test_every_path_an_example_names_exists_or_is_an_output(source, cmd):
    words = shlex.split(cmd)
    if words[0] == "python":
        assert (ROOT / words[1]).is_file(), (source, cmd)
    for path, is_output in named_paths(cmd):
        if not is_output:
            assert (ROOT / path).exists(), f"{source}: {cmd!r} names {path!r}, which does not exist"


def test_every_example_parses_with_its_tools_options(capsys):
    """The options of each example are ones its tool accepts (argparse's ``--help`` text lists them)."""
    import importlib

    for source, cmd in EXAMPLES:
        words = shlex.split(cmd)
        if words[0] != "python":
            continue
        name = Path(words[1]).stem
        if Path(words[1]).parent.name != "scripts" or name in ("deploy_example", "render_results"):
            continue
        module = importlib.import_module(f"warp_humanoid.cli.{name}")
        with pytest.raises(SystemExit) as exit_:
            module.main(["--help"])
        assert exit_.value.code == 0
        help_text = capsys.readouterr().out
        for w in words[2:]:
            if w.startswith("--"):
                assert w.split("=")[0] in help_text, f"{source}: {cmd!r}: option {w} unknown to {name}"


def test_the_cheap_examples_run(script, capsys):
    assert script("train").main(["--list-tasks"]) == 0
    assert script("kinematics_table").main(["--compare"]) == 0
    assert script("kinematics_table").main(["--json"]) == 0
    assert "knee" in capsys.readouterr().out


def test_the_deploy_example_runs_without_warp_or_torch():
    """The deployment example's own command line (shortened), in a fresh interpreter: it must not
    import Warp or torch."""
    (cmd,) = [c for s, c in EXAMPLES if s == "scripts/deploy_example.py"]
    words = shlex.split(cmd)
    words[words.index("--steps") + 1] = "40"
    r = subprocess.run([sys.executable, *words[1:], "--check-imports"], cwd=ROOT, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "heavy modules imported: none" in r.stdout
