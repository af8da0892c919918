"""Lesions of the HM area: ablation curves, double dissociations, per-field lesions.

A lesion silences HM units at every HM site (recognition, performance steps 1 and 2;
:func:`mirror_analysis.model.perturb.lesion`); the weights are never changed. Every lesion is
measured by the two tests of the paper, each in one batched call:

- performance: the Table 1 protocol
(:func:`~mirror_analysis.reproduction.experiments.table1_protocol`)
  on the caller's states, as errors per 1000 steps per behaviour and over all steps;
- recognition: :func:`~mirror_analysis.reproduction.experiments.recognition_steps` on the caller's
  demonstrations, as the share of steps whose word is recognised correctly.

*Ablation curves* (Morcos, Barrett, Rabinowitz & Botvinick 2018) lesion growing fractions of
the HM area in a given *order* (a permutation of the units): random orders give the null
band, targeted orders (e.g. by output-potent weight, :func:`output_potency`, or by class
selectivity, :func:`selectivity_index`) test whether some units matter more.

*Set lesions* (:func:`set_lesions`) silence every unit of a set beside size-matched random
sets (and, for two sets of different sizes, random subsets of the larger one to the size of
the smaller). Each lesion's *deficit* in a test is the share of the way from the intact
score to chance it lost (:func:`damage`), so the two tests are on one scale, and its
*dissociation* is the performance deficit minus the recognition deficit
(:func:`lesion_deficits`): a set whose lesion harms performance only has dissociation 1, one
that harms recognition only -1. Comparing the dissociation of a set with that of its
controls (:func:`control_difference`, :func:`matched_difference`) is the class x test
interaction of a double dissociation (Teuber 1955; Shallice 1988).

*Field lesions* (:func:`field_lesions`) silence one motor unit's receptive field at a time
and score Table 1 per teacher's action (:func:`action_errors`): the 4 x 4 table of deficits
(:func:`action_deficits`) is diagonal when each field carries only its own action
(:func:`action_specificity`). *Path lesions* (:func:`path_lesions`) restrict a lesion to the
input (step 1) or the output (step 2) path of performance. The functions take unit index
arrays, never a classifier.

*Chance*: with every HM unit silenced, no input reaches the SOM through the HM area and the
motor rows of ``W_td r2`` are zero, so both tests answer a constant (:func:`ablated_answers`)
and score the base rate of that answer (:func:`chance_levels`): for a constant action ``a``,
``1000 (1 - P(teacher = a))`` errors per 1000 steps of a behaviour; for a constant word
``w``, accuracy ``P(behaviour = w)``. Every ablation curve ends there.

Scores are long-form: ``test`` ('performance' or 'recognition'), ``behaviour`` (a word or
'all'), ``metric`` ('errors_per_1000' or 'accuracy'), ``value`` and ``n`` (steps).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import (
    as_float_array,
    as_units,
    check_choice,
    check_int,
    check_rng,
    check_table,
    integer_array,
)
from mirror_analysis.model.encoding import (
    ACTIONS,
    WORDS,
    encode_motor,
    encode_vision,
    word_distances,
)
from mirror_analysis.model.perturb import Perturbation, Perturbed, lesion
from mirror_analysis.reproduction.experiments import (
    STATE_COLUMNS,
    recognition_steps,
    table1_protocol,
)

TESTS = ("performance", "recognition")
#: The score of each test: Table 1 errors per 1000 steps; recognition accuracy.
METRICS = {"performance": "errors_per_1000", "recognition": "accuracy"}
SCORE_COLUMNS = ("test", "behaviour", "metric", "value", "n")
CURVE_COLUMNS = ("order", "repeat", "fraction", "n_ablated", *SCORE_COLUMNS)
#: The HM sites of the performance pass.
PERFORMANCE_HM_SITES = ("HM.r1", "HM.r2")
#: The two paths of a performance pass through the HM area: step 1 feeds the SOM, step 2
#: drives the motor units.
PERFORMANCE_PATHS: dict[str, tuple[str, ...]] = {"input": ("HM.r1",), "output": ("HM.r2",)}


# -- validation ---------------------------------------------------------------------------
def _n_hidden(net: Any) -> int:
    layout = getattr(net, "layout", None)
    if layout is None or not hasattr(layout, "n_hidden"):
        raise ValueError(f"net must be a MirrorNetwork (with .layout.n_hidden), got {net!r:.80}")
    return int(layout.n_hidden)


def check_fractions(fractions: Sequence[float] | np.ndarray) -> np.ndarray:
    """Fractions of units to ablate: a non-empty, strictly increasing sequence in [0, 1]."""
    arr = as_float_array(fractions, "fractions")
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"fractions must be a non-empty 1-D sequence, got shape {arr.shape}")
    outside = arr[(arr < 0.0) | (arr > 1.0)]
    if outside.size:
        raise ValueError(f"fractions must lie in [0, 1], got {float(outside[0])!r}")
    if np.any(np.diff(arr) <= 0):
        raise ValueError(f"fractions must be strictly increasing, got {arr.tolist()}")
    return arr


def check_order(order: Sequence[int] | np.ndarray, n_units: int, name: str = "order") -> np.ndarray:
    """Ablation orders as an ``(n_orders, n_units)`` array, each row a permutation of the units.

    A 1-D order is one row. Empty orders, unknown (out-of-range) units, repeated or missing
    units are refused: a curve must be able to reach the full ablation.
    """
    n_units = check_int(n_units, "n_units")
    arr = integer_array(order, name)
    if arr.size == 0:
        raise ValueError(f"{name} is empty: expected a permutation of the {n_units} units")
    arr = np.atleast_2d(arr)
    if arr.ndim != 2 or arr.shape[1] != n_units:
        raise ValueError(
            f"{name} must have shape ({n_units},) or (n_orders, {n_units}) (every unit once), "
            f"got {np.shape(order)}"
        )
    if arr.min() < 0 or arr.max() >= n_units:
        bad = int(arr.min()) if arr.min() < 0 else int(arr.max())
        raise ValueError(f"unknown unit {bad} in {name}: expected indices 0 .. {n_units - 1}")
    for k, row in enumerate(arr):
        counts = np.bincount(row, minlength=n_units)
        if np.any(counts != 1):
            dup = int(np.flatnonzero(counts > 1)[0])
            raise ValueError(
                f"{name} row {k} is not a permutation: unit {dup} appears "
                f"{int(counts[dup])} times and {int(np.sum(counts == 0))} units are missing"
            )
    return arr


def _check_named(
    items: Mapping[str, object],
    what: str,
    item: str,
    kind: str,
    check: Callable[[object, str], np.ndarray],
) -> dict[str, np.ndarray]:
    """A non-empty mapping name -> ``kind``, each value passed through ``check(value, label)``."""
    if not isinstance(items, Mapping) or len(items) == 0:
        raise ValueError(f"{what} must be a non-empty mapping name -> {kind}, got {items!r:.80}")
    out = {}
    for name, value in items.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"{item} names must be non-empty strings, got {name!r}")
        out[name] = check(value, f"{item} {name!r}")
    return out


def _check_orders(orders: Mapping[str, object], n_units: int) -> dict[str, np.ndarray]:
    return _check_named(
        orders, "orders", "order", "order", lambda o, lbl: check_order(o, n_units, lbl)
    )


def _check_sets(sets: Mapping[str, object], n_units: int, what: str) -> dict[str, np.ndarray]:
    return _check_named(sets, what, what, "units", lambda u, lbl: as_units(u, n_units, lbl))


# -- orders ---------------------------------------------------------------------------------
def n_ablated(fractions: Sequence[float] | np.ndarray, n_units: int) -> np.ndarray:
    """Units ablated at each fraction: ``round(fraction * n_units)`` (so 0 -> 0, 1 -> all)."""
    return np.rint(check_fractions(fractions) * check_int(n_units, "n_units")).astype(np.int64)


def random_orders(n_units: int, n_orders: int, rng: np.random.Generator) -> np.ndarray:
    """``(n_orders, n_units)`` independent uniform random permutations of the units."""
    n_units = check_int(n_units, "n_units")
    n_orders = check_int(n_orders, "n_orders")
    rng = check_rng(rng)
    return np.stack([rng.permutation(n_units) for _ in range(n_orders)]).astype(np.int64)


def ranked_order(scores: Sequence[float] | np.ndarray, *, descending: bool = True) -> np.ndarray:
    """The units ordered by ``scores`` (largest first by default; ties by index)."""
    s = as_float_array(scores, "scores")
    if s.ndim != 1 or s.size == 0:
        raise ValueError(f"scores must be a non-empty 1-D array, got shape {s.shape}")
    return np.argsort(-s if descending else s, kind="stable").astype(np.int64)


def class_first_order(
    first: Sequence[int] | np.ndarray,
    n_units: int,
    *,
    rng: np.random.Generator | None = None,
    scores: Sequence[float] | np.ndarray | None = None,
) -> np.ndarray:
    """An order that ablates the units ``first`` before all others.

    Within each part the units are ordered by ``scores`` (largest first) if given, else in a
    random order drawn from ``rng`` (so the curve isolates class membership from any other
    property of the units).
    """
    n_units = check_int(n_units, "n_units")
    head = as_units(first, n_units, "first")
    tail = np.setdiff1d(np.arange(n_units), head)
    if scores is not None:
        s = as_float_array(scores, "scores", shape=(n_units,))
        head = head[np.argsort(-s[head], kind="stable")]
        tail = tail[np.argsort(-s[tail], kind="stable")]
    else:
        if rng is None:
            raise ValueError("class_first_order needs rng= (random order) or scores=")
        rng = check_rng(rng)
        head, tail = rng.permutation(head), rng.permutation(tail)
    return np.concatenate([head, tail]).astype(np.int64)


def output_potency(net: Any) -> np.ndarray:
    """Each HM unit's output-potent weight: the L2 norm of its column of the motor rows of
    ``W_td`` (how strongly its activity drives the four motor units), ``(n_hidden,)``."""
    _n_hidden(net)
    w = np.asarray(net.hm.W_td, dtype=np.float64)[net.layout.motor]
    return np.linalg.norm(w, axis=0)


def selectivity_index(activity: np.ndarray, labels: Sequence[Any] | np.ndarray) -> np.ndarray:
    """Class selectivity of every unit (Morcos et al. 2018): ``(mu_max - mu_rest) /
    (mu_max + mu_rest)``.

    Parameters
    ----------
    activity
        ``(n_steps, n_units)`` non-negative activity (e.g. HM ``r2`` in execution).
    labels
        ``(n_steps,)`` class of every step (e.g. the action), at least two distinct ones.

    Returns
    -------
    numpy.ndarray
        ``(n_units,)``: ``mu_max`` is the largest class-mean activity of the unit and
        ``mu_rest`` the mean of its other class means; 0 for a unit silent in every class.
        0 means no selectivity, 1 activity in one class only.
    """
    a = as_float_array(activity, "activity")
    if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"activity must have shape (n_steps, n_units), got {a.shape}")
    lab = np.asarray(labels)
    if lab.shape != (a.shape[0],):
        raise ValueError(f"labels must have shape ({a.shape[0]},), got {lab.shape}")
    classes, inverse = np.unique(lab, return_inverse=True)
    if classes.size < 2:
        raise ValueError(f"labels must hold at least two classes, got {classes.tolist()}")
    sums = np.zeros((classes.size, a.shape[1]))
    np.add.at(sums, inverse, a)
    means = sums / np.bincount(inverse)[:, None]
    top = means.max(axis=0)
    rest = (means.sum(axis=0) - top) / (classes.size - 1)
    denom = top + rest
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denom > 0, (top - rest) / np.where(denom > 0, denom, 1.0), 0.0)


# -- measuring one lesion ---------------------------------------------------------------------
def _model(net: Any, units: np.ndarray) -> Any:
    return net if units.size == 0 else Perturbed(net, lesion(units))


def lesion_steps(
    net: Any,
    unit_sets: Mapping[str, Sequence[int] | np.ndarray],
    states: pd.DataFrame,
    demonstrations: pd.DataFrame,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every step of both tests under each lesion (an empty set is the intact network).

    Parameters
    ----------
    net
        A trained :class:`~mirror_analysis.model.network.MirrorNetwork`.
    unit_sets
        Lesion name -> HM unit indices (or a boolean mask), e.g. ``{'intact': [],
        'motor': units}``.
    states
        Table 1 states (``behaviour, vision_x, vision_y, vision_phi, teacher_action``).
    demonstrations
        Steps to recognise (:func:`~mirror_analysis.reproduction.experiments.recognition_steps`
        input).

    Returns
    -------
    (performance, recognition)
        :func:`table1_protocol` and :func:`recognition_steps` output of every lesion,
        stacked, with ``lesion`` and ``n_units`` as first columns.
    """
    n = _n_hidden(net)
    sets = _check_sets(unit_sets, n, "unit_sets")
    perf_parts, rec_parts = [], []
    for name, units in sets.items():
        model = _model(net, units)
        perf = table1_protocol(model, states)
        rec = recognition_steps(model, demonstrations)
        for part, out in ((perf, perf_parts), (rec, rec_parts)):
            part.insert(0, "n_units", int(units.size))
            part.insert(0, "lesion", name)
            out.append(part)
    return (
        pd.concat(perf_parts, ignore_index=True),
        pd.concat(rec_parts, ignore_index=True),
    )


