"""`python -m analysis.report` builds the tables and figures from small recorded runs."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from tests.box_urdf import write_box_urdf

REPO = Path(__file__).resolve().parents[1]
DATASET = ["dataset.categories=[apple,coffee_mug,cereal_box]", "dataset.instances_per_category=2",
           "dataset.views_per_instance=9", "dataset.image_size=64", "modality=rgb",
           "modality.rgb_encoder=histogram"]


def grasp_eval_run(run: Path, object_root: Path, scenario: str, methods: str, seed: int) -> dict:
    """A real grasp_eval run (pybullet, one round) on the boxes of ``object_root``."""
    from hydra import compose, initialize_config_dir

    from mvlab.run.app import CONF_DIR, run_task
    from mvlab.run.config import register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            "task=grasp_eval", f"task.scenario={scenario}", "task.rounds=1",
            f"task.method={methods}", f"task.object_root={object_root}", "task.progress=false",
            "task.record_frames=false", f"seed={seed}"])
    return run_task(cfg, run)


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
    boxes = root / "boxes"
    for name, size in {"box_a": (0.05, 0.04, 0.07), "box_b": (0.06, 0.05, 0.05),
                       "box_c": (0.045, 0.045, 0.09)}.items():
        (boxes / name).mkdir(parents=True)
        write_box_urdf(boxes / name / f"{name}.urdf", name, size)
    grasp = root / "grasp"
    summaries = {
        "orthographic": mvlab(root / "table" / "ortho", cache, "task=open_ended",
                              "experiments=2", "views=orthographic"),
        "sphere": mvlab(root / "table" / "sphere", cache, "task=open_ended", "experiments=2",
                        "views=sphere"),
        "offline": mvlab(root / "table" / "offline", cache, "task=offline_cv", "task.folds=3"),
        "pile": grasp_eval_run(grasp / "pile", boxes, "pile", "[antipodal,ours_topdown]", 2),
        "pile_seed3": grasp_eval_run(grasp / "pile-seed3", boxes, "pile", "[antipodal]", 3),
        "isolated": grasp_eval_run(grasp / "isolated", boxes, "isolated", "[antipodal]", 2),
    }
    # the same seed again (the same scenes): counts once, as the newer run
    summaries["repeat"] = grasp_eval_run(grasp / "repeat" / "pile", boxes, "pile",
                                         "[antipodal]", 2)
    # an unfinished run: left out with a line
    shutil.copytree(grasp / "isolated", grasp / "failed")
    failed = json.loads((grasp / "failed" / "summary.json").read_text())
    (grasp / "failed" / "summary.json").write_text(json.dumps({**failed, "status": "error"}))
    return root, summaries


def table_rows(text: str, first_column: str) -> list[dict[str, str]]:
    """The rows of the first markdown table in ``text`` whose header starts with
    ``first_column``, as dicts by column name."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_column} "))
    columns = [cell.strip() for cell in lines[start].split("|")[1:-1]]
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append(dict(zip(columns, (c.strip() for c in line.split("|")[1:-1]), strict=True)))
    return rows


