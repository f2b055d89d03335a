"""Simulated-user protocol on scripted agents, with metrics worked out by hand."""

import json

import numpy as np
import pytest

from mvlab.learn import (
    ALL_LEARNED,
    BREAKPOINT,
    EVENT_KEYS,
    LACK_OF_DATA,
    CategoryModel,
    NearestNeighbourAgent,
    ProtocolSettings,
    metrics_from_events,
    run_experiment,
    summarize,
)

NAMES = ("a", "b", "c", "d")


def one_hot_pool(counts: dict[str, int]) -> dict[str, list[tuple[str, np.ndarray]]]:
    """Views whose feature is the one-hot code of their category, so scripts can read the truth."""
    return {
        c: [(f"{c}/{v}", np.eye(len(NAMES))[NAMES.index(c)]) for v in range(n)]
        for c, n in counts.items()
    }


class Scripted:
    """Base of the scripted agents: counts what it was taught, reads the truth off one-hots."""

    def __init__(self) -> None:
        self.taught: set[str] = set()
        self.corrected: set[str] = set()
        self.stored = 0

    def teach(self, label, x):
        self.taught.add(label)
        self.stored += 1

    def correct(self, label, x):
        self.corrected.add(label)
        self.stored += 1

    @property
    def known_categories(self):
        return len(self.taught)

    @property
    def stored_instances(self):
        return self.stored

    @staticmethod
    def truth(x):
        return NAMES[int(np.argmax(x))]


class AlwaysRight(Scripted):
    def predict(self, x):
        return self.truth(x)


class AlwaysWrong(Scripted):
    def predict(self, x):
        return "nothing"


class RightAfterOneCorrection(Scripted):
    def predict(self, x):
        label = self.truth(x)
        return label if label in self.corrected else "nothing"


def run(agent, pool, seed=0, settings=None):
    events = []
    result = run_experiment(agent, pool, seed, settings, experiment=3, emit=events.append)
    replayed = metrics_from_events(events, len(pool), settings)
    if events:
        again = replayed[3]
        for key in ("qci", "alc", "stop_reason", "accuracies"):
            assert again[key] == getattr(result, key)
        for key in ("aic", "gca", "apa"):
            np.testing.assert_equal(again[key], getattr(result, key))
    return result, events


def test_always_right_learns_all():
    # teach X1; ask X1 (acc 1 > tau) -> teach X2; ask X1, ask X2 (k = n = 2, acc 1) -> teach X3;
    # ask X1, X2, X3 (k = n = 3, acc 1) -> every category taught: all_learned.
    result, events = run(AlwaysRight(), one_hot_pool({"a": 10, "b": 10, "c": 10}))
    assert result.stop_reason == ALL_LEARNED
    assert (result.qci, result.alc, result.corrections) == (6, 3, 0)
    assert (result.aic, result.gca, result.apa) == (3.0, 1.0, 1.0)
    assert result.accuracies == (1.0, 1.0, 1.0)
    order = result.category_order
    assert [t for _, t in result.taught] == [0, 1, 3]
    assert [c for c, _ in result.taught] == list(order)
    assert result.known_curve == (2, 2, 3, 3, 3, 3)
    assert result.stored_curve == (6, 6, 9, 9, 9, 9)
    assert [e["category"] for e in events if e["action"] == "ask"] == [
        order[0], order[0], order[1], order[0], order[1], order[2]
    ]
    assert all(tuple(e) == EVENT_KEYS for e in events)
    assert [e["iteration"] for e in events if e["action"] == "teach"] == [0] * 3 + [1] * 3 + [3] * 3
    assert [e["window_accuracy"] for e in events if e["action"] == "ask"] == [
        1.0, None, 1.0, None, None, 1.0
    ]