def lesion_scores(
    performance: pd.DataFrame,
    recognition: pd.DataFrame,
    by: Sequence[str] = ("lesion",),
) -> pd.DataFrame:
    """Scores of step tables: Table 1 errors per 1000 steps and recognition accuracy.

    Parameters
    ----------
    performance
        Rows with ``behaviour, teacher_action, student_action`` (plus ``by``).
    recognition
        Rows with ``behaviour, correct`` (plus ``by``).
    by
        Grouping columns present in both tables (e.g. ``['lesion']``; may be empty).

    Returns
    -------
    pandas.DataFrame
        ``by + [test, behaviour, metric, value, n]`` per behaviour and for ``'all'`` steps
        pooled (with Table 1's equal numbers of steps per behaviour, the mean over them).
    """
    by = list(by)
    for frame, cols, what in (
        (performance, ["behaviour", "teacher_action", "student_action"], "performance"),
        (recognition, ["behaviour", "correct"], "recognition"),
    ):
        check_table(frame, [*by, *cols], what)
    wrong = performance["teacher_action"].astype(str) != performance["student_action"].astype(str)
    parts = [
        _score_frame(performance.assign(_v=1000.0 * wrong), by, "performance"),
        _score_frame(
            recognition.assign(_v=recognition["correct"].astype(float)), by, "recognition"
        ),
    ]
    return pd.concat(parts, ignore_index=True)


