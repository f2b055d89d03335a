"""Load run directories (``session.mcap`` + ``summary.json``) into pandas tables.

A run is described by its recorded config (the ``config.yaml`` attachment) and measured by what
it recorded; nothing here trusts ``summary.json`` for figures that the recording holds.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable
from pathlib import Path

import pandas as pd
import yaml

from mvlab.learn import ProtocolSettings, metrics_from_events
from mvlab.record import Recording


def run_dirs(roots: Iterable[str | Path]) -> list[Path]:
    """Every finished run (``session.mcap`` and ``summary.json``) under the given roots."""
    found: set[Path] = set()
    for root in map(Path, roots):
        found.update(p.parent for p in [root / "session.mcap", *root.rglob("session.mcap")]
                     if p.is_file() and (p.parent / "summary.json").is_file())
    return sorted(found)


def run_config(run: Path) -> dict:
    with Recording(run / "session.mcap") as rec:
        return yaml.safe_load(rec.config())


def view_count(cfg: dict) -> int:
    """Number of virtual views of the run's setup."""
    views = cfg["views"]
    return {"orthographic": 3, "orbit": views["azimuths"],
            "sphere": views["azimuths"] * views["elevations"]}[views["setup"]]


def modality_label(cfg: dict) -> str:
    """``GOOD-like``, ``depth``, or e.g. ``rgb (efficientnet_lite0, 112 px)``, a stack of
    EfficientNet-Lite encoders as ``efficientnet_lite0+1+2``; RGB views
    without hole filling (``views.hole_radius=0``, or recorded before it existed) say so."""
    if cfg["task"]["representation"] == "good":
        return "GOOD-like"
    m = cfg["modality"]
    if m["name"] == "depth":
        return "depth"
    unfilled = ", unfilled" if cfg["views"].get("hole_radius", 0) == 0 else ""
    encoder = m["rgb_encoder"].replace("+efficientnet_lite", "+")  # a stack: efficientnet_lite0+2
    return f"{m['name']} ({encoder}, {m['rgb_resolution']} px{unfilled})"


def sharpen_label(cfg: dict) -> str:
    """The representation's exponents: ``5``, or ``5, depth 0.05`` where the depth block has
    its own."""
    modality = cfg["modality"]
    depth = modality.get("depth_sharpen")
    uses_depth = modality["name"] in ("depth", "rgbd")
    if depth is None or not uses_depth:
        return f"{modality['sharpen']:g}"
    if modality["name"] == "depth":
        return f"{depth:g}"
    return f"{modality['sharpen']:g}, depth {depth:g}"


def model_label(cfg: dict) -> str:
    """The settings a run changed from the defaults (sharpen, alpha, prior, seed), e.g.
    ``sharpen 6, alpha 1e-12``; empty for a run with the defaults."""
    from mvlab.run.config import ModalityConfig, OpenEndedTask

    changed = []
    sharpen = cfg["modality"].get("sharpen", ModalityConfig.sharpen)
    depth = cfg["modality"].get("depth_sharpen", ModalityConfig.depth_sharpen)
    if cfg["task"]["representation"] != "good":  # the GOOD-like descriptor is not sharpened
        if sharpen != ModalityConfig.sharpen:
            changed.append(f"sharpen {sharpen:g}")
        if depth != ModalityConfig.depth_sharpen and cfg["modality"]["name"] != "rgb":
            changed.append(f"depth sharpen {depth:g}" if depth is not None
                           else "depth sharpen as sharpen")
    if cfg["task"].get("alpha", OpenEndedTask.alpha) != OpenEndedTask.alpha:
        changed.append(f"alpha {cfg['task']['alpha']:g}")
    if cfg["task"].get("prior", "empirical") != "empirical":
        changed.append(f"{cfg['task']['prior']} prior")
    if cfg.get("seed", 0) != 0:
        changed.append(f"seeds {cfg['seed']}-{cfg['seed'] + cfg['experiments'] - 1}")
    return ", ".join(changed)


def open_ended_runs(runs: Iterable[Path]) -> pd.DataFrame:
    """One row per open-ended experiment, metrics recomputed from ``/interaction``."""
    rows = []
    for run in runs:
        cfg = run_config(run)
        if cfg["task"]["name"] != "open_ended":
            continue
        with Recording(run / "session.mcap") as rec:
            events = [m.value for m in rec.messages("/interaction")]
            starts = [m.value for m in rec.messages("/episode") if m.value["event"] == "start"]
        categories = {s["episode"]: s["categories"] for s in starts}
        protocol = ProtocolSettings(**cfg["protocol"])
        for n in sorted(set(categories.values())):
            subset = [e for e in events if categories[e["experiment"]] == n]
            for experiment, m in metrics_from_events(subset, n, protocol).items():
                rows.append({
                    "run": str(run), "experiment": experiment,
                    "setup": cfg["views"]["setup"], "views": view_count(cfg),
                    "modality": modality_label(cfg), "pooling": cfg["pooling"],
                    "agent": cfg["task"]["agent"], "representation": cfg["task"]["representation"],
                    "model": model_label(cfg), "categories": n, **{k: m[k] for k in
                                        ("qci", "alc", "aic", "gca", "apa", "stop_reason")},
                })
    return pd.DataFrame(rows)


def approach_name(row: pd.Series) -> str:
    if row["modality"] == "GOOD-like":
        return f"GOOD-like + {row['agent']}"
    name = f"{row['modality']} {row['setup']} ({row['views']} views) {row['pooling']}"
    if row["agent"] != "category_model":
        return f"{name} + {row['agent']}"
    return f"{name}, {row['model']}" if row["model"] else name


def markdown_cli(description: str, task: str, build: Callable[[list[Path]], pd.DataFrame]) -> None:
    """Command line of a table script: run roots in, markdown table out (and -o FILE)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("roots", nargs="+", type=Path)
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args()
    table = build(run_dirs(args.roots))
    if table.empty:
        raise SystemExit(f"no {task} recordings under {[str(r) for r in args.roots]}")
    markdown = table.to_markdown(index=False)
    print(markdown)
    if args.output:
        args.output.write_text(markdown + "\n")
