"""Restaurant Object Dataset (Kasaei et al. 2015): 10 categories of segmented object views.

Layout: ``<root>/<category>/*.pcd``. The layout carries no instance ids, so each view is its own
instance (``instance_id == view_id == "<category>/<file stem>"``). Samples are sorted by category
name, then by file name with embedded numbers compared numerically.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path

from mvlab.data.pcd import DatasetError, PcdDataset, PcdSample, natural_key

LAYOUT = "<root>/<category>/<view>.pcd"


class RestaurantDataset(PcdDataset):
    """Views of the Restaurant Object Dataset, listed eagerly, loaded lazily."""

    layout = LAYOUT

    def __init__(self, root: str | PathLike[str]) -> None:
        root_path = Path(root)
        samples = []
        for path in self.pcd_files(root_path):
            parts = path.relative_to(root_path).parts
            if len(parts) != 2:
                raise DatasetError(f"RestaurantDataset: {path} is not at the expected depth "
                                   f"under {root_path} (expected layout {LAYOUT})")
            view_id = f"{parts[0]}/{path.stem}"
            samples.append(PcdSample(parts[0], view_id, view_id, path))
        samples.sort(key=lambda s: (s.category, natural_key(s.path.name)))
        super().__init__(root_path, samples)
