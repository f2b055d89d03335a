"""A one-machine Slurm cluster on the loopback address, to run ``hydra/launcher=submitit_slurm``
sweeps on without a site cluster (tests, trying a sweep's Slurm settings).

Three daemons from the distribution's packages (Debian: ``apt-get install slurmctld slurmd
slurm-client munge``), each in a process group of its own, with every file in a fresh temporary
directory: ``munged`` (the authentication Slurm requires) with a new key and its own socket,
``slurmctld`` (the controller) and ``slurmd`` (one node with ``cpus`` CPUs and ``memory_mb`` of
memory, partition ``debug``) on free ports of 127.0.0.1, run as the current user. No
accounting database: ``sacct`` answers "accounting storage is disabled", which submitit
bypasses (it reads a job's end from its result file). Clients find the cluster through
``SLURM_CONF``, which the context manager yields.
"""

from __future__ import annotations

import getpass
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from mvlab.run.ray_cluster import free_port

DAEMONS = ("munged", "slurmctld", "slurmd")
CLIENTS = ("sbatch", "sinfo", "scancel")
PARTITION = "debug"
NODE = "mvlab-node"


def missing_programs() -> list[str]:
    """The daemons and client commands of a local cluster that are not on PATH (nor /usr/sbin,
    where Debian puts the daemons)."""
    path = f"{os.environ.get('PATH', '')}:/usr/sbin:/sbin"
    return [name for name in (*DAEMONS, *CLIENTS) if shutil.which(name, path=path) is None]


def slurm_conf(directory: Path, host: str, user: str, ports: tuple[int, int], cpus: int,
               memory_mb: int) -> str:
    """The cluster's slurm.conf: its files under ``directory``, controller on ``host``
    (127.0.0.1), one node, no cgroups (process tracking by /proc) and no accounting."""
    return "\n".join([
        "ClusterName=mvlab",
        f"SlurmctldHost={host}(127.0.0.1)",
        f"SlurmctldPort={ports[0]}",
        f"SlurmdPort={ports[1]}",
        "AuthType=auth/munge",
        "CredType=cred/munge",
        f"AuthInfo=socket={directory / 'munge.socket'}",
        f"SlurmUser={user}",
        f"SlurmdUser={user}",
        f"StateSaveLocation={directory / 'state'}",
        f"SlurmdSpoolDir={directory / 'spool'}",
        f"SlurmctldPidFile={directory / 'slurmctld.pid'}",
        f"SlurmdPidFile={directory / 'slurmd.pid'}",
        f"SlurmctldLogFile={directory / 'slurmctld.log'}",
        f"SlurmdLogFile={directory / 'slurmd.log'}",
        "ProctrackType=proctrack/linuxproc",
        "TaskPlugin=task/none",
        "JobAcctGatherType=jobacct_gather/none",
        "AccountingStorageType=accounting_storage/none",
        "SelectType=select/cons_tres",
        "SelectTypeParameters=CR_CPU_Memory",
        "MpiDefault=none",
        "ReturnToService=2",
        f"NodeName={NODE} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory={memory_mb} State=UNKNOWN",
        f"PartitionName={PARTITION} Nodes=ALL Default=YES MaxTime=INFINITE State=UP",
        "",
    ])


@contextmanager
def local_slurm_cluster(cpus: int = 2, memory_mb: int = 2048,
                        timeout_s: float = 60.0) -> Iterator[dict[str, str]]:
    """Start munged, slurmctld and slurmd, wait until the node is idle, yield the environment
    a client needs (``SLURM_CONF``), then cancel what is left of its jobs and stop the daemons.

    cpus: the node's CPUs (at most this machine's); memory_mb: its memory (MB; a job asking
    for more is refused at submission). Raises ``RuntimeError`` naming the missing programs,
    or with the daemons' log tails when the node is not up within ``timeout_s``.
    """
    missing = missing_programs()
    if missing:
        raise RuntimeError(f"no local Slurm cluster: {', '.join(missing)} not installed "
                           "(Debian: apt-get install slurmctld slurmd slurm-client munge)")
    cpus = max(1, min(cpus, os.cpu_count() or 1))
    with tempfile.TemporaryDirectory(prefix="mvlab-slurm-") as temp:
        directory = Path(temp)
        yield from _cluster(directory, cpus, memory_mb, timeout_s)


