"""Hydra callbacks: one table of every job's summary at the end of a sweep."""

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
                row[f"override.{key}"] = value
        flat = {k: v for k, v in summary.items() if k not in ("traceback", "experiments")}
        row.update(pd.json_normalize(flat, sep=".").iloc[0].to_dict())
        rows.append(row)
    return rows


class SummaryTable(Callback):
    """Writes ``summary.csv`` and ``summary.json`` into the sweep directory."""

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
