"""Error tables: Table 1 x motor-unit confusion, recognition errors, bootstrap intervals."""

from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest
from conftest import hand_table1_steps
from matplotlib.figure import Figure

from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.plots.lesions import plot_action_confusion, plot_recognition_errors
from mirror_analysis.reproduction.error_tables import (
    action_confusion,
    recognition_error_tables,
    table1_error_tables,
    worst_unit_agreement,
)
from mirror_analysis.reproduction.recognition import confusion
from mirror_analysis.reproduction.table1 import table1_counts
from mirror_analysis.stats.summary import summarise

HAND = hand_table1_steps()


def _cell(frame, behaviour, teacher, student):
    row = frame[
        (frame["behaviour"] == behaviour)
        & (frame["teacher_action"] == teacher)
        & (frame["student_action"] == student)
    ]
    assert len(row) == 1
    return row.iloc[0]


# -- Table 1 x motor unit ---------------------------------------------------------------------
def test_action_confusion_counts_rates_and_per_1000():
    conf = action_confusion(HAND)
    assert len(conf) == 3 * len(ACTIONS) ** 2
    cell = _cell(conf, "go", "forward", "left")
    assert (cell["count"], cell["steps"], cell["teacher_steps"]) == (2, 6, 5)
    assert cell["rate"] == pytest.approx(0.4)
    assert cell["per_1000"] == pytest.approx(1000 * 2 / 6)
    # every teacher row used by the teacher sums to 1; unused ones are NaN
    sums = conf.groupby(["behaviour", "teacher_action"])["rate"].sum(min_count=1)
    assert np.allclose(sums.dropna(), 1.0)
    assert np.isnan(_cell(conf, "lift", "left", "left")["rate"])
    # the off-diagonal counts are Table 1's errors
    off = conf[conf["teacher_action"] != conf["student_action"]]
    errors = off.groupby("behaviour")["count"].sum()
    ref = table1_counts(HAND).set_index("behaviour")["errors"]
    assert errors.reindex(ref.index).tolist() == ref.tolist()


def test_table1_error_tables_agree_with_table1_counts(rng):
    errors, conf = table1_error_tables(HAND, 400, rng)
    ref = table1_counts(HAND)
    assert errors["behaviour"].tolist() == list(WORDS)
    assert errors["errors"].tolist() == ref["errors"].tolist()
    np.testing.assert_allclose(errors["errors_per_1000"], 1000 * ref["error_rate"])
    for col in ("worst_unit", "worst_sign", "worst_count"):
        left, right = errors[col].tolist(), ref[col].tolist()
        assert [None if pd.isna(v) else v for v in left] == [
            None if pd.isna(v) else v for v in right
        ]
    assert (
        (errors["errors_low"] <= errors["errors_per_1000"])
        & (errors["errors_per_1000"] <= errors["errors_high"])
    ).all()
    lift = errors.set_index("behaviour").loc["lift"]
    assert (lift["errors_low"], lift["errors_high"], lift["worst_share"]) == (0.0, 0.0, 1.0)
    assert errors["worst_share"].between(0, 1).all()
    pd.testing.assert_frame_equal(conf[action_confusion(HAND).columns], action_confusion(HAND))
    assert (conf["per_1000_low"] <= conf["per_1000"] + 1e-9).all()
    assert (conf["per_1000"] <= conf["per_1000_high"] + 1e-9).all()


def test_bootstrap_interval_width_matches_the_binomial_and_is_reproducible():
    rng = np.random.default_rng(11)
    n, p = 1000, 0.25
    teacher = np.array(["forward"] * n)
    student = np.where(rng.random(n) < p, "left", "forward")
    data = pd.DataFrame({"behaviour": "go", "teacher_action": teacher, "student_action": student})
    a, _ = table1_error_tables(data, 2000, np.random.default_rng(5))
    b, _ = table1_error_tables(data, 2000, np.random.default_rng(5))
    pd.testing.assert_frame_equal(a, b)
    rate = a["errors_per_1000"].item() / 1000
    width = (a["errors_high"] - a["errors_low"]).item() / 1000
    expected = 2 * 1.96 * np.sqrt(rate * (1 - rate) / n)
    assert width == pytest.approx(expected, rel=0.15)


