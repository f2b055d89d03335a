"""What a task gets besides its config: where to write, what to record to, which caches."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from omegaconf import DictConfig

if TYPE_CHECKING:
    from mvlab.record import Recorder


@dataclass
class RunContext:
    run_dir: Path
    recorder: Recorder
    cache_dir: Path
    seed: int

    @classmethod
    def create(cls, cfg: DictConfig, run_dir: Path, recorder: Recorder) -> RunContext:
        return cls(
            run_dir=run_dir, recorder=recorder, cache_dir=Path(cfg.cache_dir), seed=int(cfg.seed)
        )

    def rng(self, *stream: int) -> np.random.Generator:
        """A generator for one independent stream of this run's randomness."""
        return np.random.default_rng([self.seed, *stream])