def _score_frame(frame: pd.DataFrame, by: list[str], test: str) -> pd.DataFrame:
    keys = [*by, "behaviour"]
    per = frame.groupby(keys, sort=False)["_v"].agg(["mean", "size"]).reset_index()
    if by:
        total = frame.groupby(by, sort=False)["_v"].agg(["mean", "size"]).reset_index()
    else:
        total = pd.DataFrame({"mean": [frame["_v"].mean()], "size": [len(frame)]})
    total["behaviour"] = "all"
    out = pd.concat([per, total], ignore_index=True)
    rank = out["behaviour"].map({w: k for k, w in enumerate(WORDS)}).fillna(len(WORDS))
    if by:
        first = {key: k for k, key in enumerate(dict.fromkeys(map(tuple, frame[by].to_numpy())))}
        group_rank = [first[tuple(row)] for row in out[by].to_numpy()]
    else:
        group_rank = np.zeros(len(out), dtype=int)
    out = out.assign(_g=group_rank, _r=rank).sort_values(["_g", "_r"], kind="stable")
    out = out.drop(columns=["_g", "_r"]).rename(columns={"mean": "value", "size": "n"})
    out.insert(len(by), "test", test)
    out.insert(len(by) + 2, "metric", METRICS[test])
    out["n"] = out["n"].astype(np.int64)
    return out[[*by, *SCORE_COLUMNS]].reset_index(drop=True)