def test_groups_are_bootstrapped_separately_and_in_order(rng):
    data = pd.concat([HAND.assign(seed=1), HAND.assign(seed=0)], ignore_index=True)
    errors, conf = table1_error_tables(data, 100, rng, by=["seed"])
    assert errors[["seed", "behaviour"]].values.tolist() == [[s, w] for s in (0, 1) for w in WORDS]
    assert len(conf) == 2 * 3 * 16


# -- recognition ------------------------------------------------------------------------------
def _recognition(rng, n_episodes=40, length=10):
    """Episodes wholly right or wholly wrong: steps within an episode are not independent."""
    rows = []
    for e in range(n_episodes):
        behaviour = WORDS[e % 3]
        wrong = rng.random() < 0.3
        said = WORDS[(e + 1) % 3] if wrong else behaviour
        rows.extend((e, s, behaviour, said) for s in range(length))
    return pd.DataFrame(rows, columns=["episode", "step", "behaviour", "recognised"])


def test_recognition_error_table_matches_the_confusion(rng):
    steps = _recognition(rng)
    errors, conf = recognition_error_tables(steps, 300, np.random.default_rng(0))
    ref = confusion(steps)
    merged = conf.merge(ref, on=["behaviour", "recognised"], suffixes=("", "_ref"))
    assert len(merged) == 9
    assert (merged["count"] == merged["count_ref"]).all()
    np.testing.assert_allclose(merged["fraction"], merged["fraction_ref"])
    total = errors.set_index("behaviour").loc["all"]
    correct = (steps["behaviour"] == steps["recognised"]).mean()
    assert total["error_rate"] == pytest.approx(1 - correct)
    assert total["n"] == len(steps)
    assert errors["behaviour"].tolist() == [*WORDS, "all"]
    assert (conf["fraction_low"] <= conf["fraction"] + 1e-12).all()


def test_resampling_whole_episodes_widens_the_interval_of_correlated_steps(rng):
    steps = _recognition(rng)
    by_step, _ = recognition_error_tables(steps, 1000, np.random.default_rng(1))
    by_episode, _ = recognition_error_tables(
        steps, 1000, np.random.default_rng(1), cluster="episode"
    )
    w_step = (by_step["error_high"] - by_step["error_low"]).iloc[-1]
    w_episode = (by_episode["error_high"] - by_episode["error_low"]).iloc[-1]
    # ten identical steps per episode: about sqrt(10) times wider
    assert w_episode > 2 * w_step


# -- across seeds -----------------------------------------------------------------------------
def test_worst_unit_agreement_counts_seeds_on_the_papers_unit():
    errors = pd.DataFrame(
        {
            "seed": [0, 1, 2, 0, 1, 2],
            "behaviour": ["go"] * 3 + ["lift"] * 3,
            "worst_unit": ["forward", "forward", "left", "backward", None, "left"],
            "worst_sign": ["-", "-", "-", "+", None, "+"],
            "worst_count": [200, 100, 50, 40, 0, 10],
        }
    )
    out = worst_unit_agreement(errors).set_index("behaviour")
    assert out.loc["go", "modal"] == "forward -"
    assert (out.loc["go", "modal_seeds"], out.loc["go", "paper_seeds"]) == (2, 2)
    assert out.loc["go", "modal_count"] == 150.0
    assert out.loc["go", "per_seed"] == "0: forward -, 1: forward -, 2: left -"
    assert out.loc["lift", "paper"] == "backward +"
    assert out.loc["lift", "paper_seeds"] == 1
    assert "1: none" in out.loc["lift", "per_seed"]


