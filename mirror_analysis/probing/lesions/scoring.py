"""Scoring a lesion: both tests of the paper on one network with HM units silenced.

A lesion silences HM units at every HM site (recognition, performance steps 1 and 2;
:func:`mirror_analysis.model.perturb.lesion`); the weights are never changed. Every lesion is
measured by the two tests of the paper, each in one batched call:

- performance: the Table 1 protocol
  (:func:`~mirror_analysis.reproduction.table1.table1_protocol`) on the caller's states,
  as errors per 1000 steps per behaviour and over all steps;
- recognition: :func:`~mirror_analysis.reproduction.recognition.recognition_steps` on the caller's
  demonstrations, as the share of steps whose word is recognised correctly.

:func:`lesion_steps` runs both tests under named lesions, :func:`lesion_scores` scores step
tables and :class:`Scorer` scores unit sets of one network, each set once (the tests' codes
built once).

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

from mirror_analysis._validation import as_units, check_choice, check_table
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_motor, encode_vision
from mirror_analysis.model.perturb import Perturbed, lesion
from mirror_analysis.reproduction.recognition import recognition_steps
from mirror_analysis.reproduction.states import STATE_COLUMNS
from mirror_analysis.reproduction.table1 import table1_protocol

TESTS = ("performance", "recognition")
#: The score of each test: Table 1 errors per 1000 steps; recognition accuracy.
METRICS = {"performance": "errors_per_1000", "recognition": "accuracy"}
SCORE_COLUMNS = ("test", "behaviour", "metric", "value", "n")


# -- validation ---------------------------------------------------------------------------
def _n_hidden(net: Any) -> int:
    layout = getattr(net, "layout", None)
    if layout is None or not hasattr(layout, "n_hidden"):
        raise ValueError(f"net must be a MirrorNetwork (with .layout.n_hidden), got {net!r:.80}")
    return int(layout.n_hidden)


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


def _check_sets(sets: Mapping[str, object], n_units: int, what: str) -> dict[str, np.ndarray]:
    return _check_named(sets, what, what, "units", lambda u, lbl: as_units(u, n_units, lbl))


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
        Steps to recognise (:func:`~mirror_analysis.reproduction.recognition.recognition_steps`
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
    """The vision codes of a table's states (as the protocols of ``reproduction`` build them)."""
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
    :func:`~mirror_analysis.reproduction.table1.table1_protocol` and
    :func:`~mirror_analysis.reproduction.recognition.recognition_steps` run them) by the network
    with ``units`` silenced (an empty set: the intact network). The input codes of both tests
    are built once, so a lesion costs one batched ``perform`` and one batched ``recognise``.
    Scores measured elsewhere (e.g. from cached steps) can be handed in with :meth:`add`; any
    callable with the same signature can stand in for a scorer in
    :func:`~mirror_analysis.probing.lesions.dissociation.set_lesions`.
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


def _keyed(frame: pd.DataFrame, by: list[str]) -> tuple[pd.DataFrame, list[str]]:
    """``frame`` and grouping keys, with a constant key ``_g`` when ``by`` is empty."""
    return (frame, by) if by else (frame.assign(_g=0), ["_g"])


# -- chance ---------------------------------------------------------------------------------
def ablated_answers(net: Any) -> tuple[str, str]:
    """What the network answers with every HM unit silenced: its own passes, fully lesioned.

    One performance and one recognition step of ``net`` with the whole HM area lesioned
    (:func:`~mirror_analysis.model.perturb.lesion` of every unit); the answers are the same
    for any state, word and action. Performance: ``r2 = 0`` so the motor rows of ``W_td r2``
    are all zero and the most active unit is the first of ``ACTIONS`` (``argmax`` of a tie).
    Recognition: the SOM input is all zeros, so the winner is the unit with the smallest
    weight norm and the word the nearest to its language weights. Returns ``(action, word)``.
    """
    silenced = lesion(np.arange(_n_hidden(net)))
    vision = np.zeros(net.layout.n_vision)
    action = net.perform(vision, WORDS[0], perturbations=silenced).action
    word = net.recognise(vision, ACTIONS[0], perturbations=silenced).word
    return str(action), str(word)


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
