"""Lesions: chance, ablation curves, double dissociations with ground truth, field lesions."""

from __future__ import annotations

import copy
import dataclasses
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, toy_pair
from matplotlib.figure import Figure

from mirror_analysis import MirrorNetwork
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.plots.lesions import (
    plot_ablation_curves,
    plot_class_lesions,
    plot_dissociation,
    plot_field_lesions,
)
from mirror_analysis.probing import lesions as L
from mirror_analysis.probing.units.motor_fields import motor_receptive_fields
from mirror_analysis.reproduction.table1 import states_from_demonstrations


@pytest.fixture(scope="module")
def toy():
    return toy_pair(7, 600)


@pytest.fixture(scope="module")
def net(toy):
    """The tiny hierarchy trained on 20,000 examples per layer: with the 8,000 of
    ``tiny_network_config`` and the sleep code's Binomial(N, 1/11) draws, its recognition
    stays at chance in 4 of 4 toy seeds (0.63-0.72 with 20,000), and these tests need a
    network that has learnt both tests."""
    cfg = tiny_network_config()
    training = dataclasses.replace(cfg.training, hm_samples=20_000, som_samples=20_000)
    return MirrorNetwork(cfg.replace(training=training)).fit(toy[0], progress=False)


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


# -- set lesions: the double dissociation, with ground truth ---------------------------------
N_STUB = 100
#: Set A harms performance only, set B recognition only, set C neither.
SET_A, SET_B, SET_C = np.arange(0, 10), np.arange(10, 30), np.arange(30, 40)
STUB_INTACT = {"performance": 100.0, "recognition": 0.9}
STUB_CHANCE = {"performance": 600.0, "recognition": 0.4}


def stub_score(units: np.ndarray) -> pd.DataFrame:
    """A stand-in scorer: each lesioned unit of A moves performance 1/|A| of the way from
    intact to chance, each of B moves recognition 1/|B| of the way; nothing else matters."""
    units = np.asarray(units)
    hit_a = np.isin(units, SET_A).sum() / SET_A.size
    hit_b = np.isin(units, SET_B).sum() / SET_B.size
    value = {
        t: STUB_INTACT[t] + share * (STUB_CHANCE[t] - STUB_INTACT[t])
        for t, share in (("performance", hit_a), ("recognition", hit_b))
    }
    return pd.DataFrame(
        {
            "test": list(L.TESTS),
            "behaviour": "all",
            "metric": [L.METRICS[t] for t in L.TESTS],
            "value": [value[t] for t in L.TESTS],
            "n": 100,
        }
    )


STUB_CHANCE_FRAME = pd.DataFrame(
    {"test": list(STUB_CHANCE), "behaviour": "all", "value": list(STUB_CHANCE.values())}
)


def stub_deficits(sets, seed=0, matched=None, n_random=5):
    out = L.set_lesions(
        stub_score,
        sets,
        N_STUB,
        n_random=n_random,
        rng=np.random.default_rng(seed),
        matched=matched,
    )
    return L.lesion_deficits(out.assign(seed=seed), STUB_CHANCE_FRAME.assign(seed=seed), ["seed"])


def test_a_performance_only_lesion_dissociates_by_plus_one_and_a_recognition_only_by_minus_one():
    d = stub_deficits({"A": SET_A, "B": SET_B, "C": SET_C})
    whole = d[d["kind"] == "class"].set_index("lesion")
    assert whole.loc["A", "performance_deficit"] == pytest.approx(1.0)
    assert whole.loc["A", "recognition_deficit"] == pytest.approx(0.0)
    assert whole.loc["A", "dissociation"] == pytest.approx(1.0)
    assert whole.loc["B", "dissociation"] == pytest.approx(-1.0)
    assert whole.loc["C", "dissociation"] == pytest.approx(0.0)
    # random sets of 10 of 100 units hit A and B in proportion: no dissociation on average
    rnd = d[(d["kind"] == "random") & (d["lesion"] == "A")]
    assert len(rnd) == 5 and abs(rnd["dissociation"].mean()) < 0.3
    # the class x test interaction against size-matched random lesions
    a = L.control_difference(d, "A").item()
    b = L.control_difference(d, "B").item()
    c = L.control_difference(d, "C").item()
    assert 0.7 < a < 1.3 and -1.3 < b < -0.7 and abs(c) < 0.3


