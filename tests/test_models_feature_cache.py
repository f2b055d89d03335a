"""Feature cache: hits skip the computation, keys follow settings and data, corruption heals."""


import numpy as np
import pytest

from mvlab.models.feature_cache import CorruptCacheWarning, FeatureCache, views_digest
from mvlab.record.digest import settings_digest

SETTINGS = {"name": "efficientnet_lite0", "weights": "abc", "resolution": 112, "pooling": "max"}


class Counter:
    """A feature function that counts its calls."""

    def __init__(self, value: np.ndarray) -> None:
        self.value = value
        self.calls = 0

    def __call__(self) -> np.ndarray:
        self.calls += 1
        return self.value


def test_hit_returns_identical_array_without_calling(tmp_path, rng):
    cache = FeatureCache(tmp_path)
    views = rng.integers(0, 256, size=(4, 8, 8, 3), dtype=np.uint8)
    fn = Counter(rng.random(32))
    first = cache.get_or_compute(SETTINGS, [views], fn)
    second = FeatureCache(tmp_path).get_or_compute(SETTINGS, [views], fn)
    assert fn.calls == 1
    assert second.dtype == first.dtype
    np.testing.assert_array_equal(first, second)
    assert (cache.hits, cache.misses) == (0, 1)


def test_key_changes_with_settings_and_data(tmp_path, rng):
    cache = FeatureCache(tmp_path)
    views = rng.random((2, 4, 4)).astype(np.float32)
    fn = Counter(np.ones(3))
    cache.get_or_compute(SETTINGS, [views], fn)
    cache.get_or_compute({**SETTINGS, "resolution": 224}, [views], fn)
    cache.get_or_compute({**SETTINGS, "pooling": "avg"}, [views], fn)
    cache.get_or_compute(SETTINGS, [views[::-1]], fn)
    cache.get_or_compute(SETTINGS, [views.astype(np.float64)], fn)
    assert fn.calls == 5
    assert settings_digest(dict(reversed(SETTINGS.items()))) == settings_digest(SETTINGS)
    assert views_digest([views]) != views_digest([views.reshape(2, 16)])
    assert views_digest(views.tobytes()) == views_digest(views.tobytes())


@pytest.mark.parametrize("damage", ["truncate", "garbage", "wrong_shape", "nan"])
def test_corrupt_entry_is_recomputed(tmp_path, damage):
    cache = FeatureCache(tmp_path)
    fn = Counter(np.arange(6, dtype=np.float64))
    cache.get_or_compute(SETTINGS, b"views", fn)
    (entry,) = cache.directory(SETTINGS).glob("*.npy")
    if damage == "truncate":
        entry.write_bytes(entry.read_bytes()[:-8])
    elif damage == "garbage":
        entry.write_bytes(b"not an npy file")
    elif damage == "wrong_shape":
        np.save(entry, np.zeros(5))
    else:
        np.save(entry, np.full(6, np.nan))
    with pytest.warns(CorruptCacheWarning, match=entry.name):
        again = cache.get_or_compute(SETTINGS, b"views", fn, expected_shape=(6,))
    np.testing.assert_array_equal(again, np.arange(6))
    assert fn.calls == 2
    np.testing.assert_array_equal(np.load(entry), np.arange(6))
    assert not list(entry.parent.glob(".*.tmp"))


def test_settings_must_be_json(tmp_path):
    with pytest.raises(ValueError, match="plain JSON"):
        FeatureCache(tmp_path).get_or_compute({"weights": object()}, b"", lambda: np.ones(1))


