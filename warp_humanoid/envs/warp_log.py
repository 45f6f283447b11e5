"""What Warp prints: its per-module load lines (about 50 per environment) and, at initialisation on
a machine without an NVIDIA driver, a no-CUDA-driver warning. The command-line tools and the
Gymnasium environments hide both unless asked to be verbose; Warp's other warnings and errors stay."""

from __future__ import annotations

import os
import sys
import tempfile
from typing import Optional

NO_CUDA_DRIVER = "Could not find or load the NVIDIA CUDA driver"
"""Warp's native warning at initialisation on a machine without an NVIDIA driver."""


def quiet_warp(verbose: bool = False, device: Optional[str] = None) -> None:
    """Warp's per-module load lines on (``verbose``) or off; for ``device == "cpu"`` (and not
    ``verbose``) Warp is initialised here without its no-CUDA-driver warning (a CPU run needs no
    driver)."""
    import warp as wp

    wp.config.log_level = wp.LOG_INFO if verbose else wp.LOG_WARNING
    if device == "cpu" and not verbose:
        init_warp_without_driver_warning()


def init_warp_without_driver_warning() -> None:
    """``wp.init()`` with what its native code writes to file descriptor 2 captured, and
    re-emitted but for the no-CUDA-driver line; nothing if Warp is initialised already."""
    import warp as wp

    if getattr(sys.modules.get("warp._src.context"), "runtime", None) is not None:
        return
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as captured:
        os.dup2(captured.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        text = captured.read().decode(errors="replace")
    for line in text.splitlines():
        if NO_CUDA_DRIVER not in line:
            print(line, file=sys.stderr)


__all__ = ["NO_CUDA_DRIVER", "quiet_warp", "init_warp_without_driver_warning"]
