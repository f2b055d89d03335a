"""Whether a labelled grasp holds, by how it lies to gravity, which an object-frame view hides.

    .venv/bin/python -m analysis.grasp_gravity DATA [--every N] [--min-score S] [-o rows.csv]

DATA is a grasp_data shard directory (every N-th shard is read). Each recorded candidate's
grasp frame gives the world z of its closing axis (gripper +X; 0: horizontal) and of its
approach (+Z; -1: straight down). Per range of either: candidates, the share scoring at least
the labels' threshold, lift tests executed and their success rate with its Wilson 95 % interval.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

CLOSING_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
"""Ranges of |world z| of the closing axis."""
APPROACH_BINS = (-1.0, -0.8, -0.5, -0.2, 0.2, 1.0)
"""Ranges of the world z of the approach."""


def grasp_axes_z(events: Iterable[dict]) -> pd.DataFrame:
    """One row per attempt event with a finite pose: closing_z (|world z| of the closing
    axis), approach_z, quality and outcome."""
    rows = []
    for event in events:
        pose = event.get("pose")
        if not pose or not np.all(np.isfinite(pose["orientation"])):
            continue
        rotation = Rotation.from_quat(pose["orientation"]).as_matrix()
        rows.append({"closing_z": abs(float(rotation[2, 0])),
                     "approach_z": float(rotation[2, 2]),
                     "quality": float(event["quality"]), "outcome": event["outcome"]})
    return pd.DataFrame(rows, columns=["closing_z", "approach_z", "quality", "outcome"])


def by_range(grasps: pd.DataFrame, column: str, edges: Iterable[float],
             min_score: float) -> pd.DataFrame:
    """Per range [low, high) of ``column`` (the last range includes its top): candidates,
    share scoring >= ``min_score``, executed lift tests, success rate and its interval."""
    from mvlab.episodes.grasp_eval import wilson_interval

    edges = list(edges)
    rows = []
    for i, (low, high) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        top = i == len(edges) - 2
        part = grasps[(grasps[column] >= low) & ((grasps[column] <= high) if top
                                                  else (grasps[column] < high))]
        executed = part[part.outcome != "not_executed"]
        successes = int((executed.outcome == "success").sum())
        low_ci, high_ci = wilson_interval(successes, len(executed)) if len(executed) else (
            np.nan, np.nan)
        rows.append({column: f"{low:g} to {high:g}", "candidates": len(part),
                     "score_ok": float((part.quality >= min_score).mean()) if len(part)
                     else np.nan,
                     "executed": len(executed),
                     "success_rate": successes / len(executed) if len(executed) else np.nan,
                     "ci_low": low_ci, "ci_high": high_ci})
    return pd.DataFrame(rows)


def main() -> None:
    from mvlab.grasp.dataset import shard_episodes, shard_paths

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path, help="a grasp_data shard directory")
    parser.add_argument("--every", type=int, default=1, help="read every N-th shard")
    parser.add_argument("--min-score", type=float, default=0.3)
    parser.add_argument("-o", "--output", type=Path, help="per-candidate rows as CSV")
    args = parser.parse_args()
    if args.every < 1:
        parser.error(f"--every must be >= 1, got {args.every}")
    paths = shard_paths(args.data)[::args.every]
    grasps = grasp_axes_z(e for path in paths for _, _, events in shard_episodes(path)
                          for e in events)
    print(f"{len(grasps)} candidates from {len(paths)} shards")
    for column, edges in (("closing_z", CLOSING_BINS), ("approach_z", APPROACH_BINS)):
        table = by_range(grasps, column, edges, args.min_score)
        print(table.to_markdown(index=False, floatfmt=".3f"), end="\n\n")
    if args.output:
        grasps.to_csv(args.output, index=False)


if __name__ == "__main__":
    main()
