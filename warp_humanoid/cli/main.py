"""``warp-humanoid <tool> [args]``: one entry point for the command-line tools.

    warp-humanoid train --task wbc_varying
    warp-humanoid play --task sym6 --checkpoint policies/sym6/policy.onnx --device cpu
    warp-humanoid evaluate --task sym6 --policy policies/sym6/policy.onnx --device cpu
"""

from __future__ import annotations

import importlib
import sys

TOOLS = {
    "train": "train", "sweep": "sweep", "play": "play", "evaluate": "evaluate", "benchmark": "benchmark", "export": "play",
    "compare": "compare", "reproduce": "reproduce", "transplant": "transplant",
    "kinematics-table": "kinematics_table", "plot-training": "plot_training",
    "plot-tracking-functions": "plot_tracking_functions", "fit-linkages": "fit_linkages",
    "timestep-study": "timestep_study", "profile-start": "profile_start",
}
"""Tool name -> module of ``warp_humanoid.cli`` (``export`` is ``play --export DIR``)."""


def plain_text(doc: str) -> str:
    """A docstring for the terminal: without reStructuredText's double backticks."""
    return doc.replace("``", "")


def usage() -> str:
    return "usage: warp-humanoid {" + ",".join(TOOLS) + "} [args]  (warp-humanoid TOOL --help)"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(plain_text(__doc__).strip() + "\n\n" + usage())
        return 0 if argv else 2
    tool, rest = argv[0], argv[1:]
    if tool not in TOOLS:
        print(f"error: unknown tool {tool!r}; known: {', '.join(TOOLS)}", file=sys.stderr)
        return 2
    return importlib.import_module(f"warp_humanoid.cli.{TOOLS[tool]}").main(rest)


if __name__ == "__main__":
    raise SystemExit(main())