def test_right_after_one_correction():
    # teach X1; asks X1: F (acc 0), T (1/2), T (2/3), T (last 3: 1.0 > 0.75) -> teach X2
    # asks X1 T (k=1 < n), X2 F + correct (1/2), X1 T (2/3), X2 T (3/4 = tau, not above),
    # X1 T (4/5 = 0.8) -> all_learned. qci 9, corrections 2, aic (2*3 + 2)/2 = 4,
    # gca 7/9, apa (1.0 + 0.8)/2 = 0.9.
    result, events = run(RightAfterOneCorrection(), one_hot_pool({"a": 10, "b": 10}))
    assert result.stop_reason == ALL_LEARNED
    assert (result.qci, result.alc, result.corrections) == (9, 2, 2)
    assert result.aic == 4.0
    assert result.gca == pytest.approx(7 / 9)
    assert result.accuracies == pytest.approx((1.0, 0.8))
    assert result.apa == pytest.approx(0.9)
    x1, x2 = result.category_order
    assert result.instances_per_category == ((x1, 4), (x2, 4))
    asks = [e for e in events if e["action"] == "ask"]
    assert [e["correct"] for e in asks] == [False, True, True, True, True, False, True, True, True]
    assert [e["window_accuracy"] for e in asks] == pytest.approx(
        [0.0, 0.5, 2 / 3, 1.0, None, 0.5, 2 / 3, 0.75, 0.8]
    )
    corrections = [e for e in events if e["action"] == "correct"]
    assert [(e["iteration"], e["category"], e["predicted"], e["correct"]) for e in corrections] == [
        (1, x1, "nothing", False), (6, x2, "nothing", False)
    ]
    assert [e["stored_instances"] for e in corrections] == [3 + 1, 3 + 1 + 3 + 1]


def test_breakpoint_with_small_breakpoint():
    # one category, always wrong: acc 0 from k = 1; k > 3n = 3 counts 1, 2, 3 at k = 4, 5, 6;
    # 3 > breakpoint 2 -> stop at qci 6. aic (3 + 6)/1 = 9, gca 0, apa 0 (one record).
    settings = ProtocolSettings(breakpoint=2)
    result, _ = run(AlwaysWrong(), one_hot_pool({"a": 20}), settings=settings)
    assert result.stop_reason == BREAKPOINT
    assert (result.qci, result.alc, result.corrections, result.aic) == (6, 1, 6, 9.0)
    assert (result.gca, result.apa, result.accuracies) == (0.0, 0.0, (0.0,))


def test_breakpoint_default_is_100_iterations_after_3n():
    result, _ = run(AlwaysWrong(), one_hot_pool({"a": 200}))
    assert result.stop_reason == BREAKPOINT
    assert (result.qci, result.aic) == (3 + 101, 3 + 104)


def test_lack_of_data_at_ask_records_window():
    # one category with 6 views: teach 3; asks F (0), T (1/2), T (2/3); no view left ->
    # lack_of_data, window of the last min(3, 3) asks = 2/3 recorded. aic (3 + 1)/1 = 4.
    result, _ = run(RightAfterOneCorrection(), one_hot_pool({"a": 6}))
    assert result.stop_reason == LACK_OF_DATA
    assert (result.qci, result.alc, result.corrections, result.aic) == (3, 1, 1, 4.0)
    assert result.gca == pytest.approx(2 / 3)
    assert result.accuracies == pytest.approx((2 / 3,))


def test_lack_of_data_when_teaching_next_category():
    pool = one_hot_pool({"a": 10, "b": 2})
    result, events = run(AlwaysRight(), pool, seed=0)
    assert result.category_order == ("a", "b")
    # teach a; ask a (acc 1) -> teaching b needs 3 views, it has 2 -> lack_of_data
    assert result.stop_reason == LACK_OF_DATA
    assert (result.qci, result.alc, result.aic, result.apa, result.accuracies) == (
        1, 1, 3.0, 1.0, (1.0,)
    )
    first_b = next(s for s in range(100) if run_experiment(AlwaysRight(), pool, s)
                   .category_order[0] == "b")
    result, events = run(AlwaysRight(), pool, seed=first_b)
    assert (result.stop_reason, result.qci, result.alc, events) == (LACK_OF_DATA, 0, 0, [])
    assert np.isnan(result.aic) and np.isnan(result.gca) and np.isnan(result.apa)


def test_lack_of_data_right_after_a_teach_records_nothing_more():
    # teach a; ask a (pass) -> teach b (3 views, all of b); ask cycles to a: a had 4 views,
    # all used -> lack_of_data with k = 0.
    pool = one_hot_pool({"a": 4, "b": 3})
    seed = next(s for s in range(100) if run_experiment(AlwaysRight(), pool, s)
                .category_order[0] == "a")
    result, events = run(AlwaysRight(), pool, seed=seed)
    assert (result.stop_reason, result.qci, result.alc, result.accuracies) == (
        LACK_OF_DATA, 1, 2, (1.0,)
    )
    assert events[-1]["action"] == "teach"


