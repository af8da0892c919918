"""Figures: each returns a Figure with the expected panels; save_figure writes a PNG."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from mirror_analysis import MirrorNetwork, NetworkConfig
from mirror_analysis.model.config import HMConfig, SOMConfig
from mirror_analysis.model.encoding import ACTIONS
from mirror_analysis.plots import (
    draw_band,
    draw_errorbars,
    interval_note,
    motor_fields,
    plot_activation_sequence,
    plot_confusion,
    plot_input_codes,
    plot_motor_fields,
    plot_som_fields,
    plot_table1,
    save_figure,
    seed_intervals,
)


@pytest.fixture(scope="module")
def net():
    # an untrained network with one hand-made field: plotting needs weights, not learning
    n = MirrorNetwork(NetworkConfig(hm=HMConfig(n_rows=6, n_cols=8), som=SOMConfig(5, 5)))
    n.hm.W_td[96, 2 * 8 + 5] = 3.0  # 'forward' field peaks at row 2, col 5
    return n


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _images(fig: Figure) -> int:
    return sum(len(ax.images) for ax in fig.axes)


def test_input_codes_figure():
    fig = plot_input_codes()
    assert isinstance(fig, Figure) and len(fig.axes) == 7
    assert _images(fig) == 4  # three words and the motor patterns
    assert fig.axes[3].images[0].get_array().shape == (4, 20)
    # every axis says what it shows: the codes' units, the words' rows and columns
    assert [ax.get_ylabel() for ax in fig.axes[:3]] == ["x input", "y input", "phi input"]
    assert "phonetic feature" in fig.axes[5].get_xlabel()
    motor = fig.axes[6]
    assert [t.get_text() for t in motor.get_xticklabels()] == list(ACTIONS)
    assert "motor unit" in motor.get_xlabel()


def test_motor_fields_are_the_motor_rows_of_w_td(net):
    fields = motor_fields(net)
    assert fields.shape == (4, 6, 8) and fields[0, 2, 5] == 3.0
    fig = plot_motor_fields(net)
    assert len(fig.axes) == 4 + 1 and fig.axes[0].get_title() == "forward"  # and a colour bar
    np.testing.assert_array_equal(fig.axes[0].images[0].get_array(), fields[0])
    assert "W_td" in fig.axes[-1].get_ylabel()
    # one grey scale for the four fields, so that the colour bar reads every panel
    assert {ax.images[0].get_clim() for ax in fig.axes[:4]} == {(0.0, float(fields.max()))}


def test_som_fields_overlay_motor_contours(net):
    fig = plot_som_fields(net, [0, 1, 2, 3])
    assert len(fig.axes) == 4 + 1 and _images(fig) == 4  # and a colour bar
    assert all(len(ax.collections) >= 1 for ax in fig.axes[:4])  # contour sets drawn
    assert "receptive field" in fig.legends[0].get_title().get_text()  # what the outlines are
    with pytest.raises(ValueError, match="not on the 25-unit map"):
        plot_som_fields(net, [25])
    with pytest.raises(ValueError, match="empty"):
        plot_som_fields(net, [])


def test_activation_sequence_has_one_row_per_area_and_one_column_per_step():
    rng = np.random.default_rng(0)
    frames = {
        "HM": rng.random((10, 48)),
        "SOM": rng.random((10, 25)),
        "language": rng.random((10, 80)),
    }
    shapes = {"HM": (6, 8), "SOM": (5, 5), "language": (4, 20)}
    fig = plot_activation_sequence(frames, shapes, "recognition of 'go'")
    assert len(fig.axes) == 30 + 3 and _images(fig) == 30  # a colour bar per row
    assert fig.axes[10].images[0].get_array().shape == (5, 5)  # row 2 is the SOM
    assert fig.axes[20].get_xlabel() == "step 1"
    with pytest.raises(ValueError, match="no sheet shape"):
        plot_activation_sequence(frames, {"HM": (6, 8)})
    with pytest.raises(ValueError, match=r"shape \(n_steps, 48\)"):
        plot_activation_sequence({"HM": np.ones((3, 47))}, shapes)
    with pytest.raises(ValueError, match="same, non-zero number of steps"):
        plot_activation_sequence({"HM": np.ones((3, 48)), "SOM": np.ones((2, 25))}, shapes)


def test_table1_bars_and_confusion_map(tmp_path):
    data = pd.DataFrame(
        {
            "seed": [0, 1, 2] * 3,
            "behaviour": ["go"] * 3 + ["pick"] * 3 + ["lift"] * 3,
            "errors": [200, 260, 230, 500, 540, 560, 50, 70, 60],
            "steps": [1000] * 9,
        }
    )
    fig = plot_table1(data)
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    assert [p.get_height() for p in ax.patches] == pytest.approx([230, 533.333, 60], rel=1e-4)
    paper = next(line for line in ax.lines if line.get_marker() == "D")
    assert list(paper.get_ydata()) == [242, 538, 62]
    conf = pd.DataFrame(
        {
            "behaviour": ["go"] * 3 + ["pick"] * 3 + ["lift"] * 3,
            "recognised": ["go", "pick", "lift"] * 3,
            "count": [8, 2, 0, 1, 9, 0, 0, 0, 10],
            "fraction": [0.8, 0.2, 0, 0.1, 0.9, 0, 0, 0, 1.0],
        }
    )
    heat = plot_confusion(conf)
    assert len(heat.axes) == 2  # the map and its colour bar
    path = save_figure(heat, tmp_path / "sub" / "confusion.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 1000
    assert not list(path.parent.glob("*.tmp"))
    assert not plt.fignum_exists(heat.number)  # saving closes the figure
    with pytest.raises(ValueError, match="lacks columns"):
        plot_table1(data.drop(columns="errors"))
    with pytest.raises(ValueError, match="no rows"):
        plot_confusion(conf.iloc[:0])


# -- intervals: the report's bounded method, none for one seed ------------------------------
def _bands(ax) -> list:
    """The filled bands (PolyCollections) of ``ax``."""
    from matplotlib.collections import PolyCollection

    return [c for c in ax.collections if isinstance(c, PolyCollection)]


def _errorbar_spans(ax) -> list[tuple[float, float]]:
    """(low, high) of every error bar segment drawn on ``ax``."""
    spans = []
    for container in ax.containers:
        lines = getattr(container, "lines", None)
        if lines is None or not lines[2]:
            continue
        spans += [(seg[0][1], seg[1][1]) for seg in lines[2][0].get_segments()]
    return spans


def test_seed_intervals_are_the_reports_and_stay_in_their_range():
    from mirror_analysis.stats.claims import interval

    data = pd.DataFrame(
        {
            "seed": [0, 1, 2, 0, 1, 2, 0],
            "g": ["a"] * 3 + ["b"] * 3 + ["c"],
            "v": [0.0, 0.1, 0.02, 0.9, 1.0, 0.95, 0.5],
        }
    )
    out = seed_intervals(data, "v", ["g"], (0.0, 1.0)).set_index("g")
    assert out.loc["a", "mean"] == pytest.approx(interval([0.0, 0.1, 0.02], (0, 1))[0])
    assert out.loc["a", "ci_low"] == pytest.approx(interval([0.0, 0.1, 0.02], (0, 1))[1])
    assert (out.loc[["a", "b"], "ci_low"] >= 0).all() and (
        out.loc[["a", "b"], "ci_high"] <= 1
    ).all()
    assert out.loc["c", "n"] == 1 and np.isnan(out.loc["c", "ci_low"])  # one seed: no interval
    _, ax = plt.subplots()
    assert draw_errorbars(ax, [0], [0.5], [np.nan], [np.nan]) is None
    assert draw_band(ax, [0, 1], [np.nan, np.nan], [np.nan, np.nan]) is None
    assert not ax.containers and not _bands(ax)
    assert interval_note(1) == "one seed: no interval"
    assert interval_note(3, "bands") == "bands (n = 3 seeds)"


def _table1(n_seeds: int) -> pd.DataFrame:
    rows = [
        (s, b, e + 20 * s, 1000)
        for s in range(n_seeds)
        for b, e in (("go", 200), ("pick", 500), ("lift", 2))
    ]
    return pd.DataFrame(rows, columns=["seed", "behaviour", "errors", "steps"])


def test_table1_bars_bounded_interval_and_none_for_one_seed():
    fig = plot_table1(_table1(3))
    ax = fig.axes[0]
    spans = _errorbar_spans(ax)
    assert len(spans) == 3 and all(0 <= lo < hi <= 1000 for lo, hi in spans)
    # the 'lift' errors (2, 22, 42 of 1000) would reach below 0 with a plain t interval
    assert min(lo for lo, _ in spans) > 0
    one = plot_table1(_table1(1)).axes[0]
    assert _errorbar_spans(one) == [] and "one seed: no interval" in one.get_title()


def test_dose_response_bands_stay_in_0_1_and_name_the_dotted_lines():
    from mirror_analysis.plots.stimulation import plot_dose_response

    rows = [
        {"seed": s, "kind": k, "site": "HM.r2", "context": "trials", "dose": d, "rate": v}
        for s, noise in ((0, 0.0), (1, 0.3), (2, 0.05))
        for k in ("canonical", "field", "mirror")
        for d in (0.0, 1.0, 2.0, 3.0)
        for v in [min(1.0, (0.3 if k != "mirror" else 0.02) * d + noise * (k == "mirror"))]
    ]
    thresholds = pd.DataFrame(
        {
            "kind": ["canonical", "canonical"],
            "site": "HM.r2",
            "context": "trials",
            "threshold": [1.5, 1.8],
            "status": ["reached", "reached"],
        }
    )
    fig = plot_dose_response(pd.DataFrame(rows), value="rate", thresholds=thresholds)
    (ax,) = fig.axes
    bands = _bands(ax)
    assert bands, "three seeds: the bands are drawn"
    for band in bands:
        for path in band.get_paths():
            y = path.vertices[:, 1]
            assert y.min() >= 0.0 and y.max() <= 1.0
    # 'canonical' and 'field' are the same units here: one line, both names
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert sum("canonical" in lab for lab in labels) == 1
    assert any("canonical" in lab and "every unit of a motor field" in lab for lab in labels)
    assert any("threshold" in lab for lab in labels)  # the dotted lines are named
    assert any("95 % interval over 3 seeds" in lab for lab in labels)
    assert len([line for line in ax.lines if line.get_linestyle() == "-"]) == 2
    one = plot_dose_response(pd.DataFrame(rows).query("seed == 0"), value="rate")
    assert not _bands(one.axes[0])  # one seed: the lines only
    assert "one seed: no interval" in one.legends[0].get_title().get_text()


def test_switch_curves_and_direct_vs_loop_draw_the_reports_intervals():
    from mirror_analysis.plots.stimulation import plot_direct_vs_loop, plot_switch_curves

    switch = pd.DataFrame(
        [
            {
                "seed": s,
                "stimulated": k,
                "pair": "'pick' trials, 'go' units",
                "dose_rel": d,
                "target_rate": min(1.0, d * (0.4 if k == "SOM word units" else 0.05) + 0.1 * s),
            }
            for s in range(3)
            for k in ("SOM word units", "HM word units @ HM.r1")
            for d in (0.0, 1.0, 2.0, 3.0)
        ]
    )
    fig = plot_switch_curves(switch)
    for band in _bands(fig.axes[0]):
        y = np.concatenate([path.vertices[:, 1] for path in band.get_paths()])
        assert y.min() >= 0.0 and y.max() <= 1.0
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "HM: units preferring the word, step 1 only (loop via SOM)" in labels
    assert not _bands(plot_switch_curves(switch[switch["seed"] == 0]).axes[0])
    dvl = pd.DataFrame(
        [
            {"seed": s, "kind": k, "path": p, "per_dose": v + 0.1 * s}
            for s in range(3)
            for k, v in (("canonical", 1.0), ("field", 1.0), ("random", 0.1))
            for p in ("direct path (step 2 only)", "loop (step 1 only)")
        ]
    )
    ax = plot_direct_vs_loop(dvl).axes[0]
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert len(ticks) == 2 and "every unit of a motor field" in ticks[0]  # the same units once
    assert len(_errorbar_spans(ax)) == 4
    assert _errorbar_spans(plot_direct_vs_loop(dvl[dvl["seed"] == 0]).axes[0]) == []


def test_class_lesion_intervals_on_the_logit_scale_of_each_score():
    from mirror_analysis.plots.lesions import plot_class_lesions

    rows = [
        {"seed": s, "kind": kind, "lesion": lesion, "test": test, "behaviour": "all", "value": v}
        for s in range(3)
        for kind, lesion in (("class", "mirror"), ("random", "mirror"), ("intact", "intact"))
        for test, v in (("performance", 5.0 + 30 * s), ("recognition", 0.97 + 0.01 * s))
    ]
    fig = plot_class_lesions(pd.DataFrame(rows))
    performance, recognition = fig.axes
    assert all(0 <= lo <= hi <= 1000 for lo, hi in _errorbar_spans(performance))
    assert all(0 <= lo <= hi <= 1 for lo, hi in _errorbar_spans(recognition))
    assert _errorbar_spans(performance)
    one = plot_class_lesions(pd.DataFrame(rows).query("seed == 0"))
    assert all(_errorbar_spans(ax) == [] for ax in one.axes)


def test_accuracy_by_step_has_no_band_for_one_seed_and_marks_chance():
    from analyses.recognition import plot_accuracy_by_step

    data = pd.DataFrame(
        [
            {"seed": s, "behaviour": b, "step_in_behaviour": t, "accuracy": a}
            for s in range(3)
            for b in ("go", "pick", "lift")
            for t in range(4)
            for a in [min(1.0, 0.6 + 0.1 * t + 0.05 * s)]
        ]
    )
    ax = plot_accuracy_by_step(data).axes[0]
    assert len(_bands(ax)) == 3
    for band in _bands(ax):
        y = np.concatenate([path.vertices[:, 1] for path in band.get_paths()])
        assert y.min() >= 0.0 and y.max() <= 1.0
    assert any(line.get_label().startswith("chance") for line in ax.lines)
    one = plot_accuracy_by_step(data[data["seed"] == 0]).axes[0]
    assert not _bands(one) and one.get_title() == "one seed: no interval"


def test_fig6_labels_the_motor_units_and_keys_the_action_letters():
    rng = np.random.default_rng(1)
    frames = {"HM step 1": rng.random((3, 48)), "motor": rng.random((3, 4))}
    shapes = {"HM step 1": (6, 8), "motor": (1, 4)}
    fig = plot_activation_sequence(frames, shapes, "Fig. 6", step_labels=["f", "f", "r"])
    motor = fig.axes[3]
    assert [t.get_text() for t in motor.get_xticklabels()] == [a[0] for a in ACTIONS]
    key = fig._suptitle.get_text()
    assert all(f"{a[0]} = {a}" in key for a in ACTIONS)
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(bars) == 2  # one grey scale per row, shown
    plain = plot_activation_sequence(frames, shapes, "t", step_labels=["a", "b", "c"])
    assert "column titles" not in plain._suptitle.get_text()


def test_class_map_keys_each_row_beside_it():
    from mirror_analysis.plots.units import plot_class_map

    cells = [(r, c) for r in range(4) for c in range(4)]
    data = pd.DataFrame(
        [
            {"seed": 0, "definition": d, "row": r, "col": c, "cls": cls}
            for d, cls in (("field", "canonical"), ("previous", "execution_only"))
            for r, c in cells
        ]
    )
    fig = plot_class_map(data)
    legends = [ax.get_legend() for ax in fig.axes]
    assert all(lg is not None for lg in legends)  # a key at the right of each row
    assert [t.get_text() for t in legends[1].get_texts()] == ["execution_only"]
    assert fig.get_size_inches()[0] < 5  # one seed: a narrow figure, not a wide legend row


def test_preference_map_has_an_opacity_key():
    from mirror_analysis.plots.maps import plot_preference_map

    data = pd.DataFrame(
        {
            "row": [0, 0, 1, 1],
            "col": [0, 1, 0, 1],
            "condition": "execution",
            "preferred_behaviour": ["go", "pick", "lift", None],
            "behaviour_index": [1.0, 0.5, 0.2, np.nan],
        }
    )
    fig = plot_preference_map(data, label="behaviour")
    key = fig.axes[-1]
    assert "behaviour index" in key.get_xlabel()
    assert [t.get_text() for t in key.get_yticklabels()] == ["go", "pick", "lift"]
