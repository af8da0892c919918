"""Lesions: ablation curves, class lesions, chance of the fully ablated network, bad input."""

from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, toy_pair
from matplotlib.figure import Figure
from scipy import stats

from mirror_analysis import MirrorNetwork
from mirror_analysis import lesions as L
from mirror_analysis.encoding import ACTIONS, WORDS
from mirror_analysis.experiments import states_from_demonstrations
from mirror_analysis.plots.lesions import plot_ablation_curves, plot_class_lesions
from mirror_analysis.statistics import CLAIM_COLUMNS


@pytest.fixture(scope="module")
def toy():
    return toy_pair(7, 600)


@pytest.fixture(scope="module")
def net(toy):
    return MirrorNetwork(tiny_network_config()).fit(toy[0], progress=False)


@pytest.fixture(scope="module")
def tests_(toy):
    states = states_from_demonstrations(toy[1], 100, np.random.default_rng(3))
    return states, toy[1]


@pytest.fixture(scope="module")
def curves(net, tests_):
    n = net.layout.n_hidden
    orders = {
        "random": L.random_orders(n, 4, np.random.default_rng(0)),
        "output-potent": L.ranked_order(L.output_potency(net)),
    }
    return L.ablation_curves(net, orders, [0.0, 0.1, 0.5, 1.0], *tests_)


def _score(frame: pd.DataFrame, test: str, behaviour: str = "all") -> pd.Series:
    rows = frame[(frame["test"] == test) & (frame["behaviour"] == behaviour)]
    return rows["value"]


# -- chance -----------------------------------------------------------------------------------
def test_ablating_every_unit_gives_chance(net, tests_):
    states, demos = tests_
    n = net.layout.n_hidden
    perf, rec = L.lesion_steps(net, {"all": np.arange(n)}, states, demos)
    # the outputs no longer depend on the input ...
    assert perf["student_action"].nunique() == 1
    assert rec["recognised"].nunique() == 1
    # ... they are the answers predicted from the weights alone ...
    action, word = L.ablated_answers(net)
    assert action == ACTIONS[0]
    assert perf["student_action"].iloc[0] == action
    assert rec["recognised"].iloc[0] == word
    # ... and they score the base rate of those answers
    scores = L.lesion_scores(perf, rec).drop(columns="lesion")
    chance = L.chance_levels(states, demos, action, word)
    np.testing.assert_allclose(scores["value"], chance["value"])
    base = 1000 * (1 - np.mean(states["teacher_action"] == action))
    assert _score(chance, "performance").item() == pytest.approx(base)
    assert _score(chance, "recognition").item() == pytest.approx(
        np.mean(demos["behaviour"] == word)
    )
    # a constant word is always right on its own behaviour and never on the others
    for w in WORDS:
        assert _score(chance, "recognition", w).item() == (1.0 if w == word else 0.0)


def test_intact_network_beats_chance(net, tests_):
    states, demos = tests_
    perf, rec = L.lesion_steps(net, {"intact": []}, states, demos)
    scores = L.lesion_scores(perf, rec)
    chance = L.chance_levels(states, demos, *L.ablated_answers(net))
    assert _score(scores, "performance").item() < 0.5 * _score(chance, "performance").item()
    assert _score(scores, "recognition").item() > _score(chance, "recognition").item() + 0.1


def test_lesion_scores_count_errors_per_1000_steps_and_accuracy():
    perf = pd.DataFrame(
        {
            "lesion": ["a"] * 4,
            "behaviour": ["go", "go", "lift", "lift"],
            "teacher_action": ["forward", "left", "left", "left"],
            "student_action": ["forward", "forward", "left", "left"],
        }
    )
    rec = pd.DataFrame(
        {"lesion": ["a"] * 3, "behaviour": ["go", "pick", "pick"], "correct": [1, 0, 1]}
    )
    out = L.lesion_scores(perf, rec)
    assert list(out.columns) == ["lesion", *L.SCORE_COLUMNS]
    assert _score(out, "performance", "go").item() == 500.0
    assert _score(out, "performance", "lift").item() == 0.0
    assert _score(out, "performance").item() == 250.0
    assert _score(out, "recognition", "pick").item() == 0.5
    assert _score(out, "recognition").item() == pytest.approx(2 / 3)
    assert list(out[out["test"] == "recognition"]["behaviour"]) == ["go", "pick", "all"]


