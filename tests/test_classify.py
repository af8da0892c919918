"""Unit classification: mirror / motor (canonical) / visual, congruence, overlap, the claims."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, toy_pair
from scipy import stats

from mirror_analysis import MirrorNetwork
from mirror_analysis import classify as C
from mirror_analysis.encoding import ACTIONS, WORDS, encode_word
from mirror_analysis.probes import Recording, record
from mirror_analysis.statistics import (
    benjamini_hochberg,
    mantel_haenszel,
    odds_ratio,
    one_sample_test,
)

F0 = 1.0 / 65.0
MIRROR = np.arange(0, 30)
SUPPRESSED = np.arange(30, 40)  # mirror units silenced below baseline in both conditions
VISUAL = np.arange(40, 60)
CANONICAL = np.arange(60, 80)  # 5 units per motor unit, in that motor unit's field
UNMODULATED = np.arange(80, 144)


def hand_built() -> MirrorNetwork:
    """A 12 x 12 HM / 10 x 10 SOM hierarchy whose unit classes hold by construction.

    - mirror units: driven by vision (bottom-up) and reinstated by every SOM unit (top-down);
    - suppressed mirror units: inhibited by vision and held at 0 by every SOM unit;
    - visual units: driven by vision, held at the baseline f(0) by every SOM unit;
    - canonical units: no vision input (only the motor input), reinstated by the SOM units,
      and the only units in the motor units' receptive fields (rows of W_td);
    - the rest: no input at all, baseline in every SOM unit.
    """
    net = MirrorNetwork(tiny_network_config())
    lay = net.layout
    rng = np.random.default_rng(7)
    W_bu = np.zeros((lay.n_hidden, lay.n_z), dtype=np.float32)
    W_bu[MIRROR, lay.vision] = 0.05
    W_bu[SUPPRESSED, lay.vision] = -0.05
    W_bu[VISUAL, lay.vision] = 0.05
    motor_cols = np.arange(lay.n_z)[lay.motor]
    W_td = np.zeros((lay.n_z, lay.n_hidden), dtype=np.float32)
    for a, col in enumerate(motor_cols):
        group = CANONICAL[5 * a : 5 * a + 5]
        W_bu[group, col] = 1.0
        W_td[col, group] = 1.0
    n_som = net.som.n_units
    hidden = np.full((n_som, lay.n_hidden), F0, dtype=np.float32)
    hidden[:, MIRROR] = rng.uniform(0.4, 0.8, (n_som, 1))
    hidden[:, SUPPRESSED] = 0.0
    # each SOM unit favours one motor unit's canonical group: varied actions
    favour = np.arange(n_som) % len(ACTIONS)
    for a in range(len(ACTIONS)):
        group = CANONICAL[5 * a : 5 * a + 5]
        hidden[:, group] = np.where(favour[:, None] == a, 0.8, 0.3)
    language = encode_word([WORDS[k % 3] for k in range(n_som)]).astype(np.float32)
    net.hm.W_bu, net.hm.W_td = W_bu, W_td
    net.som.W = np.concatenate([language, hidden], axis=1)
    net.is_fitted_ = True
    return net


@pytest.fixture(scope="module")
def built():
    net = hand_built()
    trials = toy_pair(3, 300)[1]
    return net, record(net, trials, seed=4)


@pytest.fixture(scope="module")
def classes(built):
    net, rec = built
    rf = C.motor_receptive_fields(net)
    return pd.concat(
        [C.classify_units(rec, observation=o, motor_rf=rf) for o in C.OBSERVATIONS],
        ignore_index=True,
    )


def test_classifier_recovers_hand_built_classes(classes):
    vis = classes[classes["observation"] == "vision_only"].set_index("unit")
    assert list(vis.columns[:5]) == ["seed", "observation", "row", "col", "cls"]
    assert (vis.loc[MIRROR, "cls"] == "mirror").all()
    assert (vis.loc[VISUAL, "cls"] == "visual").all()
    assert (vis.loc[CANONICAL, "cls"] == "motor").all()
    # suppression is bounded by the baseline f(0) = 1/65 < min_effect: not counted
    assert (vis.loc[SUPPRESSED, "cls"] == "unmodulated").all()
    assert (vis.loc[SUPPRESSED, "obs_sign"] == "suppression").all()
    assert (vis.loc[UNMODULATED, "cls"] == "unmodulated").all()
    assert (vis.loc[MIRROR, "obs_sign"] == "facilitation").all()
    assert vis.loc[15, ["row", "col"]].tolist() == [1, 3]
    assert (vis.loc[MIRROR, "obs_q"] < 0.05).all() and (vis["seed"] == 4).all()
    assert vis["n_episodes"].iloc[0] == 12
    # motor fields: exactly the canonical units
    assert vis.loc[CANONICAL, "in_motor_rf"].all() and vis["in_motor_rf"].sum() == 20
    assert (
        vis.loc[CANONICAL[:5], "rf_forward"].all()
        and not vis.loc[CANONICAL[5:], "rf_forward"].any()
    )


def test_suppression_counts_with_a_small_threshold(built):
    _, rec = built
    out = C.classify_units(rec, min_effect=0.01).set_index("unit")
    assert (out.loc[SUPPRESSED, "cls"] == "mirror").all()
    assert (out.loc[SUPPRESSED, ["obs_sign", "exe_sign"]] == "suppression").all().all()
    assert (out.loc[SUPPRESSED, "obs_change"] < 0).all()


def test_motor_input_turns_canonical_units_mirror(classes):
    tr = C.class_transitions(classes).set_index(["before", "after"])["n"]
    assert tr.sum() == 144
    assert tr[("motor", "mirror")] >= 10  # the teacher's motor command drives them
    assert tr[("mirror", "mirror")] == 30 and tr[("visual", "visual")] == 20
    props = C.class_proportions(classes)
    vis = props[props["observation"] == "vision_only"].set_index("cls")
    assert vis.loc["mirror", "n"] == 30
    assert vis.loc["mirror", "fraction_modulated"] == pytest.approx(30 / 70)
    mf = C.mirror_fraction(classes).set_index("observation")["mirror_fraction"]
    assert mf["observation"] > mf["vision_only"]


def test_canonical_units_sit_in_the_motor_fields(classes):
    enr = C.rf_enrichment(classes).set_index("observation")
    row = enr.loc["vision_only"]
    assert (row["a"], row["b"], row["c"], row["d"]) == (20, 0, 0, 50)
    assert row["odds_ratio"] > 100 and row["p_value"] < 1e-10
    assert row["frac_cls_in_rf"] == 1.0


def test_rf_localisation_of_the_motor_input(built):
    net, rec = built
    loc = C.rf_localisation(rec, C.motor_receptive_fields(net))
    # recognition differs from step 1 only by the motor input, onto the canonical group
    np.testing.assert_allclose(loc["share"], 1.0, rtol=1e-6)
    np.testing.assert_allclose(loc["expected"], 5 / 144)
    assert (loc["other_share"] == 0).all() and len(loc) == len(rec.trials)


def test_motor_receptive_fields_threshold():
    net = hand_built()
    W = net.hm.W_td.copy()
    col = np.arange(net.layout.n_z)[net.layout.motor][0]
    W[col, 100] = 0.6
    W[col, 101] = 0.4
    net.hm.W_td = W
    rf = C.motor_receptive_fields(net, level=0.5)
    assert rf.shape == (4, 144) and rf.dtype == bool
    assert rf[0, 100] and not rf[0, 101] and rf[0, 60:65].all() and rf[0].sum() == 6
    assert C.motor_receptive_fields(net, level=0.3)[0, 101]
    for bad in (0.0, 1.5, np.nan):
        with pytest.raises(ValueError, match="level"):
            C.motor_receptive_fields(net, level=bad)


def test_overlap_index_is_nan_for_constant_units(classes, built):
    _, rec = built
    ov = C.overlap_index(rec, "vision_only")
    assert np.isnan(ov[UNMODULATED]).all()  # constant in both conditions
    assert np.isnan(ov[VISUAL]).all()  # constant (baseline) in execution
    assert np.all(np.isfinite(ov[MIRROR])) and np.all(np.abs(ov[MIRROR]) <= 1 + 1e-9)


def fake_recording(obs: np.ndarray, exe: np.ndarray, actions, produced, episodes) -> Recording:
    n, u = obs.shape
    motor = np.zeros((n, 4), dtype=np.float32)
    motor[np.arange(n), [ACTIONS.index(a) for a in produced]] = 1.0
    trials = pd.DataFrame(
        {
            "episode": episodes,
            "step": np.arange(n),
            "behaviour": np.array(WORDS)[np.arange(n) % 3],
            "action": actions,
        }
    )
    arrays = {
        ("vision_only", "HM.r"): obs.astype(np.float32),
        ("observation", "HM.r"): obs.astype(np.float32),
        ("execution", "HM.r1"): obs.astype(np.float32),
        ("execution", "HM.r2"): exe.astype(np.float32),
        ("execution", "motor.output"): motor,
        ("null", "HM.r1"): np.full((n, u), F0, dtype=np.float32),
    }
    return Recording(seed=1, trials=trials, arrays=arrays, shapes={"HM.r": (1, u)})


def congruence_fixture():
    """Three units tuned to actions: strictly, broadly and non-congruent by construction."""
    n = 400
    actions = np.array(ACTIONS)[np.arange(n) % 4]
    a = np.arange(n) % 4
    resp = lambda tuned: np.where(np.isin(a, tuned), 0.6, 0.1)  # noqa: E731
    obs = np.stack([resp([0]), resp([1, 2]), resp([3])], axis=1)
    exe = np.stack([resp([0]), resp([2]), resp([1])], axis=1)
    jitter = np.random.default_rng(1).uniform(0, 0.01, obs.shape)
    return fake_recording(obs + jitter, exe + jitter, actions, actions, np.arange(n) // 20)


def test_congruence_categories_and_chance():
    rec = congruence_fixture()
    cls = C.classify_units(rec)
    assert (cls["cls"] == "mirror").all()
    cong = C.congruence(rec, cls, by="action").set_index("unit")
    assert cong["congruence"].tolist() == ["strictly", "broadly", "non-congruent"]
    assert (
        cong.loc[1, "obs_effective"] == "backward+right" and cong.loc[1, "exe_effective"] == "right"
    )
    assert cong.loc[0, "obs_preferred"] == "forward"
    counts = C.congruence_counts(rec, cls, n_shuffles=400, rng=np.random.default_rng(0))
    counts = counts.set_index("category")
    assert counts["count"].tolist() == [1, 1, 1]
    # chance: P(strict) = 1/4 for unit 0, 0 for unit 1 (set sizes differ), 1/4 for unit 2
    assert counts.loc["strictly", "chance_mean"] == pytest.approx(0.5, abs=0.1)
    assert counts.loc["broadly", "chance_mean"] == pytest.approx(0.5, abs=0.1)
    assert counts["n_shuffles"].iloc[0] == 400 and counts["n_units"].iloc[0] == 3
    again = C.congruence_counts(rec, cls, n_shuffles=400, rng=np.random.default_rng(0))
    pd.testing.assert_frame_equal(counts.reset_index()[again.columns], again)
    by_word = C.congruence_counts(
        rec, cls, by="behaviour", n_shuffles=50, rng=np.random.default_rng(0)
    )
    assert by_word["n_labels"].iloc[0] == 3


def test_threshold_sweep_is_monotone(classes):
    sweep = C.threshold_sweep(classes, [0.0, 0.05, 0.5, 2.0])
    vis = sweep[sweep["observation"] == "vision_only"].set_index("min_effect")
    assert vis["n_modulated"].is_monotonic_decreasing
    assert vis.loc[0.05, "n_modulated"] == 70 and vis.loc[2.0, "n_modulated"] == 0
    assert np.isnan(vis.loc[2.0, "mirror_fraction"])


def test_bad_inputs_are_refused(built, classes):
    net, rec = built
    with pytest.raises(ValueError, match="unknown observation condition 'execution'"):
        C.classify_units(rec, observation="execution")
    partial = record(net, rec.trials, conditions=["execution", "vision_only"])
    with pytest.raises(ValueError, match=r"recording lacks \['null/HM.r1'\]"):
        C.classify_units(partial)
    for alpha in (0.0, 1.0, 1.5, np.nan):
        with pytest.raises(ValueError, match="alpha must lie strictly between 0 and 1"):
            C.classify_units(rec, alpha=alpha)
    with pytest.raises(ValueError, match="min_effect must be a finite number >= 0"):
        C.classify_units(rec, min_effect=-0.1)
    with pytest.raises(ValueError, match="motor_rf must be a boolean mask of shape"):
        C.classify_units(rec, motor_rf=np.ones((4, 10), bool))
    with pytest.raises(ValueError, match=r"recording must be a mirror_analysis\.probes\.Recording"):
        C.classify_units({"arrays": {}})
    with pytest.raises(ValueError, match="n_shuffles must be an integer >= 1"):
        C.congruence_counts(rec, classes, n_shuffles=0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"rng must be a numpy\.random\.Generator"):
        C.congruence_counts(rec, classes, rng=0)
    with pytest.raises(ValueError, match="unknown tuning variable 'word'"):
        C.congruence(rec, classes, by="word")
    with pytest.raises(ValueError, match="classes lacks columns"):
        C.congruence(rec, classes[["unit", "cls"]])
    with pytest.raises(ValueError, match="classes lacks columns \\['in_motor_rf'\\]"):
        C.rf_enrichment(classes.drop(columns="in_motor_rf"))
    with pytest.raises(ValueError, match="unknown class 'unmodulated'"):
        C.rf_enrichment(classes, cls="unmodulated")


def test_modulation_p_values_equal_scipys_wilcoxon():
    rng = np.random.default_rng(4)
    clean = rng.normal(0.02, 0.05, (12, 3))  # no ties or zeros: the exact distribution
    tied = np.round(rng.normal(0.02, 0.05, (70, 3)), 2)  # ties, zeros, 70 > 50: normal approx
    for d, method in ((clean, "exact"), (tied, "approx")):
        out = C.modulation(d)
        for j in range(d.shape[1]):
            ref = stats.wilcoxon(d[:, j], method=method)
            assert out["p"][j] == pytest.approx(ref.pvalue, rel=1e-12)
            assert out["stat"][j] == pytest.approx(ref.statistic)
    # a unit whose changes are all zero has nothing to test
    assert C.modulation(np.zeros((6, 2)))["p"].tolist() == [1.0, 1.0]


def test_statistics_helpers():
    p = np.array([0.01, 0.04, 0.03, np.nan, 0.5])
    q = benjamini_hochberg(p)
    np.testing.assert_allclose(q[[0, 1, 2, 4]], [0.04, 0.04 * 4 / 3, 0.04 * 4 / 3, 0.5])
    assert np.isnan(q[3])
    with pytest.raises(ValueError, match=r"p_values must lie in \[0, 1\]"):
        benjamini_hochberg([0.5, 1.5])
    res = one_sample_test([0.6, 0.7, 0.8], 0.5)
    assert res["cohens_d"] == pytest.approx(2.0) and res["p_value"] < 0.05 and res["n"] == 3
    assert np.isnan(one_sample_test([0.7], 0.5)["p_value"])
    flat = one_sample_test([0.4, 0.4], 0.5, "greater")
    assert flat["p_value"] == 1.0 and flat["cohens_d"] == -np.inf
    assert odds_ratio([[4, 1], [2, 8]]) == pytest.approx(16.0)
    assert odds_ratio([[4, 0], [2, 8]]) == pytest.approx(4.5 * 8.5 / (0.5 * 2.5))
    mh = mantel_haenszel([[[4, 1], [2, 8]], [[4, 1], [2, 8]]])
    assert mh["odds_ratio"] == pytest.approx(16.0) and mh["p_greater"] < 0.05 and mh["k"] == 2
    with pytest.raises(ValueError, match="tables must have shape"):
        mantel_haenszel([[1, 2], [3, 4]])


def test_plots_return_figures(classes, built):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    from mirror_analysis.plots.units import (
        plot_class_map,
        plot_class_proportions,
        plot_congruence,
        plot_overlap,
    )

    _, rec = built
    counts = C.congruence_counts(rec, classes, n_shuffles=20, rng=np.random.default_rng(0))
    figs = [
        plot_class_map(classes),
        plot_class_proportions(C.class_proportions(classes)),
        plot_overlap(classes),
        plot_congruence(counts),
    ]
    assert all(isinstance(f, Figure) for f in figs)
    assert len(figs[0].axes) == 2  # two observations x one seed
    # the map shows the classes at their sheet positions
    image = figs[0].axes[0].images[0].get_array()
    assert image[0, 0] == C.CLASSES.index("mirror") and image[11, 11] == C.CLASSES.index(
        "unmodulated"
    )
    for f in figs:
        plt.close(f)
    with pytest.raises(ValueError, match="data lacks columns"):
        plot_overlap(classes.drop(columns="overlap"))


def test_probe_units_experiment_end_to_end(built, tmp_path):
    from analyses import probe_units
    from analyses.common import INPUT_NAMES, Subject, reproduce_config
    from analyses.report import Report

    net, rec = built
    frames = {}
    for seed in (0, 1):
        subject = Subject(reproduce_config("quick"), seed, tmp_path / "cache")
        subject.__dict__["network"] = net  # the hand-built network and its recording
        subject.memo["recording"] = rec
        subject.keys.update({name: f"hand-built-{seed}" for name in INPUT_NAMES})
        for name, frame in probe_units.per_seed(subject).items():
            assert (frame["seed"] == seed).all(), name
            frames.setdefault(name, []).append(frame)
    frames = {k: pd.concat(v, ignore_index=True) for k, v in frames.items()}
    findings = probe_units.section(Report(tmp_path / "report"), frames)
    claims = findings["claims_probe_units"]
    keys = ["claim", "test", "statistic", "p_value", "effect_size", "effect_measure", "n", "result"]
    assert all(list(c) == keys for c in claims) and len(claims) == 4
    # the hand-built sheet has 30 mirror units of 70 modulated: not 'most'
    assert claims[0]["claim"].startswith("most neurons display mirror neuron properties")
    assert claims[0]["result"] == "fail" and claims[0]["effect_size"] == -np.inf
    text = (tmp_path / "report" / "probe_units.md").read_text()
    assert "is not supported" in text and "0.429" in text
    assert claims[2]["claim"].startswith("differences in HM activation")
    assert claims[2]["result"] == "pass"
    assert claims[2]["effect_size"] == pytest.approx(144 / 5)
    assert claims[3]["result"] == "pass" and claims[3]["effect_size"] > 10
    assert (tmp_path / "report" / "figures" / "probe_units_map.png").exists()
