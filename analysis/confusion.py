"""Which categories the open-ended agent confuses (paper Fig. 8), from one recorded run.

    .venv/bin/python -m analysis.confusion RUN_DIR [-o confusion.png] [--top 15]

Counts every ``ask`` of every experiment in the run's ``/interaction`` messages: a heatmap of
true category (rows, in name order) against predicted category, each row normalised by its
asks, and a markdown table of the most frequent (true, predicted) errors.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from mvlab.record import topic_dataframe  # noqa: E402


def confusion(run: Path) -> pd.DataFrame:
    """Asks per (true category, predicted category): rows true, columns predicted."""
    df = topic_dataframe(run / "session.mcap", "/interaction")
    asks = df[df["action"] == "ask"]
    if asks.empty:
        raise SystemExit(f"{run / 'session.mcap'} holds no ask interactions")
    labels = sorted(set(asks["category"]) | set(asks["predicted"]))
    counts = pd.crosstab(asks["category"], asks["predicted"])
    return counts.reindex(index=labels, columns=labels, fill_value=0)


def top_errors(counts: pd.DataFrame, top: int) -> pd.DataFrame:
    """The ``top`` most frequent wrong predictions, with each as a share of its row's asks."""
    matrix = counts.to_numpy()
    asks = matrix.sum(axis=1)
    rows = [{"category": true, "predicted": predicted, "asks": int(matrix[i, j]),
             "share of its asks": round(matrix[i, j] / asks[i], 3)}
            for i, true in enumerate(counts.index) for j, predicted in enumerate(counts.columns)
            if i != j and matrix[i, j] > 0]
    errors = pd.DataFrame(rows, columns=["category", "predicted", "asks", "share of its asks"])
    return errors.sort_values(["asks", "category"], ascending=[False, True]).head(top)


def plot(counts: pd.DataFrame, output: Path, title: str) -> None:
    share = counts.div(counts.sum(axis=1).clip(lower=1), axis=0)
    n = len(share)
    fig, ax = plt.subplots(figsize=(max(6, 0.22 * n + 2), max(5, 0.22 * n + 1)))
    image = ax.imshow(share.to_numpy(), cmap="viridis", vmin=0, vmax=1)
    ax.set_xticks(range(n), share.columns, rotation=90, fontsize=7)
    ax.set_yticks(range(n), share.index, fontsize=7)
    ax.set(xlabel="predicted", ylabel="true category", title=title)
    fig.colorbar(image, ax=ax, fraction=0.03, label="share of the row's asks")
    fig.tight_layout()
    fig.savefig(output, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("-o", "--output", type=Path, help="heatmap PNG")
    parser.add_argument("--top", type=int, default=15, help="rows of the error table")
    args = parser.parse_args()
    counts = confusion(args.run)
    print(top_errors(counts, args.top).to_markdown(index=False))
    if args.output:
        plot(counts, args.output, f"open-ended asks, {args.run}")


if __name__ == "__main__":
    main()