# -- ablation curves --------------------------------------------------------------------------
def test_curves_start_intact_and_end_at_chance(net, tests_, curves):
    states, demos = tests_
    perf, rec = L.lesion_steps(net, {"intact": []}, states, demos)
    intact = L.lesion_scores(perf, rec).drop(columns="lesion")
    chance = L.chance_levels(states, demos, *L.ablated_answers(net))
    n_curves = 4 + 1
    for fraction, reference in ((0.0, intact), (1.0, chance)):
        at = curves[curves["fraction"] == fraction]
        assert len(at) == n_curves * len(reference)
        for (_, _), group in at.groupby(["order", "repeat"]):
            np.testing.assert_allclose(group["value"].to_numpy(), reference["value"].to_numpy())


def test_curve_shape_columns_and_ablated_counts(net, curves):
    assert list(curves.columns) == list(L.CURVE_COLUMNS)
    n = net.layout.n_hidden
    assert set(curves["order"]) == {"random", "output-potent"}
    assert sorted(curves.loc[curves["order"] == "random", "repeat"].unique()) == [0, 1, 2, 3]
    ks = curves.drop_duplicates("fraction").sort_values("fraction")["n_ablated"].tolist()
    assert ks == [0, round(0.1 * n), round(0.5 * n), n]
    # 4 fractions x (2 tests x 4 behaviour rows) per curve
    assert curves.groupby(["order", "repeat"]).size().unique().tolist() == [4 * 8]
    # random orders differ from each other in the middle of the curve
    middle = curves[(curves["order"] == "random") & (curves["fraction"] == 0.5)]
    assert _score(middle, "performance").nunique() > 1


def test_output_potent_order_harms_performance_faster_than_random(curves):
    # at 10 % the output-potent order does more harm than a random order does on average ...
    first = curves[(curves["fraction"] == 0.1) & (curves["behaviour"] == "all")]
    first = first[first["test"] == "performance"]
    potent = first.loc[first["order"] == "output-potent", "value"].item()
    assert potent > first.loc[first["order"] == "random", "value"].mean()
    # ... and over the whole curve it does more harm than every random order
    auc = L.curve_auc(curves)
    perf = auc[(auc["test"] == "performance") & (auc["behaviour"] == "all")]
    assert (
        perf.loc[perf["order"] == "output-potent", "auc"].item()
        > perf.loc[perf["order"] == "random", "auc"].max()
    )


def test_curve_auc_is_the_mean_height():
    frame = pd.DataFrame(
        {
            "order": "o",
            "repeat": 0,
            "fraction": [0.0, 0.5, 1.0],
            "n_ablated": [0, 1, 2],
            "test": "performance",
            "behaviour": "all",
            "metric": "errors_per_1000",
            "value": [0.0, 100.0, 100.0],
            "n": 10,
        }
    )
    assert L.curve_auc(frame)["auc"].item() == pytest.approx(75.0)


