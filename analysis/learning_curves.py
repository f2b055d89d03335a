"""Open-ended learning curves (paper Fig. 9) from recorded runs, as one PNG.

    .venv/bin/python -m analysis.learning_curves RUN_DIR [RUN_DIR ...] -o curves.png

Left: learned categories against question/correction iterations; middle: global
classification accuracy against learned categories; right: instances stored per category
at the end of the experiment. One line per run (its first experiment unless --experiment).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from analysis.recordings import run_config, run_dirs  # noqa: E402
from mvlab.record import topic_dataframe  # noqa: E402


def interactions(run: Path, experiment: int) -> pd.DataFrame:
    df = topic_dataframe(run / "session.mcap", "/interaction")
    return df[df["experiment"] == experiment].reset_index(drop=True)


def label(run: Path) -> str:
    cfg = run_config(run)
    if cfg["task"]["representation"] == "good":
        return "GOOD-like"
    return f"{cfg['modality']['name']} {cfg['views']['setup']}"


def plot(runs: list[Path], experiment: int, output: Path) -> None:
    fig, (known, accuracy, stored) = plt.subplots(1, 3, figsize=(15, 4))
    for run in runs:
        df = interactions(run, experiment)
        asks = df[df["action"] == "ask"]
        name = label(run)
        known.plot(df["iteration"], df["known_categories"], label=name)
        gca = asks["correct"].astype(float).expanding().mean()
        accuracy.plot(asks["known_categories"], gca, label=name)
        taught = df[df["action"] != "ask"].groupby("category").size()
        stored.plot(range(len(taught)), taught.sort_values(ascending=False).to_numpy(),
                    label=name)
    known.set(xlabel="question / correction iterations", ylabel="learned categories")
    accuracy.set(xlabel="learned categories", ylabel="global classification accuracy",
                 ylim=(0, 1.02))
    stored.set(xlabel="categories (sorted)", ylabel="instances stored")
    for ax in (known, accuracy, stored):
        ax.grid(alpha=0.3)
    known.legend()
    fig.tight_layout()
    fig.savefig(output, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", nargs="+", type=Path)
    parser.add_argument("--experiment", type=int, default=0)
    parser.add_argument("-o", "--output", type=Path, default=Path("learning_curves.png"))
    args = parser.parse_args()
    runs = [r for r in run_dirs(args.roots) if run_config(r)["task"]["name"] == "open_ended"]
    if not runs:
        raise SystemExit(f"no open_ended recordings under {[str(r) for r in args.roots]}")
    plot(runs, args.experiment, args.output)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
