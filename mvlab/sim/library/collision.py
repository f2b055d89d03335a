"""Collision shapes: convex pieces that pybullet can load, one OBJ per <collision> element.

Convex objects collide as their convex hull. Concave ones (vessels, curved and holed tools)
are cut into a grid of cells and each connected piece of a cell becomes its convex hull:
fast (milliseconds), deterministic, and the cavity stays open to within a cell's chord.
coacd's approximate convex decomposition is the alternative where a grid is too coarse; it
takes seconds to tens of seconds an object here.
"""

from __future__ import annotations

import coacd
import numpy as np
import trimesh

METHODS = ("grid", "coacd")

# coacd settings: coarse but bounded (threshold = concavity tolerance, relative to the size).
COACD_SETTINGS = dict(threshold=0.08, max_convex_hull=8, preprocess_mode="off", resolution=1000,
                      mcts_iterations=40, mcts_nodes=10, mcts_max_depth=2)

# Pieces smaller than this fraction of the solid's volume are slivers from cutting: dropped.
MIN_PIECE_FRACTION = 1e-4


def grid_pieces(solid: trimesh.Trimesh, cells: tuple[int, int, int]) -> list[trimesh.Trimesh]:
    """Convex hulls of the connected pieces of ``solid`` in each cell of a grid over its bounds."""
    if len(cells) != 3 or min(cells) < 1:
        raise ValueError(f"collision grid needs three positive cell counts, got {cells}")
    lo, hi = solid.bounds
    pad = 1e-3 * np.ptp(solid.bounds, axis=0).max()
    edges = [np.linspace(lo[k] - pad, hi[k] + pad, cells[k] + 1) for k in range(3)]
    floor = MIN_PIECE_FRACTION * solid.volume
    pieces = []
    for i, j, k in np.ndindex(*cells):
        cell = trimesh.creation.box(bounds=[[edges[0][i], edges[1][j], edges[2][k]],
                                            [edges[0][i + 1], edges[1][j + 1], edges[2][k + 1]]])
        part = trimesh.boolean.intersection([solid, cell], engine="manifold")
        if part.is_empty:
            continue
        for component in part.split(only_watertight=False):
            hull = component.convex_hull
            if hull.volume > floor:
                pieces.append(hull)
    return pieces


def coacd_pieces(solid: trimesh.Trimesh, seed: int) -> list[trimesh.Trimesh]:
    """Convex hulls of coacd's approximate convex decomposition of ``solid``."""
    coacd.set_log_level("error")
    mesh = coacd.Mesh(np.asarray(solid.vertices), np.asarray(solid.faces))
    parts = coacd.run_coacd(mesh, seed=seed, **COACD_SETTINGS)
    hulls = [trimesh.Trimesh(v, f).convex_hull for v, f in parts]
    return [h for h in hulls if h.volume > MIN_PIECE_FRACTION * solid.volume]


def collision_pieces(solid: trimesh.Trimesh, cells: tuple[int, int, int] | None,
                     method: str, seed: int) -> list[trimesh.Trimesh]:
    """Convex pieces for ``solid``: its hull when ``cells`` is None, else grid or coacd pieces."""
    if method not in METHODS:
        raise ValueError(f"collision method must be one of {METHODS}, got {method!r}")
    if cells is None:
        return [solid.convex_hull]
    if method == "grid":
        return grid_pieces(solid, cells)
    return coacd_pieces(solid, seed)
