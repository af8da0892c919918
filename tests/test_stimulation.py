"""Stimulation: current before f, clamps, tonic vs per step, thresholds, the F6 switch, claims."""

from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, toy_pair

from mirror_analysis import ACTIONS, MirrorNetwork, NetworkConfig
from mirror_analysis.model.config import HMConfig, SOMConfig
from mirror_analysis.model.encoding import WORDS, encode_vision
from mirror_analysis.probing.stimulation import (
    STIM_MODES,
    STIM_SITES,
    action_criterion,
    check_doses,
    clamp_levels,
    direct_projection,
    dose_response,
    dose_thresholds,
    electrode_survey,
    exclusive_winners,
    fit_threshold,
    logistic,
    observed_quantile,
    output_gains,
    performance_context,
    preferring_units,
    resting_context,
    set_curves,
    stimulate,
    stimulation,
    stimulation_sets,
    switch_margin,
    target_action,
)
from mirror_analysis.stats.claims import evaluate

DOSES = (0.0, 0.5, 1.0, 3.0, 10.0)


def f(x):
    """The HM transfer function of the paper (beta 2, n 64), written out."""
    return 1.0 / (1.0 + 64.0 * np.exp(-2.0 * np.asarray(x, dtype=np.float64)))


def f_inverse(r):
    r = np.asarray(r, dtype=np.float64)
    return np.log(64.0 * r / (1.0 - r)) / 2.0


@pytest.fixture(scope="module")
def trained():
    train, test = toy_pair(7, 120)
    net = MirrorNetwork(tiny_network_config()).fit(train, progress=False)
    vision = encode_vision(*(test[c].to_numpy() for c in ("vision_x", "vision_y", "vision_phi")))
    words = list(test["behaviour"])
    return net, vision, words, performance_context(net, vision, words)


def _motor_field_unit(net, action: str, exclude=()) -> int:
    """The HM unit that drives ``action`` most selectively through W_td."""
    W = net.hm.W_td[net.layout.motor]
    a = ACTIONS.index(action)
    margin = W[a] - np.delete(W, a, axis=0).max(axis=0)
    margin[list(exclude)] = -np.inf
    return int(np.argmax(margin))


# -- the direct path and the current -----------------------------------------------------------
def test_units_without_a_path_to_the_motor_rows_change_no_motor_output(trained):
    net, vision, words, _ = trained
    cut = np.arange(1, net.layout.n_hidden, 3)
    saved = net.hm.W_td.copy()
    try:
        net.hm.W_td[net.layout.motor, cut[:, None]] = 0.0
        ctx = performance_context(net, vision, words)
        for mode in ("current", "add"):
            curve = dose_response(net, ctx, cut, DOSES, "HM.r2", target="left", mode=mode)
            assert np.all(curve["motor_change"] == 0.0)
            assert np.all(curve["action_change"] == 0) and np.all(curve["target_rate"] == 0)
            assert np.all(curve["winner_change"] == 0)
        # a unit inside the 'left' field (with a path), activation added after f: 'left' always
        unit = _motor_field_unit(net, "left", exclude=cut)
        curve = dose_response(
            net, ctx, [unit], (0.0, 1.0, 200.0), "HM.r2", target="left", mode="add"
        )
        assert curve["target_rate"].iloc[-1] == 1.0 and curve["n_eligible"].iloc[0] > 0
        assert target_action(net, [unit]) == "left"
        # a current saturates f: the unit's step-2 output rises to 1 at most
        out = stimulate(net, ctx, "HM.r2", [unit], 200.0)
        r2 = net.som.W[ctx.base.som_winner, net.layout.hidden.start + unit].astype(np.float64)
        w = net.hm.W_td[net.layout.motor, unit].astype(np.float64)
        np.testing.assert_allclose(
            out.motor - ctx.unstimulated(net).motor, np.outer(1.0 - r2, w), rtol=1e-4, atol=1e-5
        )
    finally:
        net.hm.W_td[...] = saved


