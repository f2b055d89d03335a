"""One sweep of short CPU-bound open-ended jobs: serial vs joblib (2 workers) vs a Ray cluster.

Each job renders its own small synthetic dataset (``dataset.seed`` = job number, so no two jobs
share a cache entry), describes it with the GOOD descriptor and runs the open-ended protocol;
every sweep starts from an empty cache of its own, so all do the same work. The Ray cluster
is started on 127.0.0.1 and has run one trivial task per CPU before the first sweep is timed (a
warm cluster: its raylet, agents and worker pool are up; its start is reported apart). The
launchers take turns for ``--repeats`` rounds (drifts in a shared machine's speed then hit all
alike), and each launcher's round of median wall time is reported, every round's wall beside
it. Each Ray round starts a cluster of its own (no idle Ray processes beside the other
launchers' sweeps).

wall_s is the whole ``mvlab -m`` command; job_s each job's time inside its worker (from its
``.hydra/`` files, written as the job starts, to its ``summary.json``); overhead_per_job_s =
(wall_s x workers - sum of job_s) / jobs, the worker time a job costs besides its own work
(process and worker start, imports, composing, scheduling, collecting);
dispatch_overhead_per_job_s counts only the span from the first job's start to the last one's
end (workers already up: scheduling, handing configs and results over, idle workers at the
end). Timings are noisy on a machine whose cores other work shares: load averages before and
after are recorded.

Shared encoding: a 2-job sweep whose jobs need one data set's features (RGB orbit views of a
10-category library through EfficientNet-Lite0, max and append pooling), from a cache holding
the rendered data set but no features, serial (the second job reads what the first encoded)
against joblib with 2 workers (the jobs split the pack's chunks); each job's count of views it
encoded is read from its log.

    .venv/bin/python bench/sweep.py --json recordings/bench/sweep.json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mvlab.run.ray_cluster import local_ray_cluster

JOB = ["task=open_ended", "task.representation=good", "views=orthographic", "experiments=2",
       "dataset.instances_per_category=2", "dataset.views_per_instance=12",
       "dataset.elevations_deg=[30]", "torch_threads=1"]


def sweep(name: str, jobs: int, work: Path, launcher: list[str], job: list[str],
          env: dict[str, str] | None = None) -> dict:
    """Run the sweep of ``job`` overrides through ``launcher`` overrides; its wall time and
    per-job times."""
    sweep_dir = work / name
    command = [sys.executable, "-m", "mvlab.run.app", "-m", *job,
               f"dataset.seed={','.join(map(str, range(jobs)))}", f"cache_dir={work}/cache-{name}",
               f"hydra.sweep.dir={sweep_dir}", *launcher]
    start = time.perf_counter()
    result = subprocess.run(command, cwd=work, capture_output=True, text=True,
                            env={**os.environ, **(env or {})})
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"{name} sweep failed:\n{result.stderr[-3000:]}")
    job_s, starts, ends = [], [], []
    for i in range(jobs):
        job_dir = sweep_dir / str(i)
        summary = json.loads((job_dir / "summary.json").read_text())
        if summary["status"] != "ok":
            raise SystemExit(f"{name} job {i}: {summary.get('error')}")
        starts.append((job_dir / ".hydra" / "config.yaml").stat().st_mtime)
        ends.append((job_dir / "summary.json").stat().st_mtime)
        job_s.append(ends[-1] - starts[-1])
    return {"wall_s": wall, "jobs_span_s": max(ends) - min(starts), "job_s": job_s,
            "job_s_mean": sum(job_s) / jobs}


SHARED_JOB = ["task=open_ended", "views=orbit", "modality=rgb", "pooling=max,append",
              "experiments=1", "dataset.categories=10", "dataset.instances_per_category=2",
              "torch_threads=1"]
ENCODED = re.compile(r"rgb views \([^)]*\): (\d+) views in")


def shared_encoding(work: Path, workers: int, repeats: int) -> dict:
    """Serial against joblib on SHARED_JOB's 2 jobs, each round from a cache without features;
    the round of median wall time of each, with the views each job encoded."""
    cache = work / "cache-shared"
    launchers = {"serial": [],
                 "joblib": ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={workers}"]}
    runs: dict[str, list[dict]] = {name: [] for name in launchers}

    def timed(name: str, launcher: list[str]) -> dict:
        shutil.rmtree(cache / "features", ignore_errors=True)
        sweep_dir = work / name
        command = [sys.executable, "-m", "mvlab.run.app", "-m", *SHARED_JOB, f"cache_dir={cache}",
                   f"hydra.sweep.dir={sweep_dir}", *launcher]
        start = time.perf_counter()
        result = subprocess.run(command, cwd=work, capture_output=True, text=True)
        wall = time.perf_counter() - start
        if result.returncode != 0:
            raise SystemExit(f"shared-encoding {name} sweep failed:\n{result.stderr[-3000:]}")
        logs = [(sweep_dir / str(i) / "app.log").read_text() for i in range(2)]
        encoded = [sum(int(n) for n in ENCODED.findall(log)) for log in logs]
        return {"wall_s": wall, "encoded_views": encoded}

    timed("shared-prime", [])  # renders the data set into the cache (not timed)
    for r in range(repeats):
        for name, launcher in launchers.items():
            runs[name].append(timed(f"shared-{name}-{r}", launcher))
    rows = {name: median_row(r) for name, r in runs.items()}
    rows["joblib"]["speedup"] = rows["serial"]["wall_s"] / rows["joblib"]["wall_s"]
    return rows


def with_overhead(row: dict, workers: int, jobs: int, serial_wall: float) -> dict:
    busy = sum(row["job_s"])
    row.update(workers=workers, speedup=serial_wall / row["wall_s"],
               overhead_per_job_s=(row["wall_s"] * workers - busy) / jobs,
               dispatch_overhead_per_job_s=(row["jobs_span_s"] * workers - busy) / jobs)
    return row


def median_row(runs: list[dict]) -> dict:
    """The run of median wall time (the lower middle one of an even count), with every run's
    wall time beside it."""
    ordered = sorted(runs, key=lambda r: r["wall_s"])
    return {**ordered[(len(ordered) - 1) // 2], "walls_s": [r["wall_s"] for r in runs]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--categories", type=int, default=18,
                        help="categories of each job's dataset: sets a job's length (rendering "
                             "dominates; 18: about 8 s of work, 6: about 3 s, against about 3 s "
                             "of a process's start-up and 1 s of a job's in a worker)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="rounds of serial, joblib, Ray in turn; each launcher's run of "
                             "median wall time is reported")
    parser.add_argument("--shared-repeats", type=int, default=2,
                        help="rounds of the shared-encoding sweep, serial and joblib in turn")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    job = [*JOB, f"dataset.categories={args.categories}"]
    load_before = os.getloadavg()
    runs: dict[str, list[dict]] = {"serial": [], "joblib": [], "ray": []}
    with tempfile.TemporaryDirectory(prefix="mvlab-bench-sweep-") as tmp:
        work = Path(tmp)
        cluster_start_s = []
        for r in range(args.repeats):
            runs["serial"].append(sweep(f"serial-{r}", args.jobs, work, [], job))
            runs["joblib"].append(sweep(f"joblib-{r}", args.jobs, work, [
                "hydra/launcher=joblib", f"hydra.launcher.n_jobs={args.workers}"], job))
            start = time.perf_counter()
            with local_ray_cluster(cwd=work, num_cpus=args.workers) as env:
                cluster_start_s.append(time.perf_counter() - start)
                runs["ray"].append(sweep(f"ray-{r}", args.jobs, work, [
                    "hydra/launcher=ray",
                    f"hydra.launcher.ray.init.address={env['RAY_ADDRESS']}"], job, env=env))
        shared = shared_encoding(work, args.workers, args.shared_repeats)
    rows = {name: median_row(r) for name, r in runs.items()}
    rows["ray"]["cluster_start_s"] = sum(cluster_start_s) / len(cluster_start_s)
    serial_wall = rows["serial"]["wall_s"]
    for name, row in rows.items():
        with_overhead(row, 1 if name == "serial" else args.workers, args.jobs, serial_wall)

    print(f"{args.jobs} jobs, {args.repeats} rounds ({os.cpu_count()} CPUs, load "
          f"{load_before[0]:.1f} -> {os.getloadavg()[0]:.1f}); the median round of each:")
    print(f"{'launcher':8} {'workers':>7} {'wall s':>7} {'job s':>6} {'speedup':>7} "
          f"{'overhead s/job':>14} {'dispatch s/job':>14}  every round's wall s")
    for name, row in rows.items():
        print(f"{name:8} {row['workers']:7d} {row['wall_s']:7.1f} {row['job_s_mean']:6.2f} "
              f"{row['speedup']:7.2f} {row['overhead_per_job_s']:14.2f} "
              f"{row['dispatch_overhead_per_job_s']:14.2f}  "
              + " ".join(f"{w:.1f}" for w in row["walls_s"]))
    print(f"ray cluster start (before its sweep, mean): {rows['ray']['cluster_start_s']:.1f} s")
    print("shared encoding, 2 jobs needing one data set's features (views each job encoded):")
    for name, row in shared.items():
        print(f"{name:8} wall {row['wall_s']:6.1f} s  encoded {row['encoded_views']}  every "
              "round's wall s " + " ".join(f"{w:.1f}" for w in row["walls_s"]))
    print(f"joblib over serial: {shared['joblib']['speedup']:.2f}x")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "jobs": args.jobs, "repeats": args.repeats, "cpus": os.cpu_count(),
            "load_before": load_before, "load_after": os.getloadavg(), "job": job, **rows,
            "shared_encoding": {"job": SHARED_JOB, **shared}},
            indent=2))


if __name__ == "__main__":
    main()