def test_the_larger_class_is_compared_in_subsets_of_the_smaller_size():
    # canonical = A (10 units, performance only); mirror = B (20 units, recognition only):
    # every 10-unit subset of B moves recognition exactly half way, so its dissociation is
    # -0.5 and canonical - mirror = 1 - (-0.5)
    sets = {"canonical": SET_A, "mirror": SET_B}
    d = stub_deficits(sets, matched=("canonical", "mirror"))
    sub = d[d["kind"] == "matched"]
    assert set(sub["lesion"]) == {"mirror"} and set(sub["n_units"]) == {10} and len(sub) == 5
    assert L.matched_difference(d, "canonical", "mirror").item() == pytest.approx(1.5)
    assert L.matched_difference(d, "mirror", "canonical").item() == pytest.approx(-1.5)
    # swapped roles: the canonical class is the larger one and is subsampled
    d = stub_deficits({"canonical": SET_B, "mirror": SET_A}, matched=("canonical", "mirror"))
    assert set(d.loc[d["kind"] == "matched", "lesion"]) == {"canonical"}
    assert L.matched_difference(d, "canonical", "mirror").item() == pytest.approx(-1.5)
    # equal sizes: no subsets, the whole classes are compared
    d = stub_deficits({"canonical": SET_A, "mirror": SET_C}, matched=("canonical", "mirror"))
    assert "matched" not in set(d["kind"])
    assert L.matched_difference(d, "canonical", "mirror").item() == pytest.approx(1.0)
    # an empty class: undefined
    d = stub_deficits({"canonical": [], "mirror": SET_B}, matched=("canonical", "mirror"))
    assert np.isnan(L.matched_difference(d, "canonical", "mirror").item())
    assert np.isnan(L.control_difference(d, "canonical").item())


def test_registry_values_of_the_section_from_a_stub(tmp_path):
    from analyses import probe_lesions as P

    parts = []
    for seed in (0, 1, 2):
        sets = {P.MOTOR_RF: SET_A, P.CANONICAL: SET_A, P.MIRROR: SET_B}
        parts.append(stub_deficits(sets, seed=seed, matched=P.MATCHED))
    deficits = pd.concat(parts, ignore_index=True)
    # fields: each field's lesion costs its own action 500 errors per 1000, the others 100
    rows = [
        {"seed": s, "field": f, "action": a, "deficit": 500.0 if f == a else 100.0}
        for s in (0, 1, 2)
        for f in ACTIONS
        for a in ACTIONS
    ]
    values = P.claim_values(deficits, pd.DataFrame(rows), [0, 1, 2])
    got = values.set_index(["claim", "seed"])["value"]
    assert len(values) == 9
    for seed in (0, 1, 2):
        assert 0.7 < got["lesion_rf_dissociation", seed] < 1.3
        assert got["lesion_canonical_dissociation", seed] == pytest.approx(1.5)
        assert got["lesion_rf_action_specific", seed] == pytest.approx(400.0)
    # a seed missing from the field table gets NaN, not a shifted value
    values = P.claim_values(deficits, pd.DataFrame(rows[:32]), [0, 1, 2])
    spec = values[values["claim"] == "lesion_rf_action_specific"].set_index("seed")["value"]
    assert np.isnan(spec[2]) and spec[0] == pytest.approx(400.0)


