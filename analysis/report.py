"""One report of recorded runs: the paper's tables and figures as markdown and PNG files.

    .venv/bin/python -m analysis.report RUN_OR_SWEEP_DIR [...] -o DIR [--readme README.md]

Writes ``DIR/report.md`` and its figures ``DIR/*.png`` (each under 200 KB): the open-ended
table (Table II layout), the offline table (Table I layout: one column per modality and view
setup, its best run, then every run), the grasp table (Table III layout with pile and clutter rows,
``analysis.grasp_table``), and the figures: learning curves of the first experiment per setup
(Fig. 9), ALC and AIC per approach over the experiments' seeds, the confusion matrix of the best
open-ended run, grasp success per object and the failure reasons. Sections without runs are
left out. ``--readme`` rewrites each ``<!-- report:NAME -->`` ... ``<!-- /report:NAME -->``
block of that file with the same section (figure links made relative to it); blocks whose
section has no runs stay as they are.
"""

from __future__ import annotations

import argparse
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from analysis import (  # noqa: E402
    confusion,
    grasp_table,
    learning_curves,
    offline_table,
    open_ended_table,
)
from analysis.recordings import approach_name, open_ended_runs, run_config, run_dirs  # noqa: E402
from mvlab.episodes.grasp_eval import summarize  # noqa: E402

MAX_FIGURE_BYTES = 200_000


@dataclass(frozen=True)
class Section:
    """One block of the report: a heading, an introduction (report.md only), markdown text and
    the figures it embeds (text and figures also go to a README's block)."""

    name: str
    title: str
    intro: str
    text: str
    figures: tuple[str, ...] = ()


def save_figure(fig: plt.Figure, path: Path, dpi: int = 100) -> Path:
    """Save as PNG, lowering the resolution until the file is under MAX_FIGURE_BYTES."""
    while True:
        fig.savefig(path, dpi=dpi)
        if path.stat().st_size < MAX_FIGURE_BYTES or dpi <= 40:
            break
        dpi = int(dpi * 0.8)
    plt.close(fig)
    return path


def task_runs(runs: list[Path], task: str) -> list[Path]:
    return [r for r in runs if run_config(r)["task"]["name"] == task]


# ---- open-ended (Table II) ------------------------------------------------------------------

def best_runs_per_setup(experiments: pd.DataFrame) -> list[Path]:
    """Per learned-representation label (modality + setup) the run of lowest mean AIC."""
    learned = experiments[experiments["agent"] == "category_model"]
    if learned.empty:
        return []
    learned = learned.assign(label=learned["modality"] + " " + learned["setup"])
    mean_aic = learned.groupby(["label", "run"])["aic"].mean().reset_index()
    best = mean_aic.loc[mean_aic.groupby("label")["aic"].idxmin()]
    return [Path(run) for run in best.sort_values("label")["run"]]


def alc_aic_figure(experiments: pd.DataFrame, path: Path) -> Path:
    """ALC and AIC of every experiment per approach: the spread over seeds as box plots."""
    names = experiments.apply(approach_name, axis=1)
    order = list(dict.fromkeys(open_ended_table.table(experiments)["approach"]))
    data = {key: [experiments.loc[names == name, key].to_numpy() for name in order]
            for key in ("alc", "aic")}
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.32 * len(order) + 1.6), sharey=True)
    for ax, key, title in zip(axes, ("alc", "aic"), ("ALC (higher is better)",
                                                     "AIC (lower is better)"), strict=True):
        ax.boxplot(data[key], orientation="horizontal", widths=0.6)
        ax.set(xlabel=title)
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(range(1, len(order) + 1), order, fontsize=7)
    axes[0].invert_yaxis()
    fig.suptitle("open-ended experiments: spread over seeds")
    fig.tight_layout()
    return save_figure(fig, path)


