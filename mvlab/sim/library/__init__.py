"""Procedural, categorised object library: the 51 Washington RGB-D categories as URDFs.

``object_library`` builds (or reads from the cache) several instances per category;
``build_instance`` one of them; ``generate_model`` the in-memory model without writing files.
Load the URDFs with ``pybullet.URDF_USE_INERTIA_FROM_FILE`` to use the written inertia.
"""

from __future__ import annotations

from pathlib import Path

from mvlab.progress import progress_bar
from mvlab.sim.library.build import (
    DEFAULT_CACHE_DIR,
    LIBRARY_VERSION,
    build_instance,
    generate_model,
)
from mvlab.sim.library.categories import REGISTRY
from mvlab.sim.library.model import ObjectModel, Part
from mvlab.sim.objects import ObjectSpec

CATEGORIES: tuple[str, ...] = tuple(sorted(REGISTRY))


def select_categories(categories: int | list[str]) -> list[str]:
    """The first n of CATEGORIES for an int, else the named categories (validated)."""
    if isinstance(categories, int):
        if not 1 <= categories <= len(CATEGORIES):
            raise ValueError(f"categories must be 1..{len(CATEGORIES)}, got {categories}")
        return list(CATEGORIES[:categories])
    unknown = [c for c in categories if c not in REGISTRY]
    if unknown or not categories:
        raise ValueError(f"unknown or empty object categories {unknown}; known: {CATEGORIES}")
    return list(categories)


def object_library(categories: int | list[str], instances_per_category: int, seed: int,
                   cache_dir: str | Path = DEFAULT_CACHE_DIR,
                   progress: bool = True, collision: str = "grid") -> list[ObjectSpec]:
    """Specs of instances 0..n-1 of each category, built into ``cache_dir`` where missing.

    collision: decomposition of concave objects, "grid" (fast) or "coacd" (see ``collision``).
    """
    names = select_categories(categories)
    if instances_per_category < 1:
        raise ValueError(f"instances_per_category must be >= 1, got {instances_per_category}")
    jobs = [(c, i) for c in names for i in range(instances_per_category)]
    return [build_instance(c, i, seed, cache_dir, collision)
            for c, i in progress_bar(jobs, desc="object library", unit="object",
                                     enabled=progress)]


__all__ = ["CATEGORIES", "LIBRARY_VERSION", "ObjectModel", "ObjectSpec", "Part",
           "build_instance", "generate_model", "object_library", "select_categories"]
