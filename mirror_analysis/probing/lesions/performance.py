"""Where a lesion acts in performance: per motor field and per path of the pass.

*Field lesions* (:func:`field_lesions`) silence one motor unit's receptive field at a time
and score Table 1 per teacher's action (:func:`action_errors`): the 4 x 4 table of deficits
(:func:`action_deficits`) is diagonal when each field carries only its own action
(:func:`action_specificity`). *Path lesions* (:func:`path_lesions`) restrict a lesion to the
input (step 1) or the output (step 2) path of performance. Only performance is measured
(Table 1, :class:`~mirror_analysis.probing.lesions.scoring.Scorer`'s protocol); the functions
take unit index arrays, never a classifier.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_choice, check_int, check_rng, check_table
from mirror_analysis.model.encoding import ACTIONS
from mirror_analysis.model.perturb import Perturbation, Perturbed
from mirror_analysis.probing.lesions.scoring import (
    SCORE_COLUMNS,
    _check_sets,
    _keyed,
    _model,
    _n_hidden,
    _Performance,
    _score_frame,
    _stack,
)

#: The HM sites of the performance pass.
PERFORMANCE_HM_SITES = ("HM.r1", "HM.r2")
#: The two paths of a performance pass through the HM area: step 1 feeds the SOM, step 2
#: drives the motor units.
PERFORMANCE_PATHS: dict[str, tuple[str, ...]] = {"input": ("HM.r1",), "output": ("HM.r2",)}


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
        of :func:`mirror_analysis.probing.units.motor_fields.motor_receptive_fields` (row ``k`` is
        the
        field of ``ACTIONS[k]``).
    states
        Table 1 states, as in :func:`~mirror_analysis.probing.lesions.scoring.lesion_steps`.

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


# -- path lesions -------------------------------------------------------------------------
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
        As in :func:`~mirror_analysis.probing.lesions.scoring.lesion_steps`.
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
