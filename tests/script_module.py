"""A file of ``scripts/`` that is no console tool (``deploy_example.py``), imported as a module for
tests that call its functions or its ``main`` in this process, and what such a ``main`` says when
it refuses its input."""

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


def refusal(main, capsys, *argv) -> str:
    """What ``main(argv)`` writes to stderr when it refuses ``argv``: exit status 2 and one line."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        main([str(a) for a in argv])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    return err
