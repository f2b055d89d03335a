"""Time from an object cloud to its best decoded world grasp, per object.

Stages: virtual views of the setup, entropy ranking, the grasp network on the best view,
map decoding and the lift to 6-DoF. Objects are turntable views of the procedural library;
the network is the shipped checkpoint (or --checkpoint). Target: <= 10 ms per object.

    .venv/bin/python bench/grasp.py --json recordings/bench/grasp.json
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import torch

from mvlab.data.synthetic import turntable_dataset
from mvlab.grasp.checkpoint import load_checkpoint
from mvlab.grasp.detection import GraspDetector
from mvlab.sim.library import object_library
from mvlab.views import viewpoint_setup

DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "mvlab/models/weights/grasp_net.pt"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT)
    parser.add_argument("--setup", default="orthographic")
    parser.add_argument("--objects", type=int, default=40)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    net, _, _ = load_checkpoint(args.checkpoint)
    detector = GraspDetector(net, viewpoint_setup(args.setup))
    with tempfile.TemporaryDirectory() as cache:
        specs = object_library(10, 1, 0, cache, progress=False)
        clouds = [(v.points, v.colors) for v in
                  turntable_dataset(specs, np.random.default_rng(0), azimuths=4)]
    clouds = clouds[: args.objects]
    detector(*clouds[0])  # warm-up
    stages: dict[str, list[float]] = {}
    for points, colors in clouds:
        for k, v in detector(points, colors).seconds.items():
            stages.setdefault(k, []).append(1000 * v)
    ms = {k: float(np.median(v)) for k, v in stages.items()}
    print(f"{'stage':>10} {'median ms':>10}")
    for k, v in ms.items():
        print(f"{k:>10} {v:10.2f}")
    print(f"{len(clouds)} objects, setup {args.setup}, {args.threads} torch thread(s): "
          f"{ms['total']:.2f} ms per object (target <= 10 ms)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"ms_per_object": ms["total"], "stages_ms": ms,
                                         "objects": len(clouds), "setup": args.setup}, indent=2))


if __name__ == "__main__":
    main()
