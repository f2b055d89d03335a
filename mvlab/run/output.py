"""What a person reads at the end of a run: the figures in words, or one line of error.

Errors in what the user asked for (``USER_ERRORS``) end the run with one line on stderr,
``mvlab: error: <setting or file>: <problem>``, and exit status 2; their traceback goes to the
run's log file and to ``summary.json`` only.
"""

from __future__ import annotations

import json
import logging
import sys
import traceback
from pathlib import Path
from typing import Any, NoReturn

from mvlab.data.pcd import DatasetError, PcdError
from mvlab.run.validate import SettingsError

USER_ERRORS = (SettingsError, DatasetError, PcdError)
"""Exceptions that name a setting or an input file the user can fix."""

log = logging.getLogger("mvlab")


def exit_with_user_error(exc: BaseException) -> NoReturn:
    """One line on stderr, the traceback in the run's log file only, exit status 2."""
    record = logging.LogRecord("mvlab", logging.ERROR, __file__, 0, "%s", (exc,),
                               (type(exc), exc, exc.__traceback__))
    for handler in logging.getLogger().handlers:
        if isinstance(handler, logging.FileHandler):
            handler.handle(record)
    print(f"mvlab: error: {exc}", file=sys.stderr)
    sys.exit(2)


def error_summary(summary: dict, exc: BaseException) -> dict:
    """``summary`` with ``status: error``, the error in one line and its traceback."""
    return {**summary, "status": "error", "error": f"{type(exc).__name__}: {exc}",
            "traceback": "".join(traceback.format_exception(exc))}


def write_summary(run_dir: Path, summary: dict) -> None:
    Path(run_dir).mkdir(parents=True, exist_ok=True)
    (Path(run_dir) / "summary.json").write_text(json.dumps(summary, indent=2, default=float))


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.1f} %"


def _num(value: float | None, digits: int = 1) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def open_ended_lines(summary: dict) -> list[str]:
    """The open-ended protocol's metrics (paper V-C) in words, one line per experiment (at
    most ten) and the mean."""
    categories = summary.get("categories")
    rows = summary["experiments"]
    lines = []
    for row in rows[:10]:
        lines.append(
            f"experiment {row.get('experiment', len(lines))} (seed {row.get('seed')}): learned "
            f"{row['alc']} of {categories} categories after {row['qci']} questions "
            f"({row['stop_reason']}); {_num(row['aic'])} instances per category; "
            f"{_pct(row['gca'])} of answers right; {_pct(row['apa'])} protocol accuracy")
    if len(rows) > 1:
        mean = summary["mean"]
        learned = sum(r["alc"] == categories for r in rows)
        lines.append(
            f"mean of {len(rows)} experiments: {_num(mean['alc'])} categories learned "
            f"(all {categories} in {learned} of {len(rows)}) after {_num(mean['qci'])} "
            f"questions; {_num(mean['aic'], 2)} instances per category; {_pct(mean['gca'])} "
            f"of answers right; {_pct(mean['apa'])} protocol accuracy")
    return lines


def offline_cv_lines(summary: dict) -> list[str]:
    folds = len(summary.get("fold_accuracies", []))
    return [f"{folds}-fold cross-validation over {summary['views']} views of "
            f"{summary['categories']} categories: {_pct(summary['instance_accuracy'])} instance "
            f"accuracy, {_pct(summary['class_accuracy'])} class accuracy; "
            f"{1000 * summary['seconds_per_object']:.1f} ms per object"]


def _plain(value: Any) -> bool:
    return isinstance(value, str | int | float | bool) or value is None


def summary_lines(summary: dict) -> list[str]:
    """The final lines of a run: its figures in words, then views a dataset left out."""
    if "experiments" in summary and "mean" in summary:
        lines = open_ended_lines(summary)
    elif "instance_accuracy" in summary:
        lines = offline_cv_lines(summary)
    else:
        skip = {"task", "seed", "status", "config_digest", "skipped_views"}
        lines = ["; ".join(f"{k.replace('_', ' ')} {_num(v, 3) if isinstance(v, float) else v}"
                           for k, v in summary.items() if k not in skip and _plain(v))]
    skipped = summary.get("skipped_views") or {}
    if skipped:
        lines.append(f"skipped {sum(skipped.values())} unusable views of the dataset: "
                     + ", ".join(f"{n} {reason.replace('_', '-')}"
                                 for reason, n in skipped.items()))
    return lines
