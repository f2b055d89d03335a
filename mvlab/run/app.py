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
import secrets
import traceback
import warnings
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from mvlab.run import output, validate
from mvlab.run.config import register_configs
from mvlab.run.context import RunContext
from mvlab.run.resume import config_digest, finished_summary

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
log = logging.getLogger("mvlab")


def run_task(cfg: DictConfig, run_dir: Path) -> dict:
    """Run the configured task with a recorder open on ``run_dir/session.mcap``.

    ``summary.json`` is written whatever fails: the task, or what comes before it (importing
    it, opening the recorder). ``config_digest`` in it lets ``resume=true`` skip the run.
    """
    from mvlab.record import Recorder

    run_dir.mkdir(parents=True, exist_ok=True)
    summary: dict = {"task": cfg.task.name, "seed": int(cfg.seed),
                     "config_digest": config_digest(cfg)}
    try:
        task = importlib.import_module(f"mvlab.run.tasks.{cfg.task.name}")
        config_yaml = OmegaConf.to_yaml(cfg, resolve=True)
        with Recorder(run_dir / "session.mcap", task=cfg.task.name, seed=int(cfg.seed),
                      config_yaml=config_yaml) as recorder:
            ctx = RunContext.create(cfg, run_dir, recorder)
            summary.update(task.run(cfg, ctx))
        summary["status"] = "ok"
    except Exception as exc:  # recorded, then re-raised or kept by the caller
        summary.update(status="error", error=f"{type(exc).__name__}: {exc}")
        summary["traceback"] = traceback.format_exc()
        raise
    finally:
        (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    return summary


def check_before_run(cfg: DictConfig, run_dir: Path) -> None:
    """``validate.check_settings``; a failure leaves a summary.json saying why nothing ran.

    A run directory that holds a recording is refused (nothing in it is touched), unless
    ``resume=true`` asked to run an unfinished or changed run again from scratch.
    """
    if (run_dir / "session.mcap").exists():
        if not cfg.get("resume", False):
            raise validate.SettingsError("hydra.run.dir", run_dir, "already holds a run "
                                         "(session.mcap); choose another directory")
        for name in ("session.mcap", "summary.json"):
            (run_dir / name).unlink(missing_ok=True)
    try:
        validate.check_settings(cfg)
    except Exception as exc:
        summary = {"task": cfg.task.name, "seed": int(cfg.seed)}
        output.write_summary(run_dir, output.error_summary(summary, exc))
        raise


def _hydra_entry(cfg: DictConfig) -> None:
    hc = HydraConfig.get()
    run_dir = Path(hc.runtime.output_dir)
    if cfg.resume and finished_summary(cfg, run_dir) is not None:
        log.info("resume: %s holds an ok summary.json of this config; skipped", run_dir)
        return
    try:
        check_before_run(cfg, run_dir)
        summary = run_task(cfg, run_dir)
    except Exception as exc:
        if hc.mode == RunMode.MULTIRUN:
            log.exception("task %s failed; status recorded in %s", cfg.task.name, run_dir)
            return
        if isinstance(exc, output.USER_ERRORS):
            output.exit_with_user_error(exc)
        raise
    figures = {k: v for k, v in summary.items()
               if k not in ("task", "seed", "status", "config_digest")}
    print("\n".join(output.summary_lines(figures)))
    print(f"recording: {run_dir / 'session.mcap'}")
    print(f"summary:   {run_dir / 'summary.json'}")


def main() -> None:
    # torch's OpenMP threads spin while idle by default, which stalls sweeps sharing few cores
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    # conf/hydra/launcher/<plugin>.yaml extend the plugin's schema of the same name on purpose
    warnings.filterwarnings("ignore", message=r"\s*'hydra/launcher/\w+' is validated against")
    # a short id of this process in run and sweep directory names (conf/config.yaml), so runs
    # started in the same microsecond get their own directories; cached like ${now:}
    OmegaConf.register_new_resolver("run_id", lambda: secrets.token_hex(2), use_cache=True,
                                    replace=True)
    register_configs()
    hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")(
        _hydra_entry
    )()


if __name__ == "__main__":
    main()