def _cluster(directory: Path, cpus: int, memory_mb: int,
             timeout_s: float) -> Iterator[dict[str, str]]:
    for sub in ("state", "spool"):
        (directory / sub).mkdir()
    key = directory / "munge.key"
    key.write_bytes(os.urandom(1024))
    key.chmod(0o600)
    conf = directory / "slurm.conf"
    conf.write_text(slurm_conf(directory, socket.gethostname().split(".")[0], getpass.getuser(),
                               (free_port(), free_port()), cpus, memory_mb))
    env = {"SLURM_CONF": str(conf)}
    full_env = {**os.environ, **env}
    sbin = f"{os.environ.get('PATH', '')}:/usr/sbin:/sbin"
    commands = [
        [shutil.which("munged", path=sbin), "--foreground", "--force",
         f"--key-file={key}", f"--socket={directory / 'munge.socket'}",
         f"--pid-file={directory / 'munged.pid'}", f"--log-file={directory / 'munged.log'}",
         f"--seed-file={directory / 'munged.seed'}"],
        [shutil.which("slurmctld", path=sbin), "-D", "-f", str(conf)],
        [shutil.which("slurmd", path=sbin), "-D", "-N", NODE, "-f", str(conf)],
    ]
    daemons: list[subprocess.Popen] = []
    try:
        for name, command in zip(DAEMONS, commands, strict=True):
            with open(directory / f"{name}.out", "wb") as out:
                daemons.append(subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT,
                                                env=full_env, start_new_session=True))
            if name == "munged":
                _wait_for(lambda: (directory / "munge.socket").exists(), daemons, directory,
                          timeout_s, "munged made no socket")
        _wait_for(lambda: _node_state(full_env) == "idle", daemons, directory, timeout_s,
                  f"node {NODE} not idle")
        yield env
    finally:
        subprocess.run(["scancel", "--full", f"--partition={PARTITION}"], env=full_env,
                       capture_output=True, timeout=30)
        for daemon in reversed(daemons):
            _stop(daemon)


def _node_state(env: dict[str, str]) -> str:
    """The node's state as sinfo prints it (idle, alloc, down*, ...); '' while no answer."""
    result = subprocess.run(["sinfo", "--noheader", "--format=%t", f"--nodes={NODE}"], env=env,
                            capture_output=True, text=True, timeout=10)
    return result.stdout.strip() if result.returncode == 0 else ""


def _wait_for(ready, daemons: list[subprocess.Popen], directory: Path, timeout_s: float,
              what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not ready():
        dead = [d.args[0] for d in daemons if d.poll() is not None]
        if dead or time.monotonic() > deadline:
            logs = " | ".join(f"{p.name}: {p.read_text(errors='replace')[-600:]}"
                              for p in sorted(directory.glob("*.out")) + sorted(
                                  directory.glob("slurm*.log")))
            raise RuntimeError(f"local Slurm cluster: {what}"
                               f"{f' ({dead} exited)' if dead else ''}; {logs}")
        time.sleep(0.2)


def _stop(daemon: subprocess.Popen, grace_s: float = 10.0) -> None:
    """SIGTERM a daemon's process group, then SIGKILL what is left of it."""
    for sig, wait in ((signal.SIGTERM, grace_s), (signal.SIGKILL, None)):
        try:
            os.killpg(daemon.pid, sig)
        except ProcessLookupError:
            break
        try:
            daemon.wait(timeout=wait)
            break
        except subprocess.TimeoutExpired:
            continue
