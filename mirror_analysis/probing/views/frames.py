"""What every view of a recording shares: its trial structure, unit populations, long frames.

The trial rows sorted by episode and step (each step once in an episode), the populations a
view averages over (every unit, :data:`ALL`, then each unit class present,
:func:`unit_class_labels`), and the long-form frames of the views, led by ``seed, area,
signal, condition``, whose string columns are categorical. The views are listed in
:mod:`mirror_analysis.probing.views`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import as_units, check_table, integer_array
from mirror_analysis.probing.probes import Recording
from mirror_analysis.probing.responses import RESPONSE_SIGNALS
from mirror_analysis.probing.units.classes import CLASSES

#: The label of the whole population (every unit) and of every behaviour pooled.
ALL = "all"


def _signal(area: str, condition: str) -> str:
    """The ``signal`` label of an area's response in a condition."""
    return "-distance" if area == "SOM" else RESPONSE_SIGNALS[area][condition].split(".")[1]


def _head(recording: Recording, area: str, condition: str) -> dict[str, Any]:
    """The leading columns of a view's rows: ``seed, area, signal, condition``."""
    return {
        "seed": np.int64(recording.seed),
        "area": area,
        "signal": _signal(area, condition),
        "condition": condition,
    }


def _structure(recording: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(order, episode, step)``: the trial rows sorted by episode then step, and the
    episode and step of each sorted row. Refuses a step recorded twice in an episode."""
    if not isinstance(recording, Recording):
        raise ValueError(f"recording must be a probes.Recording, got {type(recording)!r}")
    trials = check_table(
        recording.trials, ["episode", "step", "behaviour", "action"], "recording trials"
    )
    episode = trials["episode"].to_numpy()
    step = integer_array(trials["step"].to_numpy(), "trials column 'step'")
    order = np.lexsort((step, episode))
    e, s = episode[order], step[order]
    if step.size and step.min() < 0:
        raise ValueError(f"trials column 'step' holds {step.min()}; expected steps >= 0")
    twice = np.flatnonzero((e[1:] == e[:-1]) & (s[1:] == s[:-1]))
    if twice.size:
        raise ValueError(
            f"episode {e[twice[0]]!r} holds step {s[twice[0]]} twice; expected one row per "
            "step of an episode"
        )
    return order, e, s


def unit_class_labels(classes: pd.DataFrame, n_units: int, seed: int) -> np.ndarray:
    """Each unit's class (object array ``(n_units,)``, None for units the frame lacks).

    ``classes`` is a :func:`~mirror_analysis.probing.units.classes.classify_units` frame
    (``unit, cls``; with a ``definition`` column only the field's definitions are used, with a
    ``seed`` column only the rows of ``seed``).
    """
    c = check_table(classes, ["unit", "cls"], "classes")
    if "definition" in c.columns:
        c = c[c["definition"] == "field"]
        if c.empty:
            raise ValueError("classes hold no classification of definition 'field'")
    if "seed" in c.columns:
        seeds = sorted(set(c["seed"].tolist()))
        c = c[c["seed"] == seed]
        if c.empty:
            raise ValueError(f"classes hold no unit of seed {seed}; they hold seeds {seeds}")
    units = integer_array(c["unit"].to_numpy(), "classes column 'unit'")
    as_units(units, n_units, "classes column 'unit'")
    if np.unique(units).size != units.size:
        raise ValueError("classes name a unit twice; expected one row per unit")
    cls = c["cls"].astype(str).to_numpy()
    unknown = sorted(set(cls) - set(CLASSES))
    if unknown:
        raise ValueError(f"unknown unit classes {unknown}; expected some of {CLASSES}")
    out = np.full(n_units, None, dtype=object)
    out[units] = cls
    return out


def _groups(
    recording: Recording, classes: pd.DataFrame | None, n_units: int, area: str
) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The populations averaged over: every unit (:data:`ALL`), then each class present.

    Returns their names, the averaging matrix ``(n_units, n_groups)`` (columns sum to 1)
    and their sizes.
    """
    names, masks = [ALL], [np.ones(n_units, dtype=bool)]
    if classes is not None:
        if area != "HM":
            raise ValueError(f"unit classes are classes of HM units; got area {area!r}")
        labels = unit_class_labels(classes, n_units, recording.seed)
        for cls in CLASSES:
            mask = labels == cls
            if mask.any():
                names.append(cls)
                masks.append(mask)
    member = np.stack(masks, axis=1).astype(np.float64)
    sizes = member.sum(axis=0)
    return names, member / sizes, sizes.astype(np.int64)


def _labels(values: Any, repeat: int = 1, tile: int = 1) -> pd.Categorical:
    """String labels ``values`` (None: missing), each repeated ``repeat`` times and the
    whole tiled ``tile`` times, as a categorical built from codes (fast at any length)."""
    codes, categories = pd.factorize(np.asarray(values, dtype=object), use_na_sentinel=True)
    return pd.Categorical.from_codes(
        np.tile(np.repeat(codes, repeat), tile),
        categories=pd.Index(categories.tolist(), dtype="str"),
    )


def _frame(columns: dict[str, Any], n: int) -> pd.DataFrame:
    """A frame of ``n`` rows from arrays and scalars: scalars are broadcast, strings (and
    object arrays) become categorical columns, as in :meth:`Recording.to_frame`."""
    out = {}
    for key, v in columns.items():
        if isinstance(v, str):
            v = _labels([v], n)
        elif isinstance(v, np.ndarray) and v.dtype == object:
            v = _labels(v)
        elif np.ndim(v) == 0:
            v = np.broadcast_to(v, n)
        out[key] = v
    return pd.DataFrame(out)


def _concat(parts: list[pd.DataFrame]) -> pd.DataFrame:
    """Frames of one schema stacked; categorical columns stay categorical."""
    from pandas.api.types import union_categoricals

    columns = {}
    for key in parts[0].columns:
        if isinstance(parts[0][key].dtype, pd.CategoricalDtype):
            columns[key] = union_categoricals([p[key].array for p in parts])
        else:
            columns[key] = np.concatenate([p[key].to_numpy() for p in parts])
    return pd.DataFrame(columns)
