"""A one-machine Ray cluster on the loopback address, to run ``hydra/launcher=ray`` sweeps on.

``ray start --head --block`` in a process group of its own, bound to 127.0.0.1 (Ray otherwise
binds the machine's network address; with worker nodes, Ray's multi-node mode with every node
at 127.0.0.1), with a fresh authentication token, usage statistics off,
task workers at the normal priority (:data:`HEAD_ENV`) and no autoscaler or log monitor
(:data:`LEAN_HEAD`). Stopping it ends that process group
only: ``ray stop`` would end every Ray process of the user on the machine, other people's
clusters included.
"""

from __future__ import annotations

import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

# Ray's switch for a single-node, loopback-only cluster (named for the platforms where it is
# the default), and no usage report sent anywhere
LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}
# The raylet starts task workers at niceness 15 by default (to keep itself responsive), so on a
# machine with anything else running they get a sliver of a core: the jobs are this cluster's
# work, run them at the normal priority (bench/sweep.py: 1.49x -> 1.77x with 2 workers)
HEAD_ENV = {"RAY_worker_niceness": "0"}
# Head processes a fixed one-machine cluster does without, for the CPU they take from its jobs:
# the autoscaler's monitor (nothing to scale) and the log monitor (it streams workers' output to
# drivers; each job writes its own app.log, and failures come back in its summary.json and
# through ray.get). bench/sweep.py-style A/B, 8 jobs x 3 rounds, median wall 40.0 -> 39.0 s.
LEAN_NODE = ("--include-log-monitor=false",)
LEAN_HEAD = ("--no-monitor", *LEAN_NODE)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


@contextmanager
def local_ray_cluster(cwd: str | Path = ".", num_cpus: int = 2, timeout_s: float = 90.0,
                      worker_nodes: int = 0, worker_cpus: int = 1
                      ) -> Iterator[dict[str, str]]:
    """Start the head node (and ``worker_nodes`` more nodes that join it by its address, as
    other machines' ``ray start --address=HOST:PORT`` do), wait until it runs tasks (a probe
    driver runs one per CPU), yield the environment a driver needs to join it
    (``RAY_ADDRESS``, the token, :data:`LOOPBACK_ENV`), then stop it.

    Ray's workers run in the head's working directory, not the driver's: start it in ``cwd``,
    the directory the sweep's relative paths (run directories, caches) are meant from. Worker
    node i has ``worker_cpus`` CPUs and the custom resource ``worker_node_i`` (1.0), so a task
    can be sent to it (``ray.remote(resources={"worker_node_0": 0.5})``).

    Its logs and sockets live in a fresh directory under the system's temporary directory
    (Unix socket paths must stay under 108 bytes), removed afterwards. Raises
    ``RuntimeError`` with the head's log tail if it is not up within ``timeout_s``.
    """
    with tempfile.TemporaryDirectory(prefix="mvlab-ray-") as temp_dir:
        yield from _cluster(Path(cwd), Path(temp_dir), num_cpus, timeout_s, worker_nodes,
                            worker_cpus)


def _cluster(cwd: Path, temp_dir: Path, num_cpus: int, timeout_s: float,
             worker_nodes: int = 0, worker_cpus: int = 1) -> Iterator[dict[str, str]]:
    port = free_port()
    env = {**LOOPBACK_ENV, "RAY_AUTH_TOKEN": secrets.token_hex(32),
           "RAY_ADDRESS": f"127.0.0.1:{port}"}
    # more than one node: Ray's multi-node mode, every node on the loopback address
    multi = ["--node-ip-address=127.0.0.1"] if worker_nodes else []
    if worker_nodes:
        env["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "1"
    ray_cli = Path(sys.executable).with_name("ray")
    log_path = temp_dir / "head.log"
    command = [str(ray_cli), "start", "--head", "--block", f"--port={port}",
               f"--num-cpus={num_cpus}", "--num-gpus=0", "--include-dashboard=false",
               "--disable-usage-stats", f"--temp-dir={temp_dir}", *LEAN_HEAD, *multi]
    full_env = {**os.environ, **env, **HEAD_ENV}
    full_env.pop("RAY_ADDRESS")  # the head must start a cluster, not join one
    with open(log_path, "wb") as log:
        head = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=full_env,
                                cwd=cwd, start_new_session=True)
    nodes = [head]
    try:
        deadline = time.monotonic() + timeout_s
        while not _listening(port):
            if head.poll() is not None or time.monotonic() > deadline:
                tail = log_path.read_text(errors="replace")[-2000:]
                raise RuntimeError(f"ray head on 127.0.0.1:{port} did not start: {tail}")
            time.sleep(0.2)
        for i in range(worker_nodes):
            node = [str(ray_cli), "start", "--block", f"--address=127.0.0.1:{port}",
                    f"--num-cpus={worker_cpus}", "--num-gpus=0",
                    f"--resources={{\"worker_node_{i}\": 1}}", "--disable-usage-stats",
                    *LEAN_NODE, *multi]
            with open(temp_dir / f"node-{i}.log", "wb") as log:
                nodes.append(subprocess.Popen(node, stdout=log, stderr=subprocess.STDOUT,
                                              env=full_env, cwd=cwd, start_new_session=True))
        _run_probe(full_env | env, num_cpus + worker_nodes * worker_cpus, cwd,
                   max(deadline - time.monotonic(), 1.0), log_path)
        yield env
    finally:
        for node in reversed(nodes):  # workers first: a head gone first leaves them waiting
            _stop(node)


PROBE = """import time
import ray
ray.init(log_to_driver=False)
while ray.cluster_resources().get("CPU", 0) < {n}:
    time.sleep(0.2)
ping = ray.remote(num_cpus=1)(lambda i: i)
ray.get([ping.remote(i) for i in range({n})])
"""
"""A driver that waits until the cluster has all its CPUs (every node joined), then runs one
trivial task per CPU."""


def _run_probe(env: dict[str, str], num_cpus: int, cwd: Path, timeout_s: float,
               log_path: Path) -> None:
    """Run :data:`PROBE` on the cluster: its port listens before its raylet, agents and worker
    pool are up, and a sweep timed from then would pay for their start."""
    try:
        probe = subprocess.run([sys.executable, "-c", PROBE.format(n=num_cpus)], env=env,
                               cwd=cwd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        tail = log_path.read_text(errors="replace")[-1000:]
        raise RuntimeError(f"ray cluster {env['RAY_ADDRESS']} did not have {num_cpus} CPUs "
                           f"running tasks within {timeout_s:.0f} s: {tail}") from None
    if probe.returncode != 0:
        tail = log_path.read_text(errors="replace")[-1000:]
        raise RuntimeError(f"ray head {env['RAY_ADDRESS']} runs no tasks: "
                           f"{probe.stderr[-1000:]} {tail}")


def _stop(head: subprocess.Popen, grace_s: float = 40.0) -> None:
    """SIGTERM the head (it drains, then shuts its raylet and GCS down: about 2 s when idle),
    then SIGKILL whatever is left of its process group."""
    head.terminate()
    try:
        head.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(head.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    head.wait()
