"""Instance-based nearest-neighbour baseline for the open-ended protocol.

Every taught or corrected view is stored with its label; a query takes the label of the closest
stored view. Distances between probability vectors p, q:
``chi2``: 0.5 * sum_i (p_i - q_i)^2 / (p_i + q_i) (terms with p_i + q_i = 0 count zero), in [0, 1];
``euclidean``: ||p - q||_2. Exact ties go to the view stored first.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from mvlab.learn.agent import EmptyAgentError, check_distribution

Distance = Literal["chi2", "euclidean"]
DISTANCES: tuple[str, ...] = ("chi2", "euclidean")


def chi2_distances(views: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Chi-squared distance from each row of ``views`` (M, d) to ``x`` (d,)."""
    total = views + x
    diff2 = (views - x) ** 2
    ratio = np.divide(diff2, total, out=np.zeros_like(diff2), where=total > 0)
    return 0.5 * ratio.sum(axis=1)


def euclidean_distances(views: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Euclidean distance from each row of ``views`` (M, d) to ``x`` (d,)."""
    return np.linalg.norm(views - x, axis=1)


class NearestNeighbourAgent:
    """Stores every learned view; predicts the label of the nearest one (implements ``Agent``)."""

    def __init__(self, distance: Distance = "chi2", dim: int | None = None) -> None:
        if distance not in DISTANCES:
            raise ValueError(
                f"NearestNeighbourAgent: distance must be one of {DISTANCES}, got {distance!r}"
            )
        self.distance = distance
        self._dim = dim
        self._views = np.zeros((0, dim or 0))
        self._codes = np.zeros(0, dtype=np.int64)
        self._size = 0
        self._labels: list[str] = []
        self._index: dict[str, int] = {}

    @property
    def known_categories(self) -> int:
        return len(self._labels)

    @property
    def stored_instances(self) -> int:
        """Number of stored views."""
        return self._size

    def teach(self, label: str, x: ArrayLike) -> None:
        """Store one view of ``label`` (a new label becomes a known category)."""
        v = self._check(x, "NearestNeighbourAgent.teach")
        if label not in self._index:
            self._index[label] = len(self._labels)
            self._labels.append(label)
        self._store(self._index[label], v)

    def correct(self, label: str, x: ArrayLike) -> None:
        """Store one misclassified view of the known category ``label``."""
        v = self._check(x, "NearestNeighbourAgent.correct")
        if label not in self._index:
            raise ValueError(
                f"NearestNeighbourAgent.correct: unknown category {label!r}; teach it first"
            )
        self._store(self._index[label], v)

    def distances(self, x: ArrayLike) -> np.ndarray:
        """Distance from ``x`` to every stored view, in storage order."""
        if self._size == 0:
            raise EmptyAgentError("NearestNeighbourAgent.predict: no view has been taught yet")
        v = self._check(x, "NearestNeighbourAgent.predict")
        views = self._views[: self._size]
        if self.distance == "chi2":
            return chi2_distances(views, v)
        return euclidean_distances(views, v)

    def predict(self, x: ArrayLike) -> str:
        """Label of the nearest stored view (ties: stored first)."""
        return self._labels[int(self._codes[int(np.argmin(self.distances(x)))])]

    def _check(self, x: ArrayLike, where: str) -> np.ndarray:
        v = check_distribution(x, self._dim, where)
        if self._dim is None:
            self._dim = v.size
            self._views = np.zeros((0, v.size))
        return v

    def _store(self, code: int, v: np.ndarray) -> None:
        if self._size == self._views.shape[0]:
            capacity = max(16, 2 * self._size)
            views = np.zeros((capacity, v.size))
            views[: self._size] = self._views[: self._size]
            codes = np.zeros(capacity, dtype=np.int64)
            codes[: self._size] = self._codes[: self._size]
            self._views, self._codes = views, codes
        self._views[self._size] = v
        self._codes[self._size] = code
        self._size += 1