def open_ended_section(runs: list[Path], out: Path) -> Section | None:
    experiments = open_ended_runs(runs)
    if experiments.empty:
        return None
    table = open_ended_table.table(experiments)
    curves_runs = best_runs_per_setup(experiments) or sorted(set(map(Path, experiments["run"])))
    learning_curves.plot(curves_runs, 0, out / "learning_curves.png")
    plt.close("all")
    shrink_png(out / "learning_curves.png")
    alc_aic_figure(experiments, out / "alc_aic.png")
    best = experiments.groupby("run")["aic"].mean().idxmin()
    best_name = approach_of(experiments, best)
    counts = confusion.confusion(Path(best))
    confusion.plot(counts, out / "confusion.png", f"open-ended asks, {best_name}")
    shrink_png(out / "confusion.png")
    errors = confusion.top_errors(counts, 10)
    errors_text = errors.to_markdown(index=False) if not errors.empty else "(no wrong answers)"
    intro = "Mean (std) over experiments; metrics recomputed from each run's `/interaction`."
    text = (f"{table.to_markdown(index=False)}\n\n"
            f"Learning curves of the first experiment (one run per setup, lowest mean AIC), the "
            f"spread of ALC and AIC over seeds, and the confusion matrix of the run with the "
            f"lowest mean AIC ({best_name}); its most frequent errors:\n\n"
            f"{errors_text}")
    return Section("open_ended", "Open-ended evaluation (Table II)", intro, text,
                   ("learning_curves.png", "alc_aic.png", "confusion.png"))


def approach_of(experiments: pd.DataFrame, run: str) -> str:
    return approach_name(experiments[experiments["run"] == run].iloc[0])


def shrink_png(path: Path) -> None:
    """Bring a PNG another script wrote under MAX_FIGURE_BYTES: a 256-colour palette first
    (same pixels for a plot's few colours), then scaled down while still too big."""
    from PIL import Image

    if path.stat().st_size >= MAX_FIGURE_BYTES:
        with Image.open(path) as image:
            palette = image.convert("RGB").quantize(colors=256)
        palette.save(path, optimize=True)
    while path.stat().st_size >= MAX_FIGURE_BYTES:
        with Image.open(path) as image:
            smaller = image.resize((int(image.width * 0.8), int(image.height * 0.8)),
                                   Image.Resampling.LANCZOS)
        smaller.save(path, optimize=True)


# ---- offline (Table I) ----------------------------------------------------------------------

def table_one(rows: pd.DataFrame) -> pd.DataFrame:
    """Table I layout: a column per modality and view setup (its best run by instance accuracy),
    rows #views, pooling, instance accuracy, average class accuracy and seconds per object."""
    best = rows.loc[rows.groupby(["modality", "setup"])["instance accuracy"].idxmax()]
    best = best.assign(order=best["setup"].map(open_ended_table.SETUP_ORDER))
    best = best.sort_values(["modality", "order"])
    columns = {f"{r['modality']} {r['setup']}": [r["views"], r["pooling"], r["instance accuracy"],
                                                 r["class accuracy"], r["seconds / object"]]
               for _, r in best.iterrows()}
    index = ["#views", "pooling", "instance accuracy", "avg. class accuracy",
             "avg. computation time (s)"]
    return pd.DataFrame(columns, index=index).rename_axis("camera setup").reset_index()


def offline_section(runs: list[Path], out: Path) -> Section | None:
    rows = offline_table.offline_runs(runs) if task_runs(runs, "offline_cv") else pd.DataFrame()
    if rows.empty:
        return None
    text = (f"The best run of each modality and setup:\n\n"
            f"{table_one(rows).to_markdown(index=False)}\n\nEvery run:\n\n"
            f"{rows.to_markdown(index=False)}")
    return Section("offline", "Offline evaluation (Table I)",
                   "k-fold train-then-test cross-validation (`task=offline_cv`).", text)


# ---- grasping (Table III) -------------------------------------------------------------------

def grasp_figures(runs: list[Path], out: Path) -> tuple[str, str]:
    """Success rate per object (one bar per method and scenario) and the failure reasons, from
    each grasp_eval run's /grasp/attempt and /episode records."""
    per_object, reasons = {}, {}
    for run in runs:
        scenario = run_config(run)["task"]["scenario"]
        attempts, rounds = grasp_table._records(run)
        for method, ends in rounds.items():
            figures = summarize(attempts.get(method, []), ends)
            name = f"{grasp_table.METHOD_LABELS.get(method, method)} ({scenario})"
            per_object[name] = {o: v["success_rate"] for o, v in figures["per_object"].items()}
            reasons[name] = figures["failure_reasons"]
    objects = pd.DataFrame(per_object).sort_index()
    fig, ax = plt.subplots(figsize=(min(16.0, max(6.0, 0.25 * objects.size + 2)), 4))
    objects.plot.bar(ax=ax, width=0.8)
    ax.set(ylabel="grasp success rate", ylim=(0, 1.05), xlabel="object")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    save_figure(fig, out / "grasp_per_object.png")
    failures = pd.DataFrame(reasons).fillna(0).T
    fig, ax = plt.subplots(figsize=(7, 0.4 * len(failures) + 1.8))
    if failures.empty or failures.to_numpy().sum() == 0:
        ax.text(0.5, 0.5, "no failed attempts", ha="center", va="center")
        ax.set_axis_off()
    else:
        failures.plot.barh(ax=ax, stacked=True)
        ax.set(xlabel="failed attempts")
        ax.invert_yaxis()
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "grasp_failures.png")
    return "grasp_per_object.png", "grasp_failures.png"