# -- plots ----------------------------------------------------------------------------------
def test_error_table_plots(rng):
    _, conf = table1_error_tables(HAND, 50, rng)
    assert len(plot_action_confusion(conf).axes) == 3 + 1  # and the shared colour bar
    two = pd.concat([conf.assign(lesion="motor"), conf.assign(lesion="intact")])
    fig = plot_action_confusion(two, by="lesion")
    assert len(fig.axes) == 6 + 1
    assert fig.axes[0].get_title().startswith("intact network")  # the intact row first
    assert "share of the teacher's action" in fig.axes[-1].get_ylabel()
    _, rec = recognition_error_tables(_recognition(rng), 50, rng)
    fig = plot_recognition_errors(rec.assign(lesion="intact"))
    assert isinstance(fig, Figure) and len(fig.axes) == 1 + 1
    assert "share of the behaviour's steps" in fig.axes[-1].get_ylabel()
    with pytest.raises(ValueError, match="lacks the column 'lesion'"):
        plot_recognition_errors(rec)


# -- bad input --------------------------------------------------------------------------------
def test_bad_input_is_refused(rng):
    with pytest.raises(ValueError, match="n_boot must be an integer >= 1"):
        table1_error_tables(HAND, 0, rng)
    with pytest.raises(ValueError, match=r"rng must be a numpy\.random\.Generator"):
        table1_error_tables(HAND, 10, 42)
    with pytest.raises(ValueError, match="confidence must lie strictly between 0 and 1"):
        table1_error_tables(HAND, 10, rng, confidence=1.5)
    with pytest.raises(ValueError, match="lacks columns"):
        table1_error_tables(HAND.drop(columns="student_action"), 10, rng)
    with pytest.raises(ValueError, match="unknown student_action 'jump'"):
        action_confusion(HAND.assign(student_action="jump"))
    with pytest.raises(ValueError, match="has no rows"):
        action_confusion(HAND.iloc[:0])
    steps = _recognition(rng)
    with pytest.raises(ValueError, match=r"lacks columns \['trial'\]"):
        recognition_error_tables(steps, 10, rng, cluster="trial")
    with pytest.raises(ValueError, match="unknown recognised 'fly'"):
        recognition_error_tables(steps.assign(recognised="fly"), 10, rng)


# -- Table 1's cells, intervals ---------------------------------------------------------------
def test_cell_rates_and_most_failing_values_by_hand():
    from analyses.probe_errors import cell_rates, most_failing_values

    conf = action_confusion(HAND.assign(seed=0), by=["seed"])
    cells = cell_rates(conf).set_index(["behaviour", "unit", "sign"])
    # 'go': 6 steps; forward -> left twice (forward '-' 2, left '+' 2), left -> forward once
    assert cells.loc[("go", "forward", "-"), "count"] == 2
    assert cells.loc[("go", "forward", "+"), "count"] == 1
    assert cells.loc[("go", "left", "-"), "count"] == 1
    assert cells.loc[("go", "left", "+"), "count"] == 2
    assert cells.loc[("go", "right", "-"), "count"] == 0
    assert cells.loc[("go", "forward", "-"), "per_1000"] == pytest.approx(2000 / 6)
    ref = table1_counts(HAND).set_index("behaviour")
    for (word, unit, sign), row in cells.iterrows():
        assert row["count"] == ref.loc[word, f"{'minus' if sign == '-' else 'plus'}_{unit}"]
    values = most_failing_values(conf.assign(lesion="intact")).set_index("claim")["value"]
    # 'go', forward '-': 2 of 6 steps, the other seven cells hold 1 + 1 + 2 = 4 errors
    assert values["table1_most_failing_go"] == pytest.approx(1000 * (2 / 6 - 4 / 6 / 7))
    # 'pick', right '-': 1 of 3; others: left '-' 1, backward '+' 2
    assert values["table1_most_failing_pick"] == pytest.approx(1000 * (1 / 3 - 3 / 3 / 7))
    # 'lift' makes no error: no cell fails more than another
    assert values["table1_most_failing_lift"] == 0.0


def test_wilson_interval_matches_scipy_and_stays_in_range():
    from scipy import stats

    from analyses.probe_errors import wilson_interval

    k, n = np.array([0, 3, 146, 1000]), np.array([1000, 10, 1000, 1000])
    low, high = wilson_interval(k, n)
    for i in range(k.size):
        ci = stats.binomtest(int(k[i]), int(n[i])).proportion_ci(method="wilson")
        assert (low[i], high[i]) == pytest.approx((ci.low, ci.high))
    assert low[0] == 0.0 and high[0] > 0.0 and high[-1] == 1.0 and low[-1] < 1.0
    with pytest.raises(ValueError, match="0 <= errors <= steps"):
        wilson_interval([5], [4])