def _check_names(frame: pd.DataFrame, column: str, choices: Sequence[str]) -> None:
    bad = frame[column].isna() | ~frame[column].astype(str).isin(choices)
    if bad.any():
        raise ValueError(
            f"unknown {column} {frame[column][bad].iloc[0]!r} in the data; expected one of "
            f"{tuple(choices)}"
        )


def _vision(frame: pd.DataFrame, codes: Any) -> np.ndarray:
    """The vision codes of a table's states (as the protocols of ``experiments`` build them)."""
    return encode_vision(
        frame["vision_x"].to_numpy(float),
        frame["vision_y"].to_numpy(float),
        frame["vision_phi"].to_numpy(float),
        codes,
    )


class _Performance:
    """The Table 1 protocol on fixed states, their codes built once: ``(model) -> steps``
    (``behaviour, teacher_action, student_action``), one batched ``perform``."""

    def __init__(self, net: Any, states: pd.DataFrame) -> None:
        check_table(states, ["behaviour", *STATE_COLUMNS, "teacher_action"], "states")
        _check_names(states, "behaviour", WORDS)
        _check_names(states, "teacher_action", ACTIONS)
        self.steps = states[["behaviour", "teacher_action"]].astype(str).reset_index(drop=True)
        self.words = list(self.steps["behaviour"])
        self.vision = _vision(states, net.config.codes)

    def __call__(self, model: Any) -> pd.DataFrame:
        action = model.perform(self.vision, self.words).action
        return self.steps.assign(student_action=np.asarray(action, dtype=object).astype(str))