def test_deficits_by_hand():
    lesions = pd.DataFrame(
        {
            "kind": ["intact", "intact", "class", "class"],
            "lesion": ["intact", "intact", "x", "x"],
            "repeat": 0,
            "n_units": [0, 0, 5, 5],
            "test": ["performance", "recognition"] * 2,
            "behaviour": "all",
            "value": [100.0, 0.9, 350.0, 0.8],
        }
    )
    chance = pd.DataFrame(
        {"test": ["performance", "recognition"], "behaviour": "all", "value": [600.0, 0.4]}
    )
    d = L.lesion_deficits(lesions, chance)
    assert len(d) == 1
    row = d.iloc[0]
    assert row["performance_deficit"] == pytest.approx(0.5)  # 250 of 500
    assert row["recognition_deficit"] == pytest.approx(0.2)  # 0.1 of 0.5
    assert row["dissociation"] == pytest.approx(0.3)
    # an intact network already at chance: undefined
    at_chance = chance.assign(value=[100.0, 0.4])
    assert np.isnan(L.lesion_deficits(lesions, at_chance).iloc[0]["performance_deficit"])
    with pytest.raises(ValueError, match="no 'intact' rows"):
        L.lesion_deficits(lesions[lesions["kind"] != "intact"], chance)


def test_damage_is_zero_intact_and_one_at_chance():
    np.testing.assert_allclose(L.damage([100.0, 400.0, 250.0], 100.0, 400.0), [0.0, 1.0, 0.5])
    np.testing.assert_allclose(L.damage(0.5, 0.9, 0.3), 2 / 3)
    assert np.isnan(L.damage(1.0, 2.0, 2.0))


def test_set_lesions_on_a_network_with_size_matched_random_controls(net, tests_):
    states, demos = tests_
    potent = L.ranked_order(L.output_potency(net))[:10]
    out = L.class_lesions(
        net,
        {"potent": potent, "empty": [], "other": potent[:4]},
        states,
        demos,
        n_random=3,
        rng=np.random.default_rng(1),
        matched=("potent", "other"),
    )
    assert list(out.columns) == list(L.SET_COLUMNS)
    assert set(out["kind"]) == {"intact", "class", "random", "matched"}
    rnd = out[(out["kind"] == "random") & (out["lesion"] == "potent")]
    assert sorted(rnd["repeat"].unique()) == [0, 1, 2]
    assert set(rnd["n_units"]) == {10}
    assert set(out.loc[out["kind"] == "matched", "n_units"]) == {4}
    intact = _score(out[out["kind"] == "intact"], "performance").item()
    empty = _score(out[(out["kind"] == "class") & (out["lesion"] == "empty")], "performance")
    assert empty.item() == intact
    # the output-potent units matter more than random ones of the same number
    cls = _score(out[(out["kind"] == "class") & (out["lesion"] == "potent")], "performance")
    assert cls.item() > _score(rnd, "performance").mean()


def test_the_scorer_matches_the_protocols(net, tests_):
    states, demos = tests_
    scorer = L.Scorer(net, states, demos)
    sets = {"intact": [], "some": [0, 5, 17, 60], "half": np.arange(0, 144, 2)}
    perf, rec = L.lesion_steps(net, sets, states, demos)
    reference = L.lesion_scores(perf, rec)
    for name, units in sets.items():
        got = scorer(np.asarray(units, dtype=np.int64))
        want = reference[reference["lesion"] == name].drop(columns="lesion")
        pd.testing.assert_frame_equal(got, want.reset_index(drop=True), check_dtype=False)
    # scores handed in are used as they are
    fake = reference[reference["lesion"] == "some"].drop(columns="lesion").assign(value=-1.0)
    scorer.add([1, 2], fake)
    assert (scorer(np.array([2, 1]))["value"] == -1.0).all()


def test_random_lesions_draw_distinct_units_of_the_given_size(net, tests_):
    states, demos = tests_
    out = L.random_lesions(net, {"a": 5, "b": 0}, 2, states, demos, np.random.default_rng(0))
    assert set(out["n_units"]) == {0, 5}
    assert out.groupby("lesion")["repeat"].nunique().to_dict() == {"a": 2, "b": 2}
    seen = []
    out = L.draw_lesions(
        lambda u: seen.append(u) or stub_score(u),
        {"p": ([3, 4, 5, 6], 3)},
        4,
        np.random.default_rng(2),
    )
    assert all(len(set(u)) == 3 and set(u) <= {3, 4, 5, 6} for u in seen)
    assert len({tuple(u) for u in seen}) > 1


