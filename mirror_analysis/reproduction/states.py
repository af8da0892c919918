"""The test states every experiment reads: their columns, their codes, checks of the tables.

The experiments are pure functions of plain data (no world): anything that needs the arena
(sampling random states, asking the teacher) is the caller's, and they receive DataFrames,
vision codes and models. A *model* is anything with ``perform(vision_codes, words)`` (and
``recognise(vision_codes, motor_codes)``) returning objects with ``.motor``/``.action``
(``.word``/``.word_distance``): :class:`~mirror_analysis.model.network.MirrorNetwork` and the
one-step models of :mod:`mirror_analysis.reproduction.onestep`. This module holds what they
share: the vision-frame state columns, the vision codes of a table's states under a model's
code configuration, the check of a categorical column and the extra grouping columns.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis.model.config import CodeConfig
from mirror_analysis.model.encoding import encode_vision

STATE_COLUMNS = ("vision_x", "vision_y", "vision_phi")


def _check_values(series: pd.Series, name: str, choices: Sequence[str]) -> None:
    bad = sorted(set(series.astype(str)) - set(choices))
    if series.isna().any():
        raise ValueError(f"column {name!r} has missing values; expected one of {tuple(choices)}")
    if bad:
        raise ValueError(f"unknown {name} {bad[0]!r} in the data; expected one of {tuple(choices)}")


def _codes_of(model: Any) -> CodeConfig:
    config = getattr(model, "config", None)
    codes = getattr(config, "codes", None)
    return codes if isinstance(codes, CodeConfig) else CodeConfig()


def _vision_codes(model: Any, states: pd.DataFrame) -> np.ndarray:
    return encode_vision(
        states["vision_x"].to_numpy(float),
        states["vision_y"].to_numpy(float),
        states["vision_phi"].to_numpy(float),
        _codes_of(model),
    )


def _extra(by: Sequence[str] | None) -> list[str]:
    return [] if by is None else list(by)
