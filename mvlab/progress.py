"""Progress of a long stage: a tqdm bar on a terminal, one summary line elsewhere.

Logs and pipes get no carriage-return redraws: when stderr is not a terminal the stage logs
``<desc>: <n> <unit>s in <seconds> s`` once, when it ends (logger ``mvlab``, which the
runner writes to the run's log).
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Iterable, Iterator
from typing import Any

from tqdm import tqdm

log = logging.getLogger("mvlab")


def progress_bar(iterable: Iterable | None = None, *, desc: str, unit: str = "it",
             total: int | None = None, enabled: bool = True) -> Any:
    """A bar with tqdm's interface (iterate, ``update``, ``set_postfix``, ``close``, ``with``)."""
    if enabled and sys.stderr.isatty():
        return tqdm(iterable, desc=desc, unit=unit, total=total)
    return StageLine(iterable, desc, unit, enabled)


class StageLine:
    """tqdm's interface without the bar: counts, and logs one line when closed."""

    def __init__(self, iterable: Iterable | None, desc: str, unit: str, enabled: bool) -> None:
        self.iterable, self.desc, self.unit, self.enabled = iterable, desc, unit, enabled
        self.n = 0
        self.postfix: dict[str, Any] = {}
        self._start = time.perf_counter()
        self._closed = False

    def __iter__(self) -> Iterator:
        for item in self.iterable:
            yield item
            self.n += 1
        self.close()

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix(self, ordered_dict: dict | None = None, **kwargs: Any) -> None:
        self.postfix = {**(ordered_dict or {}), **kwargs}

    def close(self) -> None:
        if self._closed or not self.enabled:
            self._closed = True
            return
        self._closed = True
        extra = "".join(f", {k} {v}" for k, v in self.postfix.items())
        log.info("%s: %d %ss in %.1f s%s", self.desc, self.n, self.unit,
                 time.perf_counter() - self._start, extra)

    def __enter__(self) -> StageLine:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
