"""The grasp evaluation table (paper Table III plus pile and clutter rows) from grasp_eval runs.

    .venv/bin/python -m analysis.grasp_table recordings/grasp_table [-o grasp.md]

One row per method, scenario, object set, network (the checkpoint digest the run's summary.json
names; scene_topdown's own network under scene_network) and viewpoint setup (task.grasp_views;
for ours and ours_random, the methods it changes): success rate (#success / #attempts, Wilson
95% interval), first-attempt success, lifted rate, objects removed / placed, rounds cleared
and ms per decision, all recomputed from each run's /grasp/attempt and /episode records. Runs
of the same method, scenario, object set, network and views are pooled.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from analysis.recordings import markdown_cli, run_config
from mvlab.episodes.grasp_eval import summarize
from mvlab.record import Recording

METHOD_LABELS = {"antipodal": "Antipodal (analytic)", "ours_topdown": "Ours (top-down)",
                 "ours_random": "Ours (random)", "ours": "Ours",
                 "scene_topdown": "Scene top-down (GG-CNN-style)"}
SCENARIO_ORDER = {"isolated": 0, "packed": 1, "pile": 2, "clutter": 3}


def _records(run: Path) -> tuple[dict[str, list], dict[str, list]]:
    attempts: dict[str, list] = {}
    rounds: dict[str, list] = {}
    with Recording(run / "session.mcap") as rec:
        for m in rec.messages("/grasp/attempt"):
            attempts.setdefault(m.value["method"], []).append(m.value)
        for m in rec.messages("/episode"):
            if m.value["event"] == "end" and "method" in m.value:
                rounds.setdefault(m.value["method"], []).append(m.value)
    return attempts, rounds


def grasp_runs(runs: list[Path]) -> pd.DataFrame:
    pooled: dict[tuple, tuple[list, list]] = {}
    for run in runs:
        cfg = run_config(run)
        if cfg["task"]["name"] != "grasp_eval":
            continue
        attempts, rounds = _records(run)
        summary = json.loads((run / "summary.json").read_text())
        for method, ends in rounds.items():
            # the checkpoint's identity (digest), not a figure; scene_topdown has its own
            network = "-" if method == "antipodal" else summary.get(
                "scene_network" if method == "scene_topdown" else "network", {}).get(
                "digest", "-")
            views = cfg["task"].get("grasp_views", cfg["views"]["setup"])
            key = (method, cfg["task"]["scenario"], cfg["task"]["object_set"], network,
                   views if method in ("ours", "ours_random") else "-")
            a, r = pooled.setdefault(key, ([], []))
            a += attempts.get(method, [])
            r += ends
    rows = []
    for (method, scenario, object_set, network, views), (attempts, ends) in pooled.items():
        s = summarize(attempts, ends)
        low, high = s["success_ci95"]
        rows.append({
            "method": METHOD_LABELS.get(method, method), "scenario": scenario,
            "objects": object_set, "network": network, "views": views, "rounds": s["rounds"],
            "success rate (%)": f"{100 * s['success_rate']:.1f} "
                                f"({s['successes']}/{s['attempts']})" if s["attempts"] else "-",
            "95% CI": f"{100 * low:.1f}-{100 * high:.1f}",
            "first attempt (%)": round(100 * s["first_attempt_rate"], 1)
            if s["first_attempt_rate"] is not None else None,
            "lifted (%)": round(100 * s["lifted_rate"], 1) if s["lifted_rate"] is not None
            else None,
            "removed / placed": f"{s['removed']}/{s['placed']}",
            "rounds cleared": f"{s['rounds_cleared']}/{s['rounds']}",
            "ms / decision": round(s["ms_per_decision"], 1) if s["ms_per_decision"] else None,
            "_order": (SCENARIO_ORDER.get(scenario, 9), object_set,
                       list(METHOD_LABELS).index(method) if method in METHOD_LABELS else 9),
        })
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    return table.sort_values("_order").drop(columns="_order").reset_index(drop=True)


def main() -> None:
    markdown_cli(__doc__.splitlines()[0], "grasp_eval", grasp_runs)


if __name__ == "__main__":
    main()
