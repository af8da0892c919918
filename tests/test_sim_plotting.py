"""Report helpers: trajectory plots."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from sim_bullet import plot_trajectories


def test_plot_trajectories_dataframe_and_arrays() -> None:
    df = pd.DataFrame(
        {
            "x": [30.0, 29.1, 28.2, 28.2],
            "y": [0.0, 0.0, 0.0, 0.0],
            "behaviour": ["go"] * 2 + ["pick"] * 2,
        }
    )
    fig, ax = plt.subplots()
    try:
        out = plot_trajectories(df, ax)
        assert out is ax
        assert len(ax.lines) >= 3
        assert ax.get_ylim()[0] > ax.get_ylim()[1]  # front wall (x = 0) at the top
        labels = {t.get_text() for t in ax.get_legend().get_texts()}
        assert {"go", "pick"} <= labels
        ax2 = plot_trajectories(
            [np.array([[10, 1, 0], [9, 1, 0]]), np.array([[20, -5], [21, -5]])],
            ax,
            labels=["a", "b"],
        )
        assert ax2 is ax
    finally:
        plt.close(fig)


def test_plot_trajectories_bad_array() -> None:
    fig, ax = plt.subplots()
    try:
        with pytest.raises(ValueError, match="trajectory"):
            plot_trajectories(np.zeros((3, 1)), ax)
    finally:
        plt.close(fig)
