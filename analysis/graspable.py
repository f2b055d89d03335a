"""Which clear_table objects a parallel gripper can hold at all, and the run's result beside it.

    .venv/bin/python -m analysis.graspable recordings/clear_table/RUN [...] [-o FILE]

A geometric screen of each procedural-library instance on the table (``object_set=synthetic``;
the library seed is the run's ``dataset.seed``), lying on its thinnest principal axis: *too
wide* when its convex hull is wider than ``MAX_WIDTH_M`` (the 140 mm stroke less 10 mm) in
every horizontal direction (sampled every 2 degrees), *too thin* when it is thinner than
``MIN_THICKNESS_M`` there (the pads stop 5 mm above the table). It is not a simulation: an
instance may come to rest on another face (a pitcher stands), so screened objects are
sometimes cleared. One row per object placed: instance, footprint width and thickness (mm),
screen, and whether the run put it in a basket.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.recordings import markdown_cli, run_config
from mvlab.sim.library.build import generate_model

MAX_WIDTH_M = 0.13
MIN_THICKNESS_M = 0.012


def footprint(category: str, index: int, seed: int) -> tuple[float, float]:
    """(smallest width of the lying-flat footprint, thickness), metres, of a library instance."""
    hull = generate_model(category, index, seed).solid.convex_hull.vertices
    centred = hull - hull.mean(axis=0)
    axes = np.linalg.svd(centred, full_matrices=False)[2]
    flat = centred @ axes.T  # columns: longest, middle, thinnest principal axis
    turns = np.radians(np.arange(0.0, 180.0, 2.0))
    widths = np.ptp(flat[:, :1] * np.cos(turns) + flat[:, 1:2] * np.sin(turns), axis=0)
    return float(widths.min()), float(np.ptp(flat[:, 2]))


def screen(width_m: float, thickness_m: float) -> str:
    """"too wide", "too thin" or "ok" (see the module docstring)."""
    if width_m > MAX_WIDTH_M:
        return "too wide"
    return "too thin" if thickness_m < MIN_THICKNESS_M else "ok"


def object_rows(summary: dict, seed: int) -> pd.DataFrame:
    """One row per object of a clear_table ``summary.json`` (its rounds' objects)."""
    rows = []
    for round_ in summary["rounds"]:
        for obj in round_["objects"]:
            category, index = obj["instance"].rsplit("_", 1)
            width, thickness = footprint(category, int(index), seed)
            rows.append({"round": round_["round"], "instance": obj["instance"],
                         "width (mm)": round(width * 1000), "thickness (mm)": round(
                             thickness * 1000), "screen": screen(width, thickness),
                         "cleared": obj["basket"] is not None})
    return pd.DataFrame(rows)


def build(runs: list[Path]) -> pd.DataFrame:
    """Rows of every clear_table run under the roots, with the run's name."""
    tables = []
    for run in runs:
        summary = json.loads((run / "summary.json").read_text())
        if summary.get("task") != "clear_table":
            continue
        table = object_rows(summary, int(run_config(run)["dataset"]["seed"]))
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
