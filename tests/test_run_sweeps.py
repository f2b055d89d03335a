"""Sweeps beyond the basic launcher: Ray and submitit, resumed sweeps, a failing sweep's exit."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from mvlab.run.app import CONF_DIR
from mvlab.run.config import register_configs
from mvlab.run.ray_cluster import local_ray_cluster
from mvlab.run.resume import config_digest, finished_summary
from mvlab.run.slurm_cluster import local_slurm_cluster, missing_programs

# the cheapest recognition job: 3 categories x 2 instances x 3 views, GOOD descriptor on the
# orthographic views, 1 experiment
TINY = ["task=open_ended", "dataset.categories=3", "dataset.instances_per_category=2",
        "dataset.views_per_instance=3", "dataset.elevations_deg=[30]", "experiments=1",
        "task.representation=good", "views=orthographic"]


def mvlab_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "mvlab.run.app", *args]


def mvlab(*args: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(mvlab_command(*args), cwd=cwd, capture_output=True, text=True,
                          timeout=300, env={**os.environ, **(env or {})})


def table(sweep: Path) -> pd.DataFrame:
    return pd.read_csv(sweep / "summary.csv")


def summaries(sweep: Path, jobs: int) -> list[dict]:
    return [json.loads((sweep / str(i) / "summary.json").read_text()) for i in range(jobs)]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    """One directory (and so one warm dataset cache) for the module's sweeps."""
    return tmp_path_factory.mktemp("sweeps")


@pytest.fixture(scope="module")
def reference(workdir) -> Path:
    """An uninterrupted 4-job sweep through the basic launcher."""
    sweep = workdir / "reference"
    result = mvlab("-m", *TINY, "seed=0,1,2,3", f"hydra.sweep.dir={sweep}", cwd=workdir)
    assert result.returncode == 0, result.stderr
    assert [s["status"] for s in summaries(sweep, 4)] == ["ok"] * 4
    return sweep


def test_ray_sweep_on_a_local_cluster(workdir, reference):
    with local_ray_cluster(cwd=workdir, num_cpus=2) as env:
        result = mvlab("-m", *TINY, "seed=0,1", "hydra/launcher=ray",
                       f"hydra.launcher.ray.init.address={env['RAY_ADDRESS']}",
                       "hydra.sweep.dir=ray", cwd=workdir, env=env)
        # its task workers run at the normal priority (the raylet's default is niceness 15)
        niceness = subprocess.run(
            [sys.executable, "-c", "import os, ray; ray.init(log_to_driver=False); "
             "print(ray.get(ray.remote(num_cpus=1)(lambda: os.nice(0)).remote()))"],
            cwd=workdir, env={**os.environ, **env}, capture_output=True, text=True)
    assert niceness.stdout.split()[-1] == str(os.nice(0)), niceness.stderr
    assert result.returncode == 0, result.stderr
    assert "Connected to Ray cluster" in result.stderr + result.stdout
    sweep = workdir / "ray"  # relative to the directory both the head and the driver run in
    assert summaries(sweep, 2) == summaries(reference, 2)
    pd.testing.assert_frame_equal(table(sweep), table(reference).iloc[:2])


def test_submitit_local_sweep(workdir, reference):
    sweep = workdir / "submitit"
    result = mvlab("-m", *TINY, "seed=0,1", "hydra/launcher=submitit_local",
                   "hydra.launcher.timeout_min=5", f"hydra.sweep.dir={sweep}", cwd=workdir)
    assert result.returncode == 0, result.stderr
    jobs = [p for p in (sweep / ".submitit").iterdir() if p.name.isdigit()]  # one a process
    assert len(jobs) == 2 and all(list(p.glob("*_result.pkl")) for p in jobs)
    assert summaries(sweep, 2) == summaries(reference, 2)
    pd.testing.assert_frame_equal(table(sweep), table(reference).iloc[:2])


@pytest.mark.skipif(bool(missing_programs()),
                    reason=f"Slurm not installed ({', '.join(missing_programs())} missing; "
                           "Debian: apt-get install slurmctld slurmd slurm-client munge)")
