"""Object sets by name, as the config names them: the procedural library or a URDF directory."""

from __future__ import annotations

from pathlib import Path

from mvlab.sim.objects import ObjectSpec


def resolve_object_set(
    name: str, *, cache_dir: Path, seed: int, categories: int | list[str] = 51,
    instances_per_category: int = 6,
) -> list[ObjectSpec]:
    """``synthetic`` (the procedural library), ``random_urdfs`` (pybullet_data, unlabelled),
    or a directory of URDF folders labelled by folder name."""
    if name == "synthetic":
        from mvlab.sim.library import object_library

        return object_library(categories, instances_per_category, seed, cache_dir / "objects")
    from mvlab.sim.urdf_set import urdf_object_set

    if name == "random_urdfs":
        import pybullet_data

        return urdf_object_set(Path(pybullet_data.getDataPath()) / "random_urdfs", labelled=False)
    root = Path(name).expanduser()
    if not root.is_dir():
        raise ValueError(
            f"object_set={name!r}: not 'synthetic', 'random_urdfs' or an existing directory "
            "of URDF folders"
        )
    return urdf_object_set(root)
