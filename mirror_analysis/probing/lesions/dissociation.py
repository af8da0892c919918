"""Double dissociations: set lesions beside random controls, and their deficits.

*Set lesions* (:func:`set_lesions`) silence every unit of a set beside size-matched random
sets (and, for two sets of different sizes, random subsets of the larger one to the size of
the smaller). Each lesion's *deficit* in a test is the share of the way from the intact
score to chance it lost (:func:`damage`), so the two tests are on one scale, and its
*dissociation* is the performance deficit minus the recognition deficit
(:func:`lesion_deficits`): a set whose lesion harms performance only has dissociation 1, one
that harms recognition only -1. Comparing the dissociation of a set with that of its
controls (:func:`control_difference`, :func:`matched_difference`) is the class x test
interaction of a double dissociation (Teuber 1955; Shallice 1988). The functions take unit
index arrays, never a classifier.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_int, check_rng, check_table, integer_array
from mirror_analysis.probing.lesions.scoring import (
    SCORE_COLUMNS,
    TESTS,
    Scorer,
    _check_sets,
    _keyed,
    _n_hidden,
    _stack,
)

# -- set lesions and their controls -----------------------------------------------------------
#: The kinds of lesion of :func:`set_lesions`.
KINDS = ("intact", "class", "random", "matched")
SET_COLUMNS = ("kind", "lesion", "repeat", "n_units", *SCORE_COLUMNS)


def draw_lesions(
    score: Callable[[np.ndarray], pd.DataFrame],
    draws: Mapping[str, tuple[Sequence[int] | np.ndarray, int]],
    n_draws: int,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Lesions of random subsets: for each name, ``n_draws`` sets of ``size`` units drawn
    uniformly without replacement from its ``pool``.

    Parameters
    ----------
    score
        Unit set -> scores (``SCORE_COLUMNS``), e.g. a :class:`Scorer`.
    draws
        Name -> ``(pool, size)``: the units to draw from (indices) and how many.
    n_draws
        Sets drawn per name.
    rng
        The only source of randomness.

    Returns
    -------
    pandas.DataFrame
        ``lesion, repeat, n_units, test, behaviour, metric, value, n``.
    """
    n_draws = check_int(n_draws, "n_draws")
    rng = check_rng(rng)
    if not isinstance(draws, Mapping) or len(draws) == 0:
        raise ValueError(
            f"draws must be a non-empty mapping name -> (pool, size), got {draws!r:.80}"
        )
    rows = []
    for name, (pool, size) in draws.items():
        pool = np.unique(integer_array(pool, f"pool of {name!r}"))
        size = check_int(size, f"size of {name!r}", minimum=0)
        if size > pool.size:
            raise ValueError(
                f"size of {name!r} is {size}, more than the {pool.size} units it is drawn from"
            )
        for repeat in range(n_draws):
            units = np.sort(rng.choice(pool, size=size, replace=False))
            labels = {"lesion": name, "repeat": repeat, "n_units": size}
            rows.append((labels, score(units)))
    return _stack(rows, ["lesion", "repeat", "n_units", *SCORE_COLUMNS])


