"""Time all virtual views (recognition + grasp batches) of one object per viewpoint setup.

The object is a realistic partial cloud: the camera-facing half of a cylinder's side plus its top
cap (radius 4 cm, height 15 cm, 1 mm noise), posed arbitrarily 0.6 m from the origin.
ms_per_object is the best wall time of `--repeats` runs (the least disturbed by other load on the
machine); the table also shows the median and the best process CPU time.

    .venv/bin/python bench/views.py --points 2000 10000 50000 --json recordings/bench/views.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from mvlab.views import (
    OrbitSetup,
    OrthographicSetup,
    ProjectionSettings,
    SphereSetup,
    ViewpointSetup,
    object_views,
)


def partial_cylinder(
    n_points: int, rng: np.random.Generator, radius_m: float = 0.04, height_m: float = 0.15
) -> tuple[np.ndarray, np.ndarray]:
    """Camera-facing half side + top cap of a cylinder, noisy, randomly posed; (xyz m, rgb)."""
    side_area, cap_area = np.pi * radius_m * height_m, np.pi * radius_m**2
    on_side = rng.random(n_points) < side_area / (side_area + cap_area)
    theta = np.where(on_side, rng.uniform(-np.pi / 2, np.pi / 2, n_points),
                     rng.uniform(-np.pi, np.pi, n_points))
    r = np.where(on_side, radius_m, radius_m * np.sqrt(rng.random(n_points)))
    z = np.where(on_side, rng.uniform(0.0, height_m, n_points), height_m)
    local = np.stack([r * np.cos(theta), r * np.sin(theta), z], axis=1)
    local += rng.normal(0.0, 0.001, local.shape)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    points = local @ rotation.T + np.array([0.6, 0.1, 0.05])
    colors = np.where(on_side[:, None], [200, 40, 40], [40, 40, 200]).astype(np.uint8)
    return points, colors


def time_setup(
    points: np.ndarray, colors: np.ndarray, setup: ViewpointSetup,
    settings: ProjectionSettings, repeats: int,
) -> tuple[float, float, float]:
    """(best wall, median wall, best process CPU) milliseconds for all views of the object."""
    object_views(points, colors, setup, settings)
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        object_views(points, colors, setup, settings)
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return 1e3 * min(wall), 1e3 * float(np.median(wall)), 1e3 * min(cpu)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, nargs="+", default=[2000, 10000, 50000])
    parser.add_argument("--resolution", type=int, default=64, help="k for both view kinds")
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, help="write the results as a JSON list here")
    args = parser.parse_args(argv)

    settings = ProjectionSettings(
        recognition_resolution=args.resolution, grasp_resolution=args.resolution
    )
    setups: list[ViewpointSetup] = [OrthographicSetup(), OrbitSetup(20, 60.0), SphereSetup(7, 4)]
    rng = np.random.default_rng(args.seed)
    results = []
    print(f"k = {args.resolution}, {args.repeats} repeats, load average {os.getloadavg()[0]:.1f}")
    print(f"{'setup':<14}{'views':>6}{'points':>8}{'best ms':>10}{'median ms':>11}{'cpu ms':>9}")
    for n_points in args.points:
        points, colors = partial_cylinder(n_points, rng)
        for setup in setups:
            best, median, cpu = time_setup(points, colors, setup, settings, args.repeats)
            print(f"{setup.name:<14}{setup.view_count:>6}{n_points:>8}"
                  f"{best:>10.2f}{median:>11.2f}{cpu:>9.2f}")
            results.append({
                "setup": setup.name, "views": setup.view_count, "points": n_points,
                "ms_per_object": round(best, 3), "ms_median": round(median, 3),
                "cpu_ms_best": round(cpu, 3), "resolution": args.resolution,
            })
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