def test_teach_views_setting_changes_aic():
    settings = ProtocolSettings(teach_views=2)
    result, events = run(AlwaysRight(), one_hot_pool({"a": 10, "b": 10}), settings=settings)
    assert (result.stop_reason, result.qci, result.aic) == (ALL_LEARNED, 3, 2.0)
    assert sum(e["action"] == "teach" for e in events) == 4


def dirichlet_pool(seed: int, categories: int = 6, views: int = 40, dim: int = 24):
    rng = np.random.default_rng(seed)
    prototypes = rng.dirichlet(np.full(dim, 0.3), size=categories)
    return {
        f"cat{k}": [(f"cat{k}_{v}", x) for v, x in
                    enumerate(rng.dirichlet(60 * prototypes[k] + 0.05, size=views))]
        for k in range(categories)
    }


def test_same_seed_same_events_and_category_model_learns_all():
    pool = dirichlet_pool(1)
    runs = []
    for seed in (7, 7, 8):
        events = []
        result = run_experiment(CategoryModel(), pool, seed, emit=events.append)
        runs.append((result, json.dumps(events)))
    assert runs[0][1] == runs[1][1]
    assert runs[0][1] != runs[2][1]
    assert runs[0][0] == runs[1][0]
    assert runs[0][0].stop_reason == ALL_LEARNED and runs[0][0].alc == 6
    assert runs[0][0].stored_curve[-1] == 6 * 3 + runs[0][0].corrections


def test_lazy_features_load_only_used_views():
    eager = dirichlet_pool(2)
    table = {vid: x for views in eager.values() for vid, x in views}
    loaded: list[str] = []

    def features(view_id):
        loaded.append(view_id)
        return table[view_id]

    lazy = {c: [vid for vid, _ in views] for c, views in eager.items()}
    a = run_experiment(NearestNeighbourAgent(), eager, 4)
    b = run_experiment(NearestNeighbourAgent(), lazy, 4, features=features)
    assert a == b
    assert len(loaded) == len(set(loaded)) == 6 * 3 + b.qci < len(table)
    with pytest.raises(ValueError, match="view-id strings"):
        run_experiment(NearestNeighbourAgent(), eager, 4, features=features)
    with pytest.raises(ValueError, match=r"\(view_id, feature\) pairs"):
        run_experiment(NearestNeighbourAgent(), lazy, 4)


def test_summarize_and_multi_experiment_replay():
    pool = dirichlet_pool(3, categories=4, views=15)
    events = []
    results = [run_experiment(CategoryModel(), pool, seed, experiment=i, emit=events.append)
               for i, seed in enumerate([0, 1, 2])]
    replayed = metrics_from_events(events, len(pool))
    assert sorted(replayed) == [0, 1, 2]
    for i, result in enumerate(results):
        assert replayed[i]["qci"] == result.qci and replayed[i]["apa"] == result.apa
    summary = summarize(results)
    assert [row["seed"] for row in summary["experiments"]] == [0, 1, 2]
    assert set(summary["mean"]) == {"qci", "alc", "aic", "gca", "apa"}
    assert summary["mean"]["qci"] == pytest.approx(np.mean([r.qci for r in results]))
    assert summary["std"]["gca"] == pytest.approx(np.std([r.gca for r in results]))
    json.dumps(summary, allow_nan=False)


def test_summarize_writes_undefined_metrics_as_none():
    pool = one_hot_pool({"a": 10, "b": 2})
    first_b = next(s for s in range(100) if run_experiment(AlwaysRight(), pool, s)
                   .category_order[0] == "b")
    empty = run_experiment(AlwaysRight(), pool, first_b)
    full = run_experiment(AlwaysRight(), pool, 0)
    summary = summarize([empty, full])
    assert summary["experiments"][0]["apa"] is None
    assert summary["mean"]["apa"] == 1.0 and summary["mean"]["qci"] == 0.5


def test_bad_settings_and_pool():
    with pytest.raises(ValueError, match="tau"):
        ProtocolSettings(tau=1.5)
    with pytest.raises(ValueError, match="teach_views"):
        ProtocolSettings(teach_views=0)
    with pytest.raises(ValueError, match="no category"):
        run_experiment(AlwaysRight(), {}, 0)
    with pytest.raises(ValueError, match="lacks keys"):
        metrics_from_events([{"action": "ask"}], 1)
