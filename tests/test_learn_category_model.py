"""Category model maths against a hand-worked example, validation, and save/load."""

import math

import numpy as np
import pytest

from mvlab.learn import Agent, CategoryModel, EmptyAgentError, NearestNeighbourAgent


def worked_model() -> CategoryModel:
    # d = 3, alpha = 1.
    # A <- [0.5, 0.5, 0], [1, 0, 0]: n_A = 2, a_A = [1.5, 0.5, 0],
    #      P(x|A) = (a + 1) / (2 + 3) = [0.5, 0.3, 0.2]
    # B <- [0, 0, 1]:                 n_B = 1, a_B = [0, 0, 1],
    #      P(x|B) = (a + 1) / (1 + 3) = [0.25, 0.25, 0.5]
    # N = 3: P(A) = 2/3, P(B) = 1/3.
    model = CategoryModel(alpha=1.0)
    model.teach("A", [0.5, 0.5, 0.0])
    model.teach("A", [1.0, 0.0, 0.0])
    model.teach("B", [0.0, 0.0, 1.0])
    return model


def test_hand_worked_likelihoods_priors_and_scores():
    model = worked_model()
    assert isinstance(model, Agent) and isinstance(NearestNeighbourAgent(), Agent)
    assert model.labels == ("A", "B")
    assert model.known_categories == 2 and model.stored_instances == 3
    np.testing.assert_array_equal(model.counts(), [2, 1])
    np.testing.assert_allclose(model.accumulators(), [[1.5, 0.5, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(
        np.exp(model.log_likelihoods()), [[0.5, 0.3, 0.2], [0.25, 0.25, 0.5]], atol=1e-12
    )
    np.testing.assert_allclose(np.exp(model.log_priors()), [2 / 3, 1 / 3])
    # q = [0.2, 0.2, 0.6]:
    # A: log(2/3) + 0.2 log 0.5 + 0.2 log 0.3 + 0.6 log 0.2 = -1.750552
    # B: log(1/3) + 0.2 log 0.25 + 0.2 log 0.25 + 0.6 log 0.5 = -2.069018
    np.testing.assert_allclose(model.scores([0.2, 0.2, 0.6]), [-1.750552, -2.069018], atol=1e-6)
    assert model.predict([0.2, 0.2, 0.6]) == "A"
    # q = [0, 0, 1]: A: log(2/3) + log 0.2 = -2.014903; B: log(1/3) + log 0.5 = -1.791759
    np.testing.assert_allclose(model.scores([0, 0, 1]), [-2.014903, -1.791759], atol=1e-6)
    assert model.predict([0, 0, 1]) == "B"


def test_uniform_prior_ablation_by_hand(tmp_path):
    model = CategoryModel(alpha=1.0, prior="uniform")
    model.teach("A", [0.5, 0.5, 0.0])
    model.teach("A", [1.0, 0.0, 0.0])
    model.teach("B", [0.0, 0.0, 1.0])
    np.testing.assert_allclose(np.exp(model.log_priors()), [0.5, 0.5])
    # q = [0.2, 0.2, 0.6], likelihood terms as in the worked model: A -1.345087, B -0.970406;
    # + log(1/2) each: B wins, where the empirical prior (2/3 vs 1/3) made it A
    np.testing.assert_allclose(model.scores([0.2, 0.2, 0.6]), [-2.038234, -1.663553], atol=1e-6)
    assert model.predict([0.2, 0.2, 0.6]) == "B" and worked_model().predict([0.2, 0.2, 0.6]) == "A"
    model.save(tmp_path / "uniform.npz")
    assert CategoryModel.load(tmp_path / "uniform.npz").prior == "uniform"
    with pytest.raises(ValueError, match="prior must be one of"):
        CategoryModel(prior="flat")


def test_correct_updates_one_category_and_all_priors():
    model = worked_model()
    # B <- [0, 0.5, 0.5]: n_B = 2, a_B = [0, 0.5, 1.5], P(x|B) = [0.2, 0.3, 0.5]; P(A) = P(B) = 1/2
    model.correct("B", [0.0, 0.5, 0.5])
    np.testing.assert_allclose(
        np.exp(model.log_likelihoods()), [[0.5, 0.3, 0.2], [0.2, 0.3, 0.5]], atol=1e-12
    )
    np.testing.assert_allclose(np.exp(model.log_priors()), [0.5, 0.5])
    assert model.stored_instances == 4
    with pytest.raises(ValueError, match="unknown category 'C'"):
        model.correct("C", [1.0, 0.0, 0.0])


def test_smoothing_alpha_changes_likelihood():
    model = CategoryModel(alpha=0.5)
    model.teach("A", [1.0, 0.0])
    # (a + 0.5) / (1 + 0.5 * 2) = [0.75, 0.25]
    np.testing.assert_allclose(np.exp(model.log_likelihoods()), [[0.75, 0.25]])


def test_exact_tie_goes_to_first_taught():
    model = CategoryModel()
    model.teach("first", [0.5, 0.5])
    model.teach("second", [0.5, 0.5])
    assert model.predict([0.5, 0.5]) == "first"
    nn = NearestNeighbourAgent()
    nn.teach("first", [0.5, 0.5])
    nn.teach("second", [0.5, 0.5])
    assert nn.predict([0.5, 0.5]) == "first"


@pytest.mark.parametrize(
    ("x", "message"),
    [
        ([0.5, 0.5], "dimension 2, expected 3"),
        ([1.2, -0.2, 0.0], "negative"),
        ([np.nan, 0.5, 0.5], "NaN"),
        ([0.2, 0.2, 0.2], "sum to 1"),
        ([[1.0, 0.0, 0.0]], "1-D"),
    ],
)
def test_bad_feature_vectors_are_rejected(x, message):
    model = worked_model()
    with pytest.raises(ValueError, match=message):
        model.teach("A", x)
    with pytest.raises(ValueError, match=message):
        model.predict(x)
    assert model.stored_instances == 3


def test_predict_before_teaching_and_bad_alpha():
    with pytest.raises(EmptyAgentError):
        CategoryModel().predict([1.0])
    with pytest.raises(ValueError, match="alpha"):
        CategoryModel(alpha=0.0)


def test_growth_beyond_initial_capacity_keeps_rows(rng):
    model = CategoryModel()
    xs = rng.dirichlet(np.full(8, 0.3), size=40)
    for i, x in enumerate(xs):
        model.teach(f"c{i}", x)
    assert model.known_categories == 40
    np.testing.assert_allclose(model.accumulators(), xs)
    np.testing.assert_allclose(model.log_likelihoods(), np.log((xs + 1.0) / 9.0))


def test_save_load_round_trip(tmp_path, rng):
    model = CategoryModel(alpha=0.7)
    for i, x in enumerate(rng.dirichlet(np.ones(16), size=30)):
        model.teach(f"cat{i % 4}", x)
    path = tmp_path / "model.npz"
    model.save(path)
    loaded = CategoryModel.load(path)
    assert loaded.labels == model.labels and loaded.alpha == 0.7 and loaded.dim == 16
    assert loaded.stored_instances == 30
    queries = rng.dirichlet(np.ones(16), size=20)
    for q in queries:
        np.testing.assert_array_equal(loaded.scores(q), model.scores(q))
    loaded.teach("cat0", queries[0])
    model.teach("cat0", queries[0])
    np.testing.assert_array_equal(loaded.scores(queries[1]), model.scores(queries[1]))
    empty = tmp_path / "empty.npz"
    CategoryModel().save(empty)
    assert CategoryModel.load(empty).known_categories == 0


def test_load_rejects_bad_files(tmp_path):
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="garbage.npz"):
        CategoryModel.load(garbage)
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, meta=np.array([{"a": 1}], dtype=object), counts=[1], accumulators=[[1.0]])
    with pytest.raises(ValueError, match="pickled.npz"):
        CategoryModel.load(pickled)
    mismatched = tmp_path / "mismatched.npz"
    worked_model().save(mismatched)
    with np.load(mismatched) as z:
        parts = dict(z)
    parts["counts"] = np.array([2])
    np.savez(mismatched, **parts)
    with pytest.raises(ValueError, match="mismatched.npz.*do not match"):
        CategoryModel.load(mismatched)


def test_nearest_neighbour_distances_by_hand():
    nn = NearestNeighbourAgent(distance="chi2")
    nn.teach("A", [1.0, 0.0])
    nn.teach("B", [0.0, 1.0])
    nn.correct("A", [0.5, 0.5])
    assert nn.known_categories == 2 and nn.stored_instances == 3
    # chi2([1,0],[0.6,0.4]) = 0.5 (0.16/1.6 + 0.16/0.4) = 0.25
    # chi2([0,1],[0.6,0.4]) = 0.5 (0.36/0.6 + 0.36/1.4) = 0.428571
    # chi2([0.5,0.5],[0.6,0.4]) = 0.5 (0.01/1.1 + 0.01/0.9) = 0.010101
    np.testing.assert_allclose(nn.distances([0.6, 0.4]), [0.25, 0.428571, 0.010101], atol=1e-6)
    assert nn.predict([0.6, 0.4]) == "A"
    euclid = NearestNeighbourAgent(distance="euclidean")
    euclid.teach("A", [1.0, 0.0])
    euclid.teach("B", [0.0, 1.0])
    np.testing.assert_allclose(euclid.distances([0.25, 0.75]), [math.sqrt(1.125), math.sqrt(0.125)])
    assert euclid.predict([0.25, 0.75]) == "B"
    with pytest.raises(ValueError, match="distance must be one of"):
        NearestNeighbourAgent(distance="manhattan")
    with pytest.raises(ValueError, match="unknown category"):
        euclid.correct("C", [1.0, 0.0])
    with pytest.raises(EmptyAgentError):
        NearestNeighbourAgent().predict([1.0])


def test_nearest_neighbour_stores_every_view(rng):
    nn = NearestNeighbourAgent()
    xs = rng.dirichlet(np.ones(5), size=50)
    for i, x in enumerate(xs):
        nn.teach(f"c{i % 3}", x)
    assert nn.stored_instances == 50 and nn.known_categories == 3
    assert [nn.predict(x) for x in xs[:6]] == ["c0", "c1", "c2", "c0", "c1", "c2"]
