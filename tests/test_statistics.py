"""Intervals over seeds: Student-t, percentile bootstrap and the tidy summary."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from mirror_analysis.stats.summary import mean_ci, summarise


def test_mean_ci_matches_the_t_interval_by_hand():
    values = [1.0, 2.0, 3.0, 4.0]
    m, low, high = mean_ci(values, 0.95)
    half = stats.t.ppf(0.975, 3) * np.std(values, ddof=1) / 2.0  # sqrt(4) = 2
    assert m == pytest.approx(2.5)
    assert (low, high) == pytest.approx((2.5 - half, 2.5 + half))
    _, low90, high90 = mean_ci(values, 0.90)
    assert low < low90 < high90 < high  # a lower confidence gives a narrower interval


def test_one_seed_has_nan_bounds_and_constant_values_a_zero_width_interval():
    m, low, high = mean_ci([3.0])
    assert m == 3.0 and np.isnan(low) and np.isnan(high)
    assert mean_ci([2.0, 2.0, 2.0]) == (2.0, 2.0, 2.0)


@pytest.mark.parametrize(
    ("values", "confidence", "match"),
    [
        ([], 0.95, "empty"),
        ([1.0, np.nan], 0.95, "non-finite"),
        ([1.0, 2.0], 1.0, "confidence"),
        ([1.0, 2.0], 0.0, "confidence"),
        (["a"], 0.95, "numeric"),
    ],
)
def test_mean_ci_refuses_bad_input(values, confidence, match):
    with pytest.raises(ValueError, match=match):
        mean_ci(values, confidence)


def test_summarise_gives_one_row_per_group_with_the_documented_columns():
    data = pd.DataFrame(
        {
            "seed": [0, 1, 2, 0, 1, 2, 0],
            "behaviour": ["go"] * 3 + ["pick"] * 3 + ["lift"],
            "errors": [10.0, 12.0, 14.0, 50.0, 50.0, 50.0, 7.0],
        }
    )
    out = summarise(data, "errors", ["behaviour"])
    assert list(out.columns) == ["behaviour", "mean", "ci_low", "ci_high", "sd", "n"]
    go = out.set_index("behaviour").loc["go"]
    assert go["mean"] == pytest.approx(12.0) and go["sd"] == pytest.approx(2.0)
    assert go["n"] == 3 and go["ci_low"] < 12.0 < go["ci_high"]
    pick = out.set_index("behaviour").loc["pick"]
    assert pick["ci_low"] == pick["ci_high"] == 50.0
    lift = out.set_index("behaviour").loc["lift"]
    assert lift["n"] == 1 and np.isnan(lift["sd"]) and np.isnan(lift["ci_low"])
    overall = summarise(data, "errors", [])
    assert len(overall) == 1 and overall["n"].item() == 7
    with pytest.raises(ValueError, match="lacks columns"):
        summarise(data, "accuracy", ["behaviour"])
    with pytest.raises(ValueError, match="no rows"):
        summarise(data.iloc[:0], "errors", ["behaviour"])
