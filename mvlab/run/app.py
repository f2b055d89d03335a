"""The ``mvlab`` command: a Hydra app whose ``task`` group selects what runs.

Each run gets Hydra's run directory holding ``session.mcap`` (everything the run saw
and did), ``summary.json`` (the task's figures) and ``.hydra/``. A task that fails
still leaves a valid recording and a summary with ``status: error``; inside a
multirun the error is recorded instead of raised, so the other jobs and the sweep's
summary table still complete.
"""

from __future__ import annotations

import importlib
import json
import logging
import os
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from mvlab.run.config import register_configs
from mvlab.run.context import RunContext

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
log = logging.getLogger("mvlab")


def run_task(cfg: DictConfig, run_dir: Path) -> dict:
    """Run the configured task with a recorder open on ``run_dir/session.mcap``."""
    from mvlab.record import Recorder

    run_dir.mkdir(parents=True, exist_ok=True)
    task = importlib.import_module(f"mvlab.run.tasks.{cfg.task.name}")
    config_yaml = OmegaConf.to_yaml(cfg, resolve=True)
    summary: dict = {"task": cfg.task.name, "seed": int(cfg.seed)}
    with Recorder(
        run_dir / "session.mcap", task=cfg.task.name, seed=int(cfg.seed), config_yaml=config_yaml
    ) as recorder:
        ctx = RunContext.create(cfg, run_dir, recorder)
        try:
            summary.update(task.run(cfg, ctx))
            summary["status"] = "ok"
        except Exception as exc:  # recorded, then re-raised or kept by the caller
            summary.update(status="error", error=f"{type(exc).__name__}: {exc}")
            summary["traceback"] = traceback.format_exc()
            raise
        finally:
            (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    return summary


def _hydra_entry(cfg: DictConfig) -> None:
    hc = HydraConfig.get()
    run_dir = Path(hc.runtime.output_dir)
    try:
        summary = run_task(cfg, run_dir)
    except Exception:
        if hc.mode == RunMode.MULTIRUN:
            log.exception("task %s failed; status recorded in %s", cfg.task.name, run_dir)
            return
        raise
    figures = {k: v for k, v in summary.items() if k not in ("task", "seed", "status")}
    print(json.dumps(figures.get("mean", figures), indent=2, default=float)[:4000])
    print(f"recording: {run_dir / 'session.mcap'}")
    print(f"summary:   {run_dir / 'summary.json'}")


def main() -> None:
    # torch's OpenMP threads spin while idle by default, which stalls sweeps sharing few cores
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    register_configs()
    hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")(
        _hydra_entry
    )()


if __name__ == "__main__":
    main()