def test_step2_current_is_f_of_the_top_down_net_input_plus_the_dose(trained):
    """The direct path, analytically: motor change = W_td[motor, U] (f(f^-1(r2) + I) - r2)."""
    net, *_, ctx = trained
    units = np.arange(10, 40)
    dose = 1.5
    r2 = net.som.W[ctx.base.som_winner][:, net.layout.hidden.start + units].astype(np.float64)
    change = (f(f_inverse(r2) + dose) - r2) @ net.hm.W_td[net.layout.motor][:, units].T
    out = stimulate(net, ctx, "HM.r2", units, dose)
    np.testing.assert_allclose(out.motor - ctx.base.motor, change, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(out.direct, np.abs(change).max(axis=1), rtol=1e-4, atol=1e-5)
    assert np.all(out.winner == ctx.base.som_winner)
    # per unit of activation, the projection is W_td[motor, units] summed (the gain)
    np.testing.assert_allclose(
        direct_projection(net, units), net.hm.W_td[net.layout.motor][:, units].sum(axis=1)
    )


def test_current_keeps_every_output_in_f_range_and_added_activation_does_not(trained):
    net, vision, words, ctx = trained
    units = np.arange(0, net.layout.n_hidden, 2)
    z1 = np.concatenate([vision, np.zeros((len(vision), 4))], axis=1)
    for dose in (0.7, 50.0):
        got = net.perform(vision, words, perturbations=stimulation("HM.both", units, dose))
        for r in (got.hm_r1, got.hm_r2):
            assert np.all((r > 0.0) & (r <= 1.0))
        # step 1: f(W_bu z + I), written out
        want = f(z1 @ net.hm.W_bu.T.astype(np.float64) + dose)[:, units]
        np.testing.assert_allclose(got.hm_r1[:, units], want, rtol=1e-5, atol=1e-6)
        # step 2: f(f^-1(the winner's HM weights) + I)
        w = net.som.W[got.som_winner][:, net.layout.hidden.start + units]
        np.testing.assert_allclose(got.hm_r2[:, units], f(f_inverse(w) + dose), rtol=1e-4)
        # the units not stimulated are the plain pass's
        others = np.setdiff1d(np.arange(net.layout.n_hidden), units)
        np.testing.assert_array_equal(got.hm_r1[:, others], ctx.base.hm_r1[:, others])
    added = net.perform(vision, words, perturbations=stimulation("HM.both", units, 3.0, "add"))
    assert added.hm_r2.max() > 3.0 and added.hm_r1.max() > 3.0  # the old design leaves [0, 1]


def test_clamps_stay_within_each_units_observed_range(trained):
    net, vision, words, ctx = trained
    units = np.arange(5, 60, 3)
    rest = resting_context(net)
    lo1, hi1 = ctx.base.hm_r1.min(axis=0)[units], ctx.base.hm_r1.max(axis=0)[units]
    lo2, hi2 = ctx.base.hm_r2.min(axis=0)[units], ctx.base.hm_r2.max(axis=0)[units]
    for q in (0.0, 0.3, 1.0):
        levels = clamp_levels(ctx, "HM.both", units, q)
        got = net.perform(
            vision, words, perturbations=stimulation("HM.both", units, q, "clamp", levels)
        )
        for r, lo, hi in ((got.hm_r1, lo1, hi1), (got.hm_r2, lo2, hi2)):
            assert np.all((r[:, units] >= lo - 1e-7) & (r[:, units] <= hi + 1e-7))
        np.testing.assert_allclose(
            got.hm_r2[0, units], np.quantile(ctx.base.hm_r2[:, units], q, axis=0), rtol=1e-6
        )
        # a clamp in the resting network takes its levels from the trial states
        out = stimulate(net, rest, "HM.both", units, q, mode="clamp", reference=ctx)
        ref = net.perform(
            np.zeros((1, net.layout.n_vision)),
            np.zeros((1, net.layout.n_language)),
            perturbations=stimulation("HM.both", units, q, "clamp", levels),
        )
        assert out.action[0] == ref.action[0] and out.winner[0] == ref.som_winner[0]
    np.testing.assert_array_equal(observed_quantile(ctx, "HM.r1", 1.0)[units], hi1)
    np.testing.assert_array_equal(observed_quantile(ctx, "HM.r2", 0.0)[units], lo2)


# -- the stimulated pass is the network's own pass -----------------------------------------------
CASES = [(s, m) for s in STIM_SITES for m in STIM_MODES if s != "SOM.distance" or m == "current"]


@pytest.mark.parametrize(("site", "mode"), CASES)
def test_stimulate_equals_perform_with_the_perturbations(trained, site, mode):
    net, vision, words, ctx = trained
    units = np.arange(0, 60, 7)
    for dose in (0.0, 0.4, 1.0) if mode == "clamp" else (0.0, 0.4, 4.0):
        got = stimulate(net, ctx, site, units, dose, mode=mode)
        levels = clamp_levels(ctx, site, units, dose) if mode == "clamp" else None
        pert = stimulation(site, units, dose, mode, levels)
        want = net.perform(vision, words, perturbations=pert)
        np.testing.assert_array_equal(got.winner, want.som_winner)
        np.testing.assert_allclose(got.motor, want.motor, rtol=1e-5, atol=1e-5)
        assert list(got.action) == list(want.action)


def test_tonic_stimulation_is_the_loop_then_the_direct_path(trained):
    net, *_, ctx = trained
    units = np.arange(0, 144, 4)
    loop = stimulate(net, ctx, "HM.r1", units, 2.0)
    direct = stimulate(net, ctx, "HM.r2", units, 2.0)
    both = stimulate(net, ctx, "HM.both", units, 2.0)
    np.testing.assert_array_equal(both.winner, loop.winner)  # step 1 picks the winner
    same = loop.winner == ctx.base.som_winner
    assert same.any() and (~same).any()
    # where the winner is unchanged, the loop changes nothing and 'both' is the direct path
    np.testing.assert_array_equal(loop.motor[same], ctx.unstimulated(net).motor[same])
    np.testing.assert_allclose(both.motor[same], direct.motor[same], rtol=1e-12)
    assert np.all(np.abs(loop.motor[~same] - ctx.unstimulated(net).motor[~same]).max(axis=1) > 0)
    assert np.all(loop.direct == 0) and np.all(both.direct > 0)


def test_som_dose_is_an_excitation(trained):
    net, *_, ctx = trained
    assert stimulation("SOM.distance", [3], 2.0)[0].value == -2.0
    assert [p.site for p in stimulation("HM.both", [3], 2.0)] == ["HM.r1", "HM.r2"]
    assert {p.mode for p in stimulation("HM.r1", [3], 2.0)} == {"current"}
    k = int(np.bincount(ctx.base.som_winner, minlength=net.som.n_units).argmin())
    out = stimulate(net, ctx, "SOM.distance", [k], 1e3)
    assert np.all(out.winner == k)
    np.testing.assert_allclose(
        out.motor[0],
        net.hm.reconstruct(net.som.W[k, net.layout.hidden])[net.layout.motor],
        rtol=1e-5,
    )


def test_the_sham_is_dose_zero_and_changes_nothing(trained):
    net, *_, ctx = trained
    crit = action_criterion(ctx)
    for site in ("HM.r1", "HM.r2", "HM.both"):
        curve = dose_response(net, ctx, np.arange(30), DOSES, site, target="right", criterion=crit)
        sham = curve.iloc[0]
        assert sham["dose"] == 0.0
        assert sham["action_change"] == 0 and sham["winner_change"] == 0
        assert sham["target_rate"] == 0 and sham["motor_change"] < 1e-5
        taken = np.mean(ctx.unstimulated(net).motor.max(axis=1) >= crit)
        assert sham["action_taken"] == pytest.approx(taken)
        rates = curve[["action_change", "target_rate", "winner_change", "action_taken"]]
        assert np.all((rates.to_numpy() >= 0) & (rates.to_numpy() <= 1))
        assert list(curve["dose"]) == list(DOSES) and set(curve["site"]) == {site}
        assert curve["action_change"].iloc[-1] > 0  # 30 units at dose 10 do something
    # step 1 alone computes f(u + 0) = f(u) exactly: no change at all
    curve = dose_response(net, ctx, np.arange(30), (0.0,), "HM.r1")
    assert curve["motor_change"].iloc[0] == 0.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"doses": (0.0, np.nan, 1.0)}, "non-finite"),
        ({"doses": (0.0, 2.0, 1.0)}, "strictly increasing"),
        ({"doses": (0.0, 1.0, 1.0)}, "strictly increasing"),
        ({"doses": (-1.0, 1.0)}, ">= 0"),
        ({"doses": ()}, "non-empty"),
        ({"units": []}, "empty unit set"),
        ({"units": [0, 10_000]}, "out of range"),
        ({"units": [0.5, 2.0]}, "integer unit indices"),
        ({"site": "HM.r3"}, "unknown stimulation site"),
        ({"site": "motor.output"}, "unknown stimulation site"),
        ({"target": "jump"}, "unknown target action"),
        ({"criterion": np.inf}, "criterion"),
        ({"mode": "zap"}, "unknown stimulation mode 'zap'"),
        ({"mode": "clamp", "doses": (0.0, 2.0)}, r"quantile of the observed activations"),
        ({"mode": "clamp", "site": "SOM.distance"}, "cannot be clamped"),
    ],
)
def test_bad_inputs_are_refused_with_a_clear_message(trained, kwargs, message):
    net, _, _, ctx = trained
    args = {"units": [0, 1], "doses": DOSES[:3], "site": "HM.r2", **kwargs}
    with pytest.raises(ValueError, match=message):
        dose_response(net, ctx, args.pop("units"), args.pop("doses"), args.pop("site"), **args)


