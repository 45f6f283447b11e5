"""The package as a whole: a light top-level import, explicit registration, no import circle, a layout by role."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "warp_humanoid"
ROLES = ("robot", "envs", "rl", "deploy", "analysis", "sweep", "cli")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path, modules: set[str]) -> set[str]:
    """Modules of ``modules`` that ``path`` imports, at module level or inside a function."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in modules}
    return found - {name}


def import_graph() -> dict[str, set[str]]:
    files = sorted(PACKAGE.rglob("*.py")) + sorted((ROOT / "tasks").rglob("*.py"))
    modules = {module_name(f) for f in files}
    return {module_name(f): imported_modules(f, modules) for f in files}


def test_no_import_circle():
    """Depth-first search for a cycle among the imports of the package and the task table, deferred
    (function-level) imports included: a module never depends on one that depends on it."""
    graph = import_graph()
    done: set[str] = set()
    stack: list[str] = []

    def visit(node: str) -> None:
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt in stack:
                pytest.fail("import circle: " + " -> ".join(stack[stack.index(nxt):] + [nxt]))
            if nxt not in done:
                visit(nxt)
        stack.pop()
        done.add(node)

    for node in sorted(graph):
        if node not in done:
            visit(node)


def test_import_circle_detector_finds_a_circle(tmp_path, monkeypatch):
    """The detector above can fail: a made-up pair of modules that import each other is reported."""
    graph = {"a.x": {"a.y"}, "a.y": {"a.x"}}
    monkeypatch.setattr(sys.modules[__name__], "import_graph", lambda: graph)
    with pytest.raises(pytest.fail.Exception, match="import circle: a.x -> a.y -> a.x"):
        test_no_import_circle()


def test_import_is_light_and_registers_the_tasks():
    """``import warp_humanoid`` loads neither Warp nor torch and registers every task and its Gymnasium id."""
    code = ("import sys, gymnasium, warp_humanoid\n"
            "from warp_humanoid.envs.registry import task_names\n"
            "heavy = sorted(m for m in ('warp', 'torch', 'mujoco_warp', 'rsl_rl') if m in sys.modules)\n"
            "missing = [t for t in task_names() if f'WarpHumanoid/{t}-v0' not in gymnasium.registry]\n"
            "print(heavy, len(task_names()), missing)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert out.startswith("[] ") and out.strip().endswith(" []"), out
    assert int(out.split()[1]) >= 13, out


def test_package_is_arranged_by_role():
    """Top-level modules of the package are only its entry points; everything else sits in a role package."""
    top = sorted(p.stem for p in PACKAGE.glob("*.py"))
    assert top == ["__init__", "registration"], top
    for role in ROLES:
        assert (PACKAGE / role / "__init__.py").is_file(), role
    tests = {p.name for p in (ROOT / "tests").iterdir() if p.is_dir() and p.name != "data" and not p.name.startswith("__")}
    assert tests <= set(ROLES), f"test folders {sorted(tests - set(ROLES))} mirror no package folder"