class _Recognition:
    """Recognition of fixed demonstration steps, their codes built once: ``(model) ->
    steps`` (``behaviour, correct``), one batched ``recognise``."""

    def __init__(self, net: Any, demonstrations: pd.DataFrame) -> None:
        cols = ["behaviour", *STATE_COLUMNS, "action"]
        check_table(demonstrations, cols, "demonstrations")
        _check_names(demonstrations, "behaviour", WORDS)
        _check_names(demonstrations, "action", ACTIONS)
        self.steps = demonstrations[["behaviour"]].astype(str).reset_index(drop=True)
        codes = net.config.codes
        self.vision = _vision(demonstrations, codes)
        self.motor = encode_motor(list(demonstrations["action"].astype(str)), codes)

    def __call__(self, model: Any) -> pd.DataFrame:
        word = np.asarray(model.recognise(self.vision, self.motor).word, dtype=object)
        return self.steps.assign(correct=word.astype(str) == self.steps["behaviour"])


class Scorer:
    """Scores of lesions of one network on fixed tests, each distinct unit set measured once.

    ``Scorer(net, states, demonstrations)(units)`` is :func:`lesion_scores` (``by=()``) of
    the Table 1 protocol on ``states`` and of recognition of ``demonstrations`` (as
    :func:`~mirror_analysis.reproduction.experiments.table1_protocol` and
    :func:`~mirror_analysis.reproduction.experiments.recognition_steps` run them) by the network
    with
    ``units`` silenced (an empty set: the intact network). The input codes of both tests
    are built once, so a lesion costs one batched ``perform`` and one batched
    ``recognise``. Scores measured elsewhere (e.g. from cached steps) can be handed in with
    :meth:`add`; any callable with the same signature can stand in for a scorer in
    :func:`set_lesions`.
    """

    def __init__(self, net: Any, states: pd.DataFrame, demonstrations: pd.DataFrame) -> None:
        self.net = net
        self.n_units = _n_hidden(net)
        self.memo: dict[bytes, pd.DataFrame] = {}
        self.performance = _Performance(net, states)
        self.recognition = _Recognition(net, demonstrations)

    @staticmethod
    def _key(units: np.ndarray) -> bytes:
        return np.unique(np.asarray(units, dtype=np.int64)).tobytes()

    def add(self, units: Sequence[int] | np.ndarray, scores: pd.DataFrame) -> None:
        """Use ``scores`` (``SCORE_COLUMNS``) for the lesion of ``units`` from now on."""
        units = as_units(units, self.n_units, "units")
        check_table(scores, SCORE_COLUMNS, "scores")
        self.memo[self._key(units)] = scores[list(SCORE_COLUMNS)].reset_index(drop=True)

    def __call__(self, units: Sequence[int] | np.ndarray) -> pd.DataFrame:
        units = as_units(units, self.n_units, "units")
        key = self._key(units)
        if key not in self.memo:
            model = _model(self.net, units)
            perf, rec = self.performance(model), self.recognition(model)
            self.memo[key] = lesion_scores(perf, rec, by=())
        return self.memo[key]


def _stack(rows: list[tuple[dict[str, Any], pd.DataFrame]], columns: Sequence[str]) -> pd.DataFrame:
    parts = []
    for labels, scores in rows:
        part = scores.copy()
        for k, (name, value) in enumerate(labels.items()):
            part.insert(k, name, value)
        parts.append(part)
    return pd.concat(parts, ignore_index=True)[list(columns)]