def test_bad_inputs_of_the_other_entry_points(trained, rng):
    net, vision, words, ctx = trained
    with pytest.raises(ValueError, match="non-finite"):
        stimulate(net, ctx, "HM.r1", [0], float("nan"))
    with pytest.raises(ValueError, match="one state"):
        electrode_survey(net, ctx, "HM.r2", DOSES)
    with pytest.raises(ValueError, match="not clamps"):
        electrode_survey(net, resting_context(net), "HM.r2", (0.0, 1.0), mode="clamp")
    with pytest.raises(ValueError, match=r"needs levels for \['HM.r1', 'HM.r2'\]"):
        stimulation("HM.both", [0], 1.0, "clamp")
    with pytest.raises(ValueError, match=r"quantile in \[0, 1\], got 1.5"):
        observed_quantile(ctx, "HM.r2", 1.5)
    with pytest.raises(ValueError, match="empty unit set"):
        switch_margin(ctx, [])
    with pytest.raises(ValueError, match="rng"):
        stimulation_sets([0], [1], np.ones((4, 144), bool), repeats=1, rng=0)
    with pytest.raises(ValueError, match="fields"):
        stimulation_sets([0], [1], np.ones((3, 144), bool), repeats=1, rng=rng)
    with pytest.raises(ValueError, match="no unit set"):
        stimulation_sets([], [1], np.zeros((4, 144), bool), repeats=1, rng=rng)
    only_unit_0 = np.zeros((4, 144), bool)
    only_unit_0[0, 0] = True  # the mirror unit lies in a field, the canonical one in none
    sets = stimulation_sets([0], [1], only_unit_0, repeats=1, rng=rng)
    assert list(sets["kind"]) == ["mirror_class", "field"]  # no canonical set, no controls
    with pytest.raises(ValueError, match="strictly between"):
        action_criterion(ctx, 1.0)
    with pytest.raises(ValueError, match="rates in"):
        fit_threshold((0, 1, 2), (0, 2, 3))
    with pytest.raises(ValueError, match="vision"):
        performance_context(net, vision[:, :5], words)


