"""Recognition tasks end to end through the Hydra app on a tiny synthetic dataset."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from mvlab.learn import metrics_from_events
from mvlab.record import Recording

DATASET = ["dataset.categories=[apple,coffee_mug,cereal_box]", "dataset.instances_per_category=2",
           "dataset.views_per_instance=9", "dataset.image_size=64"]
FAST_RGB = ["modality=rgb", "modality.rgb_encoder=histogram", "views=orthographic"]


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("cache")


def mvlab(run_dir: Path, cache: Path, *overrides: str) -> dict:
    result = subprocess.run(
        [sys.executable, "-m", "mvlab.run.app", *DATASET, *overrides, f"cache_dir={cache}",
         f"hydra.run.dir={run_dir}"],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads((run_dir / "summary.json").read_text())


def interaction_payloads(path: Path) -> list[bytes]:
    with open(path, "rb") as f:
        return [m.data for _, _, m in make_reader(f).iter_messages(topics=["/interaction"])]


def test_open_ended_records_reproduce_summary_and_are_deterministic(tmp_path, cache):
    args = ("task=open_ended", "experiments=2", "seed=5", *FAST_RGB)
    summary = mvlab(tmp_path / "a", cache, *args)
    assert [e["seed"] for e in summary["experiments"]] == [5, 6]
    assert summary["categories"] == 3 and summary["views"] == 54
    with Recording(tmp_path / "a" / "session.mcap") as rec:
        events = [m.value for m in rec.messages("/interaction")]
    assert {e["action"] for e in events} >= {"teach", "ask"}
    replayed = metrics_from_events(events, num_categories=3)
    for i, row in enumerate(summary["experiments"]):
        for key in ("qci", "alc", "aic", "gca", "apa", "stop_reason"):
            assert replayed[i][key] == pytest.approx(row[key]), key
    from analysis.open_ended_table import table
    from analysis.recordings import open_ended_runs

    row = table(open_ended_runs([tmp_path / "a"])).iloc[0]
    assert row["experiments"] == 2
    from analysis.confusion import confusion, plot, top_errors

    counts = confusion(tmp_path / "a")
    asks = [e for e in events if e["action"] == "ask"]
    assert counts.to_numpy().sum() == len(asks)
    assert counts.to_numpy().trace() == sum(e["correct"] for e in asks)
    wrong = top_errors(counts, 5)
    assert (wrong["category"] != wrong["predicted"]).all()
    plot(counts, tmp_path / "confusion.png", "test")
    assert (tmp_path / "confusion.png").stat().st_size > 1000
    assert row["#QCI"].startswith(f"{sum(e['qci'] for e in summary['experiments']) / 2:.1f}")
    again = mvlab(tmp_path / "b", cache, *args)
    assert again["experiments"] == summary["experiments"]
    assert interaction_payloads(tmp_path / "a" / "session.mcap") == interaction_payloads(
        tmp_path / "b" / "session.mcap")


def test_a_recording_of_the_same_clouds_replays_to_the_dataset_run(tmp_path, cache):
    from mvlab.data.sources import RecordedViews
    from mvlab.record import Recorder

    direct = mvlab(tmp_path / "direct", cache, "task=open_ended", "experiments=1", *FAST_RGB)
    dataset = RecordedViews(next((cache / "datasets").glob("synthetic-*.mcap")))
    captured = tmp_path / "captured.mcap"  # the labelled clouds in a recording of their own
    with Recorder(captured, task="scene_capture", seed=0, config_yaml="") as rec:
        for i, view in enumerate(dataset):
            rec.log_object(view.points, view.colors, 1000 * i, object_id=f"0:{i}",
                           category=view.category, instance=view.instance_id,
                           view_id=view.view_id, episode=0)
    replay = mvlab(tmp_path / "replay", cache, "task=open_ended", "experiments=1", *FAST_RGB,
                   "source=replay", f"source.path={captured}")
    assert replay["dataset"] != direct["dataset"]  # another file was read
    assert replay["views"] == direct["views"] == 54
    assert replay["experiments"] == direct["experiments"]


def test_a_session_recording_is_enough_to_replay_it(tmp_path, cache):
    direct = mvlab(tmp_path / "direct", cache, "task=open_ended", "experiments=1", *FAST_RGB)
    session = tmp_path / "direct" / "session.mcap"
    replay = mvlab(tmp_path / "replay", cache, "task=open_ended", "experiments=1", *FAST_RGB,
                   "source=replay", f"source.path={session}")
    assert replay["experiments"] == direct["experiments"]
    assert replay["dataset"] == direct["dataset"]
    dataset = Path(Recording(session).metadata()["mvlab.dataset"]["path"])
    copy = tmp_path / "dataset.mcap"
    copy.write_bytes(dataset.read_bytes())
    try:  # the followed dataset changed, then gone: one line naming the session and the file
        dataset.write_bytes(copy.read_bytes() + b"\0")
        for state in ("changed since the session was recorded", "is gone"):
            result = subprocess.run(
                [sys.executable, "-m", "mvlab.run.app", *DATASET, "task=open_ended", *FAST_RGB,
                 "source=replay", f"source.path={session}", f"cache_dir={cache}",
                 f"hydra.run.dir={tmp_path / state.split()[0]}"],
                capture_output=True, text=True, timeout=300)
            assert result.returncode == 2
            assert result.stderr.strip() == (f"mvlab: error: {session}: its dataset {dataset} "
                                             f"{state}" + (" (content digest differs)"
                                                           if state.startswith("changed") else ""))
            dataset.unlink(missing_ok=True)
    finally:
        dataset.write_bytes(copy.read_bytes())


def test_final_lines_say_the_metrics_in_words_and_logs_get_one_line_per_stage(tmp_path, cache):
    run_dir = tmp_path / "words"
    result = subprocess.run(
        [sys.executable, "-m", "mvlab.run.app", *DATASET, "task=open_ended", "experiments=2",
         *FAST_RGB, "views.hole_radius=1", f"cache_dir={cache}", f"hydra.run.dir={run_dir}"],
        capture_output=True, text=True, timeout=300)  # hole_radius=1: views encoded afresh
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads((run_dir / "summary.json").read_text())
    lines = result.stdout.strip().splitlines()[-5:]  # after the log lines Hydra prints there
    for i, row in enumerate(summary["experiments"]):
        assert lines[i].startswith(
            f"experiment {i} (seed {i}): learned {row['alc']} of 3 categories after "
            f"{row['qci']} questions ({row['stop_reason']}); {row['aic']:.1f} instances per "
            f"category; {100 * row['gca']:.1f} % of answers right; ")
    assert lines[2].startswith("mean of 2 experiments: ")
    assert lines[3:] == [f"recording: {run_dir / 'session.mcap'}",
                         f"summary:   {run_dir / 'summary.json'}"]
    log = (run_dir / "app.log").read_text()
    assert "\r" not in log + result.stderr  # no progress-bar redraws outside a terminal
    assert len(re.findall(r"rgb views \(histogram\): 54 views in \d+\.\d s", log)) == 1


def test_offline_cv_and_good_baseline(tmp_path, cache):
    summary = mvlab(tmp_path / "cv", cache, "task=offline_cv", "task.folds=3",
                    "task.representation=good")
    for key in ("instance_accuracy", "class_accuracy"):
        assert 1 / 3 < summary[key] <= 1.0
    assert summary["seconds_per_object"] > 0 and len(summary["fold_accuracies"]) == 3


def test_depth_modality_uses_the_grasp_checkpoint(tmp_path, cache):
    from mvlab.grasp.checkpoint import save_checkpoint
    from mvlab.models.grasp_net import build_grasp_net
    from mvlab.record.digest import file_digest

    checkpoint = tmp_path / "net.pt"
    net = build_grasp_net(seed=0)
    save_checkpoint(checkpoint, net, net.config.to_dict(), {"note": "untrained"})
    summary = mvlab(tmp_path / "depth", cache, "task=open_ended", "experiments=1",
                    "modality=depth", "views=orthographic", f"grasp_checkpoint={checkpoint}")
    experiment = summary["experiments"][0]
    assert (experiment["alc"], experiment["stop_reason"]) == (3, "all_learned")  # of 3
    assert summary["representation"]["encoder"]["depth"] == {
        "name": "grasp_net", "weights": file_digest(checkpoint)}


class MeanDepthEncoder:
    """A tiny depth encoder: mean and fill of each view (2 features); counts its calls."""

    settings = {"name": "mean-fill"}
    calls = 0

    def __call__(self, views: np.ndarray) -> np.ndarray:
        MeanDepthEncoder.calls += 1
        return np.stack([views.mean(axis=(1, 2)), (views > 0).mean(axis=(1, 2))], axis=1)


def test_modality_pooling_and_sharpening_sweeps_encode_each_view_once(tmp_path, cache):
    from mvlab.data.features import dataset_features
    from mvlab.data.synthetic_dataset import SyntheticDatasetSettings, synthetic_dataset
    from mvlab.models.feature_cache import FeatureCache
    from mvlab.models.recognition import RecognitionPipeline
    from mvlab.models.representation import ObjectEncoder
    from mvlab.models.rgb import ColorHistogramEncoder
    from mvlab.views import OrthographicSetup, ProjectionSettings

    settings = SyntheticDatasetSettings(categories=("apple",), instances_per_category=1,
                                        views_per_instance=6, image_size=64)
    source = synthetic_dataset(settings, cache, progress=False)
    MeanDepthEncoder.calls = 0
    for modality in ("depth", "rgbd"):
        for pooling in ("max", "avg", "append"):
            for sharpen in (1.0, 3.0):
                encoder = ObjectEncoder(modality, pooling, depth_encoder=MeanDepthEncoder(),
                                        rgb_encoder=ColorHistogramEncoder(), sharpen=sharpen)
                pipeline = RecognitionPipeline(OrthographicSetup(), ProjectionSettings(), encoder)
                fused = dataset_features(source, pipeline, FeatureCache(tmp_path),
                                         progress=False)
                direct = np.stack([pipeline(v.points, v.colors) for v in source])
                np.testing.assert_allclose(fused, direct, atol=1e-12)
                dense = np.asarray(fused)
                assert fused.shape == dense.shape == direct.shape
                for i in range(-1, len(fused)):  # rows built on demand equal the dense rows
                    assert np.array_equal(fused[i], dense[i])
    # 6 views encoded once for the cache, then once per direct call (2 x 3 x 2 sweeps)
    assert MeanDepthEncoder.calls == 6 + 12 * 6


def write_washington(root: Path, rng: np.random.Generator) -> None:
    """A tiny Washington RGB-D layout: 2 categories x 2 instances x 1 video x 8 frames, written
    by pypcd4."""
    from pypcd4 import PointCloud

    shapes = {"ball": (0.04, 0.04, 0.04), "marker": (0.01, 0.01, 0.07)}
    colours = {"ball": (200, 40, 40), "marker": (30, 60, 200)}
    fields = ("x", "y", "z", "rgb", "imX", "imY")
    types = [np.float32] * 4 + [np.int32] * 2
    for category, half in shapes.items():
        for instance in (1, 2):
            folder = root / category / f"{category}_{instance}"
            folder.mkdir(parents=True)
            for frame in range(1, 9):
                xyz = (rng.normal(size=(600, 3)) * half).astype(np.float32)
                rgb = np.tile(colours[category], (600, 1)) + rng.integers(0, 20, (600, 3))
                columns = [*xyz.T, PointCloud.encode_rgb(rgb.astype(np.uint8)),
                           np.zeros(600, np.int32), np.zeros(600, np.int32)]
                PointCloud.from_points(columns, fields, types).save(
                    folder / f"{category}_{instance}_1_{frame}.pcd")


def test_washington_layout_runs_through_the_same_pipeline(tmp_path, rng):
    root = tmp_path / "rgbd-dataset"
    write_washington(root, rng)
    header = ("VERSION 0.7\nFIELDS x y z rgb imX imY\nSIZE 4 4 4 4 4 4\nTYPE F F F F I I\n"
              "COUNT 1 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\n"
              "DATA ascii\n")  # real datasets hold empty and all-NaN frames
    (root / "ball" / "ball_1" / "ball_1_1_9.pcd").write_text(header.format(n=0))
    (root / "ball" / "ball_2" / "ball_2_1_9.pcd").write_text(
        header.format(n=2) + "nan nan nan 0 1 1\n" * 2)
    common = ["dataset=washington", f"dataset.root={root}", "dataset.frame_stride=1", *FAST_RGB]
    cv = mvlab(tmp_path / "cv", tmp_path / "cache", "task=offline_cv", "task.folds=2", *common)
    assert cv["views"] == 32 and cv["categories"] == 2 and cv["instance_accuracy"] == 1.0
    assert cv["skipped_views"] == {"empty": 1, "all_nan": 1}
    log = (tmp_path / "cv" / "app.log").read_text()
    assert "ball_1_1_9.pcd, line 9: empty view: POINTS 0" in log
    assert "ball_2_1_9.pcd, line 9: all 2 points are NaN" in log
    oe = mvlab(tmp_path / "oe", tmp_path / "cache", "task=open_ended", "experiments=1", *common)
    assert oe["experiments"][0]["alc"] == 2


def test_depth_view_cache_does_not_depend_on_rgb_hole_filling(tmp_path, cache):
    from mvlab.data.features import view_features
    from mvlab.data.synthetic_dataset import SyntheticDatasetSettings, synthetic_dataset
    from mvlab.models.feature_cache import FeatureCache
    from mvlab.models.recognition import RecognitionPipeline
    from mvlab.models.representation import ObjectEncoder
    from mvlab.views import OrthographicSetup, ProjectionSettings

    settings = SyntheticDatasetSettings(categories=("apple",), instances_per_category=1,
                                        views_per_instance=3, image_size=64)
    source = synthetic_dataset(settings, cache, progress=False)
    encoder = ObjectEncoder("depth", "max", depth_encoder=MeanDepthEncoder())
    features_cache = FeatureCache(tmp_path)
    first = None
    for radius in (0, 2):
        pipeline = RecognitionPipeline(OrthographicSetup(), ProjectionSettings(hole_radius=radius),
                                       encoder)
        features = view_features(source, pipeline, "depth", features_cache, progress=False)
        first = features if first is None else first
    np.testing.assert_array_equal(first, features)
    assert features_cache.misses == 3 and features_cache.hits == 3


class CountingHistogram:
    """The colour-histogram encoder, counting the views it encodes."""

    def __init__(self, bins: int) -> None:
        from mvlab.models.rgb import ColorHistogramEncoder

        self.inner = ColorHistogramEncoder(bins)
        self.name, self.dim, self.settings, self.views = "histogram", self.inner.dim, \
            self.inner.settings, 0

    def __call__(self, views: np.ndarray) -> np.ndarray:
        self.views += len(views)
        return self.inner(views)


def test_stacked_rgb_encoder_caches_each_part_and_concatenates_views(tmp_path, cache):
    from mvlab.data.features import dataset_features, view_features
    from mvlab.data.synthetic_dataset import SyntheticDatasetSettings, synthetic_dataset
    from mvlab.models.feature_cache import FeatureCache
    from mvlab.models.recognition import RecognitionPipeline
    from mvlab.models.representation import ObjectEncoder
    from mvlab.models.rgb import StackedEncoder
    from mvlab.views import OrthographicSetup, ProjectionSettings

    settings = SyntheticDatasetSettings(categories=("apple",), instances_per_category=1,
                                        views_per_instance=3, image_size=64)
    source = synthetic_dataset(settings, cache, progress=False)
    coarse, fine = CountingHistogram(2), CountingHistogram(3)

    def pipeline(rgb_encoder) -> RecognitionPipeline:
        return RecognitionPipeline(OrthographicSetup(), ProjectionSettings(),
                                   ObjectEncoder("rgb", "append", rgb_encoder=rgb_encoder))

    features_cache = FeatureCache(tmp_path)
    alone = view_features(source, pipeline(coarse), "rgb", features_cache, progress=False)
    stack = StackedEncoder([coarse, fine])
    assert stack.name == "histogram+histogram" and stack.dim == 8 + 27
    stacked = view_features(source, pipeline(stack), "rgb", features_cache, progress=False)
    assert stacked.shape == (3, 3, 35)
    np.testing.assert_array_equal(stacked[..., :8], alone)
    assert coarse.views == 3 * 3 and fine.views == 3 * 3  # the coarse part came from the cache
    fused = dataset_features(source, pipeline(stack), features_cache, progress=False)
    direct = np.stack([pipeline(stack)(v.points, v.colors) for v in source])
    np.testing.assert_allclose(fused, direct, atol=1e-12)
    with pytest.raises(ValueError, match="at least two parts"):
        StackedEncoder([coarse])


def test_unknown_rgb_encoder_in_a_stack_names_the_setting(tmp_path, cache):
    result = subprocess.run(
        [sys.executable, "-m", "mvlab.run.app", *DATASET, "task=open_ended", "modality=rgb",
         "modality.rgb_encoder=histogram+resnet", f"cache_dir={cache}",
         f"hydra.run.dir={tmp_path}"], capture_output=True, text=True, timeout=300)
    assert result.returncode != 0
    assert "modality.rgb_encoder=histogram+resnet: unknown encoder 'resnet'" in result.stderr


def test_changed_category_model_settings_name_their_table_row(tmp_path, cache):
    from analysis.open_ended_table import table
    from analysis.recordings import open_ended_runs

    mvlab(tmp_path / "default", cache, "task=open_ended", "experiments=1", *FAST_RGB)
    mvlab(tmp_path / "changed", cache, "task=open_ended", "experiments=1", *FAST_RGB,
          "task.prior=uniform", "task.alpha=1e-3", "modality.sharpen=3", "seed=4")
    names = table(open_ended_runs([tmp_path / "default", tmp_path / "changed"]))["approach"]
    assert sorted(names) == ["rgb (histogram, 112 px) orthographic (3 views) append",
                             "rgb (histogram, 112 px) orthographic (3 views) append, "
                             "sharpen 3, alpha 0.001, uniform prior, seeds 4-4"]