# -- class lesions ----------------------------------------------------------------------------
def test_class_lesions_with_size_matched_random_controls(net, tests_):
    states, demos = tests_
    potent = L.ranked_order(L.output_potency(net))[:10]
    out = L.class_lesions(
        net,
        {"potent": potent, "empty": []},
        states,
        demos,
        n_random=3,
        rng=np.random.default_rng(1),
    )
    assert list(out.columns) == ["kind", "lesion", "repeat", "n_units", *L.SCORE_COLUMNS]
    assert set(out["kind"]) == {"intact", "class", "random"}
    rnd = out[(out["kind"] == "random") & (out["lesion"] == "potent")]
    assert sorted(rnd["repeat"].unique()) == [0, 1, 2]
    assert set(rnd["n_units"]) == {10}
    intact = _score(out[out["kind"] == "intact"], "performance").item()
    empty = _score(out[(out["kind"] == "class") & (out["lesion"] == "empty")], "performance")
    assert empty.item() == intact
    # the output-potent units matter more than random ones of the same number
    cls = _score(out[(out["kind"] == "class") & (out["lesion"] == "potent")], "performance")
    assert cls.item() > _score(rnd, "performance").mean()
    again = L.class_lesions(
        net,
        {"potent": potent, "empty": []},
        states,
        demos,
        n_random=3,
        rng=np.random.default_rng(1),
    )
    pd.testing.assert_frame_equal(out, again)


def test_random_lesions_draw_distinct_units_of_the_given_size(net, tests_):
    states, demos = tests_
    out = L.random_lesions(net, {"a": 5, "b": 0}, 2, states, demos, np.random.default_rng(0))
    assert set(out["n_units"]) == {0, 5}
    assert out.groupby("lesion")["repeat"].nunique().to_dict() == {"a": 2, "b": 2}


# -- orders and unit properties ---------------------------------------------------------------
def test_orders_are_permutations_with_the_class_first():
    rng = np.random.default_rng(0)
    order = L.class_first_order([7, 2, 5], 10, rng=rng)
    assert sorted(order) == list(range(10))
    assert set(order[:3]) == {2, 5, 7}
    scored = L.class_first_order([1, 3], 5, scores=[0, 1, 2, 3, 4])
    assert scored.tolist() == [3, 1, 4, 2, 0]
    assert L.ranked_order([1.0, 3.0, 3.0, 0.0]).tolist() == [1, 2, 0, 3]
    assert L.ranked_order([1.0, 3.0, 0.0], descending=False).tolist() == [2, 0, 1]
    perms = L.random_orders(6, 3, np.random.default_rng(1))
    assert perms.shape == (3, 6)
    assert all(sorted(p) == list(range(6)) for p in perms)
    np.testing.assert_array_equal(perms, L.random_orders(6, 3, np.random.default_rng(1)))


def test_output_potency_is_the_norm_of_the_motor_weights(net):
    w = net.hm.W_td[net.layout.motor].astype(np.float64)
    potency = L.output_potency(net)
    assert potency.shape == (net.layout.n_hidden,)
    np.testing.assert_allclose(potency, np.sqrt((w**2).sum(axis=0)))


def test_selectivity_index_of_hand_built_units():
    labels = np.array(["a", "a", "b", "b", "c", "c"])
    activity = np.array(
        [
            [1.0, 1.0, 0.0, 2.0],
            [1.0, 1.0, 0.0, 2.0],
            [0.0, 1.0, 0.0, 1.0],
            [0.0, 1.0, 0.0, 1.0],
            [0.0, 1.0, 0.0, 1.0],
            [0.0, 1.0, 0.0, 1.0],
        ]
    )
    si = L.selectivity_index(activity, labels)
    # one class only -> 1; flat -> 0; silent -> 0; mean 2 vs rest 1 -> 1/3
    np.testing.assert_allclose(si, [1.0, 0.0, 0.0, 1 / 3])


def test_paired_test_matches_scipy_and_handles_no_spread():
    x, y = np.array([3.0, 5.0, 4.0, 6.0]), np.array([1.0, 2.0, 2.5, 2.0])
    res = L.paired_test(x, y, "greater")
    ref = stats.ttest_rel(x, y, alternative="greater")
    assert res["statistic"] == pytest.approx(ref.statistic)
    assert res["p_value"] == pytest.approx(ref.pvalue)
    d = x - y
    assert res["effect_size"] == pytest.approx(d.mean() / d.std(ddof=1))
    flat = L.paired_test([2.0, 2.0], [1.0, 1.0], "greater")
    assert flat["p_value"] == 0.0 and flat["statistic"] == np.inf
    assert L.paired_test([2.0, 2.0], [1.0, 1.0], "less")["p_value"] == 1.0


