"""Which clear_table objects a parallel gripper can hold at all, and the run's result beside it.

    .venv/bin/python -m analysis.graspable recordings/clear_table/RUN [...] [-o FILE]

Each procedural-library instance on the table (``object_set=synthetic``; the library seed is
the run's ``dataset.seed``, the stroke its ``sim.gripper.stroke_m``) screened as
``mvlab.sim.library.fit`` does: too wide or too thin in its resting pose. Not a simulation: an
instance may rest on another face, so screened objects are sometimes cleared. One row per
object placed: instance, narrowest width and height (mm), screen, and whether the run put it
in a basket.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from analysis.recordings import markdown_cli, run_config
from mvlab.sim.library.fit import gripper_fit, instance_extent


def object_rows(summary: dict, seed: int, stroke_m: float) -> pd.DataFrame:
    """One row per object of a clear_table ``summary.json`` (its rounds' objects)."""
    rows = []
    for round_ in summary["rounds"]:
        for obj in round_["objects"]:
            category, index = obj["instance"].rsplit("_", 1)
            width, height = instance_extent(category, int(index), seed)
            rows.append({"round": round_["round"], "instance": obj["instance"],
                         "width (mm)": round(width * 1000), "height (mm)": round(height * 1000),
                         "screen": str(gripper_fit(width, height, stroke_m)),
                         "cleared": obj["basket"] is not None})
    return pd.DataFrame(rows)


def build(runs: list[Path]) -> pd.DataFrame:
    """Rows of every clear_table run under the roots, with the run's name."""
    tables = []
    for run in runs:
        summary = json.loads((run / "summary.json").read_text())
        if summary.get("task") != "clear_table":
            continue
        config = run_config(run)
        table = object_rows(summary, int(config["dataset"]["seed"]),
                            float(config["sim"]["gripper"]["stroke_m"]))
        tables.append(table.assign(run=str(run)))
    return pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()


def bound_line(rows: pd.DataFrame) -> str:
    """Objects placed, screened out, and cleared among the others."""
    ok = rows[rows["screen"] == "ok"]
    return (f"{len(rows)} objects, {len(rows) - len(ok)} screened out "
            f"({int(rows['cleared'].sum() - ok['cleared'].sum())} of them cleared anyway); "
            f"cleared {int(ok['cleared'].sum())} of the other {len(ok)}")


def main() -> None:
    def table(runs: list[Path]) -> pd.DataFrame:
        rows = build(runs)
        if not rows.empty:
            print(bound_line(rows))
        return rows
    markdown_cli(__doc__.splitlines()[0], "clear_table", table)


if __name__ == "__main__":
    main()