def test_resting_network_and_electrode_survey(trained):
    net, *_ = trained
    rest = resting_context(net)
    assert rest.n == 1 and np.allclose(rest.base.hm_r1, 1 / 65, rtol=1e-4)
    for site in STIM_SITES:
        survey = electrode_survey(net, rest, site, (1.0, 5.0))
        n = net.som.n_units if site == "SOM.distance" else net.layout.n_hidden
        assert len(survey) == 2 * n
        for unit in (0, 17, n - 1):
            row = survey[(survey["unit"] == unit) & (survey["dose"] == 5.0)].iloc[0]
            one = stimulate(net, rest, site, [unit], 5.0)
            assert row["action"] == one.action[0] and row["winner"] == one.winner[0]
            assert row["motor_change"] == pytest.approx(
                float(np.abs(one.motor - rest.unstimulated(net).motor).max()), abs=1e-9
            )
    som = electrode_survey(net, rest, "SOM.distance", (1e4,))
    assert np.all(som["winner"] == som["unit"])


def test_output_gains(trained):
    net, *_ = trained
    gains = output_gains(net)
    W = net.hm.W_td[net.layout.motor]
    assert len(gains) == net.layout.n_hidden
    np.testing.assert_allclose(gains["gain"], np.linalg.norm(W, axis=0), rtol=1e-5)
    assert gains["potent_fraction"].sum() == pytest.approx(4.0)
    assert np.all((gains["potent_fraction"] >= -1e-12) & (gains["potent_fraction"] <= 1 + 1e-9))
    unit = _motor_field_unit(net, "forward")
    assert gains.loc[unit, "preferred"] == "forward"


# -- thresholds --------------------------------------------------------------------------------
def test_threshold_is_fitted_when_reached_and_never_extrapolated():
    doses = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0])
    fit = fit_threshold(doses, logistic(doses, 1.0, 2.0, 0.3))
    assert fit["status"] == "reached"
    assert fit["threshold"] == pytest.approx(2.0, abs=1e-3)
    assert fit["ec50"] == pytest.approx(2.0, abs=1e-3)
    low = fit_threshold(doses, logistic(doses, 1.0, 6.0, 0.5))
    assert low["status"] == "not reached" and np.isnan(low["threshold"])
    assert low["max_response"] < 0.5
    flat = fit_threshold(doses, np.zeros_like(doses))
    assert flat["status"] == "not reached" and np.isnan(flat["threshold"])
    few = fit_threshold(doses, [0, 0.5, np.nan, np.nan, np.nan, np.nan, np.nan])
    assert few["status"] == "too few points"


