"""The SOM area: the equations of paper section 2.3, the schedule, and map quality."""

from __future__ import annotations

import numpy as np
import pytest

from mirror_analysis.model.config import SOMConfig
from mirror_analysis.model.som import SigmaSchedule, SOMArea


def test_units_sit_on_the_grid_row_major():
    som = SOMArea(3, SOMConfig(n_rows=4, n_cols=5))
    assert som.W.shape == (20, 3)
    assert tuple(som.grid_[7]) == (1, 2)
    assert tuple(som.grid_[19]) == (3, 4)


def test_winner_is_the_smallest_euclidean_distance(rng):
    som = SOMArea(4, SOMConfig(n_rows=3, n_cols=3), dtype="float64")
    som.W[...] = rng.uniform(0, 1, som.W.shape)
    i = rng.uniform(0, 1, 4)
    dist = [np.sqrt(sum((som.W[k, j] - i[j]) ** 2 for j in range(4))) for k in range(9)]
    np.testing.assert_allclose(som.distances(i), dist, rtol=1e-12)
    assert som.winner(i) == int(np.argmin(dist))
    batch = np.stack([i, som.W[5]])
    assert list(som.winner(batch)) == [int(np.argmin(dist)), 5]


def test_neighbourhood_is_a_gaussian_of_grid_distance_without_wrap():
    som = SOMArea(2, SOMConfig(n_rows=4, n_cols=6))
    T = som.neighbourhood(0, 2.0)
    assert T[0] == 1.0
    assert T[1] == pytest.approx(np.exp(-1 / 8))
    assert T[6 + 1] == pytest.approx(np.exp(-2 / 8))  # diagonal neighbour (1, 1)
    assert T[5] == pytest.approx(np.exp(-25 / 8))  # far corner of the row: no wrap-around
    assert T[5] < T[1]


def test_update_step_moves_units_toward_the_input_by_alpha_T(rng):
    som = SOMArea(3, SOMConfig(n_rows=3, n_cols=3, neighbourhood_cutoff=0.0), dtype="float64")
    som.W[...] = rng.uniform(0, 1, som.W.shape)
    i = rng.uniform(0, 1, 3)
    before = som.W.copy()
    k = som.winner(i)
    sigma = 1.5
    expected = before.copy()
    for u in range(9):
        d2 = float(np.sum((som.grid_[u] - som.grid_[k]) ** 2))
        expected[u] += 0.01 * np.exp(-d2 / (2 * sigma**2)) * (i - before[u])
    assert som.update_step(i, sigma) == k
    np.testing.assert_allclose(som.W, expected, rtol=1e-12)


def test_neighbourhood_cutoff_leaves_far_units_untouched(rng):
    som = SOMArea(3, SOMConfig(n_rows=1, n_cols=12, neighbourhood_cutoff=1e-3), dtype="float64")
    som.W[...] = rng.uniform(0, 1, som.W.shape)
    before = som.W.copy()
    som.W[0] = [5.0, 5.0, 5.0]  # make unit 0 the winner
    before[0] = som.W[0]
    som.update_step(np.array([5.0, 5.0, 5.0]), sigma=1.0)
    # T(d) >= 1e-3 for d <= 3.7 units: units 0..3 move, 4.. do not
    moved = np.any(som.W != before, axis=1)
    assert list(np.flatnonzero(moved)) == [1, 2, 3]  # unit 0 is already at the input


def test_sigma_schedule_default_is_12_to_1_then_1_to_0_01():
    s = SigmaSchedule()(1001)
    assert s[0] == 12.0 and s[100] == pytest.approx(1.0) and s[-1] == pytest.approx(0.01)
    assert s[50] == pytest.approx(6.5)
    assert np.all(np.diff(s) < 0)
    custom = SigmaSchedule(((0.0, 3.0), (1.0, 1.0)))(3)
    np.testing.assert_allclose(custom, [3.0, 2.0, 1.0])