def test_pack_computes_only_missing_rows(tmp_path, rng):
    table = rng.random((10, 5))
    requested: list[list[int]] = []

    def fn(positions):
        requested.append(positions)
        return table[[int(keys[p][4:]) for p in positions]]

    cache = FeatureCache(tmp_path)
    keys = [f"obj-{i}" for i in range(6)]
    np.testing.assert_array_equal(cache.get_or_compute_many(SETTINGS, "toy", keys, fn), table[:6])
    keys = [f"obj-{i}" for i in (8, 2, 9, 0)]
    np.testing.assert_array_equal(
        cache.get_or_compute_many(SETTINGS, "toy", keys, fn), table[[8, 2, 9, 0]]
    )
    assert requested == [[0, 1, 2, 3, 4, 5], [0, 2]]
    keys = [f"obj-{i}" for i in range(10)]
    np.testing.assert_array_equal(cache.get_or_compute_many(SETTINGS, "toy", keys, fn), table)
    np.testing.assert_array_equal(cache.get_or_compute_many(SETTINGS, "toy", keys, fn), table)
    assert requested == [[0, 1, 2, 3, 4, 5], [0, 2], [6, 7]]
    assert (cache.hits, cache.misses) == (2 + 8 + 10, 10)


class Interrupted(Exception):
    """Stands for a job stopped in the middle of encoding a data set."""


def test_a_stopped_pack_computation_keeps_its_parts(tmp_path, rng):
    table = rng.random((23, 4)).astype(np.float32)
    keys = [f"obj-{i}" for i in range(23)]
    computed: list[int] = []

    def rows(stop_after=None):
        def fn(positions):  # called once per chunk of 5 rows
            for p in positions:
                if len(computed) == stop_after:
                    raise Interrupted
                computed.append(p)
                yield table[p][None]
        return fn

    cache = FeatureCache(tmp_path, part_rows=5)
    with pytest.raises(Interrupted):
        cache.get_or_compute_many(SETTINGS, "toy", keys, rows(stop_after=12))
    directory = cache.directory(SETTINGS)
    assert not (directory / "pack-toy.npz").exists()
    assert len(list(directory.glob("pack-toy.part-*.npz"))) == 2  # rows 0-4 and 5-9
    computed.clear()
    again = FeatureCache(tmp_path, part_rows=5)
    np.testing.assert_array_equal(again.get_or_compute_many(SETTINGS, "toy", keys, rows()), table)
    assert computed == list(range(10, 23))  # the parts' rows were not computed again
    assert (again.hits, again.misses) == (10, 13)
    assert not list(directory.glob("pack-toy.part-*.npz"))  # folded into the pack
    computed.clear()
    np.testing.assert_array_equal(
        FeatureCache(tmp_path).get_or_compute_many(SETTINGS, "toy", keys[::-1], rows()),
        table[::-1])
    assert computed == []


def test_corrupt_pack_is_recomputed(tmp_path):
    cache = FeatureCache(tmp_path)
    fn_calls = []

    def fn(positions):
        fn_calls.append(positions)
        return np.ones((len(positions), 2))

    cache.get_or_compute_many(SETTINGS, "toy", ["a", "b"], fn)
    pack = cache.directory(SETTINGS) / "pack-toy.npz"
    pack.write_bytes(pack.read_bytes()[:40])
    with pytest.warns(CorruptCacheWarning, match="pack-toy.npz"):
        out = cache.get_or_compute_many(SETTINGS, "toy", ["a", "b"], fn)
    assert out.shape == (2, 2) and fn_calls == [[0, 1], [0, 1]]
    with pytest.raises(ValueError, match="pack name"):
        cache.get_or_compute_many(SETTINGS, "../escape", ["a"], fn)
    with pytest.raises(ValueError, match=r"must give \(1, d\) rows"):
        cache.get_or_compute_many(SETTINGS, "toy", ["c"], lambda p: np.ones(2))


def test_chunks_split_a_pack_for_many_jobs_within_the_part_limit(tmp_path):
    cache = FeatureCache(tmp_path)  # part_rows 512
    assert cache.chunk_rows(11016) == 345  # the 51-category library: 32 chunks
    assert cache.chunk_rows(720) == 64 and cache.chunk_rows(10) == 64
    assert cache.chunk_rows(100_000) == 512
    assert FeatureCache(tmp_path, part_rows=5).chunk_rows(23) == 5
