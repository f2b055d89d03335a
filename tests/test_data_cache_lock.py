"""Shared caches under concurrent jobs: two processes asking for the same entries at once."""

import multiprocessing
import os
import time
from pathlib import Path

import numpy as np

from mvlab.data import synthetic_dataset as sd
from mvlab.models.feature_cache import FeatureCache

SETTINGS = sd.SyntheticDatasetSettings(categories=("apple", "cereal_box"),
                                       instances_per_category=1, views_per_instance=3,
                                       image_size=48, seed=5)
KEY = {"encoder": "test", "d": 4}


def features_of(keys: list[str]) -> np.ndarray:
    """Deterministic (n, 4) features of item keys."""
    return np.array([[int(k), int(k) ** 0.5, -int(k), 1.0] for k in keys])


def pack_worker(root: Path, keys: list[str], log: Path, barrier, out) -> None:
    def compute(positions: list[int]) -> np.ndarray:
        with open(log, "a") as f:
            f.write("".join(f"{keys[i]}\n" for i in positions))
        time.sleep(1.0)  # an encoder's time: the other process asks meanwhile
        return features_of([keys[i] for i in positions])

    barrier.wait()
    out.put(FeatureCache(root).get_or_compute_many(KEY, "shared", keys, compute).tolist())


def run_together(target, args_a: tuple, args_b: tuple) -> list:
    ctx = multiprocessing.get_context("spawn")
    barrier, out = ctx.Barrier(2), ctx.Queue()
    procs = [ctx.Process(target=target, args=(*args, barrier, out)) for args in (args_a, args_b)]
    for p in procs:
        p.start()
    results = [out.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == 0
    return results


def test_two_processes_fill_one_pack_once(tmp_path):
    keys_a = [str(i) for i in range(0, 60)]
    keys_b = [str(i) for i in range(30, 90)]
    log = tmp_path / "computed.txt"
    results = run_together(pack_worker, (tmp_path / "shared", keys_a, log),
                           (tmp_path / "shared", keys_b, log))
    assert sorted(results, key=lambda r: r[0][0]) == [features_of(keys_a).tolist(),
                                                      features_of(keys_b).tolist()]
    computed = log.read_text().split()
    assert sorted(computed, key=int) == [str(i) for i in range(90)]  # each row once
    single = FeatureCache(tmp_path / "single")
    alone = single.get_or_compute_many(KEY, "shared", keys_a + keys_b[30:], features_of)
    together = FeatureCache(tmp_path / "shared")
    again = together.get_or_compute_many(KEY, "shared", keys_a + keys_b[30:], features_of)
    assert together.misses == 0 and np.array_equal(again, alone)


def dataset_worker(cache: Path, log: Path, barrier, out) -> None:
    render = sd.render_dataset

    def logged_render(*args, **kwargs):
        with open(log, "a") as f:
            f.write("render\n")
        return render(*args, **kwargs)

    sd.render_dataset = logged_render
    barrier.wait()
    views = sd.synthetic_dataset(SETTINGS, cache, progress=False)
    out.put([(v.view_id, v.points.tobytes(), v.colors.tobytes()) for v in views])


def test_two_processes_render_one_dataset_once(tmp_path):
    log = tmp_path / "renders.txt"
    results = run_together(dataset_worker, (tmp_path / "shared", log),
                           (tmp_path / "shared", log))
    assert log.read_text().split() == ["render"]  # the second process waited and read it
    alone = [(v.view_id, v.points.tobytes(), v.colors.tobytes())
             for v in sd.synthetic_dataset(SETTINGS, tmp_path / "single", progress=False)]
    assert len(alone) == 6 and results == [alone, alone]
    leftovers = [p.name for p in (tmp_path / "shared" / "datasets").iterdir()
                 if "tmp" in p.name or p.name.endswith(".part")]
    assert not leftovers


def chunk_worker(root: Path, keys: list[str], log: Path, barrier, out) -> None:
    def compute(positions: list[int]) -> np.ndarray:
        time.sleep(0.3)  # an encoder's time per chunk of rows
        with open(log, "a") as f:
            f.write("".join(f"{os.getpid()} {keys[i]}\n" for i in positions))
        return features_of([keys[i] for i in positions])

    barrier.wait()
    out.put(FeatureCache(root, part_rows=4).get_or_compute_many(KEY, "shared", keys,
                                                                compute).tolist())


def test_two_processes_share_the_chunks_of_one_pack(tmp_path):
    keys = [str(i) for i in range(40)]
    log = tmp_path / "computed.txt"
    results = run_together(chunk_worker, (tmp_path / "shared", keys, log),
                           (tmp_path / "shared", keys, log))
    assert results == [features_of(keys).tolist()] * 2
    lines = [line.split() for line in log.read_text().splitlines()]
    assert sorted((key for _, key in lines), key=int) == keys  # each row once
    by_process = {pid: sum(p == pid for p, _ in lines) for pid, _ in lines}
    assert len(by_process) == 2 and min(by_process.values()) >= 4  # both computed chunks
    directory = FeatureCache(tmp_path / "shared").directory(KEY)
    assert not list(directory.glob("pack-shared.part-*"))  # folded into the pack


def dataset_features_worker(cache: Path, log: Path, barrier, out) -> None:
    from mvlab.data.features import dataset_features
    from mvlab.models.recognition import RecognitionPipeline
    from mvlab.models.representation import ObjectEncoder
    from mvlab.views import OrthographicSetup, ProjectionSettings

    phase = ["shared"]

    def depth_encoder(views: np.ndarray) -> np.ndarray:
        time.sleep(0.2)
        with open(log, "a") as f:
            f.write(f"{phase[0]}-{os.getpid()}\n")
        return np.stack([views.mean(axis=(1, 2)), (views > 0).mean(axis=(1, 2))], axis=1)

    class CountedPasses:
        """The data set, logging each pass over its views."""

        def __init__(self, views) -> None:
            self.views, self.key = views, views.key

        def labels(self):
            return self.views.labels()

        def __len__(self) -> int:
            return len(self.views)

        def __iter__(self):
            with open(log, "a") as f:
                f.write(f"{phase[0]}-pass-{os.getpid()}\n")
            return iter(self.views)

    source = CountedPasses(sd.synthetic_dataset(SETTINGS, cache, progress=False))
    pipeline = RecognitionPipeline(OrthographicSetup(), ProjectionSettings(),
                                   ObjectEncoder("depth", "max", depth_encoder=depth_encoder,
                                                 depth_settings={"name": "mean-depth"}))
    barrier.wait()
    features = dataset_features(source, pipeline, FeatureCache(cache / "features", part_rows=1),
                                progress=False)
    phase[0] = "direct"
    direct = dataset_features(source, pipeline, None, progress=False)
    out.put((np.asarray(features).tolist(), np.asarray(direct).tolist()))


def test_two_jobs_encode_one_dataset_together(tmp_path):
    """Sweep jobs needing the same views' features split the data set's views between them;
    each reads the views it encodes in one pass over the recording."""
    log = tmp_path / "encoded.txt"
    results = run_together(dataset_features_worker, (tmp_path / "shared", log),
                           (tmp_path / "shared", log))
    (shared_a, direct_a), (shared_b, direct_b) = results
    assert shared_a == shared_b == direct_a == direct_b
    shared = [line for line in log.read_text().split() if line.startswith("shared-")]
    encoded = [line for line in shared if "-pass-" not in line]
    assert len(encoded) == 6 and len(set(encoded)) == 2  # each view once, by both jobs
    assert len(shared) - len(encoded) == 2  # one pass over the recording each
