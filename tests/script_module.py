"""A file of ``scripts/`` that is no console tool (``deploy_example.py``), imported as a module for
tests that call its functions or its ``main`` in this process."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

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
