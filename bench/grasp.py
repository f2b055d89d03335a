"""Time from an object cloud to its best decoded world grasp, per object; the whole grasp
decision in the work cell; one isolated grasp-evaluation trial.

Detector stages: virtual views of the setup, entropy ranking, the grasp network on the best
view, map decoding and the lift to 6-DoF, on turntable views of the procedural library
(target: <= 10 ms per object). Decision: each method of ``mvlab.episodes.picking`` on isolated
placements of the evaluation objects (--object-root, the YCB set) seen by the work cell's
camera: views facing free space, feasibility and collision checks, network, decoding (target:
<= 30 ms per object). Trial: one isolated placement of grasp_eval (scene generation, render,
decision, execution; target: <= 3 s wall). The network is the shipped checkpoint (or
--checkpoint).

    .venv/bin/python bench/grasp.py --json recordings/bench/grasp.json
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from mvlab.data.synthetic import turntable_dataset
from mvlab.episodes.grasp_eval import EvalSettings, round_scene, run_round
from mvlab.episodes.picking import make_method, make_picker
from mvlab.grasp.checkpoint import load_checkpoint
from mvlab.grasp.detection import GraspDetector
from mvlab.sim.gripper import Gripper
from mvlab.sim.library import object_library
from mvlab.sim.perception import segment_by_mask
from mvlab.sim.scenes import build_scene
from mvlab.sim.urdf_set import urdf_object_set
from mvlab.sim.world import World
from mvlab.views import viewpoint_setup

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CHECKPOINT = ROOT / "mvlab/models/weights/grasp_net.pt"
DECISION_METHODS = ("ours", "ours_topdown", "ours_random", "ours_steepest", "antipodal",
                    "antipodal_3d")


def decision_ms(net, objects: list, settings: EvalSettings) -> dict[str, float]:
    """Median wall ms of each method's decision over one isolated placement per object."""
    methods = {name: make_method(name, net=net) for name in DECISION_METHODS}
    times: dict[str, list[float]] = {name: [] for name in methods}
    with World(settings.world) as world:
        for r in range(len(objects)):
            spec = round_scene(world, objects, settings, 0, r * settings.rounds)
            (body,) = build_scene(world, spec)
            gripper = Gripper(world.client, settings.gripper)
            cloud = segment_by_mask(world.render(np.random.default_rng(r)), [body]).get(body)
            if cloud is None:
                continue
            for name, method in methods.items():
                method.decide(world, gripper, body, cloud, np.random.default_rng(r))  # warm-up
                start = time.perf_counter()
                method.decide(world, gripper, body, cloud, np.random.default_rng(r))
                times[name].append(1000 * (time.perf_counter() - start))
    return {name: float(np.median(v)) for name, v in times.items()}


def trial_s(net, objects: list, settings: EvalSettings, method: str) -> float:
    """Median wall seconds of one isolated trial (scene, render, decision, execution)."""
    picker = make_picker(make_method(method, net=net))
    seconds = []
    for r in range(len(objects)):
        start = time.perf_counter()
        run_round(picker, method, objects, settings, 0, r * settings.rounds)
        seconds.append(time.perf_counter() - start)
    return float(np.median(seconds))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT)
    parser.add_argument("--setup", default="orthographic")
    parser.add_argument("--objects", type=int, default=40)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--object-root", type=Path, default=ROOT.parent / "shared/ycb",
                        help="evaluation objects (URDF folders) for the decision and the trial")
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
    objects = urdf_object_set(args.object_root)
    settings = EvalSettings("isolated", rounds=1, attempts_per_placement=1, record_frames=False)
    decisions = decision_ms(net, objects, settings)
    for name, value in decisions.items():
        print(f"decision {name:>13}: {value:6.1f} ms per object (median, target <= 30 ms)")
    trials = {name: trial_s(net, objects, settings, name) for name in ("ours", "antipodal")}
    for name, value in trials.items():
        print(f"isolated trial {name:>9}: {value:6.2f} s wall (median, one attempt, "
              "target <= 3 s)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"ms_per_object": ms["total"], "stages_ms": ms,
                                         "objects": len(clouds), "setup": args.setup,
                                         "decision_ms": decisions, "trial_s": trials,
                                         "evaluation_objects": len(objects)}, indent=2))


if __name__ == "__main__":
    main()
