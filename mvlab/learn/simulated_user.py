"""Simulated user and the open-ended teach/ask/correct protocol (paper Sec. V-C).

One experiment with seed ``s`` (``rng = np.random.default_rng(s)``):

* Shuffling, in this order: the category order is ``sorted(pool)`` permuted by
  ``rng.permutation(len(categories))``; then, for each category in sorted-name order, its views
  (in the order the pool lists them) are permuted by ``rng.permutation(len(views))``. Views are
  used in that permuted order, each at most once.
* teach(c): the next ``teach_views`` unused views of c are taught one by one (action ``teach``);
  c becomes known. If c has fewer unused views, the experiment stops with ``lack_of_data``.
  Teaching resets the window of asks and the no-improvement counter.
* The first category is taught, then ask iterations repeat. A cursor cycles over the known
  categories in teaching order (teaching appends a category; the cursor does not move). Its
  category c gives its next unused view; if it has none, stop with ``lack_of_data``. The agent
  predicts (``ask``); if wrong, the user corrects it in the same iteration (``correct``) with c and
  that view.
* With k asks since the last teach and n known categories: once k >= n the window accuracy is the
  accuracy of the last min(k, 3n) asks since the last teach. If it exceeds ``tau`` it is recorded
  and the next category is taught, or, when all are taught, the experiment stops with
  ``all_learned``. Otherwise, when k > 3n, one iteration without improvement is counted; when the
  count exceeds ``breakpoint`` the accuracy is recorded and the experiment stops (``breakpoint``).
  A ``lack_of_data`` stop at ask time records the window accuracy over the last min(k, 3n) asks
  when k >= 1 (a failed teach records nothing more: its window was just recorded).

Metrics: ``qci`` asks; ``alc`` categories taught; ``aic`` = (teach_views * alc + corrections) / alc,
the views learned per category; ``gca`` correct asks / asks; ``apa`` the mean of the recorded
accuracies. A metric with a zero denominator is NaN.

Every action emits one event dict with exactly the keys of ``EVENT_KEYS``: ``iteration`` counts
asks so far in the experiment, including the current one (0 for the teaches before the first
ask); ``predicted`` is None for teach and the wrong answer for correct; ``correct`` is None for
teach and False for correct; ``known_categories`` and ``stored_instances`` are read from the agent
after the action; ``window_accuracy`` is set on an ask once k >= n, else None.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from mvlab.learn.agent import Agent

ALL_LEARNED = "all_learned"
LACK_OF_DATA = "lack_of_data"
BREAKPOINT = "breakpoint"
STOP_REASONS = (ALL_LEARNED, LACK_OF_DATA, BREAKPOINT)

EVENT_KEYS = (
    "experiment",
    "iteration",
    "action",
    "category",
    "predicted",
    "correct",
    "view_id",
    "known_categories",
    "stored_instances",
    "window_accuracy",
)

ViewPool = Mapping[str, Sequence[tuple[str, ArrayLike]] | Sequence[str]]
"""Category -> its views: (view_id, feature) pairs, or bare view ids when features are lazy."""

Emit = Callable[[dict[str, Any]], None]


@dataclass(frozen=True)
class ProtocolSettings:
    """Simulated-user settings: ``tau`` accuracy threshold, ``breakpoint`` iterations without
    improvement, ``teach_views`` views per teach action."""

    tau: float = 0.75
    breakpoint: int = 100
    teach_views: int = 3

    def __post_init__(self) -> None:
        if not 0.0 <= self.tau < 1.0:
            raise ValueError(f"ProtocolSettings.tau must be in [0, 1), got {self.tau}")
        if self.breakpoint < 0:
            raise ValueError(f"ProtocolSettings.breakpoint must be >= 0, got {self.breakpoint}")
        if self.teach_views < 1:
            raise ValueError(f"ProtocolSettings.teach_views must be >= 1, got {self.teach_views}")


# Outcomes of judging the window after an ask.
WAIT = "wait"
PASSED = "passed"
STAGNANT = "stagnant"


def window_mean(window: Sequence[bool], known: int) -> float:
    """Accuracy of the last min(k, 3 * known) asks of ``window`` (k = len(window) >= 1)."""
    m = min(len(window), 3 * known)
    return float(np.mean(window[len(window) - m :]))


def judge_window(
    window: Sequence[bool], known: int, stagnant: int, settings: ProtocolSettings
) -> tuple[float | None, str, int]:
    """The user's decision after an ask: (window accuracy or None, outcome, stagnation count).

    Outcome is ``passed`` (accuracy > tau), ``breakpoint`` (stagnation count > breakpoint),
    ``stagnant`` (one more iteration without improvement) or ``wait``.
    """
    k = len(window)
    if k < known or k == 0:
        return None, WAIT, stagnant
    acc = window_mean(window, known)
    if acc > settings.tau:
        return acc, PASSED, stagnant
    if k > 3 * known:
        stagnant += 1
        return acc, (BREAKPOINT if stagnant > settings.breakpoint else STAGNANT), stagnant
    return acc, WAIT, stagnant


def ratio(numerator: float, denominator: float) -> float:
    """numerator / denominator, NaN when the denominator is zero."""
    return float(numerator) / denominator if denominator else float("nan")


@dataclass(frozen=True)
class ExperimentResult:
    """Outcome of one experiment: the paper's metrics plus curves for its plots.

    ``taught``: categories in teaching order with the iteration each was taught at;
    ``instances_per_category``: views learned per taught category (teach + corrections);
    per-ask curves (one entry per iteration, read at its end): ``known_curve`` categories known,
    ``stored_curve`` agent's stored instances, ``accuracy_curve`` global accuracy so far.
    """

    experiment: int
    seed: int
    qci: int
    alc: int
    aic: float
    gca: float
    apa: float
    stop_reason: str
    corrections: int
    accuracies: tuple[float, ...]
    category_order: tuple[str, ...]
    taught: tuple[tuple[str, int], ...]
    instances_per_category: tuple[tuple[str, int], ...]
    known_curve: tuple[int, ...]
    stored_curve: tuple[int, ...]
    accuracy_curve: tuple[float, ...]

    def summary(self) -> dict[str, Any]:
        """The per-experiment summary row: seed, qci, alc, aic, gca, apa, stop_reason."""
        return {
            "seed": self.seed,
            "qci": self.qci,
            "alc": self.alc,
            "aic": self.aic,
            "gca": self.gca,
            "apa": self.apa,
            "stop_reason": self.stop_reason,
        }


def shuffled_pool(pool: ViewPool, seed: int) -> tuple[list[str], dict[str, list[int]]]:
    """Category order and per-category view order for ``seed`` (see the module docstring)."""
    if not pool:
        raise ValueError("run_experiment: the view pool holds no category")
    rng = np.random.default_rng(seed)
    categories = sorted(pool)
    order = [categories[i] for i in rng.permutation(len(categories))]
    views = {c: [int(i) for i in rng.permutation(len(pool[c]))] for c in categories}
    return order, views


@dataclass
class _Experiment:
    """The protocol's state during one experiment; one method per step of the module docstring."""

    agent: Agent
    pool: ViewPool
    settings: ProtocolSettings
    experiment: int
    emit: Emit | None
    features: Callable[[str], ArrayLike] | None
    order: list[str]
    view_order: dict[str, list[int]]
    cursor: dict[str, int] = field(default_factory=dict)
    taught: list[tuple[str, int]] = field(default_factory=list)
    learned: dict[str, int] = field(default_factory=dict)
    window: list[bool] = field(default_factory=list)
    recorded: list[float] = field(default_factory=list)
    known_curve: list[int] = field(default_factory=list)
    stored_curve: list[int] = field(default_factory=list)
    accuracy_curve: list[float] = field(default_factory=list)
    asks: int = 0
    correct_asks: int = 0
    corrections: int = 0
    stagnant: int = 0
    position: int = 0

    def __post_init__(self) -> None:
        self.cursor = dict.fromkeys(self.order, 0)
        self.learned = dict.fromkeys(self.order, 0)

    def next_view(self, category: str) -> tuple[str, ArrayLike]:
        """The category's next unused view as (view_id, feature); advances its cursor."""
        entry = self.pool[category][self.view_order[category][self.cursor[category]]]
        self.cursor[category] += 1
        if self.features is not None:
            if not isinstance(entry, str):
                raise ValueError(f"run_experiment: with features=..., views of {category!r} "
                                 f"must be view-id strings, got {type(entry).__name__}")
            return entry, self.features(entry)
        if isinstance(entry, str) or len(entry) != 2:
            raise ValueError(f"run_experiment: views of {category!r} must be (view_id, feature) "
                             "pairs (or pass features=...)")
        return str(entry[0]), entry[1]

    def unused(self, category: str) -> int:
        return len(self.view_order[category]) - self.cursor[category]

    def send(self, action: str, category: str, predicted: str | None, correct: bool | None,
             view_id: str, window_accuracy: float | None = None) -> None:
        if self.emit is not None:
            self.emit({
                "experiment": self.experiment, "iteration": self.asks, "action": action,
                "category": category, "predicted": predicted, "correct": correct,
                "view_id": view_id, "known_categories": int(self.agent.known_categories),
                "stored_instances": int(self.agent.stored_instances),
                "window_accuracy": window_accuracy,
            })

    def teach_next(self) -> bool:
        """Teach the next category in order; False (nothing taught) when it lacks views."""
        category = self.order[len(self.taught)]
        if self.unused(category) < self.settings.teach_views:
            return False
        for _ in range(self.settings.teach_views):
            view_id, x = self.next_view(category)
            self.agent.teach(category, x)
            self.send("teach", category, None, None, view_id)
        self.learned[category] += self.settings.teach_views
        self.taught.append((category, self.asks))
        self.window.clear()
        self.stagnant = 0
        return True

    def ask(self) -> str | None:
        """One ask iteration (with its correction); the stop reason if the experiment ends."""
        category = self.taught[self.position][0]
        self.position = (self.position + 1) % len(self.taught)
        if self.unused(category) == 0:
            if self.window:
                self.recorded.append(window_mean(self.window, len(self.taught)))
            return LACK_OF_DATA
        view_id, x = self.next_view(category)
        predicted = str(self.agent.predict(x))
        hit = predicted == category
        self.asks += 1
        self.correct_asks += hit
        self.window.append(hit)
        acc, outcome, self.stagnant = judge_window(self.window, len(self.taught), self.stagnant,
                                                   self.settings)
        self.send("ask", category, predicted, hit, view_id, acc)
        if not hit:
            self.agent.correct(category, x)
            self.corrections += 1
            self.learned[category] += 1
            self.send("correct", category, predicted, False, view_id)
        stop = None
        if outcome == PASSED:
            self.recorded.append(acc)
            if len(self.taught) == len(self.order):
                stop = ALL_LEARNED
            elif not self.teach_next():
                stop = LACK_OF_DATA
        elif outcome == BREAKPOINT:
            self.recorded.append(acc)
            stop = BREAKPOINT
        self.known_curve.append(int(self.agent.known_categories))
        self.stored_curve.append(int(self.agent.stored_instances))
        self.accuracy_curve.append(self.correct_asks / self.asks)
        return stop

    def result(self, seed: int, stop_reason: str) -> ExperimentResult:
        alc = len(self.taught)
        return ExperimentResult(
            experiment=self.experiment, seed=seed, qci=self.asks, alc=alc,
            aic=ratio(self.settings.teach_views * alc + self.corrections, alc),
            gca=ratio(self.correct_asks, self.asks),
            apa=float(np.mean(self.recorded)) if self.recorded else float("nan"),
            stop_reason=stop_reason, corrections=self.corrections,
            accuracies=tuple(float(a) for a in self.recorded), category_order=tuple(self.order),
            taught=tuple(self.taught),
            instances_per_category=tuple((c, self.learned[c]) for c, _ in self.taught),
            known_curve=tuple(self.known_curve), stored_curve=tuple(self.stored_curve),
            accuracy_curve=tuple(self.accuracy_curve),
        )


def run_experiment(
    agent: Agent,
    pool: ViewPool,
    seed: int,
    settings: ProtocolSettings | None = None,
    experiment: int = 0,
    emit: Emit | None = None,
    features: Callable[[str], ArrayLike] | None = None,
) -> ExperimentResult:
    """Run one simulated-user experiment against a fresh ``agent``.

    ``pool`` maps category -> views; with ``features`` given, the views are bare view ids and
    ``features(view_id)`` loads a feature vector only when the view is used. ``emit`` receives
    every event dict.
    """
    settings = settings or ProtocolSettings()
    if not isinstance(seed, int | np.integer):
        raise ValueError(f"run_experiment: seed must be an integer, got {seed!r}")
    order, view_order = shuffled_pool(pool, int(seed))
    state = _Experiment(agent, pool, settings, experiment, emit, features, order, view_order)
    stop = state.ask() if state.teach_next() else LACK_OF_DATA
    while stop is None:
        stop = state.ask()
    return state.result(int(seed), stop)