def test_dose_thresholds_average_sets_before_fitting():
    doses = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    rows = [
        {"kind": k, "rep": r, "dose": d, "rate": float(logistic(d, 1.0, c, 0.2))}
        for k, c in (("a", 1.5), ("b", 9.0))
        for r in range(2)
        for d in doses
    ]
    out = dose_thresholds(pd.DataFrame(rows), "rate", by=["kind"]).set_index("kind")
    assert out.loc["a", "status"] == "reached" and out.loc["b", "status"] == "not reached"
    assert out.loc["a", "threshold"] == pytest.approx(1.5, abs=1e-2)
    with pytest.raises(ValueError, match="lacks columns"):
        dose_thresholds(pd.DataFrame(rows), "missing", by=["kind"])


# -- unit sets and the switch -----------------------------------------------------------------
def test_stimulation_sets_are_size_matched_and_reproducible():
    fields = np.zeros((4, 100), bool)
    fields[0, 0:10] = fields[2, 10:20] = True
    mirror = np.arange(5, 80)  # 5..9 and 10..19 lie in fields: not visually related
    canonical = np.array([0, 1, 2, 12, 13, 90])
    a = stimulation_sets(mirror, canonical, fields, repeats=3, rng=np.random.default_rng(1))
    b = stimulation_sets(mirror, canonical, fields, repeats=3, rng=np.random.default_rng(1))
    pd.testing.assert_frame_equal(a, b)
    sizes = a.groupby(["kind", "field", "set_id"]).size()
    assert set(a.loc[a["kind"] == "canonical", "field"]) == {"forward", "right"}
    assert sizes["canonical", "forward"].tolist() == [3] and sizes[
        "canonical", "right"
    ].tolist() == [2]
    assert set(sizes["mirror", "forward"]) == {3} and set(sizes["random", "right"]) == {2}
    assert len(sizes["mirror", "forward"]) == 3
    visual = a[a["kind"].isin(["mirror", "mirror_all"])]["unit"]
    assert not fields[:, visual].any()
    assert set(a.loc[a["kind"] == "mirror_all", "unit"]) == set(range(20, 80))
    assert set(a.loc[a["kind"] == "mirror_class", "unit"]) == set(range(5, 80))
    assert not set(a.loc[a["kind"] == "canonical", "unit"]) & {90}
    field = a[a["kind"] == "field"].groupby("field")["unit"].apply(set)
    assert field.to_dict() == {"forward": set(range(10)), "right": set(range(10, 20))}
    outside = stimulation_sets(
        np.arange(30, 80), canonical, fields, repeats=1, rng=np.random.default_rng(1)
    )
    assert "mirror_class" not in set(outside["kind"])  # no mirror unit in a field


def test_set_curves_label_every_set(trained, rng):
    net, *_, ctx = trained
    fields = np.zeros((4, net.layout.n_hidden), bool)
    for a in range(4):
        fields[a, _motor_field_unit(net, ACTIONS[a])] = True
    canonical = np.flatnonzero(fields.any(axis=0))
    mirror = np.setdiff1d(np.arange(net.layout.n_hidden), canonical)[:40]
    sets = stimulation_sets(mirror, canonical, fields, repeats=1, rng=rng)
    curves = set_curves(net, sets, {"trials": ctx}, (0.0, 1.0, 50.0), ("HM.r2",), mode="add")
    assert len(curves) == 3 * sets["set_id"].nunique()
    canon = curves[(curves["kind"] == "canonical") & (curves["dose"] == 50.0)]
    assert set(canon["target"]) <= set(ACTIONS)
    assert np.all(canon["target"].to_numpy() == canon["field"].to_numpy())
    assert canon["target_rate"].min() == 1.0
    # the frame is dose_response's, with the set's labels in front
    one = sets[sets["set_id"] == "canonical/left"]["unit"].to_numpy()
    want = dose_response(net, ctx, one, (0.0, 1.0, 50.0), "HM.r2", target="left", mode="add")
    got = curves[curves["set_id"] == "canonical/left"].reset_index(drop=True)
    pd.testing.assert_frame_equal(got[want.columns], want, check_dtype=False)
    clamps = set_curves(
        net, sets, {"trials": ctx}, (1.0,), ("HM.both",), mode="clamp", reference=ctx
    )
    assert set(clamps["mode"]) == {"clamp"} and len(clamps) == sets["set_id"].nunique()


def test_exclusive_winners_and_preferring_units():
    winners = np.array([1, 1, 2, 3, 3, 4, 2])
    labels = np.array(["go", "go", "go", "pick", "pick", "pick", "lift"])
    np.testing.assert_array_equal(exclusive_winners(winners, labels, "go"), [1])
    np.testing.assert_array_equal(exclusive_winners(winners, labels, "pick"), [3, 4])
    with pytest.raises(ValueError, match="labels no state"):
        exclusive_winners(winners, labels, "jump")
    activity = np.zeros((7, 5))
    activity[:3, 4] = 1.0
    activity[:3, 1] = 0.5
    activity[3:, 0] = 1.0
    np.testing.assert_array_equal(preferring_units(activity, labels, "go", 2), [1, 4])
    with pytest.raises(ValueError, match="at most"):
        preferring_units(activity, labels, "go", 6)


