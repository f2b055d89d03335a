"""The grasp evaluation table (paper Table III plus pile and clutter rows) from grasp_eval runs.

    .venv/bin/python -m analysis.grasp_table recordings/grasp_table [-o grasp.md]

One row per method, scenario, object set, network (the checkpoint digest the run's summary.json
names; scene_topdown's own network under scene_network), viewpoint setup (task.grasp_views; for
ours, ours_random and ours_steepest, the methods it changes) and, for the network methods, the
back-off limit (task.max_back_off_m), centre prior (task.centre_sigma_m), upright turn
(task.upright_deg; runs before these two existed had neither), jaw centring (task.centre_jaws; runs
before session 11 had none), contact check (task.contact_mu; runs before session 12 had none; since
session 19 it also reads the outline across the approach), lever limit (task.max_lever_m; runs
before session 19 had none, which tells their rows apart) and simulation step (sim.time_step_s;
1/240 s before session 11; all labelled where they are not the default): success rate (#success /
#attempts, Wilson 95% interval), first-attempt success, lifted rate, objects removed / placed,
rounds cleared and ms per decision, and the success rate and rounds cleared counting only what the
gripper could hold where it lay (``holdable``, ``mvlab.episodes.grasp_eval``; runs before session
11 did not record it), all recomputed from each run's /grasp/attempt and /episode records. Runs of
the same method, scenario, object set, network and views are pooled over their seeds; of two runs
with the same seed (the same scenes) only the newer one counts, and a line says so.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from analysis.recordings import markdown_cli, run_config
from mvlab.episodes.grasp_eval import summarize, wilson_interval
from mvlab.episodes.picking import (
    ANALYTIC,
    CENTRE_JAWS,
    CENTRE_SIGMA_M,
    CONTACT_MU,
    MAX_BACK_OFF_M,
    MAX_LEVER_M,
    UPRIGHT_DEG,
)
from mvlab.record import Recording
from mvlab.sim.world import WorldConfig

METHOD_LABELS = {"antipodal": "Antipodal (analytic)",
                 "antipodal_3d": "Antipodal 3D (normals)", "ours_topdown": "Ours (top-down)",
                 "ours_random": "Ours (random)", "ours_steepest": "Ours (steepest view)",
                 "ours": "Ours",
                 "scene_topdown": "Scene top-down (GG-CNN-style)"}
SCENARIO_ORDER = {"isolated": 0, "packed": 1, "pile": 2, "clutter": 3}
TIME_STEP = f"1/{round(1 / WorldConfig().time_step)}"
"""The default simulation step, as rows label theirs."""


@dataclass(frozen=True)
class GraspRun:
    """One grasp_eval run as recorded: its settings and, per method, attempts and round ends."""

    path: Path
    task: dict
    views_setup: str
    time_step: str
    seed: int
    start_time: str
    summary: dict
    attempts: dict[str, list]
    rounds: dict[str, list]


@dataclass
class Pooled:
    """The attempts and round ends of one table row, with the runs and seeds they came from."""

    method: str
    scenario: str
    object_set: str
    network: str
    views: str
    back_off: str = "-"
    centre_prior: str = "-"
    upright: str = "-"
    centre_jaws: str = "-"
    contact_mu: str = "-"
    lever: str = "-"
    time_step: str = "-"
    attempts: list = field(default_factory=list)
    rounds: list = field(default_factory=list)
    runs: list[Path] = field(default_factory=list)
    seeds: list[int] = field(default_factory=list)

    @property
    def label(self) -> str:
        """Method with the network (first 7 hex digits) and views that tell rows apart."""
        parts = [METHOD_LABELS.get(self.method, self.method)]
        parts += [self.network[:7]] if self.network != "-" else []
        parts += [self.views] if self.views != "-" else []
        if self.back_off not in ("-", str(MAX_BACK_OFF_M)):
            parts += ["no back-off limit" if self.back_off == "None"
                      else f"back-off limit {self.back_off} m"]
        if self.centre_prior not in ("-", str(CENTRE_SIGMA_M)):
            parts += ["no centre prior" if self.centre_prior == "None"
                      else f"centre prior {self.centre_prior} m"]
        if self.upright not in ("-", str(UPRIGHT_DEG)):
            parts += ["not upright" if self.upright == "None"
                      else f"upright within {self.upright} deg"]
        if self.centre_jaws not in ("-", str(CENTRE_JAWS)):
            parts += ["jaws centred" if self.centre_jaws == "True" else "jaws not centred"]
        if self.contact_mu not in ("-", str(CONTACT_MU)):
            parts += ["no contact check" if self.contact_mu == "None"
                      else f"contact check mu {self.contact_mu}"]
        if self.lever not in ("-", str(MAX_LEVER_M)):
            parts += ["no lever limit" if self.lever == "None"
                      else f"lever limit {self.lever} m"]
        if self.time_step not in ("-", TIME_STEP):
            parts += [f"{self.time_step} s steps"]
        return ", ".join(parts)


def load_run(run: Path) -> GraspRun:
    """Read one run's config, session metadata, summary.json, attempts and round ends."""
    attempts: dict[str, list] = {}
    rounds: dict[str, list] = {}
    with Recording(run / "session.mcap") as rec:
        start_time = rec.session()["start_time"]
        for m in rec.messages("/grasp/attempt"):
            attempts.setdefault(m.value["method"], []).append(m.value)
        for m in rec.messages("/episode"):
            if m.value["event"] == "end" and "method" in m.value:
                rounds.setdefault(m.value["method"], []).append(m.value)
    cfg = run_config(run)
    step = cfg.get("sim", {}).get("time_step_s", 1 / 240)  # before session 11: 1/240 s
    return GraspRun(run, cfg["task"], cfg["views"]["setup"], f"1/{round(1 / step)}",
                    int(cfg.get("seed", 0)),
                    start_time, json.loads((run / "summary.json").read_text()), attempts, rounds)


