"""Grasp labelling: throughput and the analytic score's precision against lift tests, per depth.

    .venv/bin/python bench/grasp_labelling.py --episodes 8 --depths 0.01 0.02 0.03 0.0 --executed 12
    .venv/bin/python bench/grasp_labelling.py --by-check 3 --views sphere --episodes 40 --seed 7


Isolated scenes of the training object sets (synthetic library + random_urdfs), every label of
``mvlab.episodes.grasp_labelling``; per depth it prints views, valid candidates and recorded
positives per view, lift tests, the success rate of valid and invalid candidates, the precision
of the score at a few thresholds and the executed attempts per second. With ``--by-check K``
it measures instead what each analytic check is worth: per grasp view K lift tests of valid
candidates and K of candidates failing only that check (``check_outcomes``), and their success
rates with Wilson 95 % intervals.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir

from mvlab.episodes.grasp_eval import wilson_interval
from mvlab.episodes.grasp_labelling import CHECKS, LabellingSettings, check_outcomes, label_episode
from mvlab.progress import progress_bar
from mvlab.run.app import CONF_DIR
from mvlab.run.config import register_configs
from mvlab.run.grasping import labelling_settings
from mvlab.run.objects import resolve_object_set
from mvlab.views.viewpoints import viewpoint_setup


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--depths", type=float, nargs="+", default=[0.03])
    parser.add_argument("--executed", type=int, default=8)
    parser.add_argument("--kind", default="isolated")
    parser.add_argument("--cache", default="recordings/cache")
    parser.add_argument("--views", default="orthographic", help="grasp view setup")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--by-check", type=int, metavar="K",
                        help="lift tests per view and verdict: what each analytic check is worth")
    parser.add_argument("--json", type=Path, help="also write the results here")
    args = parser.parse_args()
    results = []
    cache = Path(args.cache)
    objects = resolve_object_set("synthetic", cache_dir=cache, seed=0) + \
        resolve_object_set("random_urdfs", cache_dir=cache, seed=0)
    if args.by_check:
        by_check(objects, args)
        return
    for depth in args.depths:
        base = LabellingSettings(scene_weights=((args.kind, 1.0),), executed_valid=args.executed,
                                 setup=viewpoint_setup(args.views))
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


def by_check(objects: list, args: argparse.Namespace) -> None:
    """Success rate of lift tests by analytic verdict over ``args.episodes`` episodes, with the
    labelling settings of ``mvlab task=grasp_data views=<views>`` (its ``sim`` group)."""
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose("config", overrides=["task=grasp_data", f"views={args.views}"])
    settings = replace(labelling_settings(cfg), scene_weights=((args.kind, 1.0),))
    start = time.perf_counter()
    outcomes = []
    for episode in progress_bar(range(args.episodes), desc="episodes", unit="episode"):
        outcomes += check_outcomes(objects, settings, args.seed, episode, args.by_check)
    rows = []
    for verdict in CHECKS:
        tests = [ok for v, ok in outcomes if v == verdict]
        if not tests:
            continue
        low, high = wilson_interval(sum(tests), len(tests))
        rows.append({"verdict": verdict, "lift_tests": len(tests), "successes": sum(tests),
                     "success_rate": sum(tests) / len(tests), "ci95": [low, high]})
        print(f"{verdict if verdict == 'valid' else 'fails only ' + verdict:18} "
              f"{sum(tests):5d} / {len(tests):5d} = {sum(tests) / len(tests):.3f} "
              f"[{low:.3f}-{high:.3f}]")
    seconds = time.perf_counter() - start
    print(f"{len(outcomes)} lift tests in {seconds:.0f} s ({args.views} views, {args.kind} "
          f"scenes, seed {args.seed}, {args.episodes} episodes)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"views": args.views, "kind": args.kind,
                                         "seed": args.seed, "episodes": args.episodes,
                                         "per_check": args.by_check, "seconds": seconds,
                                         "verdicts": rows}, indent=2))


if __name__ == "__main__":
    main()
