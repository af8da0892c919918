"""Each area's unit responses in a recording, their baseline, and the labels of the steps.

What the analyses of the HM area (F5) and the SOM area (F6) read from a
:class:`~mirror_analysis.probing.probes.Recording`: HM responses are the activations
(``HM.r`` in observation and vision only, ``HM.r2`` in execution and language only;
:data:`RESPONSE_SIGNALS`), SOM responses the graded activation ``-distance``; the baseline is
the response with every input silent (the ``null`` condition, :func:`baseline`). Each step is
labelled (:func:`step_labels`) by its behaviour (word) or by its action: in the recognition
conditions (observation, vision only) the teacher's action of the step (what is seen); in the
performance conditions (execution, language only, null) the produced action, ``argmax`` of
``('<condition>', 'motor.output')``. The episodes are the trials (:func:`episode_index`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mirror_analysis._validation import check_choice
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.probing.probes import CONDITIONS, RECOGNITION_CONDITIONS, Recording

AREAS = ("HM", "SOM")
LABELS = ("behaviour", "action")
#: The recorded signal whose values are a unit's response, per area and condition.
RESPONSE_SIGNALS: dict[str, dict[str, str]] = {
    "HM": {
        "observation": "HM.r",
        "vision_only": "HM.r",
        "execution": "HM.r2",
        "language_only": "HM.r2",
    },
    "SOM": {c: "SOM.distance" for c in CONDITIONS if c != "null"},
}
#: Where the baseline of each area is recorded: every input silent.
BASELINE_SIGNALS = {"HM": ("null", "HM.r1"), "SOM": ("null", "SOM.distance")}


# -- what a recording offers ---------------------------------------------------------------
def _check_recording(recording: object) -> Recording:
    if not isinstance(recording, Recording):
        raise ValueError(f"recording must be a probes.Recording, got {type(recording)!r}")
    return recording


def _array(recording: Recording, condition: str, signal: str) -> np.ndarray:
    check_choice(condition, "condition", CONDITIONS)
    key = (condition, signal)
    if key not in recording.arrays:
        have = sorted({c for c, s in recording.arrays if s == signal})
        raise ValueError(
            f"the recording lacks {signal} in condition {condition!r}; it holds {signal} in "
            f"{have or 'no condition'} (record it with probes.record(..., conditions=...))"
        )
    return recording.arrays[key]


def responses(recording: Recording, area: str, condition: str) -> np.ndarray:
    """The units' responses ``(n_steps, n_units)`` (float64) of one area in one condition.

    HM: the activation (``HM.r`` in recognition, ``HM.r2`` in performance); SOM: the graded
    activation ``-distance`` (the nearer a unit's weights to the input, the stronger).
    """
    _check_recording(recording)
    check_choice(area, "area", AREAS)
    signals = RESPONSE_SIGNALS[area]
    check_choice(condition, f"condition for area {area}", tuple(signals))
    values = _array(recording, condition, signals[condition]).astype(np.float64)
    return -values if area == "SOM" else values


def baseline(recording: Recording, area: str) -> np.ndarray:
    """Each unit's response with every input silent (the ``null`` condition), ``(n_units,)``.

    HM: f(0) = 1/65 on every unit; SOM: ``-distance`` to the all-silent input.
    """
    _check_recording(recording)
    check_choice(area, "area", AREAS)
    condition, signal = BASELINE_SIGNALS[area]
    values = _array(recording, condition, signal).astype(np.float64).mean(axis=0)
    return -values if area == "SOM" else values


def step_labels(recording: Recording, condition: str, label: str) -> np.ndarray:
    """Each step's label: the behaviour (word), or the action of the step in ``condition``.

    Actions are the teacher's in recognition conditions and the produced ones (argmax of
    the motor output) in performance conditions.
    """
    _check_recording(recording)
    check_choice(label, "label", LABELS)
    check_choice(condition, "condition", CONDITIONS)
    if label == "behaviour":
        return recording.trials["behaviour"].astype(str).to_numpy()
    if condition in RECOGNITION_CONDITIONS:
        return recording.trials["action"].astype(str).to_numpy()
    motor = _array(recording, condition, "motor.output")
    return np.asarray(ACTIONS, dtype=object)[np.argmax(motor, axis=1)].astype(str)


def label_levels(label: str) -> tuple[str, ...]:
    """The possible values of a label, in canonical order (WORDS or ACTIONS)."""
    return WORDS if check_choice(label, "label", LABELS) == "behaviour" else ACTIONS


def _codes(values: np.ndarray, levels: Sequence[str]) -> np.ndarray:
    index = {v: i for i, v in enumerate(levels)}
    try:
        return np.fromiter((index[v] for v in values), dtype=np.int64, count=len(values))
    except KeyError as exc:
        raise ValueError(f"unknown label {exc.args[0]!r}; expected one of {tuple(levels)}") from exc


def episode_index(recording: Recording) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(index, episodes, behaviour)``: each step's episode index, the episode ids, and each
    episode's behaviour. Refuses episodes that mix behaviours (trials are single behaviours)."""
    trials = _check_recording(recording).trials
    ids, index = np.unique(trials["episode"].to_numpy(), return_inverse=True)
    behaviour = trials["behaviour"].astype(str).to_numpy()
    first = np.empty(len(ids), dtype=object)
    first[index[::-1]] = behaviour[::-1]
    mixed = ids[np.unique(index[behaviour != first[index]])]
    if len(mixed):
        raise ValueError(
            f"episodes {mixed[:5].tolist()} mix behaviours; each trial (episode) must be one "
            "behaviour"
        )
    return index, ids, first.astype(str)


def sheet_position(recording: Recording, area: str, n_units: int) -> tuple[np.ndarray, ...]:
    """``(unit, row, col)`` of every unit of an area's sheet."""
    signal = "HM.r" if area == "HM" else "SOM.distance"
    cols = recording.shapes.get(signal, (1, n_units))[1]
    unit = np.arange(n_units)
    return unit, unit // cols, unit % cols