def pool(runs: list[GraspRun]) -> tuple[list[Pooled], list[str]]:
    """Rows of pooled runs and one note per method's run left out as a repeat of a newer one
    (same row and seed)."""
    newest: dict[tuple, GraspRun] = {}
    notes = []
    for run in sorted(runs, key=lambda r: r.start_time):
        for method in run.rounds:
            key = (*row_key(run, method), run.seed)
            if key in newest:
                notes.append(f"{newest[key].path}: its {method} rounds left out, the newer run "
                             f"{run.path} repeats them (same scenario, objects, network, views "
                             f"and seed {run.seed})")
            newest[key] = run
    pooled: dict[tuple, Pooled] = {}
    for (*key, seed), run in newest.items():
        method = key[0]
        row = pooled.setdefault(tuple(key), Pooled(*key))
        row.attempts += run.attempts.get(method, [])
        row.rounds += run.rounds[method]
        row.runs.append(run.path)
        row.seeds.append(seed)
    order = sorted(pooled.values(), key=lambda p: (
        SCENARIO_ORDER.get(p.scenario, 9), p.object_set,
        list(METHOD_LABELS).index(p.method) if p.method in METHOD_LABELS else 9))
    return order, notes


def row_key(run: GraspRun, method: str) -> tuple[str, ...]:
    """(method, scenario, object set, network digest, grasp views, back-off limit, centre prior,
    upright turn, jaw centring, contact check, lever limit, simulation time step) of a method in a
    run."""
    # the checkpoint's identity (digest), not a figure; scene_topdown has its own
    network = "-" if method == "antipodal" else run.summary.get(
        "scene_network" if method == "scene_topdown" else "network", {}).get("digest", "-")
    views = run.task.get("grasp_views", run.views_setup)
    back_off = "-" if method in ANALYTIC else str(run.task.get("max_back_off_m", "-"))
    prior = "-" if method in ANALYTIC else str(run.task.get("centre_sigma_m", None))
    turn = "-" if method in ANALYTIC else str(run.task.get("upright_deg", None))
    jaws = "-" if method in ANALYTIC else str(run.task.get("centre_jaws", False))
    mu = "-" if method in ANALYTIC else str(run.task.get("contact_mu", None))
    lever = "-" if method in ANALYTIC else str(run.task.get("max_lever_m", None))
    return (method, run.task["scenario"], run.task["object_set"], network,
            views if method in ("ours", "ours_random", "ours_steepest") else "-", back_off, prior,
            turn, jaws, mu, lever, run.time_step)


def seeds_text(seeds: list[int]) -> str:
    """``0``, ``0-4`` or ``0, 2, 7``."""
    seeds = sorted(set(seeds))
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(map(str, seeds))