def cell(successes: int, attempts: int) -> str:
    from mvlab.episodes.grasp_eval import wilson_interval

    low, high = wilson_interval(successes, attempts)
    return (f"{100 * successes / attempts:.1f} ({successes}/{attempts}) "
            f"[{100 * low:.1f}-{100 * high:.1f}]")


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

    # grasping: pile seeds 2 and 3 pooled, the repeat of seed 2 counted once (the newer run),
    # the failed run left out; Table III cells and the full table from the summaries' counts
    grasping = report.split("Grasp evaluation (Table III)")[1]
    pile = [summaries["repeat"]["methods"]["antipodal"],
            summaries["pile_seed3"]["methods"]["antipodal"]]
    assert summaries["repeat"]["methods"]["antipodal"]["successes"] == \
        summaries["pile"]["methods"]["antipodal"]["successes"]  # same seed, same scenes
    successes, attempts = sum(m["successes"] for m in pile), sum(m["attempts"] for m in pile)
    isolated = summaries["isolated"]["methods"]["antipodal"]
    topdown = summaries["pile"]["methods"]["ours_topdown"]
    three = table_rows(grasping, "method")
    assert len(three) == 2 and three[0]["method"] == "Antipodal (analytic)"
    assert three[0]["pile"] == cell(successes, attempts)
    assert three[0]["isolated"] == cell(isolated["successes"], isolated["attempts"])
    assert three[1]["method"].startswith("Ours (top-down), ")
    assert three[1]["pile"] == cell(topdown["successes"], topdown["attempts"])
    assert three[1]["isolated"] == "-"
    full = table_rows(grasping.split("Every figure")[1], "method")
    assert [(row["method"], row["scenario"], row["seeds"]) for row in full] == [
        ("Antipodal (analytic)", "isolated", "2"), ("Antipodal (analytic)", "pile", "2, 3"),
        ("Ours (top-down)", "pile", "2")]
    assert full[1]["success rate (%)"] == f"{100 * successes / attempts:.1f} " \
                                          f"({successes}/{attempts})"
    assert full[1]["rounds cleared"] == f"{sum(m['rounds_cleared'] for m in pile)}/2"
    assert f"{root / 'grasp' / 'pile'}: its antipodal rounds left out" in grasping
    assert f"{root / 'grasp' / 'failed'}: left out, summary.json status is 'error'" in report
    assert f"{root / 'grasp' / 'failed'}: left out" in result.stdout
    assert "Made by `.venv/bin/python -m analysis.report " in grasping
    assert f"from 4 runs: `{root / 'grasp' / 'isolated'}`" in grasping

    names = ("learning_curves", "alc_aic", "confusion", "grasp_success", "grasp_per_object",
             "grasp_failures")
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
    block = text.split("<!-- report:grasping -->")[1]
    assert "](docs/figures/grasp_success.png)" in block and cell(successes, attempts) in block
    assert "Made by `.venv/bin/python -m analysis.report " in block
    assert "Table I" not in text  # no offline block in this README: nothing added


def test_a_missing_recording_set_is_one_line_and_its_block_stays(runs, tmp_path):
    root, _ = runs
    readme = tmp_path / "README.md"
    readme.write_text("<!-- report:open_ended -->\nmeasured elsewhere\n<!-- /report:open_ended -->"
                      "\n<!-- report:grasping -->\n<!-- /report:grasping -->\n")
    out = tmp_path / "figures"
    result = subprocess.run(
        [sys.executable, "-m", "analysis.report", str(tmp_path / "nowhere"), str(root / "grasp"),
         "-o", str(out), "--readme", str(readme)], cwd=REPO, capture_output=True, text=True,
        timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    lines = result.stdout.splitlines()
    assert f"{tmp_path / 'nowhere'}: no such directory" in lines
    assert ("no open_ended runs in these recordings: Table II, learning curves, ALC/AIC and "
            "confusion figures not made") in lines
    assert f"{readme}: block report:open_ended kept as it was (no runs for it)" in lines
    assert "measured elsewhere" in readme.read_text()
    assert "| Antipodal (analytic) " in readme.read_text().split("report:grasping")[1]
    assert not (out / "learning_curves.png").exists() and (out / "grasp_success.png").exists()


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


def test_a_block_whose_tables_would_lose_rows_is_kept_unless_allowed(runs, tmp_path):
    root, _ = runs
    rows = "".join(f"| method {i} | 50.0 |\n" for i in range(40))  # more rows than these runs
    readme = tmp_path / "README.md"
    readme.write_text(f"<!-- report:grasping -->\n| method | isolated |\n|:--|:--|\n{rows}"
                      "<!-- /report:grasping -->\n")
    before = readme.read_text()
    command = [sys.executable, "-m", "analysis.report", str(root / "grasp"), "-o",
               str(tmp_path / "figures"), "--readme", str(readme)]
    result = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert any(line.startswith(f"{readme}: block report:grasping kept as it was: these runs "
                               "give ") and "where it has 41" in line
               for line in result.stdout.splitlines())
    assert readme.read_text() == before
    result = subprocess.run([*command, "--allow-fewer-rows"], cwd=REPO, capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0 and "method 39" not in readme.read_text()
    assert "| Antipodal (analytic) " in readme.read_text()
