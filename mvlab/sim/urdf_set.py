"""Object sets from directories of URDF folders (pybullet_data random_urdfs, YCB, ...)."""

from __future__ import annotations

from pathlib import Path

from mvlab.sim.objects import ObjectSpec


def urdf_object_set(root: str | Path, pattern: str = "*/*.urdf", labelled: bool = True,
                    scale: float = 1.0) -> list[ObjectSpec]:
    """Every URDF under `root` matching `pattern`, sorted by relative path.

    Each object is named after its folder (its path relative to `root`; the URDF's stem is
    appended where a folder holds several or URDFs lie directly in `root`). labelled=True
    makes that name the category too (each folder its own category); labelled=False leaves
    the category unknown (None).
    URDF paths are stored absolute so that specs load from any working directory.
    """
    root = Path(root).expanduser()
    if not root.is_dir():
        raise FileNotFoundError(f"object set directory not found: {root}")
    if scale <= 0:
        raise ValueError(f"object set {root}: scale must be positive, got {scale}")
    urdfs = sorted(root.glob(pattern), key=lambda f: f.relative_to(root).as_posix())
    if not urdfs:
        raise ValueError(f"object set {root}: no files match pattern {pattern!r}")
    folders = [f.parent.relative_to(root).as_posix() for f in urdfs]
    if "." in folders or len(set(folders)) < len(folders):
        names = [f.relative_to(root).with_suffix("").as_posix() for f in urdfs]
    else:
        names = folders
    source = f"urdf_dir:{root.resolve().name}"
    return [ObjectSpec(str(f.resolve()), name if labelled else None, name, scale, source)
            for f, name in zip(urdfs, names, strict=True)]