# -- per-field lesions -------------------------------------------------------------------------
def test_action_errors_and_the_4x4_table_by_hand():
    perf = pd.DataFrame(
        {
            "teacher_action": ["forward"] * 4 + ["left"] * 2,
            "student_action": ["forward", "left", "forward", "forward", "left", "right"],
        }
    )
    out = L.action_errors(perf).set_index("action")
    assert out.loc["forward", "errors_per_1000"] == 250.0 and out.loc["forward", "n"] == 4
    assert out.loc["left", "errors_per_1000"] == 500.0
    assert np.isnan(out.loc["right", "errors_per_1000"]) and out.loc["right", "n"] == 0
    errors = pd.DataFrame(
        [
            {"field": f, "action": a, "errors_per_1000": base + (300.0 if f == a else 20.0)}
            for f in ACTIONS
            for a, base in zip(ACTIONS, (100.0, 50.0, 0.0, 10.0), strict=True)
        ]
        + [
            {"field": "intact", "action": a, "errors_per_1000": base}
            for a, base in zip(ACTIONS, (100.0, 50.0, 0.0, 10.0), strict=True)
        ]
    )
    deficits = L.action_deficits(errors)
    assert set(deficits["field"]) == set(ACTIONS)
    spec = L.action_specificity(deficits).iloc[0]
    assert spec["diagonal"] == pytest.approx(300.0) and spec["off_diagonal"] == pytest.approx(20.0)
    assert spec["value"] == pytest.approx(280.0)
    # an empty field (NaN row) is left out, not counted as 0
    with_nan = deficits.copy()
    with_nan.loc[with_nan["field"] == "left", "deficit"] = np.nan
    assert L.action_specificity(with_nan).iloc[0]["value"] == pytest.approx(280.0)


def carved_network(net):
    """The trained network with the motor rows of ``W_td`` cut down to disjoint fields:
    each HM unit drives only the motor unit it drives most, and only if it is in that
    unit's receptive field. So each field carries its own action and nothing else."""
    out = copy.deepcopy(net)
    mask = motor_receptive_fields(net)
    w = np.asarray(out.hm.W_td)
    motor = w[out.layout.motor].copy()
    owner = np.argmax(motor, axis=0)
    fields = mask & (owner[None, :] == np.arange(len(ACTIONS))[:, None])
    w[out.layout.motor] = np.where(fields, motor, 0.0)
    return out, fields


def _table(deficits):
    return deficits.pivot(index="field", columns="action", values="deficit").loc[
        list(ACTIONS), list(ACTIONS)
    ]


def test_fields_that_carry_only_their_action_give_a_diagonal_table(net, tests_):
    states, _ = tests_
    carved, fields = carved_network(net)
    assert fields.any(axis=1).all() and (fields.sum(axis=0) <= 1).all()
    errors = L.field_lesions(carved, fields, states)
    assert list(errors.columns) == list(L.FIELD_COLUMNS)
    assert errors.groupby("field")["n_units"].first().to_dict() == {
        "intact": 0,
        **{a: int(fields[k].sum()) for k, a in enumerate(ACTIONS)},
    }
    table = _table(L.action_deficits(errors))
    # each field's lesion harms its own action most, and by far
    for a in ACTIONS:
        assert table.loc[a].idxmax() == a
        assert table.loc[a, a] > 500
    true = L.action_specificity(L.action_deficits(errors)).iloc[0]["value"]
    assert true > 500
    # fields lesioned under the wrong names (each labelled as the next action's): the table
    # is no longer diagonal-dominant
    deranged = {ACTIONS[(k + 1) % 4]: fields[k] for k in range(4)}
    shuffled = L.action_deficits(L.field_lesions(carved, deranged, states))
    assert L.action_specificity(shuffled).iloc[0]["value"] < 0
    assert all(_table(shuffled).loc[a].idxmax() != a for a in ACTIONS)
    # random sets of the fields' sizes carry no action in particular
    rng = np.random.default_rng(0)
    random = np.zeros_like(fields)
    for k in range(len(ACTIONS)):
        random[k, rng.choice(fields.shape[1], int(fields[k].sum()), replace=False)] = True
    spread = L.action_deficits(L.field_lesions(carved, random, states))
    assert L.action_specificity(spread).iloc[0]["value"] < 0.25 * true


