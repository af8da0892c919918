"""Unit classification as the field defines it, with ground truth the pooled classifier fails."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, toy_pair
from scipy import stats

from mirror_analysis import MirrorNetwork
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_word
from mirror_analysis.probing import units as C
from mirror_analysis.probing.probes import Recording, record
from mirror_analysis.stats.summary import benjamini_hochberg, odds_ratio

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
    trials = toy_pair(3, 900)[1]
    return net, record(net, trials, seed=4)


@pytest.fixture(scope="module")
def classes(built):
    net, rec = built
    rf = C.motor_receptive_fields(net)
    return pd.concat(
        [C.classify_units(rec, motor_rf=rf), C.classify_pooled(rec, motor_rf=rf)],
        ignore_index=True,
    )


# -- a hand-built recording with one unit of each kind -------------------------------------------
EPISODES_PER_WORD, STEPS = 12, 12
KINDS = {
    "lift_mirror": "mirror",  # 58 x baseline in every 'lift' episode, execution and observation
    "scene": "visual",  # answers the scene, in execution only with vision
    "canonical": "canonical",  # answers the scene and execution without vision
    "action_observation": "visual",  # answers the observed 'forward', never executes
    "broad_weak": "visual",  # +0.06 wherever vision is on: the pooled rule calls it mirror
    "motor": "purely_motor",  # execution with and without vision, nothing else
    "silent": "unmodulated",
}


def kinds_recording(seed: int = 3) -> Recording:
    """Trials of 3 words x 12 episodes x 12 steps (actions cycle, every cell has 12 trials)
    and HM arrays built unit by unit (columns in the order of :data:`KINDS`)."""
    rng = np.random.default_rng(seed)
    n = len(WORDS) * EPISODES_PER_WORD * STEPS
    step = np.arange(n) % STEPS
    episode = np.arange(n) // STEPS
    behaviour = np.array(WORDS)[episode % len(WORDS)]
    action = np.array(ACTIONS)[step % len(ACTIONS)]
    lift, forward = behaviour == "lift", action == "forward"
    base = np.full(n, F0)
    cond = {
        c: [] for c in ("vision_only", "observation", "execution", "language_only", "motor_only")
    }

    def unit(vision, observation, execution, dark, motor_only):
        for c, v in zip(cond, (vision, observation, execution, dark, motor_only), strict=True):
            cond[c].append(v + rng.uniform(0, 0.002, n))

    unit(
        base,
        np.where(lift, 58 * F0, F0),
        np.where(lift, 58 * F0, F0),
        np.where(lift, 58 * F0, F0),
        base,
    )
    unit(base + 0.5, base + 0.5, base + 0.5, base, base)
    unit(base + 0.5, base + 0.5, base + 0.5, base + 0.5, base)
    obs_fwd = np.where(forward, F0 + 0.4, F0)
    unit(base, obs_fwd, base, base, obs_fwd)
    unit(base + 0.06, base + 0.06, base + 0.06, base, base)
    unit(base, base, base + 0.4, base + 0.4, base)
    unit(base, base, base, base, base)
    arr = {c: np.stack(v, axis=1).astype(np.float32) for c, v in cond.items()}
    motor = np.zeros((n, 4), np.float32)
    motor[np.arange(n), step % 4] = 1.0
    trials = pd.DataFrame(
        {
            "episode": episode,
            "step": step,
            "behaviour": behaviour,
            "vision_x": rng.uniform(0, 33, n),
            "vision_y": rng.uniform(-30, 30, n),
            "vision_phi": rng.uniform(-np.pi, np.pi, n),
            "action": action,
        }
    )
    arrays = {
        ("vision_only", "HM.r"): arr["vision_only"],
        ("observation", "HM.r"): arr["observation"],
        ("motor_only", "HM.r"): arr["motor_only"],
        ("execution", "HM.r1"): arr["vision_only"],
        ("execution", "HM.r2"): arr["execution"],
        ("execution", "motor.output"): motor,
        ("language_only", "HM.r2"): arr["language_only"],
        ("null", "HM.r1"): np.full((n, len(KINDS)), F0, np.float32),
    }
    return Recording(seed=seed, trials=trials, arrays=arrays, shapes={"HM.r": (1, len(KINDS))})


@pytest.fixture(scope="module")
def kinds():
    rec = kinds_recording()
    return rec, C.cell_modulation(rec)


def test_each_kind_of_unit_is_classed_as_the_field_would(kinds):
    rec, cells = kinds
    got = C.classify_units(rec, cells=cells).set_index("unit")["cls"]
    assert got.tolist() == list(KINDS.values())
    # the pooled (previous) rule misses the behaviour-selective mirror unit and calls the
    # broad weak unit a mirror unit: the two failures the field's rule corrects
    old = C.classify_pooled(rec).set_index("unit")["cls"]
    names = list(KINDS)
    assert old[names.index("lift_mirror")] == "unmodulated"
    assert old[names.index("broad_weak")] == "mirror"


def test_cells_are_episodes_per_behaviour_and_action(kinds):
    rec, cells = kinds
    assert set(cells["condition"]) == set(C.CONDITION_TESTS)
    assert (cells["n_trials"] == EPISODES_PER_WORD).all()
    assert len(cells) == len(C.CONDITION_TESTS) * 12 * len(KINDS)
    lift = cells[(cells["unit"] == 0) & (cells["condition"] == "execution")].set_index("behaviour")
    np.testing.assert_allclose(lift.loc["lift", "change"], 57 * F0, atol=0.003)
    assert (lift.loc["lift", "effect"] == 1.0).all() and (lift.loc["lift", "q"] < 0.05).all()
    assert (lift.loc["go", "change"].abs() < 0.003).all()
    np.testing.assert_allclose(cells["q"], benjamini_hochberg(cells["p"].to_numpy()))
    # the best cell and its effect are reported per unit
    cls = C.classify_units(rec, cells=cells).set_index("unit")
    assert cls.loc[0, "execution_best"].startswith("lift:") and cls.loc[0, "execution_cells"] == 4
    assert cls.loc[3, "observation_increment_best"] == "go:forward" or cls.loc[
        3, "observation_increment_best"
    ].endswith(":forward")
    assert cls.loc[3, "observation_increment_cells"] == 3 and cls.loc[3, "motor_only_modulated"]


def test_min_effect_sweep_and_both_denominators(kinds):
    rec, cells = kinds
    sweep = C.threshold_sweep(cells, [0.0, 0.05, 0.1, 2.0]).set_index(["min_effect", "cls"])
    assert sweep.loc[(0.05, "mirror"), "n"] == 1 and sweep.loc[(0.05, "visual"), "n"] == 3
    # above 0.06 the broad weak unit drops out; nothing survives a change of 2
    assert sweep.loc[(0.1, "visual"), "n"] == 2
    assert sweep.loc[(2.0, "unmodulated"), "n"] == len(KINDS)
    props = C.class_proportions(
        C.classify_units(rec, cells=cells)[["seed", "definition", "cls"]]
    ).set_index("cls")
    assert props.loc["mirror", "fraction"] == pytest.approx(1 / 7)
    assert props.loc["mirror", "fraction_modulated"] == pytest.approx(1 / 6)
    assert np.isnan(props.loc["unmodulated", "fraction_modulated"])


# -- the hand-built network ----------------------------------------------------------------------
def test_hand_built_network_classes(classes):
    field = classes[classes["definition"] == "field"].set_index("unit")
    assert list(field.columns[:5]) == ["seed", "definition", "row", "col", "cls"]
    # vision drives the mirror units, the SOM reinstates them, but recognition adds nothing
    # to vision for them: they are canonical by the field's rule (scene, no increment)
    assert (field.loc[MIRROR, "cls"] == "canonical").all()
    # the canonical group answers the motor input: an observation increment, and execution
    # without vision: mirror units by the field's rule
    assert (field.loc[CANONICAL, "cls"] == "mirror").all()
    assert (field.loc[VISUAL, "cls"] == "visual").all()
    assert (field.loc[UNMODULATED, "cls"] == "unmodulated").all()
    assert field.loc[15, ["row", "col"]].tolist() == [1, 3]
    assert field.loc[CANONICAL, "in_motor_rf"].all() and field["in_motor_rf"].sum() == 20
    prev = classes[classes["definition"] == "previous"].set_index("unit")
    assert (prev.loc[MIRROR, "cls"] == "mirror").all()
    assert (prev.loc[CANONICAL, "cls"] == "execution_only").all()
    tr = C.class_transitions(classes).set_index(["before", "after"])["n"]
    assert tr.sum() == 144 and tr[("execution_only", "mirror")] == 20


def test_rf_enrichment_counts_per_seed(classes):
    enr = C.rf_enrichment(classes, "mirror").iloc[0]
    assert (enr["a"], enr["b"], enr["c"]) == (20, 0, 0)
    assert enr["odds_ratio"] == pytest.approx(odds_ratio([[20, 0], [0, enr["d"]]]))
    assert enr["p_value"] < 1e-10 and enr["frac_cls_in_rf"] == 1.0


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


def test_overlap_index_is_nan_for_constant_units(built):
    _, rec = built
    ov = C.overlap_index(rec)
    assert np.isnan(ov[UNMODULATED]).all()  # constant in both conditions
    assert np.isnan(ov[VISUAL]).all()  # constant (baseline) in execution
    assert np.all(np.isfinite(ov[MIRROR])) and np.all(np.abs(ov[MIRROR]) <= 1 + 1e-9)


# -- congruence against the state-matched null ----------------------------------------------------
def congruence_recording(state_tuned: bool) -> tuple[Recording, pd.DataFrame]:
    """Two mirror units over 3 words x 20 episodes x 10 steps.

    The teacher turns 'left' at x < 16 in 'go' and goes 'forward' there in 'pick' (an
    ambiguous state), 'forward' elsewhere. ``state_tuned``: both units answer x < 16 in
    observation and execution whatever the action (congruent by the state alone); else
    they answer the observed / produced 'left' (congruent by the action).
    """
    rng = np.random.default_rng(5)
    n = 3 * 20 * 10
    episode = np.arange(n) // 10
    behaviour = np.array(WORDS)[episode % 3]
    x = rng.uniform(0, 33, n)
    near = x < 16
    action = np.where(near & (behaviour == "go"), "left", "forward")
    action = np.where(near & (behaviour == "lift"), "backward", action)
    tuned = near if state_tuned else action == "left"
    resp = np.where(tuned, 0.6, F0)
    r = np.stack([resp, resp], axis=1) + rng.uniform(0, 0.01, (n, 2))
    motor = np.zeros((n, 4), np.float32)
    motor[np.arange(n), [ACTIONS.index(a) for a in action]] = 1.0
    trials = pd.DataFrame(
        {
            "episode": episode,
            "step": np.arange(n) % 10,
            "behaviour": behaviour,
            "vision_x": x,
            "vision_y": rng.uniform(-30, 30, n),
            "vision_phi": rng.uniform(-np.pi, np.pi, n),
            "action": action,
        }
    )
    arrays = {
        ("observation", "HM.r"): r.astype(np.float32),
        ("execution", "HM.r2"): r.astype(np.float32),
        ("execution", "motor.output"): motor,
        ("null", "HM.r1"): np.full((n, 2), F0, np.float32),
    }
    classes = pd.DataFrame(
        {
            "unit": [0, 1],
            "cls": "mirror",
            "observation_increment_change": 0.5,
            "execution_change": 0.5,
        }
    )
    return Recording(seed=1, trials=trials, arrays=arrays, shapes={"HM.r": (1, 2)}), classes


def test_state_matched_null_separates_action_from_state_congruence():
    for state_tuned in (True, False):
        rec, classes = congruence_recording(state_tuned)
        out = C.congruence_counts(rec, classes, n_shuffles=300, rng=np.random.default_rng(0))
        strict = out[out["category"] == "strictly"].set_index("states")
        assert strict.loc["all", "count"] == 2  # congruent either way
        ambiguous = strict.loc["ambiguous"]
        if state_tuned:
            # the state explains it: shuffling labels within state bins keeps it congruent
            assert ambiguous["p_greater"] > 0.05
        else:
            assert ambiguous["p_greater"] < 0.05 and ambiguous["null_mean"] < 1
    again = C.congruence_counts(rec, classes, n_shuffles=300, rng=np.random.default_rng(0))
    pd.testing.assert_frame_equal(out, again)


def test_permute_within_keeps_each_group_s_labels():
    rng = np.random.default_rng(0)
    labels, groups = np.arange(12), np.repeat([2, 0, 1], 4)
    out = C.permute_within(labels, groups, rng)
    for g in (0, 1, 2):
        assert sorted(out[groups == g]) == sorted(labels[groups == g])
    assert not np.array_equal(out, labels)


def test_bad_inputs_are_refused(built, classes):
    net, rec = built
    partial = record(net, rec.trials, conditions=["execution", "vision_only"])
    with pytest.raises(ValueError, match=r"recording lacks \["):
        C.classify_units(partial)
    for alpha in (0.0, 1.0, 1.5, np.nan):
        with pytest.raises(ValueError, match="alpha must lie strictly between 0 and 1"):
            C.classify_units(rec, alpha=alpha)
    with pytest.raises(ValueError, match="min_effect must be a finite number >= 0"):
        C.classify_units(rec, min_effect=-0.1)
    with pytest.raises(ValueError, match="motor_rf must be a boolean mask of shape"):
        C.classify_units(rec, motor_rf=np.ones((4, 10), bool))
    with pytest.raises(
        ValueError, match=r"recording must be a mirror_analysis\.probing\.probes\.Recording"
    ):
        C.classify_units({"arrays": {}})
    with pytest.raises(ValueError, match="unknown condition test 'dark'"):
        C.cell_modulation(rec, ["dark"])
    field = classes[classes["definition"] == "field"]
    with pytest.raises(ValueError, match="n_shuffles must be an integer >= 1"):
        C.congruence_counts(rec, field, n_shuffles=0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"rng must be a numpy\.random\.Generator"):
        C.congruence_counts(rec, field, rng=0)
    with pytest.raises(ValueError, match="unknown tuning variable 'word'"):
        C.congruence_counts(rec, field, by="word", rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="classes lacks columns \\['in_motor_rf'\\]"):
        C.rf_enrichment(classes.drop(columns="in_motor_rf"))
    with pytest.raises(ValueError, match="unknown class 'unmodulated'"):
        C.rf_enrichment(classes, cls="unmodulated")
    with pytest.raises(ValueError, match="cells lack the conditions"):
        C.classes_from_cells(C.cell_modulation(rec, ["execution"]))


def test_modulation_p_values_and_effects_against_scipy():
    rng = np.random.default_rng(4)
    clean = rng.normal(0.02, 0.05, (12, 3))  # no ties or zeros: the exact distribution
    tied = np.round(rng.normal(0.02, 0.05, (70, 3)), 2)  # ties, zeros, 70 > 50: normal approx
    for d, method in ((clean, "exact"), (tied, "approx")):
        out = C.modulation(d)
        for j in range(d.shape[1]):
            ref = stats.wilcoxon(d[:, j], method=method)
            assert out["p"][j] == pytest.approx(ref.pvalue, rel=1e-12)
            assert out["stat"][j] == pytest.approx(ref.statistic)
            nz = d[:, j][d[:, j] != 0]
            ranks = stats.rankdata(np.abs(nz))
            rb = (ranks[nz > 0].sum() - ranks[nz < 0].sum()) / ranks.sum()
            assert out["effect"][j] == pytest.approx(rb)
    assert C.modulation(np.zeros((6, 2)))["p"].tolist() == [1.0, 1.0]


def test_plots_return_figures(classes, built):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    from mirror_analysis.plots.units import (
        ALL_CLASSES,
        plot_class_map,
        plot_class_proportions,
        plot_congruence,
        plot_overlap,
    )

    rec, cl = congruence_recording(False)
    counts = C.congruence_counts(rec, cl, n_shuffles=20, rng=np.random.default_rng(0))
    figs = [
        plot_class_map(classes),
        plot_class_proportions(C.class_proportions(classes)),
        plot_overlap(classes),
        plot_congruence(counts),
    ]
    assert all(isinstance(f, Figure) for f in figs)
    assert len(figs[0].axes) == 2  # two definitions x one seed
    image = figs[0].axes[0].images[0].get_array()
    assert image[0, 0] == ALL_CLASSES.index("canonical")
    assert image[11, 11] == ALL_CLASSES.index("unmodulated")
    for f in figs:
        plt.close(f)
    with pytest.raises(ValueError, match="data lacks columns"):
        plot_overlap(classes.drop(columns="overlap"))


def test_probe_units_experiment_end_to_end(built, tmp_path):
    from analyses import probe_units
    from analyses.common import reproduce_config
    from analyses.report import Report
    from analyses.subjects import INPUT_NAMES, Subject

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
    values = pd.DataFrame(findings["claim_values_probe_units"]).set_index(["claim", "seed"])
    # 20 mirror units of the 30 canonical + 20 visual + 20 mirror modulated ones
    assert values.loc[("most_mirror", 0), "value"] == pytest.approx(20 / 70)
    assert values.loc[("rf_localisation", 1), "value"] == pytest.approx(np.log2(144 / 5))
    # canonical units (the vision-driven sheet) all lie outside the motor fields
    assert values.loc[("rf_canonical", 0), "value"] < 0
    text = (tmp_path / "report" / "probe_units.md").read_text()
    assert "tested over seeds in the claims table" in text
    assert (tmp_path / "report" / "figures" / "probe_units_map.png").exists()