def test_switch_margin_is_the_median_gap_and_a_larger_dose_switches_more(trained):
    net, vision, words, _ = trained
    pick = np.asarray(words) == "pick"
    ctx = performance_context(net, vision[pick], "pick", "pick")
    go = np.unique(net.perform(vision[pick], "go").som_winner)
    go = np.setdiff1d(go, ctx.base.som_winner)
    margin = switch_margin(ctx, go)
    d = np.asarray(ctx.base.som_distance)
    gap = d[:, go].min(axis=1) - d.min(axis=1)
    assert margin == pytest.approx(float(np.median(gap)))
    won = np.isin(stimulate(net, ctx, "SOM.distance", go, margin * (1 + 1e-6)).winner, go)
    assert won.mean() >= 0.5
    target = net.perform(vision[pick], "go").action
    curve = dose_response(
        net, ctx, go, margin * np.array([0.0, 1.0, 3.0]), "SOM.distance", target=target
    )
    assert curve["target_rate"].iloc[0] == 0.0
    assert curve["winner_change"].iloc[-1] == 1.0
    assert curve["target_rate"].iloc[-1] >= curve["target_rate"].iloc[1] > 0


def test_check_doses():
    np.testing.assert_array_equal(check_doses([0, 1, 2]), [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="1-D"):
        check_doses([[0, 1]])


# -- ground truth: networks built to obey or to violate the paper's prediction ------------------
CANONICAL = np.arange(8)  # two units in each motor unit's field
MIRROR = np.arange(8, 16)  # the designated 'visually related mirror' units


def hand_network(rng: np.random.Generator, *, mirror_to_motor: float, som_path: bool):
    """A 4 x 5 HM / 3 x 3 SOM network with chosen weights, and 40 trial states.

    Canonical units drive their motor unit with weight 10 (the fields); the mirror units
    drive 'backward' with ``mirror_to_motor`` (< 5: outside every field) and, with
    ``som_path``, take part in the SOM search with unit-specific weights (otherwise every
    SOM unit has the same weight on them, so changing them cannot change the winner).
    """
    net = MirrorNetwork(
        NetworkConfig(hm=HMConfig(n_rows=4, n_cols=5), som=SOMConfig(n_rows=3, n_cols=3))
    )
    lay = net.layout
    net.hm.W_bu[...] = rng.uniform(0.0, 0.05, net.hm.W_bu.shape)
    W_td = np.zeros(net.hm.W_td.shape)
    W_td[lay.vision] = rng.uniform(0.0, 0.1, (lay.n_vision, lay.n_hidden))
    for a in range(len(ACTIONS)):
        W_td[lay.motor.start + a, CANONICAL[2 * a : 2 * a + 2]] = 10.0
    W_td[lay.motor.start + ACTIONS.index("backward"), MIRROR] = mirror_to_motor
    net.hm.W_td[...] = W_td
    W = rng.uniform(0.0, 1.0, net.som.W.shape)
    hidden = W[:, lay.hidden]
    hidden[:, CANONICAL] = rng.uniform(0.05, 0.9, (net.som.n_units, CANONICAL.size))
    hidden[:, MIRROR] = rng.uniform(0.0, 1.0, (net.som.n_units, MIRROR.size)) if som_path else 0.02
    W[:, lay.hidden] = hidden
    net.som.W[...] = W
    net.is_fitted_ = True
    n = 40
    vision = encode_vision(
        rng.uniform(0, 33, n), rng.uniform(-33, 33, n), rng.uniform(-np.pi, np.pi, n)
    )
    return net, performance_context(net, vision, list(rng.choice(WORDS, n)))


def _claims_over_seeds(mirror_to_motor: float, som_path: bool, seeds: int = 10):
    """The section's measure on ``seeds`` hand-built networks, then the registry's tests."""
    from analyses import probe_stimulation as ps
    from analyses.registry import registry

    values = []
    for seed in range(seeds):
        rng = np.random.default_rng(1000 + seed)
        net, ctx = hand_network(rng, mirror_to_motor=mirror_to_motor, som_path=som_path)
        W = net.hm.W_td[net.layout.motor]
        fields = W >= 0.5 * W.max(axis=1, keepdims=True)
        # the canonical units of two fields only: fewer control sets, a faster test
        frames = ps.stimulation_frames(
            net, ctx, MIRROR, CANONICAL[:4], fields, (0.0, 3.0), rng=rng, seed=seed
        )
        values.append(ps.claim_values(frames["curves"], frames["units"]))
    values = pd.concat(values, ignore_index=True)
    entries = {c.key: c for c in registry()}
    results = {
        key: evaluate([entries[key]], values[values["claim"] == key]).iloc[0]
        for key in ps.NO_ACTION_CLAIMS
    }
    return values, results


def test_a_network_whose_mirror_units_drive_the_motor_units_fails_the_prediction():
    values, results = _claims_over_seeds(mirror_to_motor=4.0, som_path=False)
    assert results["stim_mirror_no_action"]["result"] == "fail"
    assert results["stim_mirror_no_action"]["estimate"] > 0.3
    assert results["stim_mirror_no_action_resting"]["result"] == "fail"
    # step 1 alone has no way to the motor units here: the per-step decomposition says so
    assert results["stim_mirror_no_action_step1"]["result"] == "pass"
    step1 = values[values["claim"] == "stim_mirror_no_action_step1"]["value"]
    assert np.all(step1 == 0.0)


def test_a_network_whose_mirror_units_reach_the_motor_units_through_the_som_fails_it():
    values, results = _claims_over_seeds(mirror_to_motor=0.0, som_path=True)
    assert results["stim_mirror_no_action"]["result"] == "fail"
    assert results["stim_mirror_no_action_step1"]["result"] == "fail"
    both = values[values["claim"] == "stim_mirror_no_action"].set_index("seed")["value"]
    step1 = values[values["claim"] == "stim_mirror_no_action_step1"].set_index("seed")["value"]
    pd.testing.assert_series_equal(both, step1)  # no direct path: the loop is everything


def test_a_network_that_obeys_the_prediction_passes_it():
    values, results = _claims_over_seeds(mirror_to_motor=0.0, som_path=False)
    for key, row in results.items():
        assert row["result"] == "pass", key
        assert row["estimate"] == 0.0 and row["n"] == 10
    canonical = values[values["claim"] == "stim_canonical_vs_mirror"]["value"].dropna()
    assert len(canonical) >= 8 and np.all(canonical == 1.0)
    involuntary = values[values["claim"] == "stim_involuntary"]["value"].dropna()
    assert len(involuntary) >= 8 and np.all(involuntary == 1.0)


# -- the report sections (frames from the tiny network; no arena) -------------------------------
def _subjects(trained, n_seeds: int = 3):
    net, *_, ctx = trained
    W = net.hm.W_td[net.layout.motor]
    fields = W >= 0.5 * W.max(axis=1, keepdims=True)
    canonical = np.flatnonzero(fields.any(axis=0))
    mirror = np.setdiff1d(np.arange(net.layout.n_hidden), canonical)
    return net, ctx, mirror, canonical, fields, range(n_seeds)


def test_probe_stimulation_section_gives_the_registry_values(trained, tmp_path):
    from analyses import probe_stimulation as ps
    from analyses.registry import section_keys
    from analyses.report import Report

    net, ctx, mirror, canonical, fields, seeds = _subjects(trained)
    parts = [
        ps.stimulation_frames(
            net,
            ctx,
            mirror,
            canonical,
            fields,
            (0.0, 0.5, 1.0, 3.0),
            rng=np.random.default_rng(s),
            seed=s,
        )
        for s in seeds
    ]
    frames = {
        f"{ps.NAME}_{k}": pd.concat([p[k] for p in parts], ignore_index=True) for k in ps.FRAMES
    }
    findings = ps.section(Report(tmp_path), frames)
    assert f"claims_{ps.NAME}" not in findings
    with pytest.raises(ValueError, match="must include 0, the sham"):
        ps.stimulation_frames(
            net, ctx, mirror, canonical, fields, (0.5, 3.0), rng=np.random.default_rng(0), seed=0
        )
    values = pd.DataFrame(findings[f"claim_values_{ps.NAME}"])
    assert sorted(set(values["claim"])) == sorted(section_keys(ps.NAME))
    assert len(values) == len(section_keys(ps.NAME)) * 3
    # the same network in every seed: the values that draw no random set are the same
    fixed = values[values["claim"] != "stim_canonical_vs_mirror"]
    assert fixed.groupby("claim")["value"].nunique(dropna=False).max() == 1
    curves = frames[f"{ps.NAME}_curves"]
    top = curves[
        (curves["kind"] == "mirror_all") & (curves["dose"] == 3.0) & (curves["mode"] == "current")
    ]
    both = top[(top["site"] == "HM.both") & (top["context"] == "trials")]["action_change"].iloc[0]
    got = values[(values["claim"] == "stim_mirror_no_action")]["value"].iloc[0]
    assert got == pytest.approx(both)  # minus a sham of 0
    per_seed = pd.DataFrame(findings["probe_stimulation_mirror_per_seed"])
    assert len(per_seed) == 3 * 2  # seeds x contexts
    assert np.all(per_seed["sham (both steps, dose 0)"] == 0.0)
    assert {"step 1 (SOM loop)", "step 2 (direct path)", "both steps (tonic)"} <= set(per_seed)
    text = (tmp_path / f"{ps.NAME}.md").read_text()
    assert (
        "canonical sets (the units of each motor field) evoke" in text
        and "tested in the claims table" in text
    )
    assert not re.search(r"\b(passe[sd]|fail(s|ed)?)\b", text)  # Holm comes later
    assert (tmp_path / "figures" / "probe_stimulation_dose_response.png").exists()
    assert (tmp_path / "tables" / "probe_stimulation_mirror_per_seed.csv").exists()


def test_probe_switch_section_gives_the_registry_values(trained, tmp_path):
    from analyses import probe_switch as pw
    from analyses.registry import section_keys
    from analyses.report import Report

    net, vision, words, _ = trained
    _, test = toy_pair(7, 120)
    perf = net.perform(vision, words)
    parts = [
        pw.open_loop_frames(
            net,
            test,
            perf.som_winner,
            perf.hm_r2,
            (0.0, 1.0, 3.0),
            rng=np.random.default_rng(s),
            seed=s,
        )
        for s in range(3)
    ]
    frames = {
        f"{pw.NAME}_{k}": pd.concat([p[k] for p in parts], ignore_index=True)
        for k in ("sets", "curves", "survey")
    }
    curves = frames[f"{pw.NAME}_curves"]
    assert set(curves["stimulated"]) >= {"SOM word units", "HM word units @ HM.both"}
    top = curves[(curves["dose_rel"] == 3.0) & (curves["stimulated"] == "SOM word units")]
    assert np.all(top.loc[top["trials"] != "rest", "winner_change"] > 0)
    assert set(frames[f"{pw.NAME}_survey"]["site"]) == set(STIM_SITES)
    episodes = pd.DataFrame(
        [
            (s, b, e, stim, "go_end" if stim else "docked", 5, False)
            for s in range(3)
            for b in ("pick", "go")
            for e in range(2)
            for stim in (False, True)
        ],
        columns=["seed", "behaviour", "episode", "stimulated", "status", "steps", "lost_target"],
    )
    paths = episodes.loc[episodes.index.repeat(3)].assign(
        step=lambda f: f.groupby(["seed", "behaviour", "episode", "stimulated"]).cumcount(),
        x=lambda f: f["step"] * 1.0,
        y=0.0,
        phi=0.0,
        action="forward",
    )[["seed", "behaviour", "episode", "stimulated", "step", "x", "y", "phi", "action"]]
    frames[f"{pw.NAME}_episodes"] = episodes
    frames[f"{pw.NAME}_trajectories"] = paths
    findings = pw.section(Report(tmp_path), frames)
    values = pd.DataFrame(findings[f"claim_values_{pw.NAME}"])
    assert sorted(set(values["claim"])) == sorted(section_keys(pw.NAME))
    loop = values[values["claim"] == "f6_switch_closed_loop"]["value"]
    assert np.all(loop == 1.0) and len(loop) == 3
    survey = frames[f"{pw.NAME}_survey"]
    som = survey[(survey["site"] == "SOM.distance") & (survey["dose_rel"] == 3.0)]
    frac = values[values["claim"] == "f6_no_fast_response"]["value"].iloc[0]
    assert frac == pytest.approx(som[som["seed"] == 0]["action_change"].mean())
    assert (tmp_path / "figures" / "probe_switch_closed_loop.png").exists()


def test_dose_response_figure_draws_the_mean_over_seeds():
    from mirror_analysis.plots.stimulation import plot_dose_response

    rows = [
        {"seed": s, "kind": k, "site": "HM.both", "context": "trials", "dose": d, "rate": v}
        for s, bump in ((0, 0.0), (1, 0.2))
        for k, slope in (("canonical", 0.3), ("mirror", 0.0))
        for d in (0.0, 1.0, 2.0)
        for v in [min(1.0, slope * d + bump)]
    ]
    fig = plot_dose_response(pd.DataFrame(rows), value="rate")
    (ax,) = fig.axes
    canonical, mirror = (line for line in ax.lines if line.get_linestyle() == "-")
    np.testing.assert_allclose(canonical.get_ydata(), [0.1, 0.4, 0.7])
    np.testing.assert_allclose(mirror.get_ydata(), [0.1, 0.1, 0.1])
    names = [t.get_text() for t in fig.legends[0].get_texts()]
    assert names[:2] == ["canonical units of a motor field", "visual mirror units, size-matched"]