def grasp_section(runs: list[Path], out: Path) -> Section | None:
    evaluations = task_runs(runs, "grasp_eval")
    table = grasp_table.grasp_runs(evaluations) if evaluations else pd.DataFrame()
    if table.empty:
        return None
    figures = grasp_figures(evaluations, out)
    intro = ("Grasp evaluation in simulation (`task=grasp_eval`); every method on the same "
             "seeded scenes; figures recomputed from each run's `/grasp/attempt` and `/episode`.")
    return Section("grasping", "Grasp evaluation (Table III)", intro,
                   table.to_markdown(index=False), figures)


# ---- output ---------------------------------------------------------------------------------

BUILDERS: tuple[Callable[[list[Path], Path], Section | None], ...] = (
    open_ended_section, offline_section, grasp_section)


def section_markdown(section: Section, figure_dir: str) -> str:
    """A section's text with its figures linked from ``figure_dir`` (relative path)."""
    prefix = "" if figure_dir in ("", ".") else f"{figure_dir}/"
    links = "\n".join(f"![{name[:-4].replace('_', ' ')}]({prefix}{name})"
                      for name in section.figures)
    return section.text + (f"\n\n{links}" if links else "")


def build_report(roots: list[Path], out: Path) -> list[Section]:
    """Write ``out/report.md`` and its figures from the runs under ``roots``."""
    runs = run_dirs(roots)
    if not runs:
        raise SystemExit(f"no finished runs (session.mcap + summary.json) under "
                         f"{[str(r) for r in roots]}")
    out.mkdir(parents=True, exist_ok=True)
    sections = [s for s in (build(runs, out) for build in BUILDERS) if s is not None]
    if not sections:
        raise SystemExit(f"no open_ended, offline_cv or grasp_eval runs under "
                         f"{[str(r) for r in roots]}")
    body = "\n\n".join(f"## {s.title}\n\n{s.intro}\n\n{section_markdown(s, '.')}"
                       for s in sections)
    (out / "report.md").write_text(f"# Results\n\nFrom {len(runs)} runs.\n\n{body}\n")
    return sections


def update_readme(readme: Path, sections: list[Section], figure_dir: Path) -> list[str]:
    """Replace each ``report:NAME`` block of ``readme`` that has a section; returns the names."""
    text = readme.read_text()
    relative = Path(os.path.relpath(figure_dir, readme.parent)).as_posix()
    replaced = []
    for section in sections:
        pattern = re.compile(rf"(<!-- report:{section.name} -->\n).*?(<!-- /report:"
                             rf"{section.name} -->)", re.DOTALL)
        if pattern.search(text):
            block = section_markdown(section, relative)
            text = pattern.sub(lambda m, b=block: f"{m.group(1)}{b}\n{m.group(2)}", text)
            replaced.append(section.name)
    readme.write_text(text)
    return replaced


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", nargs="+", type=Path, help="run or sweep directories")
    parser.add_argument("-o", "--output", type=Path, required=True, help="report directory")
    parser.add_argument("--readme", type=Path, help="rewrite this file's report:NAME blocks")
    args = parser.parse_args(argv)
    sections = build_report(args.roots, args.output)
    print(f"wrote {args.output / 'report.md'}: {', '.join(s.title for s in sections)}")
    if args.readme:
        replaced = update_readme(args.readme, sections, args.output)
        print(f"updated {args.readme}: {', '.join(replaced) or 'no report blocks'}")


if __name__ == "__main__":
    main()
