"""Activity over the steps since an event: event-aligned time courses, population trajectories.

- :func:`time_courses`: PSTH-like mean activity of each unit class aligned to events
  (:func:`alignment_events`: behaviour onsets, step 0 of an episode; action changes, steps
  where the teacher's action differs from the previous step's of the same episode), in a
  window of lags, with the number of events behind every lag;
- :func:`population_trajectories`: the mean trajectory over steps since onset per behaviour
  and condition in one principal-component space fitted on the conditions together.

The model has rates, not spikes: a "PSTH" here is a mean of activations, never a count.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_choice, check_int
from mirror_analysis.model.encoding import WORDS
from mirror_analysis.probing.probes import Recording
from mirror_analysis.probing.responses import RESPONSE_SIGNALS, _codes, responses
from mirror_analysis.probing.views.frames import (
    ALL,
    _concat,
    _frame,
    _groups,
    _head,
    _structure,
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


# -- events and time courses ----------------------------------------------------------------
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
        A :func:`~mirror_analysis.probing.units.classes.classify_units` frame (HM only): adds one
        population per class present besides
        :data:`~mirror_analysis.probing.views.frames.ALL` (every unit).
    area
        ``'HM'`` or ``'SOM'`` (responses as :func:`mirror_analysis.probing.responses.responses`).
    conditions
        Conditions of :data:`mirror_analysis.probing.responses.RESPONSE_SIGNALS` for the area.
    events
        Some of :data:`EVENTS` (:func:`alignment_events`).
    lags
        ``(first, last)``: the window of lags in steps, both included (0 = the event).

    Returns
    -------
    pandas.DataFrame
        :data:`TIME_COURSE_COLUMNS`: per condition, event, ``behaviour`` (the episode's;
        :data:`~mirror_analysis.probing.views.frames.ALL` pools them), population ``cls`` (of
        ``n_units`` units) and ``lag``, the mean over events and units of the activity
        ``lag`` steps after the event.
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
