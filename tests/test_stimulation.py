"""Stimulation: the direct path, the SOM loop, thresholds, the F6 switch, and their inputs."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, toy_pair
from scipy import stats

from mirror_analysis import ACTIONS, MirrorNetwork
from mirror_analysis.encoding import encode_vision
from mirror_analysis.statistics import CLAIM_COLUMNS
from mirror_analysis.stimulation import (
    STIM_SITES,
    action_criterion,
    check_doses,
    direct_projection,
    dose_response,
    dose_thresholds,
    electrode_survey,
    exclusive_winners,
    fit_threshold,
    logistic,
    output_gains,
    performance_context,
    preferring_units,
    resting_context,
    set_curves,
    sign_flip_claim,
    sign_flip_test,
    stimulate,
    stimulation,
    stimulation_sets,
    switch_margin,
    target_action,
)

DOSES = (0.0, 0.5, 1.0, 3.0, 10.0)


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


# -- the tests the issue asks for --------------------------------------------------------------
def test_units_without_a_path_to_the_motor_rows_change_no_motor_output(trained):
    net, _, _, ctx = trained
    cut = np.arange(1, net.layout.n_hidden, 3)
    saved = net.hm.W_td.copy()
    try:
        net.hm.W_td[net.layout.motor, cut[:, None]] = 0.0
        ctx = performance_context(net, *trained[1:3])
        curve = dose_response(net, ctx, cut, DOSES, "HM.r2", target="left")
        assert np.all(curve["motor_change"] < 1e-6)
        assert np.all(curve["action_change"] == 0) and np.all(curve["target_rate"] == 0)
        assert np.all(curve["predicted_motor_change"] == 0)
        assert np.all(curve["winner_change"] == 0)
        # and a unit inside the 'left' motor field (with a path) evokes 'left' everywhere
        unit = _motor_field_unit(net, "left", exclude=cut)
        curve = dose_response(net, ctx, [unit], (0.0, 1.0, 200.0), "HM.r2", target="left")
        assert curve["motor_change"].iloc[-1] > 1.0
        assert curve["target_rate"].iloc[-1] == 1.0 and curve["n_eligible"].iloc[0] > 0
        assert target_action(net, [unit]) == "left"
    finally:
        net.hm.W_td[...] = saved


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
    ],
)
def test_bad_inputs_are_refused_with_a_clear_message(trained, kwargs, message):
    net, _, _, ctx = trained
    args = {"units": [0, 1], "doses": DOSES, "site": "HM.r2", **kwargs}
    with pytest.raises(ValueError, match=message):
        dose_response(net, ctx, args.pop("units"), args.pop("doses"), args.pop("site"), **args)


def test_bad_inputs_of_the_other_entry_points(trained, rng):
    net, vision, words, ctx = trained
    with pytest.raises(ValueError, match="non-finite"):
        stimulate(net, ctx, "HM.r1", [0], float("nan"))
    with pytest.raises(ValueError, match="one state"):
        electrode_survey(net, ctx, "HM.r2", DOSES)
    with pytest.raises(ValueError, match="empty unit set"):
        switch_margin(ctx, [])
    with pytest.raises(ValueError, match="rng"):
        stimulation_sets([0], [1], np.ones((4, 144), bool), repeats=1, rng=0)
    with pytest.raises(ValueError, match="fields"):
        stimulation_sets([0], [1], np.ones((3, 144), bool), repeats=1, rng=rng)
    only_unit_0 = np.zeros((4, 144), bool)
    only_unit_0[0, 0] = True  # the mirror unit lies in a field, the canonical one in none
    with pytest.raises(ValueError, match="no unit set"):
        stimulation_sets([0], [1], only_unit_0, repeats=1, rng=rng)
    with pytest.raises(ValueError, match="strictly between"):
        action_criterion(ctx, 1.0)
    with pytest.raises(ValueError, match="rates in"):
        fit_threshold((0, 1, 2), (0, 2, 3))
    with pytest.raises(ValueError, match="vision"):
        performance_context(net, vision[:, :5], words)


# -- the stimulated pass is the network's own pass ----------------------------------------------
@pytest.mark.parametrize("site", STIM_SITES)
@pytest.mark.parametrize("dose", [0.2, 4.0])
def test_stimulate_equals_perform_with_the_perturbation(trained, site, dose):
    net, vision, words, ctx = trained
    units = np.arange(0, 60, 7)
    got = stimulate(net, ctx, site, units, dose)
    want = net.perform(vision, words, perturbations=[stimulation(site, units, dose)])
    np.testing.assert_array_equal(got.winner, want.som_winner)
    np.testing.assert_allclose(got.motor, want.motor, rtol=1e-5, atol=1e-5)
    assert list(got.action) == list(want.action)


def test_som_dose_is_an_excitation(trained):
    net, *_, ctx = trained
    assert stimulation("SOM.distance", [3], 2.0).value == -2.0
    assert stimulation("HM.r1", [3], 2.0).value == 2.0
    k = int(np.bincount(ctx.base.som_winner, minlength=net.som.n_units).argmin())
    out = stimulate(net, ctx, "SOM.distance", [k], 1e3)
    assert np.all(out.winner == k)
    np.testing.assert_allclose(
        out.motor[0],
        net.hm.reconstruct(net.som.W[k, net.layout.hidden])[net.layout.motor],
        rtol=1e-5,
    )


def test_direct_path_is_the_output_potent_projection_and_the_loop_acts_only_via_the_winner(
    trained,
):
    net, *_, ctx = trained
    units = np.arange(10, 40)
    curve = dose_response(net, ctx, units, DOSES, "HM.r2")
    np.testing.assert_allclose(curve["motor_change"], curve["predicted_motor_change"], rtol=1e-4)
    out = stimulate(net, ctx, "HM.r2", units, 2.0)
    np.testing.assert_allclose(
        out.motor - ctx.base.motor,
        np.broadcast_to(2.0 * direct_projection(net, units), out.motor.shape),
        rtol=1e-4,
        atol=1e-5,
    )
    loop = stimulate(net, ctx, "HM.r1", units, 2.0)
    base = ctx.unstimulated(net)
    np.testing.assert_allclose(base.motor, ctx.base.motor, rtol=1e-5, atol=1e-6)
    same = loop.winner == base.winner
    assert same.any() and (~same).any()
    np.testing.assert_array_equal(loop.motor[same], base.motor[same])
    assert np.all(np.abs(loop.motor[~same] - base.motor[~same]).max(axis=1) > 0)


def test_dose_zero_is_the_unstimulated_pass_and_rates_are_rates(trained):
    net, *_, ctx = trained
    crit = action_criterion(ctx)
    curve = dose_response(net, ctx, np.arange(30), DOSES, "HM.r1", target="right", criterion=crit)
    first = curve.iloc[0]
    assert first["motor_change"] == 0 and first["action_change"] == 0
    assert first["target_rate"] == 0 and first["winner_change"] == 0
    taken = np.mean(ctx.unstimulated(net).motor.max(axis=1) >= crit)
    assert first["action_taken"] == pytest.approx(taken)
    rates = curve[["action_change", "target_rate", "winner_change", "action_taken"]].to_numpy()
    assert np.all((rates >= 0) & (rates <= 1))
    assert list(curve["dose"]) == list(DOSES) and set(curve["site"]) == {"HM.r1"}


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
                float(np.abs(one.motor - rest.base.motor).max()), abs=1e-5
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


# -- thresholds and statistics ----------------------------------------------------------------
def test_threshold_is_fitted_when_reached_and_never_extrapolated():
    doses = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0])
    fit = fit_threshold(doses, logistic(doses, 1.0, 2.0, 0.3))
    assert fit["status"] == "reached"
    assert fit["threshold"] == pytest.approx(2.0, abs=1e-3)
    assert fit["ec50"] == pytest.approx(2.0, abs=1e-3)
    # a curve that has not reached half-maximal response has no threshold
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


def test_sign_flip_test_is_exact():
    t, p = sign_flip_test([0.1, 0.2, 0.3, 0.1, 0.1])
    assert p == pytest.approx(1 / 32) and t > 0
    t, p = sign_flip_test([0.2] * 5)
    assert p == pytest.approx(1 / 32) and np.isinf(t)
    _, p = sign_flip_test([0.2, 0.0, 0.3, 0.1, 0.1])
    assert p == pytest.approx(2 / 32)  # a zero difference fits either sign
    _, p = sign_flip_test([0.2, 0.1, 0.3], alternative="less")
    assert p == pytest.approx(1.0)
    _, p = sign_flip_test([0.2, -0.1, 0.3, 0.4], alternative="two-sided")
    assert 0 < p < 1
    with pytest.raises(ValueError, match="alternative"):
        sign_flip_test([1.0], alternative="bigger")
    row = sign_flip_claim("c", "t", [0.1] * 5, effect_size=0.1, effect_measure="m", alpha=0.05)
    assert row["result"] == "pass" and row["n"] == 5
    assert set(row) == set(CLAIM_COLUMNS)
    row = sign_flip_claim(
        "c", "t", [np.nan] * 3, effect_size=np.nan, effect_measure="m", alpha=0.05
    )
    assert row["result"] == "needs >= 5 seeds" and row["n"] == 0
    # four seeds cannot reach 0.05 (floor 1/16), even when every seed agrees
    row = sign_flip_claim("c", "t", [0.1] * 4, effect_size=0.1, effect_measure="m", alpha=0.05)
    assert row["result"] == "needs >= 5 seeds" and row["p_value"] == pytest.approx(1 / 16)
    two = sign_flip_claim(
        "c",
        "t",
        [0.1] * 5,
        effect_size=0.1,
        effect_measure="m",
        alpha=0.05,
        alternative="two-sided",
    )
    assert two["result"] == "needs >= 6 seeds"


@pytest.mark.parametrize("n", [3, 5, 8, 12])
@pytest.mark.parametrize("alternative", ["greater", "less", "two-sided"])
def test_sign_flip_p_values_equal_scipys_exact_permutation_test(n, alternative):
    x = np.random.default_rng(n).normal(0.3, 1.0, n)
    _, p = sign_flip_test(x, alternative)
    ref = stats.permutation_test(
        (x,), np.mean, permutation_type="samples", alternative=alternative, n_resamples=np.inf
    )
    assert p == pytest.approx(ref.pvalue, rel=1e-12)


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
    assert not set(a.loc[a["kind"] == "canonical", "unit"]) & {90}


def test_set_curves_label_every_set(trained, rng):
    net, *_, ctx = trained
    fields = np.zeros((4, net.layout.n_hidden), bool)
    for a in range(4):
        fields[a, _motor_field_unit(net, ACTIONS[a])] = True
    canonical = np.flatnonzero(fields.any(axis=0))
    mirror = np.setdiff1d(np.arange(net.layout.n_hidden), canonical)[:40]
    sets = stimulation_sets(mirror, canonical, fields, repeats=1, rng=rng)
    curves = set_curves(net, sets, {"trials": ctx}, (0.0, 1.0, 50.0), ("HM.r2",))
    assert len(curves) == 3 * sets["set_id"].nunique()
    canon = curves[(curves["kind"] == "canonical") & (curves["dose"] == 50.0)]
    assert set(canon["target"]) <= set(ACTIONS)
    assert np.all(canon["target"].to_numpy() == canon["field"].to_numpy())
    assert canon["target_rate"].min() == 1.0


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


# -- the report sections (frames from the tiny network; no arena) -------------------------------
def _subjects(trained, n_seeds: int = 3):
    net, *_, ctx = trained
    W = net.hm.W_td[net.layout.motor]
    fields = W >= 0.5 * W.max(axis=1, keepdims=True)
    canonical = np.flatnonzero(fields.any(axis=0))
    mirror = np.setdiff1d(np.arange(net.layout.n_hidden), canonical)
    return net, ctx, mirror, canonical, fields, range(n_seeds)


def test_probe_stimulation_section_reports_claims(trained, tmp_path):
    from analyses import probe_stimulation as ps
    from analyses.report import Report

    net, ctx, mirror, canonical, fields, seeds = _subjects(trained)
    doses = (0.0, 0.5, 1.0, 3.0)
    parts = [
        ps.stimulation_frames(
            net,
            ctx,
            mirror,
            canonical,
            fields,
            doses,
            rng=np.random.default_rng(s),
            alpha=0.05,
            seed=s,
        )
        for s in seeds
    ]
    frames = {
        f"{ps.NAME}_{k}": pd.concat([p[k] for p in parts], ignore_index=True) for k in ps.FRAMES
    }
    findings = ps.section(Report(tmp_path), frames)
    claims = findings[f"claims_{ps.NAME}"]
    assert len(claims) == 6
    for row in claims:
        # 3 seeds: the exact sign-flip test cannot reach 0.05 (floor 1/8), the row says so
        assert row["result"] == "needs >= 5 seeds" and row["n"] == 3
        assert 0.0 <= row["p_value"] <= 1.0
    text = (tmp_path / f"{ps.NAME}.md").read_text()
    assert "canonical sets evoke" in text
    assert (tmp_path / "figures" / "probe_stimulation_dose_response.png").exists()
    # the direct path measured at HM.r2 is its analytic projection in every seed
    dvl = ps.direct_vs_loop(ps.per_seed_means(frames[f"{ps.NAME}_curves"]), 3.0)
    wide = dvl.pivot_table(index=["seed", "kind"], columns="path", values="per_dose")
    np.testing.assert_allclose(wide.iloc[:, 0], wide.iloc[:, 1], rtol=1e-4)


def test_probe_switch_section_reports_claims(trained, tmp_path):
    from analyses import probe_switch as pw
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
            alpha=0.05,
            seed=s,
        )
        for s in range(3)
    ]
    frames = {
        f"{pw.NAME}_{k}": pd.concat([p[k] for p in parts], ignore_index=True)
        for k in ("sets", "curves", "survey")
    }
    curves = frames[f"{pw.NAME}_curves"]
    assert set(curves["stimulated"]) >= {"SOM word units", "HM word units @ HM.r1"}
    top = curves[(curves["dose_rel"] == 3.0) & (curves["stimulated"] == "SOM word units")]
    assert np.all(top.loc[top["trials"] != "rest", "winner_change"] > 0)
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
    claims = {row["claim"]: row for row in findings[f"claims_{pw.NAME}"]}
    assert len(claims) == 4
    loop = claims["F6 acts as a switch (closed loop in the arena)"]
    assert loop["effect_size"] == 1.0 and loop["p_value"] == pytest.approx(1 / 8)
    assert loop["result"] == "needs >= 5 seeds"  # 3 seeds cannot reach p < 0.05 exactly
    assert (tmp_path / "figures" / "probe_switch_closed_loop.png").exists()
