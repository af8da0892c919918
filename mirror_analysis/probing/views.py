"""Time-resolved views of a recording: what a physiologist plots before any statistics.

Every function takes a :class:`~mirror_analysis.probing.probes.Recording` (and, where classes
enter, the unit-class frame of :func:`mirror_analysis.probing.classify.classify_units`) and returns
a long-form pandas DataFrame (``seed, area, signal, condition``, the view's keys, ``value``):

- :func:`time_courses`: PSTH-like mean activity of each unit class aligned to events
  (:func:`alignment_events`: behaviour onsets, step 0 of an episode; action changes, steps
  where the teacher's action differs from the previous step's of the same episode), in a
  window of lags, with the number of events behind every lag;
- :func:`unit_raster` and :func:`class_raster`: unit x step heatmaps ("the raster of a rate
  model") of chosen units, sorted by their preferred behaviour or action in a stated
  condition, and of the class populations' mean activity;
- :func:`population_trajectories`: the mean trajectory over steps since onset per behaviour
  and condition in one principal-component space fitted on the conditions together;
- :func:`tuning_curves`: mean activity per bin of the robot's x, y or phi, binned as
  :func:`numpy.histogram` bins (the toolkit's own tuning curve, checked against
  ``pynapple.compute_tuning_curves``);
- :func:`observation_execution`: each unit's mean response in execution, in observation
  (the observation increment) and to the scene, each against its matching reference.

The model has rates, not spikes: every value is an activation (or a distance), and a
"raster" or "PSTH" here is a mean of activations, never a count. Responses follow
:mod:`mirror_analysis.probing.selectivity`: HM activations (``HM.r`` in the recognition
conditions, ``HM.r2`` in execution and language only), SOM ``-distance`` (signal
``'-distance'``: larger is nearer). :func:`tuning_curves` records a named probe as it is.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import (
    as_float_array,
    as_units,
    check_choice,
    check_int,
    check_table,
    integer_array,
)
from mirror_analysis.model.encoding import WORDS
from mirror_analysis.probing.classify import (
    CLASSES,
    CONDITION_TESTS,
    _check_recording,
    _grid,
    label_tuning,
)
from mirror_analysis.probing.probes import Probe, Recording
from mirror_analysis.probing.selectivity import (
    RESPONSE_SIGNALS,
    _codes,
    label_levels,
    responses,
    step_labels,
)

#: The events time courses are aligned to.
EVENTS = ("onset", "action_change")
#: Conditions compared by default: action observation and execution.
DEFAULT_CONDITIONS = ("observation", "execution")
#: Default window of lags (steps, both ends included) around an event.
LAGS = (-3, 12)
#: Fewest episodes behind a point of a mean trajectory.
MIN_EPISODES = 3
#: Principal components of the trajectories.
N_COMPONENTS = 3
#: Trial columns a tuning curve can be taken over (the robot's state and its vision frame).
TUNING_FEATURES = ("x", "y", "phi", "vision_x", "vision_y", "vision_phi")
#: The label of the whole population (every unit) and of every behaviour pooled.
ALL = "all"
#: The condition tests of :func:`observation_execution`, named as in ``CONDITION_TESTS``.
RESPONSE_TESTS = ("execution", "observation_increment", "scene")
TIME_COURSE_COLUMNS = (
    "seed",
    "area",
    "signal",
    "condition",
    "event",
    "behaviour",
    "cls",
    "n_units",
    "lag",
    "n_events",
    "value",
)
TUNING_COLUMNS = (
    "seed",
    "area",
    "signal",
    "condition",
    "feature",
    "unit",
    "bin",
    "left",
    "right",
    "centre",
    "n",
    "value",
)


# -- what every view shares -----------------------------------------------------------------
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


def _event_positions(
    e: np.ndarray, s: np.ndarray, actions: np.ndarray, events: Sequence[str]
) -> dict[str, np.ndarray]:
    """Sorted positions of each event: onsets (step 0) and action changes (the teacher's
    action differs from the one of the previous step of the same episode)."""
    if not events:
        raise ValueError(f"no event given; expected some of {EVENTS}")
    out = {}
    for event in events:
        check_choice(event, "event", EVENTS)
        if event == "onset":
            out[event] = np.flatnonzero(s == 0)
        else:
            follows = (e[1:] == e[:-1]) & (s[1:] == s[:-1] + 1)
            out[event] = 1 + np.flatnonzero(follows & (actions[1:] != actions[:-1]))
    return out


def _aligned(
    order: np.ndarray, e: np.ndarray, s: np.ndarray, positions: np.ndarray, lags: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Trial rows ``(n_events, n_lags)`` at each lag of each event, and whether that step
    exists in the event's episode (lags outside the episode are not filled)."""
    q = positions[:, None] + lags[None, :]
    qc = np.clip(q, 0, len(order) - 1)
    valid = (
        (q >= 0)
        & (q < len(order))
        & (e[qc] == e[positions][:, None])
        & (s[qc] == s[positions][:, None] + lags[None, :])
    )
    return order[qc], valid


