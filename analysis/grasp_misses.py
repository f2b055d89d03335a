"""Where a grasp network's rectangle metric is lost: its top grasp on each view, taken apart.

    .venv/bin/python -m analysis.grasp_misses CHECKPOINT DATA [--part val|test] [-o misses.csv]

DATA is a grasp_data shard directory; the views are the validation (or held-out test) part of
the split ``task=train_grasp`` makes with the same seed and fractions. Per view: the number of
positives, whether the top grasp matches one (jaw = width / 2), whether it would with the angle
ignored, the length of the predicted (cos 2phi, sin 2phi) at its pixel (1: certain, 0: no
angle), whether a positive's marked area covers that pixel, and the largest angle between the
positives marking it (degrees). ``kind``: hit, angle (right place, wrong angle), place (no
positive overlaps), none (no grasp decoded).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from mvlab.grasp.decode import decode_grasps
from mvlab.grasp.maps import GraspMaps, draw_grasp_maps
from mvlab.grasp.metrics import angle_difference, grasp_matches
from mvlab.grasp.samples import GraspSample

BINS = ((1, 3), (3, 10), (10, 30), (30, None))
"""Positives-per-view ranges of the summary (lower bound included, upper excluded)."""


def miss_breakdown(maps: Sequence[GraspMaps], samples: Sequence[GraspSample],
                   max_width_px: float) -> pd.DataFrame:
    """One row per view (see the module docstring) for predicted ``maps`` of ``samples``."""
    rows = []
    for predicted, sample in zip(maps, samples, strict=True):
        top = decode_grasps(predicted, max_width_px)
        row = {"positives": len(sample.grasps), "hit": False, "hit_angle_ignored": False,
               "angle_length": np.nan, "on_positive": False, "positive_spread_deg": 0.0}
        if top:
            grasp = top[0]
            r, c = int(round(grasp.v)), int(round(grasp.u))
            marking = [t.angle for t in sample.grasps if draw_grasp_maps(
                [t], predicted.quality.shape, max_width_px).quality[r, c] > 0]
            row |= {
                "hit": grasp_matches(grasp, sample.grasps),
                "hit_angle_ignored": grasp_matches(grasp, sample.grasps,
                                                   angle_threshold_rad=np.pi),
                "angle_length": float(np.hypot(predicted.cos2[r, c], predicted.sin2[r, c])),
                "on_positive": bool(marking),
                "positive_spread_deg": float(np.degrees(max(
                    (angle_difference(a, b) for a in marking for b in marking), default=0.0))),
            }
        row["kind"] = ("none" if not top else "hit" if row["hit"]
                       else "angle" if row["hit_angle_ignored"] else "place")
        rows.append(row)
    return pd.DataFrame(rows)


def summary(views: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per kind: views, share, median angle length, share on a positive's pixel; per positives
    range: views and hit rates with and without the angle."""
    kinds = views.groupby("kind").agg(views=("hit", "size"),
                                      angle_length=("angle_length", "median"),
                                      on_positive=("on_positive", "mean"))
    kinds["share"] = kinds["views"] / len(views)
    ranges = []
    for low, high in BINS:
        part = views[(views.positives >= low) & (views.positives < (high or np.inf))]
        ranges.append({"positives": f"{low}-{high - 1}" if high else f"{low}+",
                       "views": len(part), "hit": part.hit.mean(),
                       "hit_angle_ignored": part.hit_angle_ignored.mean()})
    return kinds.reset_index(), pd.DataFrame(ranges)


def main() -> None:
    from mvlab.grasp.checkpoint import load_checkpoint
    from mvlab.grasp.dataset import read_grasp_dataset, shard_paths
    from mvlab.grasp.inference import predict_grasp_maps
    from mvlab.grasp.training import split_indices

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("data", type=Path, help="a grasp_data shard directory")
    parser.add_argument("--part", choices=("val", "test"), default="val")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--val-fraction", type=float, default=0.2)
    parser.add_argument("--test-fraction", type=float, default=0.1)
    parser.add_argument("--min-score", type=float, default=0.3)
    parser.add_argument("-o", "--output", type=Path, help="per-view rows as CSV")
    args = parser.parse_args()
    model, _, _ = load_checkpoint(args.checkpoint)
    data = read_grasp_dataset(shard_paths(args.data), 1, args.min_score)
    objects = data.objects
    _, val, test = split_indices(objects, args.val_fraction, args.seed, args.test_fraction)
    samples = [data.samples[i] for i in (val if args.part == "val" else test)]
    downs = None if any(s.down is None for s in samples) else np.stack([s.down for s in samples])
    maps, _ = predict_grasp_maps(model, np.stack([s.depth for s in samples]), downs)
    views = miss_breakdown(maps, samples, model.config.max_width_px)
    for table in summary(views):
        print(table.to_markdown(index=False, floatfmt=".3f"), end="\n\n")
    if args.output:
        views.to_csv(args.output, index=False)


if __name__ == "__main__":
    main()
