"""One report of recorded runs: the paper's tables and figures as markdown and PNG files.

    .venv/bin/python -m analysis.report RUN_OR_SWEEP_DIR [...] -o DIR [--readme README.md]

Writes ``DIR/report.md`` and its figures ``DIR/*.png`` (each under 200 KB): the open-ended
table (Table II layout), the offline table (Table I layout: one column per modality and view
setup, its best run, then every run), the grasp tables (Table III layout: a row per method, a
column per scenario with the success rate and its Wilson 95% interval, then every figure of
``analysis.grasp_table``), and the figures: learning curves of the first experiment per setup
(Fig. 9), ALC and AIC per approach over the experiments' seeds, the confusion matrix of the best
open-ended run, grasp success with its interval per method and scenario, grasp success per
object and the failure reasons. Each section names the command and the runs it was made from.
A root that does not exist, a run that did not finish (summary status not ``ok``) or cannot be
read, and a section without runs are each one line of output (and of report.md), not an error.
``--readme`` rewrites each ``<!-- report:NAME -->`` ... ``<!-- /report:NAME -->`` block of that
file with the same section (figure links made relative to it); blocks whose section has no
runs stay as they are, and so do blocks whose new tables would have fewer rows than they have
(a partial sweep under a root would otherwise drop the other rows silently) unless
``--allow-fewer-rows``; each kept block is one line of output.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import sys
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
from mvlab.episodes.grasp_eval import summarize, wilson_interval  # noqa: E402
from mvlab.record import RecordingError  # noqa: E402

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
    runs: tuple[Path, ...] = ()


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
    """Per curve label of the figure (modality + setup, ``learning_curves.label``) the run of
    lowest mean AIC, so two runs never draw under one name."""
    learned = experiments[experiments["agent"] == "category_model"]
    if learned.empty:
        return []
    labels = {run: learning_curves.label(Path(run)) for run in learned["run"].unique()}
    learned = learned.assign(label=learned["run"].map(labels))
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
                   ("learning_curves.png", "alc_aic.png", "confusion.png"),
                   tuple(sorted(set(map(Path, experiments["run"])))))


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
                   "k-fold train-then-test cross-validation (`task=offline_cv`).", text,
                   runs=tuple(task_runs(runs, "offline_cv")))


# ---- grasping (Table III) -------------------------------------------------------------------

def grasp_success_figure(rows: list[grasp_table.Pooled], path: Path) -> Path:
    """Success rate with its Wilson 95% interval, a panel per scenario, a line per method."""
    scenarios = sorted({r.scenario for r in rows},
                       key=lambda s: grasp_table.SCENARIO_ORDER.get(s, 9))
    labels = list(dict.fromkeys(f"{r.label} [{r.object_set}]" for r in rows))
    fig, axes = plt.subplots(1, len(scenarios), sharey=True, squeeze=False,
                             figsize=(2.6 * len(scenarios) + 3.2, 0.32 * len(labels) + 1.4))
    for ax, scenario in zip(axes[0], scenarios, strict=True):
        for row in (r for r in rows if r.scenario == scenario and r.attempts):
            successes = sum(a["outcome"] == "success" for a in row.attempts)
            rate = successes / len(row.attempts)
            low, high = wilson_interval(successes, len(row.attempts))
            y = labels.index(f"{row.label} [{row.object_set}]")
            ax.errorbar(100 * rate, y, xerr=[[100 * (rate - low)], [100 * (high - rate)]],
                        fmt="o", color="C0", capsize=3)
        ax.set(title=scenario, xlim=(0, 100), xlabel="success rate (%)")
        ax.grid(alpha=0.3, axis="x")
    axes[0][0].set_yticks(range(len(labels)), labels, fontsize=7)
    axes[0][0].set_ylim(len(labels) - 0.5, -0.5)
    fig.suptitle("grasp success, Wilson 95% interval", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def grasp_per_object_figure(rows: list[grasp_table.Pooled], path: Path) -> Path:
    """Success rate per object (per category where a set has over 40 objects): a heatmap of
    method and scenario against object, each cell labelled successes / attempts."""
    key = "instance" if len({a["instance"] for r in rows for a in r.attempts}) <= 40 else "category"
    counts = {}
    for row in rows:
        name = f"{row.label} ({row.scenario})"
        for a in row.attempts:
            cell = counts.setdefault(name, {}).setdefault(str(a[key]), [0, 0])
            cell[0] += a["outcome"] == "success"
            cell[1] += 1
    names = list(counts)
    objects = sorted({o for c in counts.values() for o in c})
    rate = pd.DataFrame([[counts[n][o][0] / counts[n][o][1] if o in counts[n] else float("nan")
                          for o in objects] for n in names], index=names, columns=objects)
    fig, ax = plt.subplots(figsize=(0.62 * len(objects) + 4.5, 0.3 * len(names) + 2.2))
    image = ax.imshow(rate.to_numpy(), cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
    for i, name in enumerate(names):
        for j, obj in enumerate(objects):
            if obj in counts[name]:
                s, n = counts[name][obj]
                ax.text(j, i, f"{s}/{n}", ha="center", va="center", fontsize=5.5,
                        color="white" if s / n < 0.25 or s / n > 0.85 else "black")
    ax.set_xticks(range(len(objects)), objects, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(names)), names, fontsize=7)
    ax.set(xlabel=key)
    fig.colorbar(image, ax=ax, fraction=0.03, label="success rate")
    fig.tight_layout()
    return save_figure(fig, path)


def grasp_failures_figure(rows: list[grasp_table.Pooled], path: Path) -> Path:
    """Failed attempts per reason, stacked, a bar per method and scenario."""
    reasons = {f"{r.label} ({r.scenario})": summarize(r.attempts, r.rounds)["failure_reasons"]
               for r in rows}
    failures = pd.DataFrame(reasons).fillna(0).T.reindex(list(reasons)).fillna(0)
    fig, ax = plt.subplots(figsize=(8, 0.3 * len(failures) + 1.8))
    if failures.empty or failures.to_numpy().sum() == 0:
        ax.text(0.5, 0.5, "no failed attempts", ha="center", va="center")
        ax.set_axis_off()
    else:
        failures.plot.barh(ax=ax, stacked=True, width=0.75)
        ax.set(xlabel="failed attempts")
        ax.tick_params(axis="y", labelsize=7)
        ax.invert_yaxis()
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    return save_figure(fig, path)


def grasp_section(runs: list[Path], out: Path) -> Section | None:
    evaluations = [grasp_table.load_run(run) for run in task_runs(runs, "grasp_eval")]
    rows, repeats = grasp_table.pool(evaluations)
    if not rows:
        return None
    grasp_success_figure(rows, out / "grasp_success.png")
    grasp_per_object_figure(rows, out / "grasp_per_object.png")
    grasp_failures_figure(rows, out / "grasp_failures.png")
    intro = ("Grasp evaluation in simulation (`task=grasp_eval`); every method on the same "
             "seeded scenes; figures recomputed from each run's `/grasp/attempt` and `/episode`.")
    left_out = "".join(f"\n- {note}" for note in repeats)
    text = (f"Success rate in % (successes/attempts) [Wilson 95% interval] per method "
            f"(network digest, grasp views) and scenario:\n\n"
            f"{grasp_table.table_three(rows).to_markdown(index=False)}\n\n"
            f"Every figure, runs of a row pooled over their seeds:\n\n"
            f"{grasp_table.table(rows).to_markdown(index=False)}"
            + (f"\n\nLeft out as repeats:{left_out}" if repeats else ""))
    used = sorted({run for row in rows for run in row.runs})
    return Section("grasping", "Grasp evaluation (Table III)", intro, text,
                   ("grasp_success.png", "grasp_per_object.png", "grasp_failures.png"),
                   tuple(used))


# ---- output ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Builder:
    """A section's builder, the task whose runs it reads and what it makes (for the line that
    says it was not made)."""

    name: str
    task: str
    build: Callable[[list[Path], Path], Section | None]
    makes: str


BUILDERS = (
    Builder("open_ended", "open_ended", open_ended_section,
            "Table II, learning curves, ALC/AIC and confusion figures"),
    Builder("offline", "offline_cv", offline_section, "Table I"),
    Builder("grasping", "grasp_eval", grasp_section,
            "Table III, grasp success, per-object and failure figures"))


def shown(path: Path) -> str:
    """A path as a person reads it: relative to the working directory where it lies under it."""
    path = Path(path)
    try:
        return path.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return path.as_posix()


def usable_runs(roots: list[Path]) -> tuple[list[Path], list[str]]:
    """Finished runs under ``roots`` and one line per root or run left out (and why)."""
    notes = [f"{shown(root)}: no such directory" for root in roots if not root.exists()]
    runs = []
    for run in run_dirs(root for root in roots if root.exists()):
        try:
            status = json.loads((run / "summary.json").read_text()).get("status")
            run_config(run)
        except (json.JSONDecodeError, RecordingError) as error:
            notes.append(f"{shown(run)}: left out, unreadable ({error})")
            continue
        if status != "ok":
            notes.append(f"{shown(run)}: left out, summary.json status is {status!r}")
            continue
        runs.append(run)
    return runs, notes


def section_markdown(section: Section, figure_dir: str, command: str) -> str:
    """A section's text with its figures linked from ``figure_dir`` (relative path) and the
    command and runs it was made from."""
    prefix = "" if figure_dir in ("", ".") else f"{figure_dir}/"
    links = "\n".join(f"![{name[:-4].replace('_', ' ')}]({prefix}{name})"
                      for name in section.figures)
    made = (f"Made by `{command}` from {len(section.runs)} runs: "
            + ", ".join(f"`{shown(run)}`" for run in section.runs) + ".")
    return f"{section.text}\n\n{made}" + (f"\n\n{links}" if links else "")


def build_report(roots: list[Path], out: Path, command: str) -> tuple[list[Section], list[str]]:
    """Write ``out/report.md`` and its figures from the runs under ``roots``; returns the
    sections made and one line per thing left out."""
    runs, notes = usable_runs(roots)
    if not runs:
        raise SystemExit("\n".join([*notes, f"no finished runs (session.mcap + summary.json, "
                                              f"status ok) under {[shown(r) for r in roots]}"]))
    out.mkdir(parents=True, exist_ok=True)
    sections = []
    for builder in BUILDERS:
        section = builder.build(runs, out)
        if section is None:
            notes.append(f"no {builder.task} runs in these recordings: {builder.makes} not made")
        else:
            sections.append(section)
    if not sections:
        raise SystemExit("\n".join(notes))
    body = "\n\n".join(f"## {s.title}\n\n{s.intro}\n\n{section_markdown(s, '.', command)}"
                        for s in sections)
    missing = "".join(f"- {note}\n" for note in notes)
    (out / "report.md").write_text(
        f"# Results\n\nFrom {len(runs)} runs, by `{command}`.\n\n"
        + (f"Not in these recordings:\n\n{missing}\n" if notes else "") + f"{body}\n")
    return sections, notes


def table_rows(markdown: str) -> int:
    """Rows of the markdown tables in ``markdown`` (header rows included, separators not)."""
    return sum(1 for line in markdown.splitlines()
               if line.startswith("|") and not re.fullmatch(r"\|[\s:|-]+\|?", line.strip()))


def update_readme(readme: Path, sections: list[Section], figure_dir: Path, command: str,
                  allow_fewer_rows: bool = False) -> tuple[list[str], list[str], list[str]]:
    """Replace each ``report:NAME`` block of ``readme`` that has a section and, unless
    ``allow_fewer_rows``, loses no table rows; returns the names replaced, the names of the
    blocks kept as they were for want of runs, and one line per block kept for fewer rows."""
    text = readme.read_text()
    relative = Path(os.path.relpath(figure_dir, readme.parent)).as_posix()
    replaced, held, shrunk = [], [], []
    for section in sections:
        pattern = re.compile(rf"(<!-- report:{section.name} -->\n)(.*?)(<!-- /report:"
                             rf"{section.name} -->)", re.DOTALL)
        found = pattern.search(text)
        if found is None:
            continue
        block = section_markdown(section, relative, command)
        old, new = table_rows(found.group(2)), table_rows(block)
        if new < old and not allow_fewer_rows:
            shrunk.append(f"{shown(readme)}: block report:{section.name} kept as it was: these "
                          f"runs give {new} table rows where it has {old} (a partial sweep?); "
                          "--allow-fewer-rows replaces it")
            held.append(section.name)
            continue
        text = text[:found.start()] + f"{found.group(1)}{block}\n{found.group(3)}" + text[
            found.end():]
        replaced.append(section.name)
    readme.write_text(text)
    kept = [name for name in re.findall(r"<!-- report:(\w+) -->", text)
            if name not in replaced + held]
    return replaced, kept, shrunk


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", nargs="+", type=Path, help="run or sweep directories")
    parser.add_argument("-o", "--output", type=Path, required=True, help="report directory")
    parser.add_argument("--readme", type=Path, help="rewrite this file's report:NAME blocks")
    parser.add_argument("--allow-fewer-rows", action="store_true",
                        help="replace a README block even where its tables lose rows")
    args = parser.parse_args(argv)
    command = shlex.join([".venv/bin/python", "-m", "analysis.report",
                          *(sys.argv[1:] if argv is None else argv)])
    sections, notes = build_report(args.roots, args.output, command)
    for note in notes:
        print(note)
    print(f"wrote {shown(args.output / 'report.md')}: {', '.join(s.title for s in sections)}")
    if args.readme:
        replaced, kept, shrunk = update_readme(args.readme, sections, args.output, command,
                                               args.allow_fewer_rows)
        for line in shrunk:
            print(line)
        for name in kept:
            print(f"{shown(args.readme)}: block report:{name} kept as it was (no runs for it)")
        print(f"updated {shown(args.readme)}: {', '.join(replaced) or 'no report blocks'}")


if __name__ == "__main__":
    main()