def _check_lags(lags: tuple[int, int]) -> np.ndarray:
    try:
        first, last = lags
    except (TypeError, ValueError) as exc:
        raise ValueError(f"lags must be a pair (first, last) of integers, got {lags!r}") from exc
    for v in (first, last):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ValueError(f"lags must be a pair (first, last) of integers, got {lags!r}")
    if first > last:
        raise ValueError(f"lags must run forward (first <= last), got {lags!r}")
    return np.arange(int(first), int(last) + 1)


def unit_class_labels(classes: pd.DataFrame, n_units: int, seed: int) -> np.ndarray:
    """Each unit's class (object array ``(n_units,)``, None for units the frame lacks).

    ``classes`` is a :func:`~mirror_analysis.probing.classify.classify_units` frame (``unit, cls``;
    with a ``definition`` column only the field's definitions are used, with a ``seed``
    column only the rows of ``seed``).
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


def _chosen_rows(
    order: np.ndarray, e: np.ndarray, episodes: Sequence[Any] | None, max_steps: int | None
) -> np.ndarray:
    """Trial rows of a raster, sorted by episode and step: those of ``episodes`` (all if
    None), at most the first ``max_steps`` of each episode."""
    first = np.r_[0, 1 + np.flatnonzero(e[1:] != e[:-1])]
    rank = np.arange(len(e)) - np.repeat(first, np.diff(np.r_[first, len(e)]))
    keep = np.ones(len(e), dtype=bool)
    if episodes is not None:
        wanted = np.asarray(list(episodes))
        unknown = sorted(set(wanted.tolist()) - set(e.tolist()))
        if wanted.size == 0 or unknown:
            raise ValueError(
                f"episodes {unknown or '[]'} are not in the recording; expected some of "
                f"{sorted(set(e.tolist()))[:10]}..."
            )
        keep &= np.isin(e, wanted)
    if max_steps is not None:
        keep &= rank < check_int(max_steps, "max_steps")
    return order[keep]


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


def _raster(
    recording: Recording,
    area: str,
    condition: str,
    per_row: dict[str, Any],
    rows: np.ndarray,
    values: np.ndarray,
) -> pd.DataFrame:
    """The long form of a heatmap ``values`` ``(steps, raster rows)`` over the trial
    ``rows``: ``per_row`` columns (one value per raster row, or a scalar), then ``order``
    (the raster row), ``t`` (the column), the step's ``episode, step, behaviour`` and
    ``value``."""
    n_t, n_r = values.shape
    trials = recording.trials
    head = {
        k: v
        if isinstance(v, str)
        else (_labels(v, repeat=n_t) if v.dtype == object else np.repeat(v, n_t))
        for k, v in per_row.items()
    }
    return _frame(
        {
            **_head(recording, area, condition),
            **head,
            "order": np.repeat(np.arange(n_r), n_t),
            "t": np.tile(np.arange(n_t), n_r),
            "episode": np.tile(trials["episode"].to_numpy()[rows], n_r),
            "step": np.tile(trials["step"].to_numpy()[rows], n_r),
            "behaviour": _labels(trials["behaviour"].astype(str).to_numpy()[rows], tile=n_r),
            "value": values.T.ravel(),
        },
        n_t * n_r,
    )


# -- events and time courses ----------------------------------------------------------------
def alignment_events(recording: Recording, events: Sequence[str] = EVENTS) -> pd.DataFrame:
    """The events time courses are aligned to.

    ``'onset'``: the first step of a behaviour (``step == 0`` of an episode; an episode
    recorded without its step 0 has no onset); ``'action_change'``: a step whose teacher's
    action differs from the action of the previous step (``step - 1``) of the same episode.

    Returns
    -------
    pandas.DataFrame
        One row per event: ``seed, event, row`` (the trial row, the index into the
        recording's arrays), ``episode, step, behaviour, action`` (the teacher's action at
        the event) and ``previous_action`` (before it; missing at an onset).
    """
    order, e, s = _structure(recording)
    trials = recording.trials
    actions = trials["action"].astype(str).to_numpy()[order]
    behaviour = trials["behaviour"].astype(str).to_numpy()[order]
    parts = []
    for event, pos in _event_positions(e, s, actions, list(events)).items():
        before = np.full(len(pos), None, dtype=object) if event == "onset" else actions[pos - 1]
        parts.append(
            _frame(
                {
                    "seed": np.int64(recording.seed),
                    "event": event,
                    "row": order[pos],
                    "episode": e[pos],
                    "step": s[pos],
                    "behaviour": behaviour[pos].astype(object),
                    "action": actions[pos].astype(object),
                    "previous_action": before.astype(object),
                },
                len(pos),
            )
        )
    return _concat(parts)


def time_courses(
    recording: Recording,
    classes: pd.DataFrame | None = None,
    *,
    area: str = "HM",
    conditions: Sequence[str] = DEFAULT_CONDITIONS,
    events: Sequence[str] = EVENTS,
    lags: tuple[int, int] = LAGS,
) -> pd.DataFrame:
    """Event-aligned mean activity (PSTH-like) of the whole area and of each unit class.

    Parameters
    ----------
    recording
        A recording holding the area's response in each of ``conditions``.
    classes
        A :func:`~mirror_analysis.probing.classify.classify_units` frame (HM only): adds one
        population per class present besides :data:`ALL` (every unit).
    area
        ``'HM'`` or ``'SOM'`` (responses as :func:`mirror_analysis.probing.selectivity.responses`).
    conditions
        Conditions of :data:`mirror_analysis.probing.selectivity.RESPONSE_SIGNALS` for the area.
    events
        Some of :data:`EVENTS` (:func:`alignment_events`).
    lags
        ``(first, last)``: the window of lags in steps, both included (0 = the event).

    Returns
    -------
    pandas.DataFrame
        :data:`TIME_COURSE_COLUMNS`: per condition, event, ``behaviour`` (the episode's;
        :data:`ALL` pools them), population ``cls`` (of ``n_units`` units) and ``lag``, the
        mean over events and units of the activity ``lag`` steps after the event.
        ``n_events`` counts the events whose episode holds that step: a lag before the
        episode's first step or after its last is not filled, so ``value`` is NaN where
        ``n_events`` is 0.
    """
    lag = _check_lags(lags)
    conditions = list(conditions)
    if not conditions:
        raise ValueError(f"no condition given; expected some of {tuple(RESPONSE_SIGNALS[area])}")
    order, e, s = _structure(recording)
    trials = recording.trials
    actions = trials["action"].astype(str).to_numpy()[order]
    behaviour = trials["behaviour"].astype(str).to_numpy()[order]
    found = _event_positions(e, s, actions, list(events))
    aligned = {event: _aligned(order, e, s, pos, lag) for event, pos in found.items()}
    parts = []
    for condition in conditions:
        X = responses(recording, area, condition)
        names, average, sizes = _groups(recording, classes, X.shape[1], area)
        pooled = X @ average  # (n_steps, n_groups): each population's mean per step
        for event, pos in found.items():
            rows, valid = aligned[event]
            values = np.where(valid[..., None], pooled[rows], 0.0)  # (events, lags, groups)
            for b in (ALL, *WORDS):
                pick = np.ones(len(pos), bool) if b == ALL else behaviour[pos] == b
                n = valid[pick].sum(axis=0)
                with np.errstate(invalid="ignore", divide="ignore"):
                    mean = values[pick].sum(axis=0) / n[:, None]
                size = len(names) * len(lag)
                parts.append(
                    _frame(
                        {
                            **_head(recording, area, condition),
                            "event": event,
                            "behaviour": b,
                            "cls": np.tile(np.asarray(names, dtype=object), len(lag)),
                            "n_units": np.tile(sizes, len(lag)),
                            "lag": np.repeat(lag, len(names)),
                            "n_events": np.repeat(n, len(names)),
                            "value": mean.ravel(),
                        },
                        size,
                    )
                )
    return _concat(parts)


# -- rasters --------------------------------------------------------------------------------
def typical_episodes(recording: Recording, per_behaviour: int = 1) -> np.ndarray:
    """Per behaviour, the ``per_behaviour`` episodes whose length is nearest that
    behaviour's median episode length (ties: the lower episode id), for rasters of
    typical trials. Returns the episode ids, behaviours in :data:`WORDS` order."""
    k = check_int(per_behaviour, "per_behaviour")
    _structure(recording)
    trials = recording.trials
    sizes = trials.groupby("episode", sort=True).size()
    first = trials.groupby("episode", sort=True)["behaviour"].first().astype(str)
    chosen = []
    for b in WORDS:
        lengths = sizes[first == b]
        if lengths.empty:
            continue
        gap = (lengths - lengths.median()).abs()
        ranked = sorted(zip(gap.to_numpy(), lengths.index.tolist(), strict=True))
        chosen.extend(ep for _, ep in ranked[:k])
    return np.asarray(chosen)


def unit_raster(
    recording: Recording,
    condition: str = "execution",
    *,
    units: Sequence[int] | np.ndarray | None = None,
    classes: pd.DataFrame | None = None,
    episodes: Sequence[Any] | None = None,
    max_steps: int | None = None,
    area: str = "HM",
    sort_by: str = "behaviour",
    preference: str = "execution",
) -> pd.DataFrame:
    """A unit x step heatmap of one condition: chosen units, sorted by preference.

    Parameters
    ----------
    recording
        A recording holding the area's response in ``condition`` and in ``preference``.
    condition
        The condition shown.
    units
        Flat unit indices (default: every unit, or every unit ``classes`` names).
    classes
        A :func:`~mirror_analysis.probing.classify.classify_units` frame (HM only): rows are
        grouped by class first (in :data:`~mirror_analysis.probing.classify.CLASSES` order).
    episodes
        Episode ids shown (default: all), in episode order.
    max_steps
        At most this many steps of each episode (its first ones).
    sort_by
        ``'behaviour'`` or ``'action'``: the label a unit's preference is taken over.
    preference
        The condition that defines the preference (default execution): the label of the
        largest mean response over all steps of the recording in that condition (actions:
        the teacher's in a recognition condition, the produced ones in a performance
        condition, as :func:`mirror_analysis.probing.selectivity.step_labels`).

    Returns
    -------
    pandas.DataFrame
        ``seed, area, signal, condition, unit, cls, preferred, sort_by, preference, order``
        (the unit's row, 0 at the top: class, then preferred label in canonical order, then
        the larger preferred response first), ``t`` (the step's column), ``episode, step,
        behaviour, value``.
    """
    order, e, _ = _structure(recording)
    X = responses(recording, area, condition)
    P = responses(recording, area, preference)
    n_units = X.shape[1]
    labels = None
    if classes is not None:
        if area != "HM":
            raise ValueError(f"unit classes are classes of HM units; got area {area!r}")
        labels = unit_class_labels(classes, n_units, recording.seed)
    if units is None:
        chosen = np.arange(n_units) if labels is None else np.flatnonzero(pd.notna(labels))
    else:
        chosen = as_units(units, n_units, allow_empty=False)
    levels = label_levels(sort_by)
    tuning = label_tuning(P[:, chosen], step_labels(recording, preference, sort_by), levels)
    filled = np.where(np.isnan(tuning), -np.inf, tuning)
    preferred = np.argmax(filled, axis=0)
    peak = filled[preferred, np.arange(chosen.size)]
    cls = np.full(chosen.size, None, dtype=object) if labels is None else labels[chosen]
    rank = np.array([CLASSES.index(c) if c in CLASSES else len(CLASSES) for c in cls])
    sort = np.lexsort((-peak, preferred, rank))
    rows = _chosen_rows(order, e, episodes, max_steps)
    shown = chosen[sort]
    per_unit = {
        "unit": shown,
        "cls": cls[sort],
        "preferred": np.asarray(levels, dtype=object)[preferred[sort]],
        "sort_by": sort_by,
        "preference": preference,
    }
    return _raster(recording, area, condition, per_unit, rows, X[np.ix_(rows, shown)])


def class_raster(
    recording: Recording,
    classes: pd.DataFrame,
    condition: str = "execution",
    *,
    episodes: Sequence[Any] | None = None,
    max_steps: int | None = None,
) -> pd.DataFrame:
    """A class x step heatmap: each HM class population's mean activity at every step.

    Rows are :data:`ALL` (every unit) and each class present, in
    :data:`~mirror_analysis.probing.classify.CLASSES` order (``order``); ``episodes`` and
    ``max_steps`` as :func:`unit_raster`.

    Returns
    -------
    pandas.DataFrame
        ``seed, area, signal, condition, cls, n_units, order, t, episode, step, behaviour,
        value``.
    """
    order, e, _ = _structure(recording)
    X = responses(recording, "HM", condition)
    names, average, sizes = _groups(recording, classes, X.shape[1], "HM")
    rows = _chosen_rows(order, e, episodes, max_steps)
    per_class = {"cls": np.asarray(names, dtype=object), "n_units": sizes}
    return _raster(recording, "HM", condition, per_class, rows, X[rows] @ average)


# -- population trajectories ----------------------------------------------------------------
def population_trajectories(
    recording: Recording,
    *,
    area: str = "HM",
    conditions: Sequence[str] = DEFAULT_CONDITIONS,
    n_components: int = N_COMPONENTS,
    min_episodes: int = MIN_EPISODES,
) -> pd.DataFrame:
    """Mean population trajectories over steps since onset in one shared PCA space.

    One PCA (scikit-learn, exact: the eigenvectors of the covariance) is fitted on the
    area's responses of every step of all ``conditions`` stacked, so observation and
    execution live in the same space; each condition's steps are projected into it and
    averaged per behaviour and step since onset (the trial's ``step``: 0 at the behaviour's
    onset) over the episodes that reach that step, keeping only steps reached by at least
    ``min_episodes`` episodes.

    Returns
    -------
    pandas.DataFrame
        ``seed, area, signal, condition, behaviour, step, n_episodes, component`` (1 =
        PC1), ``explained`` (that component's share of the variance of the stacked
        responses) and ``value`` (the mean projection).
    """
    from sklearn.decomposition import PCA

    conditions = list(conditions)
    if not conditions:
        raise ValueError(f"no condition given; expected some of {tuple(RESPONSE_SIGNALS[area])}")
    m = check_int(min_episodes, "min_episodes")
    _structure(recording)
    data = [responses(recording, area, c) for c in conditions]
    n_rows, n_units = sum(len(x) for x in data), data[0].shape[1]
    k = check_int(n_components, "n_components")
    if k > min(n_units, n_rows):
        raise ValueError(
            f"n_components must be at most {min(n_units, n_rows)} (units and steps), got {k}"
        )
    pca = PCA(n_components=k, svd_solver="covariance_eigh").fit(np.vstack(data))
    trials = recording.trials
    behaviour = trials["behaviour"].astype(str).to_numpy()
    step = trials["step"].to_numpy(np.int64)
    width = int(step.max()) + 1
    cell = _codes(behaviour, WORDS) * width + step
    counts = np.bincount(cell, minlength=len(WORDS) * width)
    keep = np.flatnonzero(counts >= m)
    parts = []
    for condition, X in zip(conditions, data, strict=True):
        Z = pca.transform(X)
        sums = np.stack(
            [np.bincount(cell, weights=Z[:, j], minlength=counts.size) for j in range(k)], 1
        )
        means = sums[keep] / counts[keep, None]  # (cells, components)
        n_cells = keep.size
        parts.append(
            _frame(
                {
                    **_head(recording, area, condition),
                    "behaviour": np.repeat(np.asarray(WORDS, dtype=object)[keep // width], k),
                    "step": np.repeat(keep % width, k),
                    "n_episodes": np.repeat(counts[keep], k),
                    "component": np.tile(np.arange(1, k + 1), n_cells),
                    "explained": np.tile(pca.explained_variance_ratio_, n_cells),
                    "value": means.ravel(),
                },
                n_cells * k,
            )
        )
    return _concat(parts)


# -- tuning curves --------------------------------------------------------------------------
def bin_edges(values: np.ndarray, bins: int | Sequence[float] | np.ndarray) -> np.ndarray:
    """Bin edges as :func:`numpy.histogram_bin_edges`: ``bins`` equal bins over the range
    of ``values`` (an integer), or the given edges (increasing, at least two)."""
    if isinstance(bins, (int, np.integer)) and not isinstance(bins, bool):
        return np.histogram_bin_edges(values, bins=check_int(bins, "bins"))
    edges = as_float_array(bins, "bins")
    if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError(
            f"bins must be an integer >= 1 or at least two strictly increasing edges, got {bins!r}"
        )
    return edges


def tuning_curves(
    recording: Recording,
    feature: str = "x",
    condition: str = "vision_only",
    probe: str = "HM.r",
    bins: int | Sequence[float] | np.ndarray = 10,
    units: Sequence[int] | np.ndarray | None = None,
) -> pd.DataFrame:
    """Mean activity of each unit per bin of a state feature: the toolkit's tuning curve.

    Parameters
    ----------
    recording
        A recording holding ``(condition, probe)`` and the trial column ``feature``.
    feature
        One of :data:`TUNING_FEATURES` (``x, y, phi``: the robot's state).
    condition, probe
        The recorded array, as recorded (e.g. ``'HM.r'`` in ``'vision_only'``, ``'HM.r2'``
        in ``'execution'``; a SOM distance stays a distance).
    bins
        An integer: that many equal bins over the recorded range of ``feature``
        (:func:`numpy.histogram_bin_edges`); or the bin edges.
    units
        Flat unit indices (default: every unit).

    Returns
    -------
    pandas.DataFrame
        :data:`TUNING_COLUMNS`, one row per unit and bin: ``left`` and ``right`` the bin's
        edges, ``centre`` their midpoint, ``n`` the steps in the bin, ``value`` the
        unweighted mean of the unit's values over those steps (NaN for an empty bin). Bins
        follow :func:`numpy.histogram` (and ``pynapple.compute_tuning_curves``): each bin
        holds ``left <= v < right`` except the last, which holds its right edge too; values
        outside the edges are left out.
    """
    if not isinstance(probe, str) or probe.count(".") != 1:
        raise ValueError(f"probe must be 'area.signal' (e.g. 'HM.r'), got {probe!r}")
    Probe(*probe.split(".")).check(condition)
    if not isinstance(recording, Recording):
        raise ValueError(f"recording must be a probes.Recording, got {type(recording)!r}")
    if (condition, probe) not in recording.arrays:
        have = sorted(f"{c}/{p}" for c, p in recording.arrays)
        raise ValueError(f"the recording lacks {condition}/{probe}; it holds {have}")
    check_choice(feature, "feature", TUNING_FEATURES)
    trials = check_table(recording.trials, [feature], "recording trials")
    v = as_float_array(trials[feature].to_numpy(), f"trials column {feature!r}")
    X = recording.arrays[(condition, probe)]
    if X.shape[0] != len(v):
        raise ValueError(f"{condition}/{probe} has {X.shape[0]} rows for {len(v)} trial steps")
    chosen = np.arange(X.shape[1]) if units is None else as_units(units, X.shape[1])
    edges = bin_edges(v, bins)
    n_bins = edges.size - 1
    index = np.searchsorted(edges, v, side="right") - 1
    index[v == edges[-1]] = n_bins - 1  # the last bin is closed
    inside = (v >= edges[0]) & (v <= edges[-1])
    onehot = np.zeros((int(inside.sum()), n_bins))
    onehot[np.arange(onehot.shape[0]), index[inside]] = 1.0
    counts = onehot.sum(axis=0)
    sums = onehot.T @ np.asarray(X[inside][:, chosen], dtype=np.float64)  # (bins, units)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(counts[:, None] > 0, sums / counts[:, None], np.nan)
    area, signal = probe.split(".")
    n_u = chosen.size
    return _frame(
        {
            "seed": np.int64(recording.seed),
            "area": area,
            "signal": signal,
            "condition": condition,
            "feature": feature,
            "unit": np.repeat(chosen, n_bins),
            "bin": np.tile(np.arange(n_bins), n_u),
            "left": np.tile(edges[:-1], n_u),
            "right": np.tile(edges[1:], n_u),
            "centre": np.tile(edges[:-1] + np.diff(edges) / 2, n_u),
            "n": np.tile(counts.astype(np.int64), n_u),
            "value": means.T.ravel(),
        },
        n_bins * n_u,
    )


# -- observation against execution ----------------------------------------------------------
def observation_execution(
    recording: Recording, classes: pd.DataFrame | None = None
) -> pd.DataFrame:
    """Each HM unit's mean response in execution, in observation and to the scene.

    Each response is the mean over every trial step of the change from its matching
    reference on the same step (:data:`mirror_analysis.probing.classify.CONDITION_TESTS`):

    - ``execution``: ``HM.r2`` in execution minus ``HM.r1`` with every input silent (the
      null baseline, f(0) = 1/65);
    - ``observation_increment``: ``HM.r`` in observation minus ``HM.r`` in vision only (the
      action-specific part of observation: the observed motor command added to the scene);
    - ``scene``: ``HM.r`` in vision only minus the null baseline (observation against the
      null baseline is ``observation_increment + scene``).

    Unlike the classification, which tests per behaviour x action cell on episode means,
    this pools every step, for a scatter of the whole population.

    Returns
    -------
    pandas.DataFrame
        One row per unit and test: ``seed, area, signal`` (of the tested array),
        ``condition``, ``reference`` (``'condition/probe'`` of the reference), ``test``
        (one of :data:`RESPONSE_TESTS`), ``unit, row, col, cls`` (None without
        ``classes``) and ``value``.
    """
    keys = sorted({k for t in RESPONSE_TESTS for k in CONDITION_TESTS[t]})
    _check_recording(recording, keys)
    n_units = recording.arrays[CONDITION_TESTS["execution"][0]].shape[1]
    cls = (
        np.full(n_units, None, dtype=object)
        if classes is None
        else unit_class_labels(classes, n_units, recording.seed)
    )
    _, cols = _grid(recording, n_units)
    unit = np.arange(n_units)
    parts = []
    for test in RESPONSE_TESTS:
        (condition, probe), ref = CONDITION_TESTS[test]
        a = np.asarray(recording.arrays[(condition, probe)], dtype=np.float64)
        b = np.asarray(recording.arrays[ref], dtype=np.float64)
        parts.append(
            _frame(
                {
                    "seed": np.int64(recording.seed),
                    "area": "HM",
                    "signal": probe.split(".")[1],
                    "condition": condition,
                    "reference": f"{ref[0]}/{ref[1]}",
                    "test": test,
                    "unit": unit,
                    "row": unit // cols,
                    "col": unit % cols,
                    "cls": cls,
                    "value": (a - b).mean(axis=0),
                },
                n_units,
            )
        )
    return _concat(parts)