def test_submitit_slurm_sweep_on_a_local_cluster(workdir, reference):
    sweep = workdir / "slurm"
    with local_slurm_cluster(cpus=2, memory_mb=2048) as env:
        result = mvlab("-m", *TINY, "seed=0,1", "hydra/launcher=submitit_slurm",
                       "hydra.launcher.partition=debug", "hydra.launcher.cpus_per_task=1",
                       "hydra.launcher.mem_gb=1", "hydra.launcher.timeout_min=5",
                       f"hydra.sweep.dir={sweep}", cwd=workdir, env=env)
        assert result.returncode == 0, result.stderr
        # both jobs were tasks of one Slurm array (sbatch's job id, then _<task>)
        tasks = sorted(p.name for p in (sweep / ".submitit").iterdir()
                       if re.fullmatch(r"\d+_\d+", p.name))
        assert len(tasks) == 2 and tasks[0].endswith("_0") and tasks[1].endswith("_1")
        assert all(list((sweep / ".submitit" / t).glob("*_result.pkl")) for t in tasks)
        # too much memory for the node: sbatch refuses it, and the sweep fails naming it
        refused = mvlab("-m", *TINY, "seed=0", "hydra/launcher=submitit_slurm",
                        "hydra.launcher.mem_gb=64", f"hydra.sweep.dir={workdir / 'slurm-big'}",
                        cwd=workdir, env=env)
    assert summaries(sweep, 2) == summaries(reference, 2)
    pd.testing.assert_frame_equal(table(sweep), table(reference).iloc[:2])
    assert refused.returncode != 0
    assert "sbatch" in refused.stderr and "memory" in refused.stderr.lower()


def test_killed_sweep_resumes_to_the_uninterrupted_table(workdir, reference):
    sweep = workdir / "resumed"
    args = ["-m", *TINY, "seed=0,1,2,3", f"hydra.sweep.dir={sweep}"]
    first = subprocess.Popen(mvlab_command(*args), cwd=workdir, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while not (sweep / "1" / "summary.json").exists():
        assert first.poll() is None and time.monotonic() < deadline, "sweep ended too early"
        time.sleep(0.02)
    os.killpg(first.pid, signal.SIGKILL)
    first.wait()
    done = {p.parent.name: p.stat().st_mtime_ns for p in sweep.glob("*/summary.json")}
    assert {"0", "1"} <= set(done) and len(done) < 4, "the kill should leave jobs unfinished"
    assert not (sweep / "summary.csv").exists()

    result = mvlab(*args, "resume=true", cwd=workdir)
    assert result.returncode == 0, result.stderr
    assert (result.stdout + result.stderr).count("holds an ok summary.json") == len(done)
    for job, mtime in done.items():  # finished jobs were not run again
        assert (sweep / job / "summary.json").stat().st_mtime_ns == mtime
    assert summaries(sweep, 4) == summaries(reference, 4)
    pd.testing.assert_frame_equal(table(sweep), table(reference))


def test_resume_needs_an_ok_summary_of_the_same_config(tmp_path):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg, resumed, other = (compose(config_name="config", overrides=[*TINY, *extra])
                               for extra in ([], ["resume=true"], ["protocol.tau=0.5"]))
    assert finished_summary(cfg, tmp_path) is None  # no summary.json
    summary = tmp_path / "summary.json"
    summary.write_text("{")
    assert finished_summary(cfg, tmp_path) is None
    summary.write_text(json.dumps({"status": "error", "config_digest": config_digest(cfg)}))
    assert finished_summary(cfg, tmp_path) is None
    summary.write_text(json.dumps({"status": "ok", "config_digest": config_digest(cfg)}))
    assert finished_summary(cfg, tmp_path)["status"] == "ok"
    assert finished_summary(resumed, tmp_path) is not None  # the switch itself does not count
    assert finished_summary(other, tmp_path) is None


def test_failed_jobs_make_the_sweep_exit_nonzero_after_the_table(workdir, reference):
    sweep = workdir / "failing"
    result = mvlab("-m", *TINY, "seed=0", "dataset=synthetic,washington",
                   "dataset.root=missing-root", f"hydra.sweep.dir={sweep}", cwd=workdir)
    assert result.returncode == 1
    rows = table(sweep)
    assert rows["status"].tolist() == ["ok", "error"]
    failed = json.loads((sweep / "1" / "summary.json").read_text())
    assert failed["status"] == "error" and "missing-root" in failed["error"]
    message = result.stderr.strip().splitlines()
    assert message[-2].startswith("1 of 2 jobs failed")
    assert message[-1].startswith("job 1 (") and "dataset=washington" in message[-1]
    assert "missing-root" in message[-1]


def test_ray_sweep_on_a_node_that_joined_the_head_by_its_address(workdir, reference):
    """Two nodes on this machine: the head (1 CPU) and a node started with
    ``ray start --address=HEAD`` as another machine's would be; the jobs ask for a resource only
    that node has, so the sweep finishes only if they ran there."""
    with local_ray_cluster(cwd=workdir, num_cpus=1, worker_nodes=1, worker_cpus=1) as env:
        result = mvlab("-m", *TINY, "seed=0,1", "hydra/launcher=ray",
                       f"hydra.launcher.ray.init.address={env['RAY_ADDRESS']}",
                       "+hydra.launcher.ray.remote.resources={worker_node_0:0.5}",
                       "hydra.sweep.dir=ray-nodes", cwd=workdir, env=env)
    assert result.returncode == 0, result.stderr
    sweep = workdir / "ray-nodes"
    assert summaries(sweep, 2) == summaries(reference, 2)
    pd.testing.assert_frame_equal(table(sweep), table(reference).iloc[:2])
