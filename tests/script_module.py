"""A file of ``scripts/`` that is no console tool (``deploy_example.py``), imported as a module for
tests that call its functions or its ``main`` in this process, and what a tool's or script's
``main`` says when it refuses its input."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def script_module(name: str):
    """``scripts/<name>.py`` as the module ``scripts_<name>``, imported once and registered in
    ``sys.modules`` (its dataclasses look their module up there)."""
    key = f"scripts_{name}"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, SCRIPTS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[key]
            raise
    return sys.modules[key]


def refused_stderr(main, capsys, *argv) -> str:
    """What ``main(argv)`` writes to stderr when it refuses ``argv`` with exit status 2 (a user
    error, or argparse's usage error)."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        main([str(a) for a in argv])
    assert exit_.value.code == 2, exit_.value.code
    return capsys.readouterr().err


def refusal(main, capsys, *argv) -> str:
    """:func:`refused_stderr`, which must be one line (a user error)."""
    err = refused_stderr(main, capsys, *argv)
    assert len(err.strip().splitlines()) == 1, err
    return err
