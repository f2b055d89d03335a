"""Open-ended Bayesian category model (paper Sec. IV).

Category k is the tuple <n_k, a_k, P(C_k), P(x_i | C_k)>: n_k views learned, a_k the sum of their
feature vectors, P(C_k) = n_k / N with N = sum_k n_k, and the Laplace-smoothed likelihood
P(x_i | C_k) = (a_ik + alpha) / (n_k + alpha d). Because every view sums to one, each likelihood
row sums to one. A view is classified by argmax_k log P(C_k) + sum_i x_i log P(x_i | C_k); exact
ties go to the category taught first. Teach and correct update one category in O(d) and forget
the view. The log-likelihood rows are kept as a matrix so prediction is one matrix-vector product.

``prior="uniform"`` replaces P(C_k) by 1 / K, an ablation of the paper's model: corrections
raise n_k, so with the empirical prior the categories corrected most draw later asks to them.
"""

from __future__ import annotations

import json
from os import PathLike
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from mvlab.learn.agent import EmptyAgentError, check_distribution

FORMAT = "mvlab.category_model"
FORMAT_VERSION = 1
PRIORS = ("empirical", "uniform")


class CategoryModel:
    """Naive-Bayes category memory learned one view at a time (implements ``Agent``)."""

    def __init__(self, alpha: float = 1.0, dim: int | None = None,
                 prior: str = "empirical") -> None:
        """``alpha``: Laplace smoothing pseudo-count (> 0); ``dim``: feature length (None: the
        length of the first taught view); ``prior``: P(C_k) = n_k / N (``empirical``, the
        paper's) or 1 / K (``uniform``)."""
        if not np.isfinite(alpha) or alpha <= 0.0:
            raise ValueError(f"CategoryModel: alpha must be a positive number, got {alpha}")
        if prior not in PRIORS:
            raise ValueError(f"CategoryModel: prior must be one of {PRIORS}, got {prior!r}")
        self.prior = prior
        if dim is not None and dim < 1:
            raise ValueError(f"CategoryModel: dim must be >= 1, got {dim}")
        self.alpha = float(alpha)
        self._dim = dim
        self._labels: list[str] = []
        self._index: dict[str, int] = {}
        self._counts = np.zeros(0, dtype=np.int64)
        self._accumulators = np.zeros((0, dim or 0))
        self._log_likelihood = np.zeros((0, dim or 0))

    @property
    def dim(self) -> int | None:
        """Feature-vector length, fixed by the constructor or the first taught view."""
        return self._dim

    @property
    def labels(self) -> tuple[str, ...]:
        """Category labels in the order they were first taught."""
        return tuple(self._labels)

    @property
    def known_categories(self) -> int:
        return len(self._labels)

    @property
    def stored_instances(self) -> int:
        """N = sum of n_k: the views used to train (the views themselves are not kept)."""
        return int(self._counts[: len(self._labels)].sum())

    def counts(self) -> np.ndarray:
        """n_k per category, in teaching order (copy)."""
        return self._counts[: len(self._labels)].copy()

    def accumulators(self) -> np.ndarray:
        """a_k per category, shape (K, d), in teaching order (copy)."""
        return self._accumulators[: len(self._labels)].copy()

    def log_priors(self) -> np.ndarray:
        """log P(C_k) per category: log(n_k / N), or log(1 / K) for the uniform prior."""
        n = self._counts[: len(self._labels)].astype(np.float64)
        if self.prior == "uniform":
            return np.full(n.size, -np.log(n.size))
        return np.log(n) - np.log(n.sum())

    def log_likelihoods(self) -> np.ndarray:
        """log P(x_i | C_k), shape (K, d) (copy)."""
        return self._log_likelihood[: len(self._labels)].copy()

    def teach(self, label: str, x: ArrayLike) -> None:
        """Add one view to category ``label``, creating the category if it is new."""
        v = self._check(x, "CategoryModel.teach")
        k = self._index.get(label)
        if k is None:
            k = self._add_category(label)
        self._update(k, v)

    def correct(self, label: str, x: ArrayLike) -> None:
        """Add one misclassified view to the known category ``label``."""
        v = self._check(x, "CategoryModel.correct")
        k = self._index.get(label)
        if k is None:
            raise ValueError(f"CategoryModel.correct: unknown category {label!r}; teach it first")
        self._update(k, v)

    def scores(self, x: ArrayLike) -> np.ndarray:
        """log P(C_k) + sum_i x_i log P(x_i | C_k) for every category, in teaching order."""
        if not self._labels:
            raise EmptyAgentError("CategoryModel.predict: no category has been taught yet")
        v = self._check(x, "CategoryModel.predict")
        return self.log_priors() + self._log_likelihood[: len(self._labels)] @ v

    def predict(self, x: ArrayLike) -> str:
        """Label of the maximum-a-posteriori category (ties: first taught)."""
        return self._labels[int(np.argmax(self.scores(x)))]

    def save(self, path: str | PathLike[str]) -> None:
        """Write the model to ``path`` as ``.npz`` (arrays plus a JSON string; no pickle)."""
        meta = {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "alpha": self.alpha,
            "prior": self.prior,
            "dim": self._dim,
            "labels": self._labels,
        }
        with open(path, "wb") as f:
            np.savez(
                f,
                meta=np.array(json.dumps(meta)),
                counts=self.counts(),
                accumulators=self.accumulators(),
            )

    @classmethod
    def load(cls, path: str | PathLike[str]) -> CategoryModel:
        """Read a model written by ``save``; raises ValueError naming the file if it is invalid."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                counts = np.asarray(z["counts"])
                accumulators = np.asarray(z["accumulators"], dtype=np.float64)
        except (OSError, KeyError, ValueError) as e:
            raise ValueError(f"{path}: not a readable category-model file ({e})") from e
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise ValueError(f"{path}: not a category-model file (format {meta!r})")
        if meta.get("version") != FORMAT_VERSION:
            raise ValueError(f"{path}: unsupported category-model version {meta.get('version')}")
        labels, dim, alpha = meta.get("labels"), meta.get("dim"), meta.get("alpha")
        if not isinstance(labels, list) or len(set(labels)) != len(labels):
            raise ValueError(f"{path}: labels must be a list of distinct names")
        k = len(labels)
        expected = (k, dim if dim is not None else 0)
        if (dim is None and k) or counts.shape != (k,) or accumulators.shape != expected:
            raise ValueError(
                f"{path}: {k} labels, counts {counts.shape} and accumulators "
                f"{accumulators.shape} do not match (dim {dim})"
            )
        if np.any(counts < 1) or not np.all(np.isfinite(accumulators)):
            raise ValueError(f"{path}: counts must be >= 1 and accumulators finite")
        try:
            model = cls(alpha=alpha, dim=dim, prior=meta.get("prior", "empirical"))
        except (TypeError, ValueError) as e:
            raise ValueError(f"{path}: invalid alpha {alpha!r}, dim {dim!r} or prior ({e})") from e
        model._labels = list(labels)
        model._index = {label: i for i, label in enumerate(labels)}
        model._counts = counts.astype(np.int64)
        model._accumulators = accumulators
        if k:
            model._log_likelihood = np.log(accumulators + model.alpha) - np.log(
                model._counts[:, None] + model.alpha * dim
            )
        return model

    def _check(self, x: ArrayLike, where: str) -> np.ndarray:
        v = check_distribution(x, self._dim, where)
        if self._dim is None:
            self._dim = v.size
            self._accumulators = np.zeros((0, v.size))
            self._log_likelihood = np.zeros((0, v.size))
        return v

    def _add_category(self, label: str) -> int:
        k = len(self._labels)
        if k == self._counts.shape[0]:
            capacity = max(4, 2 * k)
            self._counts = _grown(self._counts, capacity)
            self._accumulators = _grown(self._accumulators, capacity)
            self._log_likelihood = _grown(self._log_likelihood, capacity)
        self._labels.append(label)
        self._index[label] = k
        return k

    def _update(self, k: int, v: np.ndarray) -> None:
        self._counts[k] += 1
        self._accumulators[k] += v
        d = v.size
        self._log_likelihood[k] = np.log(self._accumulators[k] + self.alpha) - np.log(
            self._counts[k] + self.alpha * d
        )


def _grown(rows: np.ndarray, capacity: int) -> np.ndarray:
    """Copy of ``rows`` with room for ``capacity`` rows; the new rows are zero."""
    out = np.zeros((capacity, *rows.shape[1:]), dtype=rows.dtype)
    out[: rows.shape[0]] = rows
    return out
