"""Simulation throughput: turntable object views per second and scene settling time per kind.

Views per second cover render + noise + segmentation (plus writing each view's cloud to an
MCAP file through `mvlab.record.Recorder` with --record); settling is the wall time of
`generate_scene` (layout, drop, settle) for each scene kind, median over --scene-reps seeds.

    .venv/bin/python bench/sim.py --json recordings/bench/sim.json
"""

import argparse
import json
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pybullet_data

from mvlab.data.synthetic import TurntableSettings, ViewSample, turntable_dataset
from mvlab.record import Recorder
from mvlab.sim.objects import ObjectSpec
from mvlab.sim.scenes import generate_scene, sample_objects
from mvlab.sim.urdf_set import urdf_object_set
from mvlab.sim.world import World, WorldConfig

SCENE_COUNTS = {"isolated": 1, "packed": 5, "pile": 5, "clutter": 16}
VIEW_PERIOD_NS = 33_333_333


def measure_turntable(specs: Sequence[ObjectSpec], rng: np.random.Generator,
                      elevations: Sequence[float], azimuths: int, settings: TurntableSettings,
                      sink: Callable[[ViewSample], None] | None = None) -> dict:
    """Render every view of `specs`, handing each to `sink`; returns count, seconds, views/s."""
    start = time.perf_counter()
    views = 0
    for view in turntable_dataset(specs, rng, elevations, azimuths, settings):
        if sink is not None:
            sink(view)
        views += 1
    seconds = time.perf_counter() - start
    return {"views": views, "seconds": seconds, "views_per_s": views / seconds}


def recorder_sink(recorder: Recorder) -> Callable[[ViewSample], None]:
    """A sink logging each view's cloud and identity as one object message."""
    count = 0

    def log(view: ViewSample) -> None:
        nonlocal count
        recorder.log_object(view.points, view.colors, count * VIEW_PERIOD_NS,
                            object_id=view.view_id, category=view.category,
                            instance=view.instance_id, view_id=view.view_id)
        count += 1

    return log


def measure_settling(objects: Sequence[ObjectSpec], seed: int, reps: int,
                     inertia_from_file: bool) -> dict[str, float]:
    """Median wall seconds of generating each scene kind with SCENE_COUNTS objects."""
    out = {}
    with World(WorldConfig(inertia_from_file=inertia_from_file)) as world:
        for kind, count in SCENE_COUNTS.items():
            times = []
            for rep in range(reps):
                rng = np.random.default_rng([seed, rep])
                chosen = sample_objects(objects, count, rng)
                start = time.perf_counter()
                generate_scene(world, kind, chosen, rng)
                times.append(time.perf_counter() - start)
            out[kind] = float(np.median(times))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=Path,
                        default=Path(pybullet_data.getDataPath()) / "random_urdfs",
                        help="directory of URDF object folders (default: pybullet random_urdfs)")
    parser.add_argument("--instances", type=int, default=10)
    parser.add_argument("--elevations", type=float, nargs="+", default=[30.0, 45.0, 60.0])
    parser.add_argument("--azimuths", type=int, default=12)
    parser.add_argument("--image-size", type=int, default=160)
    parser.add_argument("--scene-reps", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--record", action="store_true",
                        help="also write every view to a temporary MCAP via mvlab Recorder")
    parser.add_argument("--inertia-from-file", action="store_true",
                        help="use the URDFs' stated inertia (random_urdfs' is not physical)")
    parser.add_argument("--json", type=Path, help="write the figures to this JSON file")
    args = parser.parse_args()

    objects = urdf_object_set(args.objects)
    specs = objects[: args.instances]
    settings = TurntableSettings(image_size=args.image_size)
    rng = np.random.default_rng(args.seed)
    turntable = measure_turntable(specs, rng, args.elevations, args.azimuths, settings)
    print(f"turntable {args.image_size}px: {turntable['views']} views in "
          f"{turntable['seconds']:.2f} s = {turntable['views_per_s']:.1f} views/s")
    result: dict = {"views_per_s": turntable["views_per_s"], "image_size": args.image_size}
    if args.record:
        with tempfile.TemporaryDirectory() as tmp:
            with Recorder(Path(tmp) / "views.mcap", task="bench_sim", seed=args.seed,
                          config_yaml="bench: sim\n") as recorder:
                recorded = measure_turntable(specs, np.random.default_rng(args.seed),
                                             args.elevations, args.azimuths, settings,
                                             recorder_sink(recorder))
        print(f"turntable + recording: {recorded['views_per_s']:.1f} views/s")
        result["views_per_s_recorded"] = recorded["views_per_s"]
    settle = measure_settling(objects, args.seed, args.scene_reps, args.inertia_from_file)
    for kind, seconds in settle.items():
        print(f"settle {kind:8s} ({SCENE_COUNTS[kind]:2d} objects): {seconds:.2f} s")
    result["settle_s"] = settle
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
