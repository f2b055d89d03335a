"""Grasp labelling: throughput and the analytic score's precision against lift tests, per depth.

    .venv/bin/python bench/grasp_labelling.py --episodes 8 --depths 0.01 0.02 0.03 0.0 --executed 12

Isolated scenes of the training object sets (synthetic library + random_urdfs), every label of
``mvlab.episodes.grasp_labelling``; per depth it prints views, valid candidates and recorded
positives per view, lift tests, the success rate of valid and invalid candidates, the precision
of the score at a few thresholds and the executed attempts per second.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from mvlab.episodes.grasp_labelling import LabellingSettings, label_episode
from mvlab.run.objects import resolve_object_set


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--depths", type=float, nargs="+", default=[0.03])
    parser.add_argument("--executed", type=int, default=8)
    parser.add_argument("--kind", default="isolated")
    parser.add_argument("--cache", default="recordings/cache")
    parser.add_argument("--json", type=Path, help="also write the results here")
    args = parser.parse_args()
    results = []
    cache = Path(args.cache)
    objects = resolve_object_set("synthetic", cache_dir=cache, seed=0) + \
        resolve_object_set("random_urdfs", cache_dir=cache, seed=0)
    for depth in args.depths:
        base = LabellingSettings(scene_weights=((args.kind, 1.0),), executed_valid=args.executed)
        settings = replace(base, execution=replace(base.execution, grasp_depth_m=depth))
        start = time.perf_counter()
        views = 0
        scores, success, valid = [], [], []
        recorded = 0
        for episode in range(args.episodes):
            labels = label_episode(objects, settings, seed=0, episode=episode)
            views += len(labels.views)
            recorded += sum(g.score > 0 for g in labels.grasps)
            for g in labels.executed:
                scores.append(g.score)
                success.append(g.result.success)
                valid.append(g.score > 0)
        seconds = time.perf_counter() - start
        scores, success, valid = map(np.asarray, (scores, success, valid))
        line = [f"depth {depth:.3f} m: {views} views, {recorded / max(views, 1):.1f} scored "
                f"positives/view, {len(success)} lift tests in {seconds:.0f} s "
                f"({len(success) / seconds:.2f}/s)"]
        if valid.any():
            line.append(f"success valid {success[valid].mean():.3f} (n={valid.sum()})")
        if (~valid).any():
            line.append(f"invalid {success[~valid].mean():.3f} (n={(~valid).sum()})")
        for threshold in (0.3, 0.5, 0.6, 0.7, 0.8):
            above = scores >= threshold
            if above.any():
                line.append(f"prec@{threshold} {success[above].mean():.3f} (n={above.sum()})")
        print("; ".join(line), flush=True)
        results.append({
            "grasp_depth_m": depth, "views": views, "lift_tests": int(len(success)),
            "seconds": seconds, "lift_tests_per_s": len(success) / seconds,
            "valid_success_rate": float(success[valid].mean()) if valid.any() else None,
            "invalid_success_rate": float(success[~valid].mean()) if (~valid).any() else None})
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
