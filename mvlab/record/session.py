"""The ``mvlab.session`` metadata record: what produced a recording, and when."""

import platform
import subprocess
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import mvlab
from mvlab.record.schemas import SESSION_KEYS

_UNKNOWN = "unknown"


def package_version(name: str) -> str:
    """Installed version of a distribution, without importing it; 'unknown' if absent."""
    try:
        return version(name)
    except PackageNotFoundError:
        return _UNKNOWN


def git_commit() -> str:
    """Commit hash of the git checkout holding the mvlab package, or 'unknown'."""
    try:
        result = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(mvlab.__file__).parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return _UNKNOWN
    commit = result.stdout.strip()
    return commit if result.returncode == 0 and commit else _UNKNOWN


def session_metadata(task: str, seed: int, start_time: datetime | None = None) -> dict[str, str]:
    """Metadata values (all strings, as MCAP requires) for the keys in SESSION_KEYS."""
    started = start_time or datetime.now(UTC)
    values = {
        "mvlab_version": mvlab.__version__,
        "git_commit": git_commit(),
        "task": task,
        "seed": str(int(seed)),
        "start_time": started.isoformat(),
        "python_version": platform.python_version(),
        "torch_version": package_version("torch"),
    }
    return {key: values[key] for key in SESSION_KEYS}