# -- ablation curves -----------------------------------------------------------------------
def ablation_curves(
    net: Any,
    orders: Mapping[str, Sequence[int] | np.ndarray],
    fractions: Sequence[float] | np.ndarray,
    states: pd.DataFrame,
    demonstrations: pd.DataFrame,
) -> pd.DataFrame:
    """Scores of both tests as growing fractions of the HM units are ablated in each order.

    Parameters
    ----------
    net
        A trained :class:`~mirror_analysis.model.network.MirrorNetwork`.
    orders
        Order name -> one permutation of the HM units ``(n_hidden,)`` or several
        ``(n_repeats, n_hidden)`` (e.g. ``{'random': random_orders(...), 'output-potent':
        ranked_order(output_potency(net))}``).
    fractions
        Increasing fractions in [0, 1]; ``round(f * n_hidden)`` units are ablated at ``f``.
    states, demonstrations
        The tests, as in :func:`lesion_steps`.

    Returns
    -------
    pandas.DataFrame
        ``order, repeat, fraction, n_ablated, test, behaviour, metric, value, n``. A unit
        set reached by several orders (always the empty and the full set) is measured once,
        so at fraction 0 every curve is the intact network and at 1 the chance level.
    """
    n = _n_hidden(net)
    checked = _check_orders(orders, n)
    fr = check_fractions(fractions)
    ks = n_ablated(fr, n)
    scorer = Scorer(net, states, demonstrations)
    rows = []
    for name, perms in checked.items():
        for repeat, perm in enumerate(perms):
            for f, k in zip(fr, ks, strict=True):
                labels = {
                    "order": name,
                    "repeat": repeat,
                    "fraction": float(f),
                    "n_ablated": int(k),
                }
                rows.append((labels, scorer(perm[:k])))
    return _stack(rows, CURVE_COLUMNS)


def curve_auc(curves: pd.DataFrame) -> pd.DataFrame:
    """The mean height of each ablation curve: trapezoidal area over the fractions divided
    by their span (Morcos et al. compare curves this way), per ``order, repeat, test,
    behaviour, metric``."""
    need = ["order", "repeat", "fraction", "test", "behaviour", "metric", "value"]
    check_table(curves, need, "curves")
    extra = [c for c in curves.columns if c not in (*CURVE_COLUMNS,) and c != "kind"]
    keys = [*extra, "order", "repeat", "test", "behaviour", "metric"]
    rows = []
    for key, group in curves.groupby(keys, sort=False):
        g = group.sort_values("fraction")
        x, y = g["fraction"].to_numpy(float), g["value"].to_numpy(float)
        span = x[-1] - x[0]
        auc = float(np.trapezoid(y, x) / span) if span > 0 else float(y.mean())
        rows.append((*key, auc))
    return pd.DataFrame(rows, columns=[*keys, "auc"])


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


def path_lesions(
    net: Any,
    unit_sets: Mapping[str, Sequence[int] | np.ndarray],
    states: pd.DataFrame,
    *,
    n_random: int,
    rng: np.random.Generator,
    paths: Mapping[str, Sequence[str]] = PERFORMANCE_PATHS,
) -> pd.DataFrame:
    """Table 1 under lesions restricted to some HM sites of the performance pass.

    A lesion silences its units at every HM site; this asks *where* it acts in
    performance: on the input path to the SOM (step 1, ``HM.r1``: which SOM unit wins) or on
    the output path (step 2, ``HM.r2``: the activity projected through the motor rows of
    ``W_td``). Recognition is not measured: it only passes through ``HM.r``, so the full
    lesion's recognition score is already the input-path one.

    Parameters
    ----------
    net, states
        As in :func:`lesion_steps`.
    unit_sets
        Lesion name -> HM units (each non-empty).
    n_random
        Size-matched random sets per lesion (the same draw is used on every path).
    rng
        The only source of randomness.
    paths
        Path name -> HM performance sites (default :data:`PERFORMANCE_PATHS`).

    Returns
    -------
    pandas.DataFrame
        ``kind ('class' | 'random'), lesion, path, repeat, n_units, test, behaviour, metric,
        value, n`` (performance rows only).
    """
    n = _n_hidden(net)
    sets = _check_sets(unit_sets, n, "unit_sets")
    n_random = check_int(n_random, "n_random")
    rng = check_rng(rng)
    if not isinstance(paths, Mapping) or len(paths) == 0:
        raise ValueError(f"paths must be a non-empty mapping name -> sites, got {paths!r:.80}")
    for name, sites in paths.items():
        for site in sites:
            check_choice(site, f"site of path {name!r}", PERFORMANCE_HM_SITES)
    perform = _Performance(net, states)
    rows = []
    for name, units in sets.items():
        if units.size == 0:
            raise ValueError(f"unit set {name!r} is empty: nothing to lesion")
        draws = [("class", 0, units)] + [
            ("random", r, np.sort(rng.choice(n, size=units.size, replace=False)))
            for r in range(n_random)
        ]
        for kind, repeat, chosen in draws:
            for path, sites in paths.items():
                model = Perturbed(net, [Perturbation(s, chosen, "silence") for s in sites])
                perf = perform(model)
                wrong = perf["teacher_action"] != perf["student_action"]
                scores = _score_frame(perf.assign(_v=1000.0 * wrong), [], "performance")
                labels = {
                    "kind": kind,
                    "lesion": name,
                    "path": path,
                    "repeat": repeat,
                    "n_units": int(units.size),
                }
                rows.append((labels, scores))
    columns = ["kind", "lesion", "path", "repeat", "n_units", *SCORE_COLUMNS]
    return _stack(rows, columns)


