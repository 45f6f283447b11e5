"""The collision broad phase mujoco_warp runs: one set of names for the task configs and the CLI.

mujoco_warp's ``nxn`` broad phase tests every pair of geoms that may collide, in every world and
physics step, with a bounding-volume check. On the plane that is a handful of pairs; on the box
terrain (``TerrainConfig.geometry="boxes"``) it is each sole sphere against each box of the grid
(8 spheres x 444 boxes on ``TERRAINS["training"]``, about 3,600 pairs per world). The ``sap_*``
broad phases project each world's bounding spheres on one axis, sort them (``sap_tile``: a
tile sort, ``sap_segmented``: a segmented sort) and test only the pairs whose projections
overlap. They find the same pairs; which costs less depends on the ground and the number of
worlds, so it is a task setting measured with ``scripts/benchmark.py --env broadphase=NAME``.
C MuJoCo has no such option; the C side of sim-to-sim is unaffected.
"""

from __future__ import annotations

BROADPHASES: dict[str, int] = {"nxn": 0, "sap_tile": 1, "sap_segmented": 2}
"""Allowed ``EnvConfig.broadphase`` names -> the value of ``mujoco_warp.BroadphaseType``
(``_src/types.py``; a test checks the two agree)."""
DEFAULT_BROADPHASE = "nxn"
"""What ``mujoco_warp.put_model`` chooses for every model of this project (it sorts only past
250,000 candidate geom pairs)."""


def check_broadphase(name: object, what: str = "EnvConfig.broadphase") -> str:
    """``name`` if it is one of :data:`BROADPHASES`, else a one-line ValueError listing them."""
    if not isinstance(name, str) or name not in BROADPHASES:
        raise ValueError(f"{what} {name!r} is not a broad phase; allowed: {', '.join(BROADPHASES)}")
    return name


__all__ = ["BROADPHASES", "DEFAULT_BROADPHASE", "check_broadphase"]
