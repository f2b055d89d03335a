"""Protocol metrics recomputed from recorded events, and the summary over experiments.

``metrics_from_events`` replays the simulated user's window rule over the emitted event dicts, so
a recording alone reproduces qci, alc, aic, gca, apa and the stop reason of each experiment
(``mvlab.learn.simulated_user`` defines the rule and the event keys).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from mvlab.learn.simulated_user import (
    ALL_LEARNED,
    BREAKPOINT,
    EVENT_KEYS,
    LACK_OF_DATA,
    PASSED,
    ExperimentResult,
    ProtocolSettings,
    judge_window,
    ratio,
    window_mean,
)

METRICS = ("qci", "alc", "aic", "gca", "apa")


def metrics_from_events(
    events: Iterable[Mapping[str, Any]],
    num_categories: int,
    settings: ProtocolSettings | None = None,
) -> dict[int, dict[str, Any]]:
    """Experiment index -> {qci, alc, aic, gca, apa, stop_reason, accuracies} from its events.

    ``num_categories`` is the size of the pool (it tells ``all_learned`` from a failed teach);
    ``settings`` must be those of the run. Experiments that emitted no event are absent.
    """
    settings = settings or ProtocolSettings()
    by_experiment: dict[int, list[Mapping[str, Any]]] = {}
    for i, event in enumerate(events):
        missing = [key for key in EVENT_KEYS if key not in event]
        if missing:
            raise ValueError(f"metrics_from_events: event {i} lacks keys {missing}")
        by_experiment.setdefault(int(event["experiment"]), []).append(event)
    return {
        experiment: _replay(experiment, evs, num_categories, settings)
        for experiment, evs in by_experiment.items()
    }


def _replay(
    experiment: int,
    events: Sequence[Mapping[str, Any]],
    num_categories: int,
    settings: ProtocolSettings,
) -> dict[str, Any]:
    taught: list[str] = []
    window: list[bool] = []
    recorded: list[float] = []
    asks = hits = learned = stagnant = 0
    outcome = None
    for event in events:
        action = event["action"]
        if action == "teach":
            if not taught or taught[-1] != event["category"]:
                taught.append(event["category"])
                window.clear()
                stagnant = 0
            learned += 1
        elif action == "ask":
            asks += 1
            hits += bool(event["correct"])
            window.append(bool(event["correct"]))
            acc, outcome, stagnant = judge_window(window, len(taught), stagnant, settings)
            if outcome in (PASSED, BREAKPOINT):
                recorded.append(acc)
        elif action == "correct":
            learned += 1
        else:
            raise ValueError(f"metrics_from_events: experiment {experiment} has unknown action "
                             f"{action!r}")
    last = events[-1]["action"] if events else "teach"
    if last == "teach":
        stop_reason = LACK_OF_DATA
    elif outcome == BREAKPOINT:
        stop_reason = BREAKPOINT
    elif outcome == PASSED:
        stop_reason = ALL_LEARNED if len(taught) == num_categories else LACK_OF_DATA
    else:
        stop_reason = LACK_OF_DATA
        recorded.append(window_mean(window, len(taught)))
    alc = len(taught)
    return {
        "qci": asks,
        "alc": alc,
        "aic": ratio(learned, alc),
        "gca": ratio(hits, asks),
        "apa": float(np.mean(recorded)) if recorded else float("nan"),
        "stop_reason": stop_reason,
        "accuracies": tuple(recorded),
    }


def summarize(results: Sequence[ExperimentResult | Mapping[str, Any]]) -> dict[str, Any]:
    """{"experiments": [{seed, qci, alc, aic, gca, apa, stop_reason}, ...], "mean": {...},
    "std": {...}}, ready for JSON.

    Mean and population standard deviation run over the experiments where a metric is defined;
    an undefined metric (NaN) is written as None.
    """
    rows = [r.summary() if isinstance(r, ExperimentResult) else dict(r) for r in results]
    for row in rows:
        for key in METRICS:
            row[key] = _json_number(row[key])
    mean: dict[str, float | None] = {}
    std: dict[str, float | None] = {}
    for key in METRICS:
        values = np.array([row[key] for row in rows if row[key] is not None], dtype=np.float64)
        mean[key] = float(values.mean()) if values.size else None
        std[key] = float(values.std()) if values.size else None
    return {"experiments": rows, "mean": mean, "std": std}


def _json_number(value: float | int | None) -> float | int | None:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    return value