# -- chance ---------------------------------------------------------------------------------
def ablated_answers(net: Any) -> tuple[str, str]:
    """What the network answers with every HM unit silenced, from its weights alone.

    Performance: ``r2 = 0`` so the motor rows of ``W_td r2`` are all zero and the most
    active unit is the first of ``ACTIONS`` (``argmax`` of a tie). Recognition: the SOM input
    is all zeros, so the winner is the unit with the smallest weight norm and the word the
    nearest to its language weights. Returns ``(action, word)``.
    """
    n = _n_hidden(net)
    layout = net.layout
    motor = net.hm.reconstruct(np.zeros((1, n)))[:, layout.motor]
    action = ACTIONS[int(np.argmax(motor, axis=1)[0])]
    winner = int(np.argmin(net.som.distances(np.zeros((1, layout.n_i))), axis=1)[0])
    language = net.som.W[winner, layout.language][None, :]
    word = WORDS[int(np.argmin(word_distances(language, net.config.codes), axis=1)[0])]
    return action, word


def chance_levels(
    states: pd.DataFrame, demonstrations: pd.DataFrame, action: str, word: str
) -> pd.DataFrame:
    """The scores of a network that answers the constant ``action`` and ``word``.

    A network whose outputs no longer depend on the input scores the base rate of its
    answer: Table 1 errors ``1000 (1 - P(teacher_action = action))`` per behaviour and
    recognition accuracy ``P(behaviour = word)``.

    Returns
    -------
    pandas.DataFrame
        ``test, behaviour, metric, value, n, answer`` (behaviours and ``'all'``).
    """
    action = check_choice(action, "action", ACTIONS)
    word = check_choice(word, "word", WORDS)
    perf = states.assign(student_action=action) if isinstance(states, pd.DataFrame) else states
    if isinstance(demonstrations, pd.DataFrame):
        if "behaviour" not in demonstrations.columns:
            raise ValueError(
                f"demonstrations lacks columns ['behaviour']; it has {list(demonstrations.columns)}"
            )
        rec = demonstrations.assign(correct=demonstrations["behaviour"].astype(str) == word)
    else:
        rec = demonstrations
    out = lesion_scores(perf, rec, by=())
    out["answer"] = np.where(out["test"] == "performance", action, word)
    return out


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


def _keyed(frame: pd.DataFrame, by: list[str]) -> tuple[pd.DataFrame, list[str]]:
    """``frame`` and grouping keys, with a constant key ``_g`` when ``by`` is empty."""
    return (frame, by) if by else (frame.assign(_g=0), ["_g"])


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
        :func:`chance_levels` output (``test, behaviour, value`` plus ``by``).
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


# -- per-field lesions ---------------------------------------------------------------------------
FIELD_COLUMNS = ("field", "n_units", "action", "errors_per_1000", "n")


def action_errors(performance: pd.DataFrame, by: Sequence[str] = ()) -> pd.DataFrame:
    """Table 1 errors per teacher's action: of the steps whose teacher's action is ``action``,
    how many per 1000 the student performs wrongly.

    Returns
    -------
    pandas.DataFrame
        ``by + [action, errors_per_1000, n]``, every action of ``ACTIONS`` per group
        (``errors_per_1000`` NaN and ``n`` 0 for an action the teacher never takes).
    """
    by = list(by)
    check_table(performance, [*by, "teacher_action", "student_action"], "performance")
    teacher = performance["teacher_action"].astype(str)
    frame = performance.assign(
        action=teacher, _v=1000.0 * (teacher != performance["student_action"].astype(str))
    )
    groups = frame[by].drop_duplicates() if by else pd.DataFrame(index=[0])
    grid = groups.merge(pd.DataFrame({"action": list(ACTIONS)}), how="cross")
    agg = frame.groupby([*by, "action"], sort=False)["_v"].agg(["mean", "size"]).reset_index()
    out = grid.merge(agg, on=[*by, "action"], how="left")
    out = out.rename(columns={"mean": "errors_per_1000", "size": "n"})
    out["n"] = out["n"].fillna(0).astype(np.int64)
    return out[[*by, "action", "errors_per_1000", "n"]].reset_index(drop=True)


