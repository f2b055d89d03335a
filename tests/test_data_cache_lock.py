"""Shared caches under concurrent jobs: two processes asking for the same entries at once."""

import multiprocessing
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
