"""The synthetic recognition dataset as one recording, cached by a hash of its settings.

Every instance of the procedural library is rendered on the turntable (``mvlab.data.synthetic``)
and each view's labelled cloud is written to ``<cache>/datasets/synthetic-<hash>.mcap``. The
file appears atomically when complete, so a second request (or a later task) is instant and
an interrupted build leaves nothing half-written behind.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mvlab.data.cache_lock import entry_lock
from mvlab.data.sources import RecordedViews
from mvlab.progress import progress_bar

LOG_STEP_NS = 1_000_000  # logical time between views in the dataset recording


@dataclass(frozen=True)
class SyntheticDatasetSettings:
    """Which instances and how many turntable views (views_per_instance over all elevations)."""

    categories: int | tuple[str, ...] = 51
    instances_per_category: int = 6
    views_per_instance: int = 36
    elevations_deg: tuple[float, ...] = (30.0, 45.0, 60.0)
    image_size: int = 128
    seed: int = 0
    library_version: str = field(default="")

    def __post_init__(self) -> None:
        from mvlab.sim.library import LIBRARY_VERSION

        if not self.library_version:
            object.__setattr__(self, "library_version", LIBRARY_VERSION)
        if self.views_per_instance % len(self.elevations_deg):
            raise ValueError(
                f"dataset.views_per_instance={self.views_per_instance} must be a multiple of the "
                f"number of camera elevations ({len(self.elevations_deg)}: {self.elevations_deg})")
        if self.instances_per_category < 1:
            raise ValueError("dataset.instances_per_category must be >= 1")

    @property
    def azimuths(self) -> int:
        return self.views_per_instance // len(self.elevations_deg)

    def digest(self) -> str:
        blob = json.dumps(asdict(self), sort_keys=True, default=list)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def dataset_path(settings: SyntheticDatasetSettings, cache_dir: Path) -> Path:
    return Path(cache_dir) / "datasets" / f"synthetic-{settings.digest()}.mcap"


def synthetic_dataset(settings: SyntheticDatasetSettings, cache_dir: Path,
                      progress: bool = True) -> RecordedViews:
    """The dataset's views, rendering and recording them first if not cached (a job that
    finds another rendering the same dataset waits for it, then reads its file)."""
    path = dataset_path(settings, cache_dir)
    if not path.exists():
        with entry_lock(path):
            if not path.exists():
                render_dataset(settings, cache_dir, path, progress)
    return RecordedViews(path, key=settings.digest())


def render_dataset(settings: SyntheticDatasetSettings, cache_dir: Path, path: Path,
                   progress: bool = True) -> int:
    """Render every view into ``path`` (atomically); returns the number of views."""
    from mvlab.data.synthetic import Turntable, TurntableSettings
    from mvlab.record import Recorder
    from mvlab.sim.library import object_library

    categories = settings.categories
    if not isinstance(categories, int):
        categories = list(categories)
    specs = object_library(categories, settings.instances_per_category, settings.seed,
                           Path(cache_dir) / "objects", progress=progress)
    rng = np.random.default_rng(settings.seed)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.unlink(missing_ok=True)  # left by a killed process that had this process id
    config = json.dumps(asdict(settings), indent=2, default=list)
    total = len(specs) * settings.views_per_instance
    count = 0
    with (Recorder(tmp, task="make_dataset", seed=settings.seed, config_yaml=config) as rec,
          Turntable(TurntableSettings(image_size=settings.image_size)) as turntable,
          progress_bar(total=total, desc="dataset views", unit="view", enabled=progress) as bar):
        for spec in specs:
            for view in turntable.views(spec, settings.elevations_deg, settings.azimuths, rng):
                rec.log_object(view.points, view.colors, count * LOG_STEP_NS,
                               object_id=view.view_id, category=view.category,
                               instance=view.instance_id, view_id=view.view_id,
                               elevation_deg=view.elevation_deg, azimuth_deg=view.azimuth_deg)
                count += 1
                bar.update()
            rec.boundary()
    os.replace(tmp, path)
    return count