def test_field_lesions_refuse_bad_fields(net, tests_):
    states, _ = tests_
    with pytest.raises(ValueError, match=r"field mask must have shape \(4, 144\)"):
        L.field_lesions(net, np.zeros((3, 144), dtype=bool), states)
    with pytest.raises(ValueError, match="unknown field 'jump'"):
        L.field_lesions(net, {"jump": [1, 2]}, states)
    empty = L.field_lesions(net, {"left": []}, states)
    assert empty.loc[empty["field"] == "left", "errors_per_1000"].isna().all()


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


def test_output_potency_is_the_norm_of_each_units_motor_weights():
    w_td = np.zeros((104, 3))
    w_td[100:104, 0] = [3.0, 4.0, 0.0, 0.0]  # the motor rows of z = [vision (100), motor (4)]
    w_td[100:104, 2] = [1.0, 1.0, 1.0, 1.0]
    w_td[:100, 1] = 9.0  # vision weights do not drive the motor units
    fake = SimpleNamespace(
        layout=SimpleNamespace(n_hidden=3, motor=slice(100, 104)),
        hm=SimpleNamespace(W_td=w_td),
    )
    np.testing.assert_allclose(L.output_potency(fake), [5.0, 0.0, 2.0])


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
    deficits = L.lesion_deficits(classes, chance)
    fig = plot_dissociation(deficits)
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    lines = fig.axes[0].get_lines()
    assert len(lines) >= 2  # the set and its random controls
    fields = L.action_deficits(L.field_lesions(net, motor_receptive_fields(net), tests_[0]))
    fig = plot_field_lesions(fields)
    image = fig.axes[0].collections[0].get_array().reshape(4, 4)
    want = _table(fields).to_numpy()
    np.testing.assert_allclose(image, want)
    with pytest.raises(ValueError, match="no rows of kind 'class'"):
        plot_dissociation(deficits[deficits["kind"] != "class"])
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
    with pytest.raises(ValueError, match="matched must name two different sets"):
        L.class_lesions(
            net,
            {"a": [1]},
            states,
            demos,
            n_random=1,
            rng=np.random.default_rng(),
            matched=("a", "b"),
        )
    with pytest.raises(ValueError, match="size of 'p' is 5, more than the 2 units"):
        L.draw_lesions(stub_score, {"p": ([1, 2], 5)}, 1, np.random.default_rng())
    with pytest.raises(ValueError, match="unknown teacher_action 'jump'"):
        L.Scorer(net, states.assign(teacher_action="jump"), demos)
    with pytest.raises(ValueError, match="needs rng= "):
        L.class_first_order([1], 4)
    with pytest.raises(ValueError, match="MirrorNetwork"):
        L.output_potency(object())