def test_damage_is_zero_intact_and_one_at_chance():
    np.testing.assert_allclose(L.damage([100.0, 400.0, 250.0], 100.0, 400.0), [0.0, 1.0, 0.5])
    np.testing.assert_allclose(L.damage(0.5, 0.9, 0.3), 2 / 3)
    assert np.isnan(L.damage(1.0, 2.0, 2.0))


# -- plots ----------------------------------------------------------------------------------
def test_lesion_plots_return_figures(net, tests_, curves):
    chance = L.chance_levels(*tests_, *L.ablated_answers(net))
    fig = plot_ablation_curves(curves, chance=chance)
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    classes = L.class_lesions(
        net, {"a": [0, 1, 2]}, *tests_, n_random=2, rng=np.random.default_rng(0)
    )
    fig = plot_class_lesions(classes, chance=chance)
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    with pytest.raises(ValueError, match="lacks columns"):
        plot_ablation_curves(curves.drop(columns="order"))
    with pytest.raises(ValueError, match="behaviour 'fly'"):
        plot_class_lesions(classes, behaviour="fly")


# -- bad input --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("fractions", "message"),
    [
        ([0.0, 1.5], r"must lie in \[0, 1\], got 1.5"),
        ([-0.1, 0.5], r"must lie in \[0, 1\], got -0.1"),
        ([0.0, np.nan], "non-finite"),
        ([0.5, 0.2], "strictly increasing"),
        ([], "non-empty"),
        ("abc", "numeric"),
    ],
)
def test_bad_fractions_are_refused(net, tests_, fractions, message):
    orders = {"random": L.random_orders(net.layout.n_hidden, 1, np.random.default_rng(0))}
    with pytest.raises(ValueError, match=message):
        L.ablation_curves(net, orders, fractions, *tests_)


@pytest.mark.parametrize(
    ("order", "message"),
    [
        ([], "is empty"),
        (np.arange(143), r"must have shape \(144,\)"),
        (np.r_[np.arange(143), 500], "unknown unit 500"),
        (np.r_[np.arange(143), -1], "unknown unit -1"),
        (np.r_[np.arange(143), 0], "unit 0 appears 2 times and 1 units are missing"),
        (np.r_[np.arange(143.0), np.nan], "non-finite"),
        (np.r_[np.arange(143.0), 143.5], "integer unit indices"),
        (["a"] * 144, "integer unit indices"),
    ],
)
def test_bad_orders_are_refused(net, tests_, order, message):
    with pytest.raises(ValueError, match=message):
        L.ablation_curves(net, {"o": order}, [0.0, 1.0], *tests_)


def test_other_bad_input_is_refused(net, tests_):
    states, demos = tests_
    with pytest.raises(ValueError, match="non-empty mapping"):
        L.ablation_curves(net, {}, [0.0, 1.0], states, demos)
    with pytest.raises(ValueError, match="out of range for 144 units"):
        L.lesion_steps(net, {"a": [3, 144]}, states, demos)
    with pytest.raises(ValueError, match="non-finite"):
        L.lesion_steps(net, {"a": [3.0, np.nan]}, states, demos)
    with pytest.raises(ValueError, match="reserved"):
        L.class_lesions(
            net, {"intact": [1]}, states, demos, n_random=1, rng=np.random.default_rng()
        )
    with pytest.raises(ValueError, match=r"rng must be a numpy\.random\.Generator"):
        L.random_lesions(net, {"a": 3}, 1, states, demos, rng=0)
    with pytest.raises(ValueError, match="more than the 144 HM units"):
        L.random_lesions(net, {"a": 145}, 1, states, demos, np.random.default_rng())
    with pytest.raises(ValueError, match="n_repeats must be an integer >= 1"):
        L.random_lesions(net, {"a": 3}, 0, states, demos, np.random.default_rng())
    with pytest.raises(ValueError, match="at least two classes"):
        L.selectivity_index(np.ones((3, 2)), ["a", "a", "a"])
    with pytest.raises(ValueError, match=r"labels must have shape \(3,\)"):
        L.selectivity_index(np.ones((3, 2)), ["a", "b"])
    with pytest.raises(ValueError, match="non-finite"):
        L.selectivity_index(np.full((2, 2), np.nan), ["a", "b"])
    with pytest.raises(ValueError, match="unknown action 'fly'"):
        L.chance_levels(states, demos, "fly", "go")
    with pytest.raises(ValueError, match="at least two pairs"):
        L.paired_test([1.0], [0.0])
    with pytest.raises(ValueError, match="unknown alternative"):
        L.paired_test([1.0, 2.0], [0.0, 0.0], "bigger")
    with pytest.raises(ValueError, match="needs rng= "):
        L.class_first_order([1], 4)
    with pytest.raises(ValueError, match="MirrorNetwork"):
        L.output_potency(object())