def field_lesions(
    net: Any,
    fields: Mapping[str, Sequence[int] | np.ndarray] | np.ndarray,
    states: pd.DataFrame,
) -> pd.DataFrame:
    """Table 1, per teacher's action, intact and with each motor unit's field silenced.

    Parameters
    ----------
    net
        A trained :class:`~mirror_analysis.model.network.MirrorNetwork`.
    fields
        Field name (a motor unit of ``ACTIONS``) -> HM units, or the ``(4, n_hidden)`` mask
        of :func:`mirror_analysis.probing.classify.motor_receptive_fields` (row ``k`` is the field
        of
        ``ACTIONS[k]``).
    states
        Table 1 states, as in :func:`lesion_steps`.

    Returns
    -------
    pandas.DataFrame
        :data:`FIELD_COLUMNS`: ``field`` ('intact' or the lesioned field's action),
        its size, ``action`` (the teacher's), errors per 1000 steps of that action and the
        steps. One batched ``perform`` per field (an empty field is not run: NaN rows).
    """
    n = _n_hidden(net)
    if isinstance(fields, np.ndarray) and fields.dtype == bool:
        if fields.shape != (len(ACTIONS), n):
            raise ValueError(
                f"a field mask must have shape ({len(ACTIONS)}, {n}), got {fields.shape}"
            )
        fields = {a: fields[k] for k, a in enumerate(ACTIONS)}
    sets = _check_sets(fields, n, "fields")
    for name in sets:
        check_choice(name, "field", ACTIONS)
    perform = _Performance(net, states)
    parts = []
    for name, units in {"intact": np.array([], dtype=np.int64), **sets}.items():
        if name != "intact" and units.size == 0:
            part = action_errors(
                perform.steps.assign(student_action=perform.steps["teacher_action"])
            )
            part["errors_per_1000"] = np.nan
        else:
            part = action_errors(perform(_model(net, units)))
        part.insert(0, "n_units", int(units.size))
        part.insert(0, "field", name)
        parts.append(part)
    return pd.concat(parts, ignore_index=True)[list(FIELD_COLUMNS)]


def action_deficits(errors: pd.DataFrame, by: Sequence[str] = ()) -> pd.DataFrame:
    """The 4 x 4 table of field lesions: per lesioned field and teacher's action, errors per
    1000 steps of that action after the lesion minus intact (``deficit``).

    Returns
    -------
    pandas.DataFrame
        ``by + [field, action, deficit]`` for every field but 'intact'.
    """
    by = list(by)
    check_table(errors, [*by, "field", "action", "errors_per_1000"], "errors")
    intact = errors[errors["field"] == "intact"]
    if len(intact) == 0:
        raise ValueError("errors has no 'intact' rows: the deficits are measured from them")
    ref = intact[[*by, "action", "errors_per_1000"]].rename(columns={"errors_per_1000": "_i"})
    out = errors[errors["field"] != "intact"].merge(ref, on=[*by, "action"], how="left")
    out["deficit"] = out["errors_per_1000"] - out["_i"]
    return out[[*by, "field", "action", "deficit"]].reset_index(drop=True)


def action_specificity(deficits: pd.DataFrame, by: Sequence[str] = ()) -> pd.DataFrame:
    """Mean deficit of a field's own action minus the mean deficit of the other actions.

    The mean of the diagonal (``field == action``) of the 4 x 4 table minus the mean of its
    off-diagonal cells, per group; NaN cells (an empty field, an action the teacher never
    takes) are left out. Positive when each field's lesion harms its own action most.

    Returns
    -------
    pandas.DataFrame
        ``by + [diagonal, off_diagonal, value]``.
    """
    by = list(by)
    check_table(deficits, [*by, "field", "action", "deficit"], "deficits")
    frame, keys = _keyed(deficits, by)
    frame = frame.assign(_diag=frame["field"].astype(str) == frame["action"].astype(str))
    means = frame.groupby([*keys, "_diag"], sort=False)["deficit"].mean().unstack("_diag")
    means = means.reindex(columns=[True, False])
    out = pd.DataFrame(
        {"diagonal": means[True].to_numpy(float), "off_diagonal": means[False].to_numpy(float)}
    )
    out["value"] = out["diagonal"] - out["off_diagonal"]
    if by:
        out = pd.concat([means.index.to_frame(index=False), out], axis=1)
    return out[[*by, "diagonal", "off_diagonal", "value"]]
