"""Tables over a classification of HM units: how many units of each class, and where.

Per seed and definition (:mod:`mirror_analysis.probing.units.classes`):
:func:`class_proportions` under both denominators and :func:`mirror_fraction`;
:func:`class_transitions`, how the previous definitions' classes map onto the field's;
:func:`threshold_sweep`, the field's proportions for other ``min_effect`` thresholds of the
same cell tests; :func:`rf_enrichment`, whether the units of a class are enriched in the
motor units' receptive fields (:mod:`mirror_analysis.probing.units.motor_fields`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from mirror_analysis._validation import check_choice, check_positive
from mirror_analysis.probing.units.classes import (
    CLASSES,
    DEFINITIONS,
    PREVIOUS_CLASSES,
    _check_classes,
    classes_from_cells,
)
from mirror_analysis.stats.summary import odds_ratio


def _classes_of(definition: str) -> tuple[str, ...]:
    return CLASSES if definition == "field" else PREVIOUS_CLASSES


def class_proportions(classes: pd.DataFrame) -> pd.DataFrame:
    """Counts and fractions of each class per seed and definition, under both denominators.

    Returns columns ``seed, definition, cls, n, fraction`` (of all units),
    ``fraction_modulated`` (of the modulated units; NaN for ``'unmodulated'`` and when no
    unit is modulated), ``n_modulated`` and ``n_units``.
    """
    c = _check_classes(classes, ["seed", "definition", "cls"])
    rows = []
    for (seed, definition), g in c.groupby(["seed", "definition"], sort=True):
        names = _classes_of(definition)
        counts = g["cls"].value_counts()
        n_mod = int(sum(counts.get(k, 0) for k in names[:-1]))
        for k in names:
            n = int(counts.get(k, 0))
            frac_mod = n / n_mod if (k != "unmodulated" and n_mod) else np.nan
            rows.append((seed, definition, k, n, n / len(g), frac_mod, n_mod, len(g)))
    return pd.DataFrame(
        rows,
        columns=[
            "seed",
            "definition",
            "cls",
            "n",
            "fraction",
            "fraction_modulated",
            "n_modulated",
            "n_units",
        ],
    )


def mirror_fraction(classes: pd.DataFrame) -> pd.DataFrame:
    """The mirror fraction among modulated units per seed and definition."""
    p = class_proportions(classes)
    m = p[p["cls"] == "mirror"][["seed", "definition", "fraction_modulated", "n_modulated"]]
    return m.rename(columns={"fraction_modulated": "mirror_fraction"}).reset_index(drop=True)


def class_transitions(classes: pd.DataFrame) -> pd.DataFrame:
    """How each unit's class under the previous definitions maps onto the field's.

    Returns columns ``seed, before`` (previous class), ``after`` (field class), ``n`` (every
    pair, zero counts included).
    """
    c = _check_classes(classes, ["seed", "definition", "unit", "cls"])
    for d in DEFINITIONS:
        if d not in set(c["definition"]):
            raise ValueError(f"classes hold no classification of definition {d!r}")
    wide = c.pivot_table(
        index=["seed", "unit"], columns="definition", values="cls", aggfunc="first"
    )
    rows = []
    for seed, g in wide.groupby(level="seed", sort=True):
        pair = pd.crosstab(g["previous"], g["field"]).reindex(
            index=PREVIOUS_CLASSES, columns=CLASSES
        )
        pair = pair.fillna(0).astype(int)
        rows.extend((seed, b, a, int(pair.loc[b, a])) for b in PREVIOUS_CLASSES for a in CLASSES)
    return pd.DataFrame(rows, columns=["seed", "before", "after", "n"])


def threshold_sweep(
    cells: pd.DataFrame, min_effects: Sequence[float], alpha: float = 0.05
) -> pd.DataFrame:
    """The field's class proportions for other ``min_effect`` thresholds (same cell tests).

    Returns ``seed, min_effect, cls, n, fraction, fraction_modulated, n_modulated,
    n_units`` (:func:`class_proportions` per threshold).
    """
    parts = []
    for m in min_effects:
        m = check_positive(m, "min_effect", allow_zero=True)
        cls = classes_from_cells(cells, alpha=alpha, min_effect=m)
        props = class_proportions(cls[["seed", "cls"]].assign(definition="field"))
        parts.append(props.drop(columns="definition").assign(min_effect=m))
    out = pd.concat(parts, ignore_index=True)
    return out[["seed", "min_effect", *[c for c in out.columns if c not in ("seed", "min_effect")]]]


# -- the paper's claims about F5 ----------------------------------------------------------------
def rf_enrichment(classes: pd.DataFrame, cls: str = "canonical") -> pd.DataFrame:
    """Are units of class ``cls`` enriched in the union of the motor fields?

    Per seed (field definitions), the 2 x 2 table of modulated units: ``cls`` vs the other
    modulated classes, inside vs outside any motor unit's receptive field (column
    ``in_motor_rf``, see :func:`~mirror_analysis.probing.units.classes.classify_units`'
    ``motor_rf``); Fisher's exact test (one-sided, enrichment) and the odds ratio
    (Haldane-corrected when a cell is 0).

    Returns columns ``seed, cls, a`` (cls in RF), ``b`` (cls outside), ``c`` (others in RF),
    ``d`` (others outside), ``odds_ratio``, ``p_value``, ``frac_cls_in_rf`` (``a / (a +
    b)``), ``frac_other_in_rf`` (``c / (c + d)``) and ``frac_rf_is_cls`` (``a / (a + c)``).
    """
    check_choice(cls, "class", CLASSES[:4])
    c = _check_classes(classes, ["seed", "definition", "cls", "in_motor_rf"])
    c = c[c["definition"] == "field"]
    rows = []
    for seed, g in c.groupby("seed", sort=True):
        g = g[g["cls"] != "unmodulated"]
        target, inside = (g["cls"] == cls).to_numpy(), g["in_motor_rf"].to_numpy(bool)
        a, b = int(np.sum(target & inside)), int(np.sum(target & ~inside))
        cc, d = int(np.sum(~target & inside)), int(np.sum(~target & ~inside))
        table = [[a, b], [cc, d]]
        rows.append(
            {
                "seed": seed,
                "cls": cls,
                "a": a,
                "b": b,
                "c": cc,
                "d": d,
                "odds_ratio": odds_ratio(table),
                "p_value": float(stats.fisher_exact(table, alternative="greater").pvalue),
                "frac_cls_in_rf": a / (a + b) if a + b else np.nan,
                "frac_other_in_rf": cc / (cc + d) if cc + d else np.nan,
                "frac_rf_is_cls": a / (a + cc) if a + cc else np.nan,
            }
        )
    return pd.DataFrame(rows)
