"""The offline cross-validation table (paper Table I) from recorded offline_cv runs, as markdown.

    .venv/bin/python -m analysis.offline_table recordings/table [-o offline.md]

One row per run: view setup, number of views, modality, pooling, instance accuracy, average
class accuracy and computation time per object.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from analysis.recordings import markdown_cli, modality_label, run_config, sharpen_label, view_count


def offline_runs(runs: list[Path]) -> pd.DataFrame:
    rows = []
    for run in runs:
        summary_file = run / "summary.json"
        cfg = run_config(run)
        if cfg["task"]["name"] != "offline_cv":
            continue
        summary = json.loads(summary_file.read_text())
        if summary.get("status") != "ok":
            continue
        rows.append({"setup": cfg["views"]["setup"], "views": view_count(cfg),
                     "modality": modality_label(cfg),
                     "pooling": cfg["pooling"], "sharpen": sharpen_label(cfg),
                     "alpha": cfg["task"]["alpha"], "folds": cfg["task"]["folds"],
                     "instance accuracy": round(summary["instance_accuracy"], 4),
                     "class accuracy": round(summary["class_accuracy"], 4),
                     "seconds / object": round(summary["seconds_per_object"], 4)})
    table = pd.DataFrame(rows)
    order = table["setup"].map({"orthographic": 0, "orbit": 1, "sphere": 2})
    return (table.assign(order=order).sort_values(["modality", "order", "views", "pooling"])
            .drop(columns="order").reset_index(drop=True))


def main() -> None:
    markdown_cli(__doc__.splitlines()[0], "offline_cv", offline_runs)


if __name__ == "__main__":
    main()
