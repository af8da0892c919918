"""The compiled training loops compute the same as the public one-step methods."""

from __future__ import annotations

import numpy as np
import pytest

from mirror_analysis.model.config import HMConfig, SOMConfig
from mirror_analysis.model.hm import HMArea
from mirror_analysis.model.som import SigmaSchedule, SOMArea

TOL = {"float64": {"rtol": 1e-9, "atol": 1e-12}, "float32": {"rtol": 2e-4, "atol": 2e-6}}


@pytest.mark.parametrize("dtype", ["float64", "float32"])
@pytest.mark.parametrize("grid", [(8, 8), (6, 7)])  # 42 units: the last block of rows is short
def test_hm_numba_loop_equals_the_one_step_methods(rng, dtype, grid):
    Z = rng.uniform(0, 2, (400, 20))
    scale = np.where(rng.random(400) < 0.2, 5.0, 1.0)
    cfg = HMConfig(n_rows=grid[0], n_cols=grid[1], eta=0.01)
    fast = HMArea(20, cfg, seed=4, dtype=dtype)
    slow = HMArea(20, cfg, seed=4, dtype=dtype)
    fast.fit(Z, scale, n_samples=600, engine="numba", chunk_size=128, progress=False)
    slow.fit(Z, scale, n_samples=600, engine="numpy", chunk_size=128, progress=False)
    np.testing.assert_allclose(fast.W_td, slow.W_td, **TOL[dtype])
    np.testing.assert_allclose(fast.W_bu, slow.W_bu, **TOL[dtype])
    np.testing.assert_allclose(
        fast.reconstruction_error_,
        slow.reconstruction_error_,
        rtol=1e-3 if dtype == "float32" else 1e-9,
    )
    assert not np.allclose(fast.W_td, HMArea(20, cfg, seed=4, dtype=dtype).W_td)


@pytest.mark.parametrize("dtype", ["float64", "float32"])
@pytest.mark.parametrize("cutoff", [0.0, 1e-9])
def test_som_numba_loop_equals_the_one_step_methods(rng, dtype, cutoff):
    X = rng.uniform(0, 1, (300, 30))
    cfg = SOMConfig(n_rows=6, n_cols=7, neighbourhood_cutoff=cutoff)
    schedule = SigmaSchedule(((0.0, 4.0), (0.3, 1.0), (1.0, 0.05)))
    fast = SOMArea(30, cfg, seed=9, dtype=dtype)
    slow = SOMArea(30, cfg, seed=9, dtype=dtype)
    fast.fit(X, schedule, engine="numba", chunk_size=64, progress=False)
    slow.fit(X, schedule, engine="numpy", chunk_size=64, progress=False)
    np.testing.assert_array_equal(fast.winners_, slow.winners_)
    np.testing.assert_allclose(fast.W, slow.W, **TOL[dtype])


def test_som_numba_winners_equal_numpy_over_a_long_stream(rng):
    # the paper's schedule over 4,000 steps in chunks that do not divide it: whole-map
    # updates, then shrinking neighbourhoods whose units carry their next distance along
    X = rng.uniform(0, 1, (1500, 40))
    cfg = SOMConfig(n_rows=8, n_cols=9)
    fast = SOMArea(40, cfg, seed=3, dtype="float64")
    slow = SOMArea(40, cfg, seed=3, dtype="float64")
    fast.fit(X, n_samples=4000, engine="numba", chunk_size=700, progress=False)
    slow.fit(X, n_samples=4000, engine="numpy", chunk_size=700, progress=False)
    np.testing.assert_array_equal(fast.winners_, slow.winners_)
    assert len(np.unique(fast.winners_[-1000:])) > cfg.n_units // 2
    np.testing.assert_allclose(fast.W, slow.W, **TOL["float64"])
