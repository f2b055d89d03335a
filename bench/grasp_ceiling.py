"""The ceiling of view-based grasp labels on the evaluation objects (a diagnostic, not a method).

On isolated placements of the grasp evaluation (``mvlab.episodes.grasp_eval``), an oracle picks
the grasp the labeller would rank first: the dense candidates of each grasp view in entropy
order (``mvlab.episodes.grasp_labelling.view_candidates``), scored analytically on the object's
true mesh (``mvlab.sim.antipodal``), the best valid one that passes the feasibility check. Each
chosen grasp is verified both ways from the same state: the labeller's lift test and the full
pick-and-place. A network trained on such labels cannot beat the pick-and-place rate; the
agreement of the two tests says how well the labels predict execution.

    .venv/bin/python bench/grasp_ceiling.py --object-root ../shared/ycb --rounds 2 \\
        --json recordings/bench/grasp_ceiling.json
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from mvlab.episodes.grasp_eval import EvalSettings, run_round, summarize
from mvlab.episodes.grasp_labelling import LabellingSettings, view_candidates
from mvlab.episodes.picking import FLIP, NO_GRASP, GraspDecision, PickResult
from mvlab.sim.antipodal import analyse_grasps
from mvlab.sim.feasibility import placement_check
from mvlab.sim.grasp_execution import GraspSettings, execute_grasp, lift_test
from mvlab.sim.urdf_set import urdf_object_set
from mvlab.views import ProjectionSettings, grasp_views, viewpoint_setup
from mvlab.views.entropy import rank_views
from mvlab.views.frame import local_reference_frame
from mvlab.views.viewpoints import camera_rotations


def oracle_picker(setup_name: str, tried: int, agreement: Counter):
    """A picker choosing the labeller's best feasible candidate (``tried`` per view at most)."""
    setup = viewpoint_setup(setup_name)
    labelling = LabellingSettings(setup=setup, pixel_step=2)
    execution = GraspSettings()

    def pick(world, gripper, body, cloud, basket, rng, failed=()) -> PickResult:
        frame = local_reference_frame(np.asarray(cloud.points, dtype=np.float64))
        rotations = np.array(camera_rotations(setup))
        for i, rotation in enumerate(rotations):  # face free space, as ``ours`` does
            if (frame.axes @ rotation[:, 2])[2] > 0.0:
                rotations[i] = rotation @ FLIP
        batch = grasp_views(cloud.points, frame, rotations, ProjectionSettings())
        state = p.saveState(physicsClientId=world.client)
        for index in rank_views(batch.depth).tolist():
            _, _, positions, rots = view_candidates(batch, index, labelling, world.table_top_z)
            if not len(positions):
                continue
            scored = analyse_grasps(world.client, body, positions, rots, gripper.geometry,
                                    labelling.analytic)
            p.restoreState(state, physicsClientId=world.client)
            valid = np.flatnonzero(scored.valid)
            for i in valid[np.argsort(-scored.score[valid])][:tried]:
                quat = Rotation.from_matrix(rots[i]).as_quat(canonical=True)
                width = float(scored.width_m[i])
                if placement_check(world.client, gripper, positions[i], quat, width, body,
                                   execution, 0.0, cloud.points) is not None:
                    continue
                lifted = lift_test(world.client, gripper, positions[i], quat, width, body)
                p.restoreState(state, physicsClientId=world.client)
                result = execute_grasp(world.client, gripper, positions[i], quat, width, body,
                                       basket, execution)
                world.settle(2.0)
                p.removeState(state, physicsClientId=world.client)
                agreement[(bool(lifted.success), bool(result.success))] += 1
                decision = GraspDecision(positions[i], quat, width, float(scored.score[i]),
                                         {"setup": setup_name, "index": int(index),
                                          "key": str(index)}, None, 0.0)
                return PickResult(decision, result.success, result.lifted, result.reason)
        p.removeState(state, physicsClientId=world.client)
        return PickResult(None, False, False, NO_GRASP)

    return pick


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--object-root", required=True, help="directory of URDF folders (YCB)")
    parser.add_argument("--rounds", type=int, default=2, help="placements per object")
    parser.add_argument("--views", default="sphere", help="viewpoint setup of the grasp views")
    parser.add_argument("--tried", type=int, default=10, help="candidates checked per view")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, help="write the figures here")
    args = parser.parse_args()
    root = Path(args.object_root)
    if not root.is_dir():
        parser.error(f"--object-root {root}: not a directory of URDF folders")
    objects = urdf_object_set(root)
    settings = EvalSettings(scenario="isolated", rounds=args.rounds, record_frames=False)
    agreement: Counter = Counter()
    pick = oracle_picker(args.views, args.tried, agreement)
    attempts, ends = [], []
    for r in range(settings.round_count(len(objects))):
        result = run_round(pick, "oracle", objects, settings, args.seed, r)
        attempts += result.attempts
        ends.append(result.end_event("oracle", "isolated"))
    figures = summarize(attempts, ends)
    both = {f"lift_{'ok' if lift else 'fail'}_place_{'ok' if place else 'fail'}": n
            for (lift, place), n in sorted(agreement.items())}
    out = {"objects": len(objects), "rounds": args.rounds, "views": args.views,
           "success_rate": figures["success_rate"], "success_ci95": figures["success_ci95"],
           "attempts": figures["attempts"], "failure_reasons": figures["failure_reasons"],
           "lift_test_vs_pick_and_place": both}
    print(f"oracle on {len(objects)} objects x {args.rounds}: "
          f"{100 * figures['success_rate']:.1f} % of {figures['attempts']} attempts "
          f"[{100 * figures['success_ci95'][0]:.1f}-{100 * figures['success_ci95'][1]:.1f}]; "
          f"lift test vs pick-and-place {both}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
