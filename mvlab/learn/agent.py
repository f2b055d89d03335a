"""The learning-agent interface shared by the category model and its baselines (paper Sec. IV).

An agent learns object categories open-endedly from feature vectors: ``teach`` introduces or
extends a category, ``correct`` repairs a category after a wrong answer, ``predict`` answers an
``ask``. Feature vectors are probability distributions (non-negative, summing to one).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

SUM_TOLERANCE = 1e-4
"""Largest accepted deviation of a feature vector's sum from one (float32 softmax noise)."""


class EmptyAgentError(RuntimeError):
    """Raised when an agent is asked to predict before any category was taught."""


@runtime_checkable
class Agent(Protocol):
    """What the simulated user and cross-validation need from a learner."""

    def teach(self, label: str, x: ArrayLike) -> None:
        """Learn one labelled view, creating the category if it is new."""
        ...

    def correct(self, label: str, x: ArrayLike) -> None:
        """Learn one labelled view of a known category after a wrong prediction."""
        ...

    def predict(self, x: ArrayLike) -> str:
        """Return the label of the best-matching known category."""
        ...

    @property
    def known_categories(self) -> int:
        """Number of categories taught so far."""
        ...

    @property
    def stored_instances(self) -> int:
        """Number of views the agent has learned from (or keeps)."""
        ...


def check_distribution(
    x: ArrayLike, dim: int | None, where: str, tolerance: float = SUM_TOLERANCE
) -> np.ndarray:
    """Validate a feature vector as a probability distribution and return it as float64.

    ``dim`` is the expected length (None: any length >= 1); ``where`` names the caller in errors.
    """
    v = np.asarray(x, dtype=np.float64)
    if v.ndim != 1 or v.size == 0:
        raise ValueError(f"{where}: feature vector must be 1-D and non-empty, got shape {v.shape}")
    if dim is not None and v.size != dim:
        raise ValueError(f"{where}: feature vector has dimension {v.size}, expected {dim}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{where}: feature vector contains NaN or infinite values")
    if np.any(v < 0.0):
        raise ValueError(f"{where}: feature vector has negative entries (min {v.min():.3g})")
    total = float(v.sum())
    if abs(total - 1.0) > tolerance:
        raise ValueError(
            f"{where}: feature vector must sum to 1 (a probability vector), sums to {total:.6g}"
        )
    return v