def test_som_orders_a_uniform_2d_input(rng):
    X = rng.uniform(0, 1, (6000, 2))
    som = SOMArea(2, SOMConfig(n_rows=10, n_cols=10, alpha=0.1, init_scale=1.0), seed=1)
    schedule = SigmaSchedule(((0.0, 5.0), (0.5, 1.0), (1.0, 0.3)))
    som.fit(X, schedule, n_samples=12000, progress=False)
    test = rng.uniform(0, 1, (1000, 2))
    assert som.topographic_error(test) < 0.1
    assert som.quantisation_error(test) < 0.08
    # a random map of the same inputs is far from ordered
    shuffled = SOMArea(2, SOMConfig(n_rows=10, n_cols=10), seed=1)
    shuffled.W[...] = som.W[np.random.default_rng(0).permutation(100)]
    assert shuffled.topographic_error(test) > 0.5


def test_fit_is_deterministic_per_seed(rng):
    X = rng.uniform(0, 1, (500, 6))
    cfg = SOMConfig(n_rows=5, n_cols=5)
    a = SOMArea(6, cfg, seed=2).fit(X, progress=False)
    b = SOMArea(6, cfg, seed=2).fit(X, progress=False)
    c = SOMArea(6, cfg, seed=3).fit(X, progress=False)
    np.testing.assert_array_equal(a.W, b.W)
    np.testing.assert_array_equal(a.winners_, b.winners_)
    assert not np.array_equal(a.W, c.W)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda s: s.update_step(np.ones(4), sigma=0.0), "sigma must be"),
        (lambda s: s.update_step(np.ones(4), sigma=-1.0), "sigma must be"),
        (lambda s: s.update_step(np.ones(4), sigma=1.0, alpha=-0.1), "alpha must be"),
        (lambda s: s.update_step(np.ones(2), sigma=1.0), r"i must have shape \(4,\)"),
        (lambda s: s.winner(np.array([1.0, np.nan, 0, 0])), "non-finite"),
        (lambda s: s.neighbourhood(99, 1.0), "not on the"),
        (lambda s: s.fit(np.ones((3, 5)), progress=False), "I must have shape"),
    ],
)
def test_bad_input_is_refused(call, match):
    som = SOMArea(4, SOMConfig(n_rows=3, n_cols=3))
    with pytest.raises(ValueError, match=match):
        call(som)


def test_weights_that_do_not_match_the_grid_are_refused():
    som = SOMArea(4, SOMConfig(n_rows=3, n_cols=3))
    som.W = np.zeros((10, 4), dtype=som.dtype)
    with pytest.raises(ValueError, match=r"3 x 3 grid over 4 inputs needs \(9, 4\)"):
        som.winner(np.ones(4))


@pytest.mark.parametrize(
    "changes",
    [
        {"sigma_knots": ((0.0, 12.0), (1.0, 0.0))},
        {"sigma_knots": ((0.1, 12.0), (1.0, 1.0))},
        {"sigma_knots": ((0.0, 12.0), (0.5, 2.0), (0.4, 1.0), (1.0, 0.5))},
        {"alpha": 0.0},
        {"neighbourhood_cutoff": 1.5},
    ],
)
def test_impossible_configurations_are_refused(changes):
    with pytest.raises(ValueError):
        SOMConfig(**changes)


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_weights_decaying_to_zero_are_flushed_not_left_subnormal(engine):
    som = SOMArea(2, SOMConfig(n_rows=2, n_cols=2, alpha=0.5, init_scale=0.0))
    som.W[:, 0] = 2e-38  # normal float32, just above the smallest normal number
    som.W[:, 1] = 1.0
    x = np.tile([0.0, 1.0], (3, 1))  # feature 0 always silent: its weights decay toward 0
    som.fit(x, SigmaSchedule(((0.0, 5.0), (1.0, 5.0))), engine=engine, progress=False)
    assert np.all(som.W[:, 0] == 0.0)
    assert np.all(som.W[:, 1] == 1.0)