# -- the report section -----------------------------------------------------------------------
CLAIM_KEYS = list(CLAIM_COLUMNS)


def _seed_frames(net, tests_, seed):
    """The per-seed frames of analyses.probe_lesions, from explicit unit sets."""
    from mirror_analysis.classify import motor_receptive_fields

    states, demos = tests_
    n = net.layout.n_hidden
    rng = np.random.default_rng(seed)
    potent = L.ranked_order(L.output_potency(net))
    sets = {
        "mirror": potent[40:80],
        "motor": potent[:20],
        "motor_rf": np.flatnonzero(motor_receptive_fields(net).any(axis=0)),
    }
    orders = {
        "random": L.random_orders(n, 2, rng),
        "output-potent": potent,
        "motor first": L.class_first_order(sets["motor"], n, rng=rng),
    }
    curves = L.ablation_curves(net, orders, [0.0, 0.2, 1.0], states, demos)
    curves.insert(1, "kind", np.where(curves["order"] == "random", "random", "targeted"))
    classes = L.class_lesions(net, sets, states, demos, n_random=2, rng=rng)
    paths = L.path_lesions(
        net, {"motor_rf": sets["motor_rf"], "motor": sets["motor"]}, states, n_random=2, rng=rng
    )
    chance = L.chance_levels(states, demos, *L.ablated_answers(net))
    frames = {"curves": curves, "classes": classes, "paths": paths, "chance": chance}
    return {f"probe_lesions_{k}": v.assign(seed=seed) for k, v in frames.items()}


def test_probe_lesions_section_reports_claims_from_the_numbers(net, tests_, tmp_path):
    from analyses import probe_lesions
    from analyses.report import Report

    other = MirrorNetwork(tiny_network_config().replace(seed=4)).fit(
        toy_pair(7, 600)[0], progress=False
    )
    parts = [_seed_frames(net, tests_, 0), _seed_frames(other, tests_, 1)]
    frames = {k: pd.concat([p[k] for p in parts], ignore_index=True) for k in parts[0]}
    findings = probe_lesions.section(Report(tmp_path), frames)
    claims = findings["claims_probe_lesions"]
    assert len(claims) == 4
    for row in claims:
        assert list(row) == CLAIM_KEYS
        # a seed whose intact network is already at chance is left out, and the test says so
        undefined = re.search(r"undefined in (\d+) seed", row["test"])
        assert row["n"] == 2 - (int(undefined.group(1)) if undefined else 0)
        if row["n"] >= 2:
            assert 0.0 <= row["p_value"] <= 1.0 and row["result"] in ("pass", "fail")
        else:
            assert np.isnan(row["p_value"]) and row["result"] == "needs >= 2 seeds"
    text = (tmp_path / "probe_lesions.md").read_text()
    assert "where every curve ends." in text
    assert (tmp_path / "figures" / "probe_lesions_curves.png").exists()
    assert (tmp_path / "tables" / "probe_lesions_classes.csv").exists()