def test_summary_over_seeds_is_student_t_or_bounded():
    from analyses.table1 import summarise_over_seeds

    frame = pd.DataFrame(
        {
            "seed": [0, 1, 2, 0, 1, 2, 0],
            "behaviour": ["go"] * 3 + ["pick"] * 3 + ["lift"],
            "rate": [0.97, 0.99, 1.0, 0.2, 0.3, np.nan, np.nan],
        }
    )
    t = summarise_over_seeds(frame, "rate", ["behaviour"]).set_index("behaviour")
    ref = summarise(frame.dropna(), "rate", ["behaviour"]).set_index("behaviour")
    pd.testing.assert_frame_equal(t.loc[["go", "pick"]], ref.loc[["go", "pick"]])
    assert t.loc["go", "ci_high"] > 1.0  # why rates need the bounded interval
    assert np.isnan(t.loc["lift", "mean"]) and t.loc["lift", "n"] == 0
    b = summarise_over_seeds(frame, "rate", ["behaviour"], bounds=(0, 1)).set_index("behaviour")
    assert b.loc["go", "mean"] == pytest.approx(t.loc["go", "mean"])
    assert 0 < b.loc["go", "ci_low"] < b.loc["go", "mean"] < b.loc["go", "ci_high"] < 1
    assert b.loc["pick", "n"] == 2 and np.isnan(b.loc["lift", "mean"])


def test_table1_figure_draws_the_tables_interval():
    from mirror_analysis.plots.table1 import plot_table1_summary

    summary = pd.DataFrame(
        {
            "behaviour": ["lift", "go", "pick"],
            "mean": [60.0, 230.0, 533.0],
            "ci_low": [20.0, 200.0, np.nan],
            "ci_high": [130.0, 260.0, np.nan],
            "n": [3, 3, 1],
        }
    )
    fig = plot_table1_summary(summary)
    ax = fig.axes[0]
    assert [p.get_height() for p in ax.patches] == pytest.approx([230.0, 533.0, 60.0])
    bars = next(c for c in ax.containers if hasattr(c, "lines") and c.lines[2])
    segments = bars.lines[2][0].get_segments()
    spans = [(seg[0][1], seg[1][1]) for seg in segments]
    # the table's intervals as drawn; 'pick' has one seed: no bar at all (not a flat one)
    want = [(200.0, 260.0), (20.0, 130.0)]
    assert len(spans) == len(want)
    for got, expected in zip(spans, want, strict=True):
        assert got == pytest.approx(expected)
    assert [c for c in ax.containers if hasattr(c, "lines")] == [bars]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "95 % interval over seeds" in labels and "paper's Table 1" in labels


def test_table1_figure_of_one_seed_draws_no_interval():
    from mirror_analysis.plots.table1 import plot_table1_readings, plot_table1_summary

    summary = pd.DataFrame(
        {
            "behaviour": ["go", "pick", "lift"],
            "mean": [50.0, 490.0, 0.0],
            "ci_low": np.nan,
            "ci_high": np.nan,
            "n": 1,
        }
    )
    ax = plot_table1_summary(summary).axes[0]
    assert not [c for c in ax.containers if hasattr(c, "lines")]
    assert "one seed: no interval" in ax.get_title() and "95 % CI" not in ax.get_title()
    assert any(t.get_text() == "0" for t in ax.texts)  # a bar of no error is marked, not lost
    counts = pd.DataFrame(
        {
            "reading": ["a", "a", "b", "b"],
            "seed": 0,
            "behaviour": ["go", "lift", "go", "lift"],
            "errors": [30, 0, 40, 10],
            "steps": 200,
        }
    )
    ax = plot_table1_readings(counts, bounded=True).axes[0]
    assert not [c for c in ax.containers if hasattr(c, "lines")]
    assert "one seed: no interval" in ax.get_title()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["a", "b", "paper's Table 1"]  # the dashed line is the paper's
    three = pd.concat([counts.assign(seed=s, errors=counts["errors"] + 3 * s) for s in range(3)])
    ax = plot_table1_readings(three, bounded=True).axes[0]
    spans = [
        (seg[0][1], seg[1][1])
        for c in ax.containers
        if hasattr(c, "lines") and c.lines[2]
        for seg in c.lines[2][0].get_segments()
    ]
    assert spans and all(0.0 <= lo <= hi <= 1000.0 for lo, hi in spans)


