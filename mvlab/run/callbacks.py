"""Hydra callbacks: one table of every job's summary at the end of a sweep.

A sweep with failed jobs exits non-zero once the table is written, naming each failed job,
its overrides and its error.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

log = logging.getLogger("mvlab")


def collect_summaries(sweep_dir: Path) -> list[dict]:
    """Each job's summary.json flattened to one row, with the job's overrides as columns."""
    import pandas as pd

    rows = []
    for path in sorted(sweep_dir.glob("*/summary.json"), key=lambda p: p.parent.name):
        summary = json.loads(path.read_text())
        overrides_file = path.parent / ".hydra" / "overrides.yaml"
        row: dict[str, Any] = {"job": path.parent.name}
        if overrides_file.exists():
            from omegaconf import OmegaConf

            for item in OmegaConf.load(overrides_file):
                key, _, value = str(item).partition("=")
                if key != "resume":  # how the job was run, not what it ran
                    row[f"override.{key}"] = value
        flat = {k: v for k, v in summary.items() if k not in ("traceback", "experiments")}
        row.update(pd.json_normalize(flat, sep=".").iloc[0].to_dict())
        rows.append(row)
    return rows


def failed_jobs(rows: list[dict]) -> list[str]:
    """One line per row of :func:`collect_summaries` whose status is not ok."""
    lines = []
    for row in rows:
        if row.get("status") == "ok":
            continue
        overrides = " ".join(f"{k.removeprefix('override.')}={v}" for k, v in row.items()
                             if k.startswith("override.") and isinstance(v, str))
        error = row.get("error")
        if not isinstance(error, str) or not error:
            error = "no status: the job did not finish"
        lines.append(f"job {row['job']} ({overrides}): {error.splitlines()[0]}")
    return lines


class SummaryTable(Callback):
    """Writes ``summary.csv`` and ``summary.json`` into the sweep directory, then exits 1
    naming the failed jobs if there are any (Hydra turns a callback's exception into a
    warning, so this raises ``SystemExit``)."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        import pandas as pd

        sweep_dir = Path(config.hydra.sweep.dir)
        rows = collect_summaries(sweep_dir)
        if not rows:
            return
        table = pd.DataFrame(rows)
        table.to_csv(sweep_dir / "summary.csv", index=False)
        (sweep_dir / "summary.json").write_text(table.to_json(orient="records", indent=2))
        log.info("sweep summary of %d jobs: %s", len(rows), sweep_dir / "summary.csv")
        failed = failed_jobs(rows)
        if failed:
            raise SystemExit(f"{len(failed)} of {len(rows)} jobs failed (table: "
                             f"{sweep_dir / 'summary.csv'}):\n" + "\n".join(failed))
