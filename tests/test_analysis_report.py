"""`python -m analysis.report` builds the tables and figures from small recorded runs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from mvlab.record import Recorder

REPO = Path(__file__).resolve().parents[1]
DATASET = ["dataset.categories=[apple,coffee_mug,cereal_box]", "dataset.instances_per_category=2",
           "dataset.views_per_instance=9", "dataset.image_size=64", "modality=rgb",
           "modality.rgb_encoder=histogram"]


def attempt(method: str, round_: int, index: int, instance: str, outcome: str) -> dict:
    return {"episode": round_, "attempt": index, "object_id": f"{round_}:{instance}",
            "category": instance.split("_")[0], "method": method,
            "view": {"setup": "orthographic", "index": 0},
            "pose": {"position": [0.5, 0.0, 0.75], "orientation": [0.0, 0.0, 0.0, 1.0]},
            "width_m": 0.06, "quality": 0.7, "outcome": outcome,
            "reason": None if outcome == "success" else ("slipped" if index % 2 else "collision"),
            "instance": instance, "lifted": outcome == "success", "decision_ms": 10.0 + index,
            "scenario": "pile", "round": round_}


def grasp_eval_run(run: Path, scenario: str) -> dict:
    """A grasp_eval recording of two methods x two rounds and the summary its figures give."""
    from mvlab.episodes.grasp_eval import summarize

    plans = {"ours": [["success", "failure", "success"], ["success", "success"]],
             "antipodal": [["failure", "success", "failure", "failure"], ["success"]]}
    config = (f"task:\n  name: grasp_eval\n  scenario: {scenario}\n  object_set: ycb\n"
              "  grasp_views: orthographic\nviews:\n  setup: orthographic\n")
    summary = {"scenario": scenario, "object_set": "ycb", "rounds": 2, "methods": {},
               "network": {"digest": "abc123"}, "status": "ok"}
    with Recorder(run / "session.mcap", task="grasp_eval", seed=0, config_yaml=config) as rec:
        t = 0
        for method, rounds in plans.items():
            attempts, ends = [], []
            for r, outcomes in enumerate(rounds):
                for i, outcome in enumerate(outcomes):
                    attempts.append(attempt(method, r, i, ("mug_0", "can_1")[i % 2], outcome))
                    rec.log_event("GraspAttempt", attempts[-1], t := t + 1)
                removed = outcomes.count("success")
                ends.append({"episode": r, "event": "end", "method": method, "placed": 3,
                             "removed": removed, "cleared": removed == 3})
                rec.log_event("Episode", ends[-1], t := t + 1)
            summary["methods"][method] = summarize(attempts, ends)
    (run / "summary.json").write_text(json.dumps(summary))
    return summary


def mvlab(run: Path, cache: Path, *overrides: str) -> dict:
    result = subprocess.run(
        [sys.executable, "-m", "mvlab.run.app", *DATASET, *overrides, f"cache_dir={cache}",
         f"hydra.run.dir={run}"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads((run / "summary.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> tuple[Path, dict]:
    root = tmp_path_factory.mktemp("runs")
    cache = root / "cache"
    summaries = {
        "orthographic": mvlab(root / "table" / "ortho", cache, "task=open_ended",
                              "experiments=2", "views=orthographic"),
        "sphere": mvlab(root / "table" / "sphere", cache, "task=open_ended", "experiments=2",
                        "views=sphere"),
        "offline": mvlab(root / "table" / "offline", cache, "task=offline_cv", "task.folds=3"),
        "pile": grasp_eval_run(root / "grasp" / "pile", "pile"),
        "clutter": grasp_eval_run(root / "grasp" / "clutter", "clutter"),
    }
    return root, summaries


def test_report_tables_match_the_summaries_and_figures_are_small_pngs(runs, tmp_path):
    root, summaries = runs
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- report:open_ended -->\nold table\n<!-- /report:open_ended -->\n"
                      "prose kept\n<!-- report:grasping -->\n<!-- /report:grasping -->\nend\n")
    out = tmp_path / "docs" / "figures"
    result = subprocess.run(
        [sys.executable, "-m", "analysis.report", str(root / "table"), str(root / "grasp"),
         "-o", str(out), "--readme", str(readme)], cwd=REPO, capture_output=True, text=True,
        timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    report = (out / "report.md").read_text()
    for title in ("Table II", "Table I", "Table III"):
        assert f"({title})" in report

    # open-ended: mean #QCI and AIC of each run as its summary gives them
    for setup in ("orthographic", "sphere"):
        experiments = summaries[setup]["experiments"]
        row = next(line for line in report.splitlines() if f"{setup} (" in line
                   and "views)" in line)
        qci = sum(e["qci"] for e in experiments) / len(experiments)
        aic = sum(e["aic"] for e in experiments) / len(experiments)
        assert f"{qci:.1f} (" in row and f"{aic:.2f} (" in row
    # offline: the instance accuracy of the only run, in the Table I layout and the full table
    accuracy = f"{summaries['offline']['instance_accuracy']:.4f}".rstrip("0")
    table_one = report.split("Offline evaluation (Table I)")[1].split("Every run")[0]
    assert "| instance accuracy" in table_one and accuracy in table_one
    # grasping: pile before clutter, success rate as % (successes/attempts), per method
    lines = report.split("Grasp evaluation (Table III)")[1].splitlines()
    header = next(line for line in lines if line.startswith("| method"))
    columns = [cell.strip() for cell in header.split("|")[1:-1]]
    rows = [dict(zip(columns, (cell.strip() for cell in line.split("|")[1:-1]), strict=True))
            for line in lines if line.startswith(("| Ours", "| Antipodal"))]
    assert [(row["method"], row["scenario"]) for row in rows] == [
        ("Antipodal (analytic)", "pile"), ("Ours", "pile"), ("Antipodal (analytic)", "clutter"),
        ("Ours", "clutter")]
    for row, method in zip(rows[:2], ("antipodal", "ours"), strict=True):
        figures = summaries["pile"]["methods"][method]
        low, high = figures["success_ci95"]
        assert row["success rate (%)"] == (f"{100 * figures['success_rate']:.1f} "
                                           f"({figures['successes']}/{figures['attempts']})")
        assert row["95% CI"] == f"{100 * low:.1f}-{100 * high:.1f}"
        assert row["rounds cleared"] == f"{figures['rounds_cleared']}/2"
    names = ("learning_curves", "alc_aic", "confusion", "grasp_per_object", "grasp_failures")
    for name in names:
        path = out / f"{name}.png"
        assert path.stat().st_size < 200_000, f"{path} is {path.stat().st_size} bytes"
        with Image.open(path) as image:
            image.verify()
            assert image.format == "PNG" and image.width >= 400 and image.height >= 200
        assert f"({name}.png)" in report

    text = readme.read_text()
    assert text.startswith("intro\n<!-- report:open_ended -->\n") and "old table" not in text
    assert "prose kept\n" in text and text.endswith("<!-- /report:grasping -->\nend\n")
    assert "](docs/figures/learning_curves.png)" in text
    assert "](docs/figures/grasp_failures.png)" in text and "| clutter" in text
    assert "Table I" not in text  # no offline block in this README: nothing added


def test_report_names_roots_without_runs(tmp_path):
    result = subprocess.run([sys.executable, "-m", "analysis.report", str(tmp_path), "-o",
                             str(tmp_path / "out")], cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 1 and "no finished runs" in result.stderr


def test_a_figure_over_the_limit_is_brought_under_it(tmp_path):
    import numpy as np

    from analysis.report import MAX_FIGURE_BYTES, shrink_png

    rng = np.random.default_rng(0)
    path = tmp_path / "big.png"
    Image.fromarray(rng.integers(0, 256, (600, 800, 3), dtype=np.uint8)).save(path)
    assert path.stat().st_size > MAX_FIGURE_BYTES
    shrink_png(path)
    assert path.stat().st_size < MAX_FIGURE_BYTES
    with Image.open(path) as image:
        assert image.format == "PNG" and image.width >= 200
