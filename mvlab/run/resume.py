"""Resumable sweeps: a job whose run directory already holds its result is not run again.

A run's ``summary.json`` carries ``config_digest``, a hash of the run's resolved config
(``resume`` itself left out). With ``resume=true`` a job is skipped when its run directory's
summary has ``status: ok`` and the same digest; anything else (no summary, an error, a run
killed before it finished, another config) runs again from scratch.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from omegaconf import DictConfig, OmegaConf


def config_digest(cfg: DictConfig) -> str:
    """SHA-256 (128 bits, hex) of the resolved config without the ``resume`` switch."""
    resolved = OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)
    resolved.pop("resume", None)
    blob = json.dumps(resolved, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def finished_summary(cfg: DictConfig, run_dir: Path) -> dict | None:
    """The ok summary of a finished run of this very config in ``run_dir``, else None."""
    path = Path(run_dir) / "summary.json"
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict) or summary.get("status") != "ok":
        return None
    return summary if summary.get("config_digest") == config_digest(cfg) else None
