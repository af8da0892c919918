"""Demonstration tables as training codes: checked whole, then encoded a chunk at a time.

A demonstration table (docs/arena.md section 8: ``vision_x, vision_y, vision_phi, action,
behaviour`` and optionally ``direction_change``) is checked row by row before any training
(:func:`check_demonstrations`) and reaches the layers as :class:`TrainingCodes`, the codes of
its rows, through a :class:`CodeStream` that encodes only the rows a chunk of training needs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from mirror_analysis._validation import as_float_array, check_table
from mirror_analysis.model.config import CodeConfig
from mirror_analysis.model.encoding import ACTIONS, WORDS

#: The columns every demonstration table has.
DEMONSTRATION_COLUMNS = ("vision_x", "vision_y", "vision_phi", "action", "behaviour")


@dataclass(frozen=True)
class TrainingCodes:
    """Encoded training streams: one row per control step."""

    vision: np.ndarray
    motor: np.ndarray
    language: np.ndarray
    lr_scale: np.ndarray

    def __len__(self) -> int:
        return len(self.vision)

    def rows(self, rows: np.ndarray) -> TrainingCodes:
        """The codes of the given rows."""
        return TrainingCodes(
            self.vision[rows], self.motor[rows], self.language[rows], self.lr_scale[rows]
        )


@dataclass(frozen=True)
class CodeStream:
    """Training codes of a demonstration stream, encoded on demand, a chunk at a time.

    ``stream(steps)`` gives the codes of training steps ``steps``, which take the rows in
    order and cycle (row ``step % n_rows``). The layers train from it chunk by chunk, so
    a 500,000-step stream is never held encoded (its float64 codes would take 720 MB).
    Encoding is row by row, so a chunk's codes equal the rows of the whole stream's.
    """

    n_rows: int
    encode: Callable[[np.ndarray], TrainingCodes]

    def __call__(self, steps: np.ndarray) -> TrainingCodes:
        return self.encode(np.asarray(steps) % self.n_rows)


def check_demonstrations(
    data: object, codes: CodeConfig | None = None, what: str = "demonstration table"
) -> pd.DataFrame:
    """Refuse a demonstration table that encoding would fail on, naming what is wrong.

    Cheap checks of every row: the columns of :data:`DEMONSTRATION_COLUMNS`, finite
    numeric vision columns, ``vision_x`` and ``vision_y`` inside the coded ranges of
    ``codes`` (default :class:`~mirror_analysis.model.config.CodeConfig`), known actions and
    words, and a boolean ``direction_change`` where present.

    Raises
    ------
    ValueError
        Naming ``what``, the column, the first bad value and what was expected.
    """
    table = check_table(data, DEMONSTRATION_COLUMNS, what)
    c = codes if codes is not None else CodeConfig()
    for col, bounds in (("vision_x", c.x_range), ("vision_y", c.y_range), ("vision_phi", None)):
        values = as_float_array(table[col].to_numpy(), f"{what} column {col!r}")
        if bounds is not None:
            outside = (values < bounds[0]) | (values > bounds[1])
            if outside.any():
                row = int(np.flatnonzero(outside)[0])
                raise ValueError(
                    f"{what} column {col!r} holds {float(values[row])!r} (row {row}); expected "
                    f"values in [{bounds[0]}, {bounds[1]}]"
                )
    for col, names in (("action", ACTIONS), ("behaviour", WORDS)):
        known = table[col].isin(names).to_numpy()
        if not known.all():
            row = int(np.flatnonzero(~known)[0])
            raise ValueError(
                f"{what} column {col!r} holds {table[col].iloc[row]!r:.80} (row {row}); "
                f"expected one of {names}"
            )
    if "direction_change" in table.columns:
        flags = table["direction_change"]
        if not (pd.api.types.is_bool_dtype(flags) or flags.isin([0, 1]).all()):
            bad = flags[~flags.isin([0, 1])].iloc[0]
            raise ValueError(
                f"{what} column 'direction_change' holds {bad!r}; expected true or false"
            )
    return table
