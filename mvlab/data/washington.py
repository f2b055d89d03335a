"""Washington RGB-D Object Dataset (Lai et al. 2011), point-cloud release.

Layout: ``<root>/<category>/<category>_<instance>/<category>_<instance>_<video>_<frame>.pcd``
(category names may contain underscores, e.g. ``food_box``). Fields are ``x y z rgb imX imY``;
``rgb`` is packed 0x00RRGGBB. Samples are sorted by category name, then instance, video and
frame numbers. ``frame_stride`` keeps every stride-th frame of each video in that order, starting
with the first (the usual convention is 5).
"""

from __future__ import annotations

import re
from os import PathLike
from pathlib import Path

from mvlab.data.pcd import DatasetError, PcdDataset, PcdSample

LAYOUT = "<root>/<category>/<category>_<instance>/<category>_<instance>_<video>_<frame>.pcd"


class WashingtonDataset(PcdDataset):
    """Views of the Washington RGB-D Object Dataset, listed eagerly, loaded lazily."""

    layout = LAYOUT

    def __init__(self, root: str | PathLike[str], frame_stride: int = 1) -> None:
        if frame_stride < 1:
            raise ValueError(f"WashingtonDataset: frame_stride must be >= 1, got {frame_stride}")
        self.frame_stride = frame_stride
        keyed = sorted((_parse(Path(root), path) for path in self.pcd_files(root)),
                       key=lambda item: item[0])
        samples = [sample for (*_, frame_index), sample in _index_frames(keyed)
                   if frame_index % frame_stride == 0]
        super().__init__(root, samples)


def _parse(root: Path, path: Path) -> tuple[tuple[str, int, int, int], PcdSample]:
    """Sort key (category, instance, video, frame) and sample of one file, checking its name."""
    parts = path.relative_to(root).parts
    if len(parts) != 3:
        raise DatasetError(f"WashingtonDataset: {path} is not at the expected depth under "
                           f"{root} (expected layout {LAYOUT})")
    category, instance_dir, name = parts
    instance = re.fullmatch(re.escape(category) + r"_(\d+)", instance_dir)
    view = re.fullmatch(re.escape(instance_dir) + r"_(\d+)_(\d+)\.pcd", name)
    if instance is None or view is None:
        raise DatasetError(f"WashingtonDataset: {path} does not match the expected layout "
                           f"{LAYOUT}")
    key = (category, int(instance.group(1)), int(view.group(1)), int(view.group(2)))
    return key, PcdSample(category, instance_dir, path.stem, path)


def _index_frames(
    keyed: list[tuple[tuple[str, int, int, int], PcdSample]],
) -> list[tuple[tuple[str, int, int, int], PcdSample]]:
    """Replace each key's frame number by the frame's position within its video (sorted input)."""
    out = []
    previous = None
    position = 0
    for (category, instance, video, _), sample in keyed:
        video_key = (category, instance, video)
        position = position + 1 if video_key == previous else 0
        previous = video_key
        out.append(((category, instance, video, position), sample))
    return out
