"""The claims protocol: sign-flip and equivalence tests over seeds, Holm, bounded intervals."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analyses.registry import REGISTRY, registry, section_values
from mirror_analysis.stats.claims import (
    Claim,
    equivalence_test,
    evaluate,
    headline,
    holm,
    interval,
    seeds_needed,
    sign_flip_test,
)


def _scipy_sign_flip(x: np.ndarray, alternative: str) -> float:
    res = stats.permutation_test(
        (x,),
        np.mean,
        permutation_type="samples",
        alternative=alternative,
        n_resamples=np.inf,
    )
    return float(res.pvalue)


@pytest.mark.parametrize("alternative", ["greater", "less", "two-sided"])
def test_sign_flip_p_values_equal_scipys_exact_permutation_test(alternative):
    rng = np.random.default_rng(3)
    for n in (3, 6, 10):
        x = rng.normal(0.3, 1.0, n)
        assert sign_flip_test(x, alternative) == pytest.approx(_scipy_sign_flip(x, alternative))


def test_sign_flip_floor_zero_spread_and_monte_carlo():
    assert sign_flip_test(np.ones(10)) == 2.0**-10
    assert sign_flip_test(np.zeros(6)) == 1.0  # the one convention at zero spread
    x = np.random.default_rng(0).normal(0.5, 1.0, 30)
    with pytest.raises(ValueError, match="pass rng"):
        sign_flip_test(x)
    p = sign_flip_test(x, rng=np.random.default_rng(1))
    assert p == pytest.approx(stats.ttest_1samp(x, 0, alternative="greater").pvalue, abs=0.01)
    assert p == sign_flip_test(x, rng=np.random.default_rng(1))
    with pytest.raises(ValueError, match="non-finite"):
        sign_flip_test([1.0, np.nan])


def test_equivalence_is_two_one_sided_tests():
    assert equivalence_test(np.zeros(10), 0.05) == 2.0**-10
    # a consistent effect of 0.1 is not equivalent to 0 within 0.05
    assert equivalence_test(np.full(10, 0.1), 0.05) == 1.0
    x = np.random.default_rng(2).normal(0.0, 0.01, 8)
    lower = sign_flip_test(x + 0.05, "greater")
    upper = sign_flip_test(x - 0.05, "less")
    assert equivalence_test(x, 0.05) == max(lower, upper)
    with pytest.raises(ValueError, match="margin must be a finite number > 0"):
        equivalence_test(x, 0.0)


def test_holm_against_a_hand_computation():
    p = np.array([0.01, 0.04, 0.03, np.nan, 0.005])
    adj = holm(p)
    np.testing.assert_allclose(adj[[4, 0, 2, 1]], [0.02, 0.03, 0.06, 0.06])
    assert np.isnan(adj[3])


def test_seeds_needed_for_a_holm_family():
    assert seeds_needed(0.05) == 5  # 1/32 < 0.05
    assert seeds_needed(0.05, 15) == 9  # 1/512 < 0.05 / 15 <= 1/256
    with pytest.raises(ValueError, match="family_size"):
        seeds_needed(0.05, 0)


def test_bounded_intervals_stay_in_their_range():
    rates = np.array([0.98, 1.0, 0.95, 1.0, 0.99])
    m, lo, hi = interval(rates, (0.0, 1.0))
    t_hi = interval(rates)[2]
    assert t_hi > 1.0  # the Student-t interval leaves the range
    assert 0 < lo < m < hi < 1 and m == pytest.approx(rates.mean())
    assert interval(np.ones(4), (0.0, 1.0)) == (1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="outside their declared range"):
        interval([0.5, 1.5], (0.0, 1.0))
    assert np.isnan(interval([0.3])[1])


def test_registry_is_declared_and_valid():
    claims = registry()
    assert len({c.key for c in claims}) == len(claims)
    kinds = {c.kind for c in claims}
    assert kinds == {"claim", "consistency check", "analogy"}
    # every "no motor action" statement is an equivalence test with a declared margin
    no_action = [c for c in claims if c.key.startswith("stim_mirror_no_action")]
    assert len(no_action) == 3
    assert all(c.test == "equivalence" and c.margin == 0.05 for c in no_action)
    with pytest.raises(ValueError, match="must say why"):
        Claim("k", "s", "q", "analogy", "m")
    with pytest.raises(ValueError, match="needs a margin"):
        Claim("k", "s", "q", "claim", "m", test="equivalence")
    with pytest.raises(ValueError, match="exactly its registered claims"):
        section_values(
            "probe_units", pd.DataFrame({"claim": ["most_mirror"], "seed": [0], "value": [1.0]})
        )
    assert set(REGISTRY) >= {"probe_units", "probe_stimulation", "probe_lesions"}


def test_evaluate_holm_corrects_within_kinds_and_counts_claims_only():
    claims = [
        Claim("a", "s", "q", "claim", "m"),
        Claim("b", "s", "q", "claim", "m", test="equivalence", margin=0.05),
        Claim("c", "s", "q", "claim", "m", null_value=0.5, bounds=(0.0, 1.0)),
        Claim("d", "s", "q", "consistency check", "m", why="by construction"),
    ]
    seeds = np.arange(10)
    values = pd.concat(
        [
            pd.DataFrame({"claim": "a", "seed": seeds, "value": 1.0 + 0.1 * seeds}),
            pd.DataFrame({"claim": "b", "seed": seeds, "value": 0.2}),  # an effect: not "none"
            pd.DataFrame({"claim": "c", "seed": seeds, "value": 0.9}),
            pd.DataFrame({"claim": "d", "seed": seeds, "value": 5.0}),
        ]
    )
    out = evaluate(claims, values).set_index("claim")
    assert out.loc["a", "p_value"] == 2**-10 and out.loc["a", "p_holm"] == 3 * 2**-10
    assert out.loc["b", "result"] == "fail" and out.loc["b", "p_value"] == 1.0
    assert out.loc["c", "result"] == "pass" and out.loc["c", "ci_high"] <= 1.0
    assert out.loc["d", "p_holm"] == 2**-10  # its own family of one
    assert headline(out.reset_index()).startswith("2 of 3 testable claims")
    few = evaluate(claims, values[values["seed"] < 4]).set_index("claim")
    assert (few.loc[["a", "b", "c"], "result"] == "needs >= 6 seeds").all()
    assert few.loc["d", "result"] == "needs >= 5 seeds"
    assert few["seeds_needed"].to_dict() == {"a": 6, "b": 6, "c": 6, "d": 5}
    nan = values.assign(value=np.where(values["claim"] == "a", np.nan, values["value"]))
    assert evaluate(claims, nan).set_index("claim").loc["a", "n"] == 0
    with pytest.raises(ValueError, match="not in the registry"):
        evaluate(claims, values.assign(claim="zz"))
    with pytest.raises(ValueError, match="two values for seed"):
        evaluate(claims, pd.concat([values, values]))


def test_paper_to_code_lists_the_registry():
    from pathlib import Path

    from analyses.registry import markdown

    doc = (Path(__file__).parents[1] / "docs" / "paper_to_code.md").read_text()
    block = doc.split("<!-- registry:start -->\n", 1)[1].split("\n<!-- registry:end -->", 1)[0]
    assert block == markdown()


def test_each_row_says_which_way_its_estimate_points_and_untestable_families_say_so():
    claims = [
        Claim("up", "s", "q", "claim", "m"),
        Claim("down", "s", "q", "claim", "m", null_value=0.5, bounds=(0.0, 1.0)),
        Claim("none", "s", "q", "claim", "m", test="equivalence", margin=0.05),
        Claim("big", "s", "q", "claim", "m", test="equivalence", margin=0.05),
        Claim("empty", "s", "q", "claim", "m"),
    ]
    one_seed = pd.DataFrame(
        {
            "claim": ["up", "down", "none", "big", "empty"],
            "seed": 0,
            "value": [0.3, 0.2, -0.01, 0.4, np.nan],
        }
    )
    out = evaluate(claims, one_seed).set_index("claim")
    assert out["direction"].to_dict() == {
        "up": "with the claim",
        "down": "against the claim",
        "none": "with the claim",  # inside the margin
        "big": "against the claim",  # outside it
        "empty": "undefined",
    }
    text = headline(out.reset_index())
    assert text.startswith("With 1 seed none of the paper's 5 claims can be tested")
    assert "needs >= 7 seeds" in text and "with the claim in 2 and against it in 2" in text
    assert "testable claims" not in text  # never a count of passes out of nothing
    assert Claim("z", "s", "q", "claim", "m").direction(0.0) == "undefined"