# -- the report section -----------------------------------------------------------------------
def _seed_frames(net, tests_, seed, empty_canonical=False):
    """The per-seed frames of analyses.probe_lesions, from explicit unit sets."""
    from analyses import probe_lesions as P

    states, demos = tests_
    n = net.layout.n_hidden
    rng = np.random.default_rng(seed)
    potent = L.ranked_order(L.output_potency(net))
    sets = {
        P.MOTOR_RF: np.flatnonzero(motor_receptive_fields(net).any(axis=0)),
        P.CANONICAL: potent[:0] if empty_canonical else potent[:20],
        P.MIRROR: potent[40:80],
    }
    orders = {
        "random": L.random_orders(n, 2, rng),
        "output-potent": potent,
        "canonical first": L.class_first_order(sets[P.CANONICAL], n, rng=rng),
    }
    curves = L.ablation_curves(net, orders, [0.0, 0.2, 1.0], states, demos)
    curves.insert(1, "kind", np.where(curves["order"] == "random", "random", "targeted"))
    classes = L.class_lesions(net, sets, states, demos, n_random=2, rng=rng, matched=P.MATCHED)
    fields = L.field_lesions(net, motor_receptive_fields(net), states)
    chosen = {k: sets[k] for k in P.PATH_SETS if sets[k].size}
    paths = L.path_lesions(net, chosen, states, n_random=2, rng=rng)
    chance = L.chance_levels(states, demos, *L.ablated_answers(net))
    frames = {
        "curves": curves,
        "classes": classes,
        "fields": fields,
        "paths": paths,
        "chance": chance,
    }
    return {f"probe_lesions_{k}": v.assign(seed=seed) for k, v in frames.items()}


def test_probe_lesions_section_gives_registry_values_and_intervals(net, tests_, tmp_path):
    from analyses import probe_lesions as P
    from analyses.registry import section_keys
    from analyses.report import Report

    parts = [_seed_frames(net, tests_, seed) for seed in (0, 1)]
    frames = {k: pd.concat([p[k] for p in parts], ignore_index=True) for k in parts[0]}
    findings = P.section(Report(tmp_path), frames)
    assert "claims_probe_lesions" not in findings
    values = pd.DataFrame(findings["claim_values_probe_lesions"])
    assert sorted(values["claim"].unique()) == sorted(section_keys("probe_lesions"))
    assert sorted(values["seed"].unique()) == [0, 1]
    # canonical (20 units) against mirror (40): the mirror class entered in 20-unit subsets
    classes = frames["probe_lesions_classes"]
    matched = classes[classes["kind"] == "matched"]
    assert set(matched["lesion"]) == {P.MIRROR} and set(matched["n_units"]) == {20}
    # the field-lesion value of the section is the trained network's diagonal dominance
    spec = values[values["claim"] == "lesion_rf_action_specific"]["value"]
    assert (spec > 0).all()
    text = (tmp_path / "probe_lesions.md").read_text()
    assert "tested in the claims table" in text
    assert "pass" not in text.lower().replace("passes through", "")
    assert "where every curve ends." in text
    # a seed whose canonical class is empty has no canonical value, the others keep theirs
    parts.append(_seed_frames(net, tests_, 2, empty_canonical=True))
    frames = {k: pd.concat([p[k] for p in parts], ignore_index=True) for k in parts[0]}
    findings = P.section(Report(tmp_path / "with_empty"), frames)
    values = pd.DataFrame(findings["claim_values_probe_lesions"]).set_index(["claim", "seed"])
    canonical = values.loc["lesion_canonical_dissociation", "value"]
    assert np.isnan(canonical[2]) and np.isfinite(canonical[[0, 1]]).all()
    assert np.isfinite(values.loc["lesion_rf_dissociation", "value"]).all()
    table = pd.read_csv(tmp_path / "tables" / "probe_lesions_dissociation.csv")
    assert list(table["lesion"]) == [P.MOTOR_RF, P.CANONICAL, P.MIRROR, P.CANONICAL]
    assert table["difference"].str.contains(r"\[").all()  # mean [interval] over 2 seeds
    per_seed = pd.read_csv(tmp_path / "tables" / "probe_lesions_fields_per_seed.csv")
    assert len(per_seed) == 8 and list(per_seed.columns[2:]) == list(ACTIONS)
    for name in ("dissociation", "fields", "classes", "curves"):
        assert (tmp_path / "figures" / f"probe_lesions_{name}.png").exists()