def table(rows: list[Pooled]) -> pd.DataFrame:
    """The full table: one row per pooled method, scenario, object set, network, views,
    back-off limit, centre prior, upright turn, jaw centring, contact check and lever limit."""
    out = []
    for row in rows:
        s = summarize(row.attempts, row.rounds)
        low, high = s["success_ci95"]
        held = s["holdable"]
        out.append({
            "method": METHOD_LABELS.get(row.method, row.method), "scenario": row.scenario,
            "objects": row.object_set, "network": row.network, "views": row.views,
            "back-off limit (m)": row.back_off, "centre prior (m)": row.centre_prior,
            "upright (deg)": row.upright, "jaws centred": row.centre_jaws,
            "contact mu": row.contact_mu, "lever limit (m)": row.lever,
            "time step (s)": row.time_step,
            "seeds": seeds_text(row.seeds),
            "rounds": s["rounds"],
            "success rate (%)": f"{100 * s['success_rate']:.1f} "
                                f"({s['successes']}/{s['attempts']})" if s["attempts"] else "-",
            "95% CI": f"{100 * low:.1f}-{100 * high:.1f}",
            "first attempt (%)": round(100 * s["first_attempt_rate"], 1)
            if s["first_attempt_rate"] is not None else None,
            "lifted (%)": round(100 * s["lifted_rate"], 1) if s["lifted_rate"] is not None
            else None,
            "removed / placed": f"{s['removed']}/{s['placed']}",
            "rounds cleared": f"{s['rounds_cleared']}/{s['rounds']}",
            "holdable success (%)": holdable_cell(held),
            "holdable rounds cleared": f"{held['rounds_cleared']}/{s['rounds']}" if held
            else "-",
            "ms / decision": round(s["ms_per_decision"], 1) if s["ms_per_decision"] else None,
        })
    return pd.DataFrame(out)


def holdable_cell(held: dict | None) -> str:
    """``97.1 (297/306) [94.5-98.4]`` over the attempts on targets the gripper could hold;
    ``-`` for runs that did not record the screen."""
    if not held or not held["attempts"]:
        return "-"
    low, high = held["success_ci95"]
    return (f"{100 * held['success_rate']:.1f} ({held['successes']}/{held['attempts']}) "
            f"[{100 * low:.1f}-{100 * high:.1f}]")


def success_cell(row: Pooled) -> str:
    """``59.1 (139/235) [52.8-65.2]``: success rate in %, counts and Wilson 95% interval."""
    successes = sum(a["outcome"] == "success" for a in row.attempts)
    if not row.attempts:
        return "-"
    low, high = wilson_interval(successes, len(row.attempts))
    return (f"{100 * successes / len(row.attempts):.1f} ({successes}/{len(row.attempts)}) "
            f"[{100 * low:.1f}-{100 * high:.1f}]")


def table_three(rows: list[Pooled]) -> pd.DataFrame:
    """Table III layout: a row per method (and network, views, object set), a column per
    scenario holding the success rate in %, its counts and Wilson 95% interval."""
    scenarios = sorted({r.scenario for r in rows}, key=lambda s: SCENARIO_ORDER.get(s, 9))
    cells: dict[tuple[str, str], dict[str, str]] = {}
    for row in sorted(rows, key=lambda r: (r.object_set, list(METHOD_LABELS).index(r.method)
                                           if r.method in METHOD_LABELS else 9)):
        cells.setdefault((row.label, row.object_set), {})[row.scenario] = success_cell(row)
    return pd.DataFrame([{"method": label, "objects": objects,
                          **{s: by_scenario.get(s, "-") for s in scenarios}}
                         for (label, objects), by_scenario in cells.items()])


def grasp_runs(runs: list[Path]) -> pd.DataFrame:
    """The full table of the grasp_eval runs among ``runs``; notes on repeats go to stderr."""
    loaded = [load_run(run) for run in runs if run_config(run)["task"]["name"] == "grasp_eval"]
    rows, notes = pool(loaded)
    for note in notes:
        print(note, file=sys.stderr)
    return table(rows)


def main() -> None:
    markdown_cli(__doc__.splitlines()[0], "grasp_eval", grasp_runs)


if __name__ == "__main__":
    main()