# -- the report section -----------------------------------------------------------------------
def test_probe_errors_section_tables_and_claim_values(tmp_path):
    from conftest import tiny_network_config, toy_pair

    from analyses import probe_errors, registry
    from analyses.report import Report
    from mirror_analysis import MirrorNetwork
    from mirror_analysis.probing import lesions as L
    from mirror_analysis.reproduction.table1 import PAPER_TABLE1, states_from_demonstrations

    train, test = toy_pair(7, 300)
    states = states_from_demonstrations(test, 60, np.random.default_rng(0))
    per_seed = {k: [] for k in probe_errors.FRAMES}
    all_steps = []
    for seed in (0, 1):
        net = MirrorNetwork(tiny_network_config().replace(seed=4 + seed)).fit(train, progress=False)
        sets = {"intact": [], "motor": L.ranked_order(L.output_potency(net))[:20]}
        perf, rec = L.lesion_steps(net, sets, states, test)
        perf.insert(0, "seed", seed)
        rec.insert(0, "seed", seed)
        all_steps.append(perf)
        rng = np.random.default_rng(seed)
        t_err, t_conf = table1_error_tables(perf, 100, rng, by=["seed", "lesion"])
        r_err, r_conf = recognition_error_tables(
            rec, 100, rng, by=["seed", "lesion"], cluster="episode"
        )
        for key, frame in zip(probe_errors.FRAMES, (t_err, t_conf, r_err, r_conf), strict=True):
            per_seed[key].append(frame)
    frames = {f"probe_errors_{k}": pd.concat(v, ignore_index=True) for k, v in per_seed.items()}
    frames_steps = pd.concat(all_steps, ignore_index=True)
    frames["probe_errors_settings"] = pd.DataFrame({"seed": [0, 1], "n_bootstrap": 100})
    findings = probe_errors.section(Report(tmp_path), frames)
    assert "claims_probe_errors" not in findings
    values = pd.DataFrame(findings["claim_values_probe_errors"])
    assert set(values["claim"]) == set(registry.section_keys("probe_errors"))
    assert sorted(values["seed"].unique()) == [0, 1] and len(values) == 6
    table = pd.DataFrame(findings["probe_errors_table1"])
    assert table["behaviour"].tolist() == list(WORDS)
    assert (table["paper_errors"] == [PAPER_TABLE1[w][0] for w in WORDS]).all()
    # the same numbers as the Table 1 section on the same steps: its interval over seeds of
    # the errors per 1000 steps, inside [0, 1000]
    from analyses import table1

    steps = frames_steps[frames_steps["lesion"] == "intact"]
    t1 = table1.section(Report(tmp_path / "t1"), {"table1_steps": steps})
    ref = pd.DataFrame(t1["table1_errors"]).set_index("behaviour")
    got = table.set_index("behaviour")
    for col, ref_col in (("errors_per_1000", "mean"), ("ci_low", "ci_low"), ("ci_high", "ci_high")):
        np.testing.assert_allclose(got[col], ref.loc[got.index, ref_col])
    assert ((got["ci_low"] >= 0) & (got["ci_high"] <= 1000)).all()
    lesioned = pd.DataFrame(findings["probe_errors_lesions"])
    assert set(lesioned["lesion"]) == {"intact", "motor"}
    text = (tmp_path / "probe_errors.md").read_text()
    assert "Table 1's braces column" in text and "'motor' lesion" in text
    # the section gives effects; passing or failing is the claims table's (Holm) verdict
    assert "claims table" in text and re.search(r"\bpass(es|ed)?\b", text) is None
    assert "Wilson" in text
    assert (tmp_path / "figures" / "probe_errors_actions_lesions.png").exists()
