"""Intervals over seeds: Student-t, percentile bootstrap and the tidy summary."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from mirror_analysis.statistics import (
    bootstrap_ci,
    claim_row,
    is_testable,
    mean_ci,
    result_phrase,
    seeds_needed,
    summarise,
)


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


def test_bootstrap_is_reproducible_and_covers_the_mean(rng):
    values = np.random.default_rng(3).normal(5.0, 1.0, size=40)
    a = bootstrap_ci(values, rng=np.random.default_rng(1))
    b = bootstrap_ci(values, rng=np.random.default_rng(1))
    assert a == b
    est, low, high = a
    assert est == pytest.approx(values.mean()) and low < est < high
    # the percentile interval of the mean is close to the t interval for normal data
    _, tl, th = mean_ci(values)
    assert abs(low - tl) < 0.15 and abs(high - th) < 0.15
    # a statistic without an axis argument goes through the slow path, same result type
    med = bootstrap_ci(values, statistic=lambda s: float(np.median(s)), n_boot=200, rng=rng)
    assert med[1] < med[0] < med[2]


def test_bootstrap_refuses_bad_input(rng):
    with pytest.raises(ValueError, match="n_boot"):
        bootstrap_ci([1.0, 2.0], n_boot=0, rng=rng)
    with pytest.raises(ValueError, match="confidence"):
        bootstrap_ci([1.0, 2.0], confidence=1.5, rng=rng)
    with pytest.raises(ValueError, match="Generator"):
        bootstrap_ci([1.0, 2.0], rng=0)
    est, low, high = bootstrap_ci([4.0], rng=rng)
    assert est == 4.0 and np.isnan(low) and np.isnan(high)


def test_seeds_needed_is_the_fewest_seeds_an_exact_test_can_reach_alpha_with():
    assert seeds_needed(0.05, 0.5) == 5  # one-sided sign flip: 1/32 < 0.05 <= 1/16
    assert seeds_needed(0.05, 0.5, 2.0) == 6  # two-sided: 2/64 < 0.05 <= 2/32
    assert seeds_needed(0.001, 0.5) == 10  # 1/1024
    assert seeds_needed(0.05, 1 / 8) == 2  # binomial against 1 in 8: 1/64 < 0.05 <= 1/8
    with pytest.raises(ValueError, match=r"floor_per_seed=1\.5"):
        seeds_needed(0.05, 1.5)


def test_a_claim_with_too_few_seeds_says_so_instead_of_failing():
    row = dict(statistic=1.0, effect_size=0.5, effect_measure="m", alpha=0.05)
    tested = claim_row("c", "t", p_value=0.5, n=5, min_n=5, **row)
    assert tested["result"] == "fail" and is_testable(tested["result"])
    short = claim_row("c", "t", p_value=0.5, n=4, min_n=5, **row)
    assert short["result"] == "needs >= 5 seeds" and not is_testable(short["result"])
    # even a small p-value cannot make a row with too few seeds a pass
    assert claim_row("c", "t", p_value=0.01, n=1, min_n=2, **row)["result"] == "needs >= 2 seeds"
    assert claim_row("c", "t", p_value=0.01, n=1, **row)["result"] == "pass"
    assert [result_phrase(r) for r in ("pass", "fail", short["result"])] == [
        "passed",
        "failed",
        "needs >= 5 seeds",
    ]