def random_lesions(
    net: Any,
    sizes: Mapping[str, int],
    n_repeats: int,
    states: pd.DataFrame,
    demonstrations: pd.DataFrame,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Size-matched random lesions: for each name, ``n_repeats`` sets of ``sizes[name]``
    units drawn uniformly without replacement from all HM units.

    Returns
    -------
    pandas.DataFrame
        ``lesion, repeat, n_units, test, behaviour, metric, value, n``.
    """
    n = _n_hidden(net)
    n_repeats = check_int(n_repeats, "n_repeats")
    rng = check_rng(rng)
    if not isinstance(sizes, Mapping) or len(sizes) == 0:
        raise ValueError(f"sizes must be a non-empty mapping name -> size, got {sizes!r:.80}")
    for name, size in sizes.items():
        if check_int(size, f"size of {name!r}", minimum=0) > n:
            raise ValueError(f"size of {name!r} is {size}, more than the {n} HM units")
    scorer = Scorer(net, states, demonstrations)
    pools = {name: (np.arange(n), size) for name, size in sizes.items()}
    return draw_lesions(scorer, pools, n_repeats, rng)


def set_lesions(
    score: Callable[[np.ndarray], pd.DataFrame],
    sets: Mapping[str, Sequence[int] | np.ndarray],
    n_units: int,
    *,
    n_random: int,
    rng: np.random.Generator,
    matched: tuple[str, str] | None = None,
) -> pd.DataFrame:
    """Lesion every unit of each set, beside size-matched random sets (and size-matched
    subsets of two sets to be compared).

    Parameters
    ----------
    score
        Unit set -> scores (``SCORE_COLUMNS``): a :class:`Scorer`, or a stand-in.
    sets
        Lesion name -> unit indices (or a mask); ``'intact'`` is reserved.
    n_units
        Units of the area (the random sets are drawn from ``0 .. n_units - 1``).
    n_random
        Random sets per lesion, and subsets per matched pair.
    rng
        The only source of randomness.
    matched
        Two names of ``sets`` to compare at equal size: when both are non-empty and of
        different sizes, the larger is also lesioned in ``n_random`` random subsets of the
        smaller's size (rows of kind ``'matched'``, named after the larger).

    Returns
    -------
    pandas.DataFrame
        :data:`SET_COLUMNS`: ``kind`` ``'intact'`` (``lesion`` 'intact', no units),
        ``'class'`` (each set whole, repeat 0), ``'random'`` (as many units drawn from the
        whole area, repeats 0 .. n_random - 1, named after the set they control) and
        ``'matched'``. An empty set scores as the intact network.
    """
    n_units = check_int(n_units, "n_units")
    checked = _check_sets(sets, n_units, "sets")
    if "intact" in checked:
        raise ValueError("'intact' is reserved for the unlesioned network; rename that set")
    n_random = check_int(n_random, "n_random")
    rng = check_rng(rng)
    rows = [
        (
            {"kind": "intact", "lesion": "intact", "repeat": 0, "n_units": 0},
            score(np.array([], dtype=np.int64)),
        )
    ]
    for name, units in checked.items():
        labels = {"kind": "class", "lesion": name, "repeat": 0, "n_units": int(units.size)}
        rows.append((labels, score(units)))
    out = [_stack(rows, SET_COLUMNS)]
    pools = {name: (np.arange(n_units), int(units.size)) for name, units in checked.items()}
    out.append(draw_lesions(score, pools, n_random, rng).assign(kind="random"))
    if matched is not None:
        if len(matched) != 2 or any(m not in checked for m in matched) or matched[0] == matched[1]:
            raise ValueError(
                f"matched must name two different sets of {list(checked)}, got {matched!r}"
            )
        a, b = (checked[m] for m in matched)
        if a.size and b.size and a.size != b.size:
            big, small = (matched[0], b.size) if a.size > b.size else (matched[1], a.size)
            draws = {big: (checked[big], int(small))}
            out.append(draw_lesions(score, draws, n_random, rng).assign(kind="matched"))
    return pd.concat([o[list(SET_COLUMNS)] for o in out], ignore_index=True)


def class_lesions(
    net: Any,
    classes: Mapping[str, Sequence[int] | np.ndarray],
    states: pd.DataFrame,
    demonstrations: pd.DataFrame,
    *,
    n_random: int,
    rng: np.random.Generator,
    matched: tuple[str, str] | None = None,
) -> pd.DataFrame:
    """:func:`set_lesions` of a network on the given tests (one :class:`Scorer`)."""
    n = _n_hidden(net)
    scorer = Scorer(net, states, demonstrations)
    return set_lesions(scorer, classes, n, n_random=n_random, rng=rng, matched=matched)


# -- deficits and dissociations ---------------------------------------------------------
def damage(
    value: np.ndarray | float, intact: np.ndarray | float, chance: np.ndarray | float
) -> np.ndarray:
    """How far a lesion moved a score from the intact network toward chance:
    ``(value - intact) / (chance - intact)``: 0 intact, 1 at chance (NaN if the intact
    network scores at chance). Comparable between tests of different units."""
    v, i, c = (np.asarray(a, dtype=np.float64) for a in (value, intact, chance))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(c != i, (v - i) / np.where(c != i, c - i, 1.0), np.nan)


#: The columns :func:`lesion_deficits` adds: each test's deficit and their difference.
DEFICIT_COLUMNS = ("performance_deficit", "recognition_deficit", "dissociation")


def lesion_deficits(
    lesions: pd.DataFrame, chance: pd.DataFrame, by: Sequence[str] = ()
) -> pd.DataFrame:
    """Each lesion's deficit in both tests on one scale, and its dissociation.

    The deficit in a test is :func:`damage` of the score over all steps (behaviour
    ``'all'``): the share of the way from the intact score to chance lost, 0 intact, 1 at
    chance (above 1: worse than a constant answer; negative: better than intact). The
    *dissociation* is the performance deficit minus the recognition deficit: +1 for a lesion
    that harms performance only, as far as chance; -1 for one that harms recognition only.

    Parameters
    ----------
    lesions
        :func:`set_lesions` output (``kind, lesion, repeat, n_units, test, behaviour,
        value``, plus ``by``), with one ``'intact'`` row per test and ``by`` group.
    chance
        :func:`~mirror_analysis.probing.lesions.scoring.chance_levels` output (``test, behaviour,
        value`` plus ``by``).
    by
        Grouping columns of both tables (e.g. ``['seed']``).

    Returns
    -------
    pandas.DataFrame
        One row per lesion but the intact one: ``by + [kind, lesion, repeat, n_units,
        performance, recognition, performance_deficit, recognition_deficit,
        dissociation]`` (``performance``, ``recognition``: the raw scores). NaN where the
        intact network already scores at chance.
    """
    by = list(by)
    need = ["kind", "lesion", "repeat", "n_units", "test", "behaviour", "value"]
    check_table(lesions, [*by, *need], "lesions")
    check_table(chance, [*by, "test", "behaviour", "value"], "chance")
    (rows, keys), (ch, _) = _keyed(lesions, by), _keyed(chance, by)
    ids = [*keys, "kind", "lesion", "repeat", "n_units"]
    rows = rows[rows["behaviour"] == "all"]
    wide = rows.groupby([*ids, "test"], sort=False)["value"].first().unstack("test")
    missing = [t for t in TESTS if t not in wide.columns]
    if missing:
        raise ValueError(f"lesions lacks scores of the tests {missing}")
    wide = wide[list(TESTS)].reset_index().rename_axis(columns=None)
    intact = wide[wide["kind"] == "intact"]
    if len(intact) == 0:
        raise ValueError("lesions has no 'intact' rows: the deficits are measured from them")
    if intact.duplicated(keys).any():
        raise ValueError(f"lesions has more than one 'intact' row per group of {by}")
    ch = ch[ch["behaviour"] == "all"].groupby([*keys, "test"])["value"].first().unstack("test")
    ch = ch.reindex(columns=list(TESTS)).reset_index().rename_axis(columns=None)
    out = wide[wide["kind"] != "intact"].merge(
        intact[[*keys, *TESTS]], on=keys, how="left", suffixes=("", "_intact")
    )
    out = out.merge(ch, on=keys, how="left", suffixes=("", "_chance"))
    for t in TESTS:
        out[f"{t}_deficit"] = damage(out[t], out[f"{t}_intact"], out[f"{t}_chance"])
    out["dissociation"] = out["performance_deficit"] - out["recognition_deficit"]
    ids = [*by, "kind", "lesion", "repeat", "n_units"]
    return out[[*ids, *TESTS, *DEFICIT_COLUMNS]].reset_index(drop=True)


def _set_values(deficits: pd.DataFrame, by: list[str], measure: str) -> pd.DataFrame:
    """Per group and set: the mean ``measure`` of its whole lesion (NaN for an empty set), of
    its random controls and of its matched subsets, as columns ``class, random, matched``."""
    check_table(deficits, [*by, "kind", "lesion", "n_units", measure], "deficits")
    frame, keys = _keyed(deficits, by)
    frame = frame.assign(_v=frame[measure].where(frame["n_units"] > 0))
    frame = frame[frame["kind"].isin(["class", "random", "matched"])]
    wide = frame.groupby([*keys, "lesion", "kind"], sort=False)["_v"].mean().unstack("kind")
    return wide.reindex(columns=["class", "random", "matched"])


def _per_group(values: pd.Series, deficits: pd.DataFrame, by: list[str]) -> pd.Series:
    """``values`` (indexed by the group keys) for every group of ``deficits``, in order."""
    frame, keys = _keyed(deficits, by)
    groups = frame[keys].drop_duplicates()
    index = pd.MultiIndex.from_frame(groups) if len(keys) > 1 else pd.Index(groups[keys[0]])
    out = values.reindex(index)
    return out.reset_index(drop=True) if not by else out


def _of(wide: pd.DataFrame, lesion: str, kind: str) -> pd.Series:
    """Column ``kind`` of set ``lesion``, indexed by the group keys (empty if no such set)."""
    if lesion not in wide.index.get_level_values("lesion"):
        return pd.Series(dtype=float)
    return wide.xs(lesion, level="lesion")[kind]


def control_difference(
    deficits: pd.DataFrame,
    lesion: str,
    measure: str = "dissociation",
    by: Sequence[str] = ("seed",),
) -> pd.Series:
    """``measure`` of the lesion of the whole set ``lesion`` minus the mean over its
    size-matched random controls, per ``by`` group (NaN where the set is empty or missing).
    """
    by = list(by)
    wide = _set_values(deficits, by, measure)
    diff = _of(wide, lesion, "class") - _of(wide, lesion, "random")
    return _per_group(diff, deficits, by).rename(f"{lesion} - random")


def matched_difference(
    deficits: pd.DataFrame,
    first: str,
    second: str,
    measure: str = "dissociation",
    by: Sequence[str] = ("seed",),
) -> pd.Series:
    """``measure`` of set ``first`` minus that of set ``second`` at equal size, per group.

    The larger of the two sets enters as the mean over its random subsets of the smaller's
    size (the ``'matched'`` rows of :func:`set_lesions`), the smaller whole; two sets of
    one size enter whole. NaN where either set is empty or missing.
    """
    by = list(by)
    wide = _set_values(deficits, by, measure)

    def value(name: str) -> pd.Series:
        whole, sub = _of(wide, name, "class"), _of(wide, name, "matched")
        if len(whole) == 0:
            return whole
        return sub.where(sub.notna() & whole.notna(), whole)

    diff = value(first) - value(second)
    return _per_group(diff, deficits, by).rename(f"{first} - {second}")
