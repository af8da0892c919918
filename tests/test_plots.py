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
from mirror_analysis.plots import (
    motor_fields,
    plot_activation_sequence,
    plot_confusion,
    plot_input_codes,
    plot_motor_fields,
    plot_som_fields,
    plot_table1,
    save_figure,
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


def test_motor_fields_are_the_motor_rows_of_w_td(net):
    fields = motor_fields(net)
    assert fields.shape == (4, 6, 8) and fields[0, 2, 5] == 3.0
    fig = plot_motor_fields(net)
    assert len(fig.axes) == 4 and fig.axes[0].get_title() == "forward"
    np.testing.assert_array_equal(fig.axes[0].images[0].get_array(), fields[0])


def test_som_fields_overlay_motor_contours(net):
    fig = plot_som_fields(net, [0, 1, 2, 3])
    assert len(fig.axes) == 4 and _images(fig) == 4
    assert all(len(ax.collections) >= 1 for ax in fig.axes)  # contour sets drawn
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
    assert len(fig.axes) == 30 and _images(fig) == 30
    assert fig.axes[10].images[0].get_array().shape == (5, 5)  # row 2 is the SOM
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
