"""Selectivity maps: preferences, eta-squared, SOM labelling, map quality, the SOM claims."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, toy_pair
from matplotlib.figure import Figure
from scipy import stats

from mirror_analysis import MirrorNetwork
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.plots.maps import plot_eta_map, plot_preference_map
from mirror_analysis.probing.maps.bindings import (
    action_topography,
    behaviour_purity_test,
    som_preferences,
)
from mirror_analysis.probing.maps.quality import som_quality, winner_stability
from mirror_analysis.probing.maps.selectivity import (
    anova_by_label,
    episode_label_means,
    unit_selectivity,
)
from mirror_analysis.probing.probes import Recording, record
from mirror_analysis.probing.responses import step_labels

BASE = 1.0 / 65.0


def make_trials(episodes_per_behaviour: int = 4, steps: int = 10, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    episode = 0
    for _ in range(episodes_per_behaviour):
        for behaviour in WORDS:
            for step in range(steps):
                rows.append(
                    {
                        "episode": episode,
                        "step": step,
                        "behaviour": behaviour,
                        "vision_x": rng.uniform(-10, 10),
                        "vision_y": rng.uniform(-10, 10),
                        "vision_phi": rng.uniform(-3, 3),
                        "action": ACTIONS[(step // 3) % 4],
                    }
                )
            episode += 1
    return pd.DataFrame(rows)


def make_recording(trials: pd.DataFrame, n_hm: int = 6, n_som: int = 9, seed: int = 0):
    """HM: unit 0 fires only in 'go', unit 1 is noise, unit 2 is flat at baseline, unit 3
    fires for the teacher's 'left' (observation) / the produced 'right' (execution)."""
    rng = np.random.default_rng(seed)
    n = len(trials)
    go = (trials["behaviour"] == "go").to_numpy()
    left = (trials["action"] == "left").to_numpy()
    produced = np.asarray(ACTIONS)[(np.arange(n) // 2) % 4]
    motor = np.full((n, 4), 0.1)
    motor[np.arange(n), [ACTIONS.index(a) for a in produced]] = 1.0
    hm = np.full((n, n_hm), BASE) + rng.uniform(0, 1e-3, (n, n_hm))
    hm[:, 0] += 0.8 * go
    hm[:, 1] = rng.uniform(0, 1, n)
    hm[:, 2] = BASE
    hm_obs, hm_exe = hm.copy(), hm.copy()
    hm_obs[:, 3] += 0.6 * left
    hm_exe[:, 3] += 0.6 * (produced == "right")
    winners = (np.arange(n) % n_som).astype(np.float32)[:, None]
    dist = rng.uniform(5, 10, (n, n_som))
    arrays = {
        ("observation", "HM.r"): hm_obs,
        ("vision_only", "HM.r"): hm_obs,
        ("execution", "HM.r2"): hm_exe,
        ("execution", "motor.output"): motor,
        ("execution", "SOM.winner"): winners,
        ("execution", "SOM.distance"): dist,
        ("observation", "SOM.winner"): winners,
        ("observation", "SOM.distance"): dist,
        ("null", "HM.r1"): np.full((n, n_hm), BASE),
        ("null", "SOM.distance"): np.full((n, n_som), 9.0),
    }
    arrays = {k: np.asarray(v, dtype=np.float32) for k, v in arrays.items()}
    side = int(np.sqrt(n_som))
    shapes = {"HM.r": (2, n_hm // 2), "SOM.distance": (side, side)}
    return Recording(seed=7, trials=trials, arrays=arrays, shapes=shapes)


@pytest.fixture(scope="module")
def hand():
    return make_recording(make_trials())


@pytest.fixture(scope="module")
def trained():
    train, test = toy_pair(5, 300)
    net = MirrorNetwork(tiny_network_config()).fit(train, progress=False)
    return net, record(net, test, seed=5)


# -- unit selectivity ---------------------------------------------------------------------
def test_a_go_only_unit_prefers_go_with_eta_near_one(hand):
    sel = unit_selectivity(hand, "HM", conditions=["observation", "execution"])
    beh = sel[(sel["label"] == "behaviour") & (sel["condition"] == "observation")]
    beh = beh.set_index("unit")
    assert beh.loc[0, "preferred"] == "go"
    assert beh.loc[0, "eta_squared"] > 0.99
    assert beh.loc[0, "preference_index"] > 0.99
    assert beh.loc[0, "q_value"] < 1e-6
    assert beh.loc[0, "n"] == 12  # behaviour is analysed over the 12 trials (episodes)
    # pure noise: no behaviour effect; a flat unit has no statistics and no preference
    assert beh.loc[1, "eta_squared"] < 0.5 and beh.loc[1, "q_value"] > 0.01
    assert np.isnan(beh.loc[2, "eta_squared"]) and beh.loc[2, "preference_index"] == 0.0
    assert set(sel.columns) >= {"seed", "area", "unit", "row", "col", "condition", "label"}
    assert (sel["seed"] == 7).all() and beh.loc[5, "row"] == 1 and beh.loc[5, "col"] == 2


def test_action_labels_are_seen_in_observation_and_produced_in_execution(hand):
    sel = unit_selectivity(hand, "HM", labels=["action"])
    unit3 = sel[sel["unit"] == 3].set_index("condition")
    assert unit3.loc["observation", "preferred"] == "left"
    assert unit3.loc["execution", "preferred"] == "right"
    # actions over (episode, action) means: the produced actions cycle in runs of 2 steps,
    # the teacher's in runs of 3 (all 4 in each 10-step episode)
    episode = hand.trials["episode"].to_numpy()
    produced = step_labels(hand, "execution", "action")
    assert unit3.loc["execution", "n"] == len(set(zip(episode, produced, strict=True)))
    assert unit3.loc["observation", "n"] == 12 * 4
    produced = step_labels(hand, "execution", "action")
    assert list(produced[:4]) == ["forward", "forward", "backward", "backward"]
    assert list(step_labels(hand, "observation", "action")) == list(hand.trials["action"])


def test_episode_label_means_by_hand():
    X = np.array([[1.0, 0.0], [3.0, 2.0], [5.0, 4.0], [7.0, 6.0], [9.0, 8.0]])
    episode = np.array([0, 0, 0, 1, 1])
    codes = np.array([2, 2, 0, 2, 2])
    means, cell_codes = episode_label_means(X, episode, codes, 4)
    # cells (episode 0, code 0), (0, 2), (1, 2), in that order
    np.testing.assert_allclose(means, [[5.0, 4.0], [2.0, 1.0], [8.0, 7.0]])
    assert cell_codes.tolist() == [0, 2, 2]
    with pytest.raises(ValueError, match="one entry per step"):
        episode_label_means(X, episode[:4], codes, 4)


def autocorrelated_recording(seed: int, effect: float, n_units: int = 20) -> Recording:
    """Observation activity with no action effect except on unit 0, but with a strong
    episode effect: each unit has its own offset per episode and an AR(1) drift (0.95), and
    every episode shows two actions in two halves. Steps of an episode are far from
    independent replicates of its actions."""
    rng = np.random.default_rng(seed)
    rows, episode = [], 0
    for _ in range(8):
        for behaviour in WORDS:
            first, second = rng.choice(4, 2, replace=False)
            for step in range(30):
                action = ACTIONS[first if step < 15 else second]
                rows.append((episode, step, behaviour, 0.0, 0.0, 0.0, action))
            episode += 1
    trials = pd.DataFrame(
        rows,
        columns=["episode", "step", "behaviour", "vision_x", "vision_y", "vision_phi", "action"],
    )
    n = len(trials)
    offset = rng.normal(0, 1, (episode, n_units))[trials["episode"].to_numpy()]
    drift = np.zeros((n, n_units))
    for i in range(1, n):
        drift[i] = 0.95 * drift[i - 1] + rng.normal(0, 0.1, n_units)
    X = BASE + 0.5 + 0.2 * offset + 0.2 * drift
    X[:, 0] += effect * (trials["action"] == "left").to_numpy()
    rec = make_recording(trials, n_hm=n_units)
    rec.arrays[("observation", "HM.r")] = X.astype(np.float32)
    return rec


def test_action_anova_on_episode_means_is_not_fooled_by_autocorrelated_steps():
    rec = autocorrelated_recording(0, effect=0.5)
    X = rec.arrays[("observation", "HM.r")].astype(np.float64)
    codes = np.array([ACTIONS.index(a) for a in rec.trials["action"]])
    step_p = anova_by_label(X, codes, 4)["p_value"][1:]
    # the step-level F test counts 720 autocorrelated steps as replicates: tiny p
    assert np.median(step_p) < 1e-3
    sel = unit_selectivity(rec, "HM", conditions=["observation"], labels=["action"])
    sel = sel.set_index("unit")
    p = sel["p_value"].to_numpy()[1:]
    assert (sel["n"] == 24 * 2).all()  # one value per (episode, action)
    assert np.median(p) > 0.2 and np.mean(p < 0.01) <= 0.1
    # a real action effect is still found on episode means
    assert sel.loc[0, "p_value"] < 1e-3 and sel.loc[0, "preferred"] == "left"


def test_anova_matches_scipy_and_handles_absent_levels():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(40, 3))
    codes = rng.integers(0, 3, 40)
    X[codes == 1, 0] += 2.0
    res = anova_by_label(X, codes, 4)  # level 3 never occurs
    for u in range(3):
        F, p = stats.f_oneway(*(X[codes == k, u] for k in range(3)))
        assert res["F"][u] == pytest.approx(F)
        assert res["p_value"][u] == pytest.approx(p)
    assert np.isnan(res["means"][3]).all() and res["df_between"] == 2


def test_som_selectivity_uses_minus_distance(hand):
    sel = unit_selectivity(hand, "SOM", labels=["behaviour"])
    assert set(sel["condition"]) == {"observation", "execution"}
    assert len(sel) == 2 * 9 and (sel["area"] == "SOM").all()


# -- SOM labelling by hits ----------------------------------------------------------------
def test_som_preferences_count_wins_and_purity():
    trials = make_trials(episodes_per_behaviour=2, steps=2)
    rec = make_recording(trials)
    winners = np.zeros(len(trials), dtype=np.float32)
    # unit 4 wins 3 'go' steps and 1 'pick' step; every other step goes to unit 8
    b = trials["behaviour"].to_numpy()
    go_idx, pick_idx = np.flatnonzero(b == "go")[:3], np.flatnonzero(b == "pick")[:1]
    winners[:] = 8
    winners[go_idx] = 4
    winners[pick_idx] = 4
    rec.arrays[("execution", "SOM.winner")] = winners[:, None]
    prefs = som_preferences(rec, "execution").set_index("unit")
    assert prefs.loc[4, "n_wins"] == 4 and prefs.loc[4, "wins_go"] == 3
    assert prefs.loc[4, "preferred_behaviour"] == "go"
    assert prefs.loc[4, "behaviour_purity"] == pytest.approx(0.75)
    assert prefs.loc[4, "behaviour_index"] == pytest.approx((3 - 0.5) / (3 + 0.5))
    assert prefs.loc[0, "n_wins"] == 0 and pd.isna(prefs.loc[0, "preferred_behaviour"])
    assert np.isnan(prefs.loc[0, "behaviour_purity"])
    assert prefs.loc[4, "row"] == 1 and prefs.loc[4, "col"] == 1


def test_purity_null_keeps_episodes_together():
    trials = make_trials(episodes_per_behaviour=6, steps=5)
    episode = trials["episode"].to_numpy()
    behaviour = trials["behaviour"].to_numpy()
    rng = np.random.default_rng(3)
    # (a) one unit per behaviour, pooling wins over that behaviour's episodes: selective
    pooled = make_recording(trials)
    pooled.arrays[("execution", "SOM.winner")] = np.array(
        [WORDS.index(b) for b in behaviour], dtype=np.float32
    )[:, None]
    res = behaviour_purity_test(pooled, n_permutations=200, rng=rng).iloc[0]
    assert res["observed"] == 1.0 and res["p_value"] < 0.01 and res["null_mean"] < 0.9
    # (b) one unit per episode: pure, but the episode-level null is pure too -> no evidence
    single = make_recording(trials, n_som=25)
    single.arrays[("execution", "SOM.winner")] = episode.astype(np.float32)[:, None]
    res = behaviour_purity_test(single, n_permutations=200, rng=rng).iloc[0]
    assert res["p_value"] > 0.2


def test_topography_detects_a_smooth_map_and_not_a_random_one():
    rows, cols = np.divmod(np.arange(64), 8)
    base = pd.DataFrame(
        {"seed": 0, "condition": "execution", "unit": np.arange(64), "row": rows, "col": cols}
    )
    smooth = base.assign(
        preferred_action=np.where(cols < 4, "left", "forward"), preferred_behaviour="go"
    )
    rng = np.random.default_rng(4)
    res = action_topography(smooth, n_permutations=300, rng=rng).set_index("units")
    assert res.loc["all", "observed"] > 0.8 and res.loc["all", "p_value"] < 0.01
    assert set(res.index) == {"all", "go"}
    shuffled = smooth.assign(preferred_action=rng.permutation(smooth["preferred_action"]))
    res = action_topography(shuffled, n_permutations=300, rng=rng).set_index("units")
    assert res.loc["all", "p_value"] > 0.01
    # within-behaviour strata: a map whose actions only follow the behaviour halves is
    # topographic over the whole map but not within a behaviour
    halves = base.assign(
        preferred_behaviour=np.where(cols < 4, "go", "lift"),
        preferred_action=np.where(cols < 4, "forward", "backward"),
    )
    strat = action_topography(halves, n_permutations=200, rng=rng).set_index("units")
    whole = action_topography(halves, stratify=None, n_permutations=200, rng=rng)
    assert strat.loc["all", "p_value"] == 1.0
    assert whole.set_index("units").loc["all", "p_value"] < 0.01


def test_claim_values_are_the_excess_over_the_null_per_seed():
    from analyses import probe_selectivity, registry

    purity = pd.DataFrame(
        {
            "seed": [0, 0, 1, 1],
            "condition": ["execution", "observation"] * 2,
            "observed": [1.0, 0.9, 0.95, 0.7],
            "null_mean": [0.8, 0.8, 0.75, 0.72],
        }
    )
    topography = pd.DataFrame(
        {
            "seed": [0, 0, 0, 1],
            "condition": ["execution", "execution", "observation", "execution"],
            "units": ["all", "go", "all", "all"],
            "observed": [0.9, 0.2, 0.1, np.nan],  # seed 1: one labelled unit, undefined
            "null_mean": [0.5, 0.1, 0.0, np.nan],
        }
    )
    values = probe_selectivity.claim_values(purity, topography)
    got = values.set_index(["claim", "seed"])["value"]
    assert got[("som_bindings", 0)] == pytest.approx(0.2)
    assert got[("som_bindings", 1)] == pytest.approx(0.2)
    assert got[("som_bindings_observation", 1)] == pytest.approx(-0.02)
    assert got[("som_topography", 0)] == pytest.approx(0.4)  # execution, all units only
    assert np.isnan(got[("som_topography", 1)])
    rows = registry.section_values("probe_selectivity", values)
    assert len(rows) == 6 and {r["claim"] for r in rows} == set(
        registry.section_keys("probe_selectivity")
    )


# -- on a trained network -----------------------------------------------------------------
def test_quality_and_stability_on_a_trained_network(trained):
    net, rec = trained
    q = som_quality(net, rec).set_index("condition")
    # the recorded winner distance is the quantisation error of the same inputs
    for c in ("observation", "execution"):
        recorded = rec.arrays[(c, "SOM.distance")].min(axis=1).mean()
        assert q.loc[c, "quantisation_error"] == pytest.approx(recorded, rel=1e-4)
    assert q.loc["training", "quantisation_error"] < q.loc["observation", "quantisation_error"]
    assert q["topographic_error"].between(0, 1).all()
    st = winner_stability(net, rec)
    assert set(st["measure"]) == {
        "same_winner",
        "same_preferred_behaviour",
        "instructed_preferred",
        "same_action",
    }
    assert st["value"].between(0, 1).all()
    # with language weights of zero the word shifts every distance alike: nothing changes
    flat = MirrorNetwork(net.config)
    flat.hm.W_bu[...], flat.hm.W_td[...] = net.hm.W_bu, net.hm.W_td
    flat.som.W[...] = net.som.W
    flat.som.W[:, flat.layout.language] = 0.0
    flat.is_fitted_ = True  # hand-built: the trained weights, language weights zeroed
    st = winner_stability(flat, record(flat, rec.trials, seed=5)).set_index(
        ["behaviour", "measure"]
    )
    assert st.loc[("all", "same_winner"), "value"] == 1.0
    assert st.loc[("all", "same_action"), "value"] == 1.0


def test_maps_and_claims_on_a_trained_network_are_deterministic(trained):
    _, rec = trained
    a = behaviour_purity_test(rec, n_permutations=50, rng=np.random.default_rng(9))
    b = behaviour_purity_test(rec, n_permutations=50, rng=np.random.default_rng(9))
    pd.testing.assert_frame_equal(a, b)
    sel = unit_selectivity(rec, "HM")
    assert len(sel) == 144 * 3 * 2 and sel["preference_index"].between(0, 1).all()
    fig = plot_preference_map(sel, label="behaviour")
    assert isinstance(fig, Figure) and len(fig.axes) == 3 + 1  # a panel per condition, the key
    fig = plot_eta_map(sel, label="action")
    assert fig._suptitle.get_text() == "eta squared of action (episode x action means)"
    assert len(fig.axes) == 3 + 1  # a panel per condition and the colour bar
    prefs = som_preferences(rec, "execution")
    fig = plot_preference_map(prefs, label="action")
    assert isinstance(fig, Figure) and len(fig.axes) == 1 + 1


# -- bad input ----------------------------------------------------------------------------
def test_bad_inputs_are_refused_with_clear_errors(hand, trained):
    with pytest.raises(ValueError, match="unknown condition for area HM 'sleep'"):
        unit_selectivity(hand, "HM", conditions=["sleep"])
    with pytest.raises(ValueError, match="unknown area 'V1'"):
        unit_selectivity(hand, "V1")
    with pytest.raises(ValueError, match="unknown label 'colour'"):
        unit_selectivity(hand, "HM", labels=["colour"])
    arrays = {k: v for k, v in hand.arrays.items() if k[0] != "null"}
    no_null = Recording(seed=0, trials=hand.trials, arrays=arrays, shapes=hand.shapes)
    with pytest.raises(ValueError, match=r"lacks HM\.r1 in condition 'null'"):
        unit_selectivity(no_null, "HM")
    with pytest.raises(ValueError, match=r"lacks SOM\.winner in condition 'vision_only'"):
        som_preferences(hand, "vision_only")
    mixed = hand.trials.copy()
    mixed.loc[0, "behaviour"] = "lift"
    with pytest.raises(ValueError, match="mix behaviours"):
        unit_selectivity(Recording(0, mixed, hand.arrays, hand.shapes), "HM")
    with pytest.raises(ValueError, match="n_permutations must be an integer >= 1"):
        behaviour_purity_test(hand, n_permutations=0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"rng must be a numpy\.random\.Generator"):
        behaviour_purity_test(hand, n_permutations=5, rng=0)
    with pytest.raises(ValueError, match=r"recording must be a probes\.Recording"):
        unit_selectivity({"HM.r": 1})
    net, _ = trained
    with pytest.raises(ValueError, match="but the network has 144"):
        som_quality(net, hand)
    with pytest.raises(ValueError, match="data lacks columns"):
        plot_preference_map(pd.DataFrame({"row": [0]}), label="behaviour")
