"""The paper's tests of a trained model, as pure functions of plain data (no world).

- Table 1 (paper section 3; DESIGN.md section 7): per behaviour, how often the student's
  action differs from the teacher's in the same state, and which motor unit fails most,
  '-' (the teacher's unit wrongly inactive) or '+' (the student's unit wrongly active).
- Recognition (language omitted): per-step recognised word, accuracy per behaviour, the
  confusion matrix and accuracy as a function of the step within a behaviour.
- Word sensitivity (paper section 2.1): in a fixed visual state, does the motor output
  change with the word?
- Error tables (issue 5): Table 1 and the behaviour x motor-unit confusion with percentile
  bootstrap intervals over steps, the recognition error table (behaviour x recognised word)
  likewise, intervals over seeds, and how consistently the seeds fail on the paper's unit.

Anything that needs the arena (sampling random states, asking the teacher) is the caller's:
these functions receive DataFrames, vision codes and models. A *model* is anything with
``perform(vision_codes, words)`` (and ``recognise(vision_codes, motor_codes)``) returning
objects with ``.motor``/``.action`` (``.word``/``.word_distance``): :class:`MirrorNetwork`
and the one-step models of :mod:`mirror_analysis.reproduction.onestep`.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import as_float_array, check_int, check_rng, check_table
from mirror_analysis.model.config import CodeConfig
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_motor, encode_vision

#: The paper's Table 1: behaviour -> (errors in 1000 steps, most failing unit, sign, count).
PAPER_TABLE1: dict[str, tuple[int, str, str, int]] = {
    "go": (242, "forward", "-", 205),
    "pick": (538, "right", "-", 218),
    "lift": (62, "backward", "+", 48),
}
SIGNS = ("-", "+")
STATE_COLUMNS = ("vision_x", "vision_y", "vision_phi")


# -- validation ---------------------------------------------------------------------------


def _check_values(series: pd.Series, name: str, choices: Sequence[str]) -> None:
    bad = sorted(set(series.astype(str)) - set(choices))
    if series.isna().any():
        raise ValueError(f"column {name!r} has missing values; expected one of {tuple(choices)}")
    if bad:
        raise ValueError(f"unknown {name} {bad[0]!r} in the data; expected one of {tuple(choices)}")


def _codes_of(model: Any) -> CodeConfig:
    config = getattr(model, "config", None)
    codes = getattr(config, "codes", None)
    return codes if isinstance(codes, CodeConfig) else CodeConfig()


def _vision_codes(model: Any, states: pd.DataFrame) -> np.ndarray:
    return encode_vision(
        states["vision_x"].to_numpy(float),
        states["vision_y"].to_numpy(float),
        states["vision_phi"].to_numpy(float),
        _codes_of(model),
    )


def _extra(by: Sequence[str] | None) -> list[str]:
    return [] if by is None else list(by)


# -- Table 1 ------------------------------------------------------------------------------
def table1_long(data: pd.DataFrame, by: Sequence[str] | None = None) -> pd.DataFrame:
    """Per behaviour (and ``by`` groups, e.g. ``['seed']``), the '-' and '+' count of every unit.

    Parameters
    ----------
    data
        One row per performance step with columns ``behaviour, teacher_action,
        student_action`` (plus the ``by`` columns).
    by
        Extra grouping columns placed before ``behaviour``.

    Returns
    -------
    pandas.DataFrame
        Columns ``by + [behaviour, unit, sign, count]``: ``'-'`` counts steps where the
        teacher used ``unit`` and the student did not; ``'+'`` steps where the student used
        ``unit`` and the teacher did not. Every (behaviour, unit, sign) appears, zeros too.
    """
    extra = _extra(by)
    data = check_table(data, [*extra, "behaviour", "teacher_action", "student_action"], "data")
    _check_values(data["behaviour"], "behaviour", WORDS)
    _check_values(data["teacher_action"], "teacher_action", ACTIONS)
    _check_values(data["student_action"], "student_action", ACTIONS)
    teacher = data["teacher_action"].astype(str).to_numpy()
    student = data["student_action"].astype(str).to_numpy()
    wrong = teacher != student
    flags = {}
    for unit in ACTIONS:
        flags[(unit, "-")] = wrong & (teacher == unit)
        flags[(unit, "+")] = wrong & (student == unit)
    rows = []
    keys = [*extra, "behaviour"]
    for key, index in data.groupby(keys, sort=True).indices.items():
        key = key if isinstance(key, tuple) else (key,)
        for unit in ACTIONS:
            for sign in SIGNS:
                rows.append((*key, unit, sign, int(flags[(unit, sign)][index].sum())))
    out = pd.DataFrame(rows, columns=[*keys, "unit", "sign", "count"])
    return _order_behaviours(out, extra)


def _order_behaviours(frame: pd.DataFrame, extra: list[str]) -> pd.DataFrame:
    order = {w: k for k, w in enumerate(WORDS)}
    rank = frame["behaviour"].map(order)
    frame = frame.assign(_rank=rank).sort_values([*extra, "_rank"], kind="stable")
    return frame.drop(columns="_rank").reset_index(drop=True)


def table1_counts(data: pd.DataFrame, by: Sequence[str] | None = None) -> pd.DataFrame:
    """Table 1 of the paper: errors per behaviour and the most failing motor unit.

    Parameters
    ----------
    data
        One row per performance step: ``behaviour, teacher_action, student_action``.
    by
        Extra grouping columns (e.g. ``['seed']``).

    Returns
    -------
    pandas.DataFrame
        One row per behaviour (in ``WORDS`` order) with ``steps``, ``errors`` (student !=
        teacher), ``error_rate``, ``minus_<unit>`` and ``plus_<unit>`` for every unit of
        ``ACTIONS`` and ``worst_unit``, ``worst_sign``, ``worst_count``: the largest of the
        eight counts. Ties go to the first unit in ``ACTIONS`` order, '-' before '+'. With
        no errors ``worst_unit`` and ``worst_sign`` are missing (``None``) and ``worst_count`` 0.
        Every error adds one '-' (teacher's unit) and one '+' (student's unit), so the
        '-' counts and the '+' counts each sum to ``errors``.
    """
    extra = _extra(by)
    long = table1_long(data, by)
    keys = [*extra, "behaviour"]
    steps = data.groupby(keys, sort=True).size().rename("steps")
    errors = (
        (data["teacher_action"].astype(str) != data["student_action"].astype(str))
        .groupby([data[k] for k in keys], sort=True)
        .sum()
        .rename("errors")
    )
    rows = []
    for key, group in long.groupby(keys, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        counts = {(u, s): int(c) for u, s, c in group[["unit", "sign", "count"]].itertuples(False)}
        row: dict[str, Any] = dict(zip(keys, key, strict=True))
        row["steps"] = int(steps.loc[key if len(key) > 1 else key[0]])
        row["errors"] = int(errors.loc[key if len(key) > 1 else key[0]])
        row["error_rate"] = row["errors"] / row["steps"]
        for unit in ACTIONS:
            row[f"minus_{unit}"] = counts[(unit, "-")]
            row[f"plus_{unit}"] = counts[(unit, "+")]
        worst = _worst(counts)
        row.update(worst, worst_count=int(worst["worst_count"]))
        rows.append(row)
    return pd.DataFrame(rows)


def _worst(counts: Mapping[tuple[str, str], float]) -> dict[str, Any]:
    best_unit, best_sign, best = None, None, 0
    for unit in ACTIONS:
        for sign in SIGNS:
            if counts[(unit, sign)] > best:
                best_unit, best_sign, best = unit, sign, counts[(unit, sign)]
    return {"worst_unit": best_unit, "worst_sign": best_sign, "worst_count": best}


def count_column(unit: str, sign: str) -> str:
    """The :func:`table1_counts` column of ``unit``'s ``sign`` errors: ``minus_<unit>`` or
    ``plus_<unit>``."""
    return f"{'minus' if sign == '-' else 'plus'}_{unit}"


def mean_worst_unit(rows: pd.DataFrame) -> dict[str, Any]:
    """The most failing unit over several :func:`table1_counts` rows (e.g. seeds): the unit
    and sign with the largest mean count, ``worst_count`` that mean (ties as in
    :func:`table1_counts`; no errors: ``None``, ``None``, 0)."""
    means = {(u, s): float(rows[count_column(u, s)].mean()) for u in ACTIONS for s in SIGNS}
    return _worst(means)


def _cell(errors: float, unit: str | None, sign: str | None, count: float) -> str:
    err = f"{errors:.0f}" if float(errors).is_integer() else f"{errors:.1f}"
    if unit is None:
        return err
    cnt = f"{count:.0f}" if float(count).is_integer() else f"{count:.1f}"
    return f"{err} ({unit}, {sign}{cnt})"


def format_table1(
    counts: pd.DataFrame,
    paper: Mapping[str, tuple[int, str, str, int]] = PAPER_TABLE1,
) -> str:
    """Table 1 as Markdown, this model's figures beside the paper's.

    ``counts`` is :func:`table1_counts` output. With several rows per behaviour (seeds),
    the cell shows the mean errors, the most failing unit over the rows
    (:func:`mean_worst_unit`: the largest mean count) with that mean count, and the number
    of rows; the paper's counts are per 1000 steps, so ``steps`` is shown too.
    """
    needed = [
        "behaviour",
        "steps",
        "errors",
        *(count_column(u, s) for u in ACTIONS for s in SIGNS),
    ]
    counts = check_table(counts, needed, "counts")
    lines = [
        "| Performing | steps | errors (this model) | errors (paper, 1000 steps) |",
        "|---|---|---|---|",
    ]
    for word in WORDS:
        rows = counts[counts["behaviour"] == word]
        if len(rows) == 0:
            continue
        ours = _cell_from_rows(rows)
        ref = paper.get(word)
        theirs = _cell(ref[0], ref[1], ref[2], ref[3]) if ref else "-"
        steps = rows["steps"].mean()
        steps_txt = f"{steps:.0f}" + (f" x {len(rows)}" if len(rows) > 1 else "")
        lines.append(f"| '{word}' | {steps_txt} | {ours} | {theirs} |")
    return "\n".join(lines) + "\n"


def _cell_from_rows(rows: pd.DataFrame) -> str:
    worst = mean_worst_unit(rows)
    text = _cell(
        float(rows["errors"].mean()), worst["worst_unit"], worst["worst_sign"], worst["worst_count"]
    )
    return text if len(rows) == 1 else f"{text}, mean of {len(rows)}"


def table1_protocol(model: Any, states: pd.DataFrame) -> pd.DataFrame:
    """Run the Table 1 protocol on states the caller sampled: the student's action per state.

    Parameters
    ----------
    model
        Anything with ``perform(vision_codes, words)`` returning ``.action``.
    states
        One row per test step: ``behaviour`` (the instruction, held fixed), the
        vision-frame state ``vision_x, vision_y, vision_phi`` and the teacher's action in
        that state ``teacher_action``.

    Returns
    -------
    pandas.DataFrame
        A copy of ``states`` with ``student_action`` (one batched ``perform`` call).
    """
    states = check_table(states, ["behaviour", *STATE_COLUMNS, "teacher_action"], "states")
    _check_values(states["behaviour"], "behaviour", WORDS)
    _check_values(states["teacher_action"], "teacher_action", ACTIONS)
    vision = _vision_codes(model, states)
    perf = model.perform(vision, list(states["behaviour"].astype(str)))
    out = states.copy()
    out["student_action"] = np.asarray(perf.action, dtype=object).astype(str)
    return out


def states_from_demonstrations(
    demonstrations: pd.DataFrame, n_per_behaviour: int, rng: np.random.Generator
) -> pd.DataFrame:
    """Random test states of each behaviour drawn from recorded demonstration steps.

    A physics-free stand-in for sampling random arena states: ``n_per_behaviour`` rows of
    each behaviour drawn uniformly with replacement; the recorded ``action`` is the
    teacher's action. Returns ``behaviour, vision_x, vision_y, vision_phi, teacher_action``.
    """
    demonstrations = check_table(
        demonstrations, ["behaviour", *STATE_COLUMNS, "action"], "demonstrations"
    )
    if isinstance(n_per_behaviour, bool) or not isinstance(n_per_behaviour, (int, np.integer)):
        raise ValueError(f"n_per_behaviour must be a positive integer, got {n_per_behaviour!r}")
    if n_per_behaviour < 1:
        raise ValueError(f"n_per_behaviour must be a positive integer, got {n_per_behaviour!r}")
    parts = []
    for word in WORDS:
        rows = demonstrations[demonstrations["behaviour"] == word]
        if len(rows) == 0:
            continue
        pick = rng.integers(0, len(rows), size=int(n_per_behaviour))
        parts.append(rows.iloc[pick])
    if not parts:
        raise ValueError(f"demonstrations hold none of the behaviours {WORDS}")
    out = pd.concat(parts, ignore_index=True)
    out = out[["behaviour", *STATE_COLUMNS, "action"]].rename(columns={"action": "teacher_action"})
    return out.reset_index(drop=True)


# -- recognition --------------------------------------------------------------------------
def recognition_steps(model: Any, demonstrations: pd.DataFrame) -> pd.DataFrame:
    """Recognise every step of demonstrations with the language omitted.

    Returns
    -------
    pandas.DataFrame
        One row per step: ``episode, step, behaviour, action, recognised, correct,
        som_winner`` (``-1`` for models without a winning unit, e.g. the one-step HM) and
        the distance of the top-down language activation to each word, ``d_go, d_pick,
        d_lift``.
    """
    cols = ["episode", "step", "behaviour", *STATE_COLUMNS, "action"]
    demonstrations = check_table(demonstrations, cols, "demonstrations")
    _check_values(demonstrations["behaviour"], "behaviour", WORDS)
    _check_values(demonstrations["action"], "action", ACTIONS)
    codes = _codes_of(model)
    vision = _vision_codes(model, demonstrations)
    motor = encode_motor(list(demonstrations["action"].astype(str)), codes)
    rec = model.recognise(vision, motor)
    word = np.asarray(rec.word, dtype=object).astype(str)
    winner = getattr(rec, "som_winner", None)
    out = pd.DataFrame(
        {
            "episode": demonstrations["episode"].to_numpy(),
            "step": demonstrations["step"].to_numpy(),
            "behaviour": demonstrations["behaviour"].astype(str).to_numpy(),
            "action": demonstrations["action"].astype(str).to_numpy(),
            "recognised": word,
            "correct": word == demonstrations["behaviour"].astype(str).to_numpy(),
            "som_winner": (
                np.full(len(word), -1, dtype=np.int64)
                if winner is None
                else np.asarray(winner, dtype=np.int64)
            ),
        }
    )
    distance = np.atleast_2d(np.asarray(rec.word_distance, dtype=np.float64))
    for k, w in enumerate(WORDS):
        out[f"d_{w}"] = distance[:, k]
    return out


def recognition_accuracy(steps: pd.DataFrame, *, overall: bool = True) -> pd.DataFrame:
    """Accuracy per behaviour: ``behaviour, n, correct, accuracy`` (plus ``'all'`` if asked)."""
    steps = check_table(steps, ["behaviour", "correct"], "steps")
    _check_values(steps["behaviour"], "behaviour", WORDS)
    grouped = steps.groupby("behaviour")["correct"]
    out = pd.DataFrame({"n": grouped.size(), "correct": grouped.sum().astype(int)})
    out = out.reindex([w for w in WORDS if w in out.index]).rename_axis("behaviour")
    out = out.reset_index()
    if overall:
        total = pd.DataFrame(
            {"behaviour": ["all"], "n": [len(steps)], "correct": [int(steps["correct"].sum())]}
        )
        out = pd.concat([out, total], ignore_index=True)
    out["accuracy"] = out["correct"] / out["n"]
    return out


def confusion(steps: pd.DataFrame) -> pd.DataFrame:
    """Long-form confusion matrix: ``behaviour, recognised, count, fraction``.

    ``fraction`` is the share of the behaviour's steps recognised as each word (each
    behaviour's fractions sum to 1). All ``WORDS`` x ``WORDS`` pairs of the behaviours
    present appear, zero counts included.
    """
    steps = check_table(steps, ["behaviour", "recognised"], "steps")
    _check_values(steps["behaviour"], "behaviour", WORDS)
    _check_values(steps["recognised"], "recognised", WORDS)
    table = pd.crosstab(steps["behaviour"], steps["recognised"])
    present = [w for w in WORDS if w in table.index]
    table = table.reindex(index=present, columns=list(WORDS), fill_value=0)
    long = table.stack().rename("count").reset_index()
    long.columns = ["behaviour", "recognised", "count"]
    long["count"] = long["count"].astype(int)
    totals = long.groupby("behaviour")["count"].transform("sum")
    long["fraction"] = long["count"] / totals
    return long


def confusion_wide(conf: pd.DataFrame, value: str = "fraction") -> pd.DataFrame:
    """The confusion matrix as a behaviour x recognised table of ``value`` (mean over rows)."""
    conf = check_table(conf, ["behaviour", "recognised", value], "confusion")
    wide = conf.pivot_table(index="behaviour", columns="recognised", values=value, aggfunc="mean")
    rows = [w for w in WORDS if w in wide.index]
    return wide.reindex(index=rows, columns=list(WORDS)).fillna(0.0)


def behaviour_step(steps: pd.DataFrame) -> np.ndarray:
    """The position (0, 1, ...) of each row within its run of one behaviour in one episode.

    Rows are ordered by ``episode, step``; a run is a maximal stretch of consecutive rows
    with the same episode and behaviour, so this works whether an episode is one behaviour
    or a whole go -> pick -> lift loop.
    """
    steps = check_table(steps, ["episode", "step", "behaviour"], "steps")
    order = np.lexsort((steps["step"].to_numpy(), steps["episode"].to_numpy()))
    ep = steps["episode"].to_numpy()[order]
    beh = steps["behaviour"].astype(str).to_numpy()[order]
    new_run = np.r_[True, (ep[1:] != ep[:-1]) | (beh[1:] != beh[:-1])]
    run = np.cumsum(new_run) - 1
    starts = np.flatnonzero(new_run)
    position = np.arange(len(order)) - starts[run]
    out = np.empty(len(order), dtype=np.int64)
    out[order] = position
    return out


def accuracy_by_step(steps: pd.DataFrame, max_step: int | None = None) -> pd.DataFrame:
    """Recognition accuracy as a function of the step within the behaviour.

    Returns ``behaviour, step_in_behaviour, n, accuracy``; steps beyond ``max_step`` are
    dropped (not pooled).
    """
    steps = check_table(steps, ["episode", "step", "behaviour", "correct"], "steps")
    if max_step is not None and (
        isinstance(max_step, bool) or not isinstance(max_step, (int, np.integer)) or max_step < 0
    ):
        raise ValueError(f"max_step must be a non-negative integer or None, got {max_step!r}")
    frame = steps.assign(step_in_behaviour=behaviour_step(steps))
    if max_step is not None:
        frame = frame[frame["step_in_behaviour"] <= max_step]
    grouped = frame.groupby(["behaviour", "step_in_behaviour"])["correct"]
    out = pd.DataFrame({"n": grouped.size(), "accuracy": grouped.mean()}).reset_index()
    rank = out["behaviour"].map({w: k for k, w in enumerate(WORDS)})
    out = out.assign(_rank=rank).sort_values(["_rank", "step_in_behaviour"], kind="stable")
    return out.drop(columns="_rank").reset_index(drop=True)


# -- word sensitivity (paper section 2.1) -------------------------------------------------
def word_sensitivity(
    model: Any, vision_codes: np.ndarray, words: Sequence[str] = WORDS
) -> pd.DataFrame:
    """Does the motor output change with the word in a fixed visual state?

    Parameters
    ----------
    model
        Anything with ``perform(vision_codes, words)`` returning ``.motor`` ``(n, 4)`` and
        ``.action`` ``(n,)``.
    vision_codes
        ``(n, n_vision)`` vision codes, one fixed state per row.
    words
        At least two distinct words of ``WORDS``.

    Returns
    -------
    pandas.DataFrame
        One row per state: ``state``, ``action_<word>`` for every word, ``n_actions``
        (distinct actions over the words), ``differs`` (``n_actions > 1``) and
        ``motor_distance``: the mean over word pairs of the L2 distance between the motor
        activation vectors.
    """
    words = list(words)
    if len(set(words)) < 2:
        raise ValueError(f"word_sensitivity needs at least two distinct words, got {words}")
    for w in words:
        if w not in WORDS:
            raise ValueError(f"unknown word {w!r}; expected one of {WORDS}")
    v = as_float_array(vision_codes, "vision_codes")
    if v.ndim != 2 or len(v) == 0:
        raise ValueError(f"vision_codes must have shape (n, n_vision) with n >= 1, got {v.shape}")
    motor, actions = {}, {}
    for w in words:
        perf = model.perform(v, [w] * len(v))
        motor[w] = np.atleast_2d(np.asarray(perf.motor, dtype=np.float64))
        actions[w] = np.asarray(perf.action, dtype=object).astype(str).reshape(len(v))
    out = pd.DataFrame({"state": np.arange(len(v))})
    for w in words:
        out[f"action_{w}"] = actions[w]
    stacked = np.stack([actions[w] for w in words], axis=1)
    out["n_actions"] = [len(set(row)) for row in stacked]
    out["differs"] = out["n_actions"] > 1
    pairs = list(itertools.combinations(words, 2))
    dist = np.mean([np.linalg.norm(motor[a] - motor[b], axis=1) for a, b in pairs], axis=0)
    out["motor_distance"] = dist
    return out


# -- activation sequences (Figs. 5 and 6) -------------------------------------------------
def activation_frames(
    net: Any, demonstrations: pd.DataFrame, mode: str = "recognition", *, som_sigma: float = 1.0
) -> tuple[dict[str, np.ndarray], dict[str, tuple[int, int]]]:
    """Per-step activations of every area (input of ``plots.plot_activation_sequence``).

    Parameters
    ----------
    net
        A :class:`~mirror_analysis.model.network.MirrorNetwork`.
    demonstrations
        The steps to show, in order (e.g. ten steps of one 'go' episode).
    mode
        ``'recognition'`` (Fig. 5: rows HM, SOM, language = the winner's language weights)
        or ``'performance'`` (Fig. 6: rows HM step 1, SOM, HM step 2, motor), with the
        instruction taken from the ``behaviour`` column.
    som_sigma
        The SOM row shows the Gaussian ``T`` of this width around the winner (the winner
        alone would be a single dark pixel).

    Returns
    -------
    (frames, shapes)
        Area name -> ``(n_steps, n_units)`` and area name -> sheet shape.
    """
    if mode not in ("recognition", "performance"):
        raise ValueError(f"unknown mode {mode!r}; expected 'recognition' or 'performance'")
    cols = ["behaviour", *STATE_COLUMNS, "action"]
    demonstrations = check_table(demonstrations, cols, "demonstrations")
    _check_values(demonstrations["behaviour"], "behaviour", WORDS)
    _check_values(demonstrations["action"], "action", ACTIONS)
    codes = _codes_of(net)
    vision = _vision_codes(net, demonstrations)
    hm_shape, som_shape = tuple(net.hm.grid_shape), tuple(net.som.grid_shape)
    if mode == "recognition":
        rec = net.recognise(vision, encode_motor(list(demonstrations["action"]), codes))
        som = np.stack([net.som.neighbourhood(int(k), som_sigma) for k in rec.som_winner])
        frames = {"HM": np.asarray(rec.hm_r), "SOM": som, "language": np.asarray(rec.language)}
        shapes = {"HM": hm_shape, "SOM": som_shape, "language": (4, 20)}
        return frames, shapes
    perf = net.perform(vision, list(demonstrations["behaviour"].astype(str)))
    som = np.stack([net.som.neighbourhood(int(k), som_sigma) for k in perf.som_winner])
    frames = {
        "HM step 1": np.asarray(perf.hm_r1),
        "SOM": som,
        "HM step 2": np.asarray(perf.hm_r2),
        "motor": np.asarray(perf.motor),
    }
    shapes = {"HM step 1": hm_shape, "SOM": som_shape, "HM step 2": hm_shape, "motor": (1, 4)}
    return frames, shapes


# -- error tables (issue 5) ---------------------------------------------------------------
#: Resamples evaluated at once by the bootstrap of the error tables (bounds the memory).
_BOOT_CHUNK = 250


def _check_confidence(confidence: float) -> float:
    c = float(confidence)
    if not 0.0 < c < 1.0:
        raise ValueError(f"confidence must lie strictly between 0 and 1, got {confidence!r}")
    return c


def _bootstrap_cells(
    codes: np.ndarray,
    n_cells: int,
    n_boot: int,
    rng: np.random.Generator,
    clusters: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Cell counts of one stratum and of ``n_boot`` percentile-bootstrap resamples of it.

    ``codes`` holds one cell index per row. Rows are resampled with replacement, or whole
    ``clusters`` (e.g. episodes) when given, so that the counts of one resample are jointly
    consistent (every derived rate of a resample comes from the same draw).

    Returns
    -------
    (counts, boot)
        ``(n_cells,)`` counts of the sample and ``(n_boot, n_cells)`` counts of the resamples.
    """
    counts = np.bincount(codes, minlength=n_cells).astype(np.int64)
    if clusters is None:
        ids, n_groups = codes, len(codes)
        per_group = None
    else:
        _, inverse = np.unique(clusters, return_inverse=True)
        n_groups = int(inverse.max()) + 1
        per_group = np.bincount(inverse * n_cells + codes, minlength=n_groups * n_cells)
        per_group = per_group.reshape(n_groups, n_cells).astype(np.float64)
    boot = np.empty((n_boot, n_cells), dtype=np.int64)
    for start in range(0, n_boot, _BOOT_CHUNK):
        k = min(_BOOT_CHUNK, n_boot - start)
        draws = rng.integers(0, n_groups, size=(k, n_groups))
        row = np.arange(k)[:, None]
        if per_group is None:
            flat = (row * n_cells + ids[draws]).ravel()
            boot[start : start + k] = np.bincount(flat, minlength=k * n_cells).reshape(k, n_cells)
        else:
            mult = np.bincount((row * n_groups + draws).ravel(), minlength=k * n_groups)
            boot[start : start + k] = np.rint(mult.reshape(k, n_groups) @ per_group)
    return counts, boot


def _quantiles(boot: np.ndarray, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """Percentile bounds over resamples (axis 0); NaN resamples (an empty row) are skipped
    and a bound is NaN when every resample is."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        q = [0.5 - confidence / 2.0, 0.5 + confidence / 2.0]
        low, high = np.nanquantile(np.asarray(boot, dtype=np.float64), q, axis=0)
    return low, high


def _eight_counts(cells: np.ndarray) -> np.ndarray:
    """The '-' and '+' count of every unit, interleaved ``(unit0 -, unit0 +, unit1 -, ...)``,
    from ``(..., 16)`` teacher x student cell counts (cell ``4 * teacher + student``)."""
    k = len(ACTIONS)
    grid = cells.reshape(*cells.shape[:-1], k, k)
    off = grid * (1 - np.eye(k, dtype=grid.dtype))
    minus = off.sum(axis=-1)  # the teacher used the unit, the student another
    plus = off.sum(axis=-2)  # the student used the unit, the teacher another
    return np.stack([minus, plus], axis=-1).reshape(*cells.shape[:-1], 2 * k)


def _worst_index(eight: np.ndarray) -> np.ndarray:
    """Index of the worst of the eight counts (first on ties, as :func:`table1_counts`);
    ``-1`` where there is no error."""
    idx = np.argmax(eight, axis=-1)
    return np.where(eight.max(axis=-1) > 0, idx, -1)


def _strata(data: pd.DataFrame, keys: list[str]) -> list[tuple[tuple, np.ndarray]]:
    groups = data.groupby(keys, sort=True).indices
    out = []
    for key, index in groups.items():
        out.append((key if isinstance(key, tuple) else (key,), np.asarray(index)))
    rank = {w: k for k, w in enumerate(WORDS)}
    pos = keys.index("behaviour")
    return sorted(out, key=lambda kv: (kv[0][:pos], rank[kv[0][pos]], kv[0][pos + 1 :]))


def action_confusion(data: pd.DataFrame, by: Sequence[str] | None = None) -> pd.DataFrame:
    """The confusion over behaviour x motor unit: the teacher's action x the student's.

    Parameters
    ----------
    data
        One row per performance step: ``behaviour, teacher_action, student_action`` (plus
        the ``by`` columns), e.g. :func:`table1_protocol` output.
    by
        Extra grouping columns placed before ``behaviour`` (e.g. ``['seed']``).

    Returns
    -------
    pandas.DataFrame
        Columns ``by + [behaviour, teacher_action, student_action, count, steps,
        teacher_steps, per_1000, rate]``, every ``ACTIONS`` x ``ACTIONS`` pair of every
        group (zeros too): ``steps`` the group's steps, ``teacher_steps`` those where the
        teacher used ``teacher_action``, ``per_1000 = 1000 count / steps`` (the paper's unit)
        and ``rate = count / teacher_steps`` (each teacher row sums to 1; NaN if the teacher
        never used the action).
    """
    extra = _extra(by)
    data = check_table(data, [*extra, "behaviour", "teacher_action", "student_action"], "data")
    _check_values(data["behaviour"], "behaviour", WORDS)
    _check_values(data["teacher_action"], "teacher_action", ACTIONS)
    _check_values(data["student_action"], "student_action", ACTIONS)
    codes = _action_codes(data)
    rows = []
    for key, index in _strata(data, [*extra, "behaviour"]):
        counts = np.bincount(codes[index], minlength=len(ACTIONS) ** 2)
        rows.extend(_confusion_rows(key, counts, len(index)))
    columns = [*extra, "behaviour", "teacher_action", "student_action", "count", "steps"]
    out = pd.DataFrame(rows, columns=columns)
    return _finish_action_confusion(out, extra)


def _action_codes(data: pd.DataFrame) -> np.ndarray:
    index = {a: k for k, a in enumerate(ACTIONS)}
    teacher = data["teacher_action"].astype(str).map(index).to_numpy(np.int64)
    student = data["student_action"].astype(str).map(index).to_numpy(np.int64)
    return teacher * len(ACTIONS) + student


def _confusion_rows(key: tuple, counts: np.ndarray, steps: int) -> list[tuple]:
    k = len(ACTIONS)
    return [
        (*key, ACTIONS[t], ACTIONS[s], int(counts[t * k + s]), int(steps))
        for t in range(k)
        for s in range(k)
    ]


def _finish_action_confusion(out: pd.DataFrame, extra: list[str]) -> pd.DataFrame:
    keys = [*extra, "behaviour", "teacher_action"]
    out["teacher_steps"] = out.groupby(keys, sort=False)["count"].transform("sum").astype(int)
    out["per_1000"] = 1000.0 * out["count"] / out["steps"]
    with np.errstate(invalid="ignore", divide="ignore"):
        out["rate"] = np.where(
            out["teacher_steps"] > 0, out["count"] / out["teacher_steps"].clip(lower=1), np.nan
        )
    return out


def table1_error_tables(
    data: pd.DataFrame,
    n_boot: int,
    rng: np.random.Generator,
    *,
    by: Sequence[str] | None = None,
    confidence: float = 0.95,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Table 1 and its behaviour x motor-unit confusion, with bootstrap intervals over steps.

    Within each group (``by`` + behaviour) the steps are resampled with replacement
    ``n_boot`` times (a stratified percentile bootstrap, Efron & Tibshirani 1993: the
    protocol fixes the number of steps per behaviour); every figure of one resample comes
    from the same draw.

    Parameters
    ----------
    data
        One row per performance step: ``behaviour, teacher_action, student_action`` (plus
        the ``by`` columns), e.g. :func:`table1_protocol` output.
    n_boot
        Bootstrap resamples (>= 1).
    rng
        The only source of randomness; groups draw from it in sorted order.
    by
        Extra grouping columns (e.g. ``['seed', 'condition']``).
    confidence
        Coverage of the percentile intervals.

    Returns
    -------
    (errors, confusion)
        ``errors``: one row per group: ``by + [behaviour, steps, errors, errors_per_1000,
        errors_low, errors_high, worst_unit, worst_sign, worst_count, worst_share]`` where
        the worst unit and sign follow :func:`table1_counts` and ``worst_share`` is the share
        of resamples whose worst (unit, sign) is the same (the stability of the paper's
        braces column). ``confusion``: :func:`action_confusion` plus ``per_1000_low,
        per_1000_high, rate_low, rate_high``.
    """
    extra = _extra(by)
    n_boot = check_int(n_boot, "n_boot")
    rng = check_rng(rng)
    c = _check_confidence(confidence)
    data = check_table(data, [*extra, "behaviour", "teacher_action", "student_action"], "data")
    _check_values(data["behaviour"], "behaviour", WORDS)
    _check_values(data["teacher_action"], "teacher_action", ACTIONS)
    _check_values(data["student_action"], "student_action", ACTIONS)
    codes = _action_codes(data)
    k = len(ACTIONS)
    error_rows, conf_rows, conf_bounds = [], [], []
    for key, index in _strata(data, [*extra, "behaviour"]):
        n = len(index)
        counts, boot = _bootstrap_cells(codes[index], k * k, n_boot, rng)
        diagonal = np.arange(k) * (k + 1)
        errors = n - int(counts[diagonal].sum())
        boot_errors = n - boot[:, diagonal].sum(axis=1)
        low, high = _quantiles(1000.0 * boot_errors / n, c)
        worst = int(_worst_index(_eight_counts(counts)))
        share = float(np.mean(_worst_index(_eight_counts(boot)) == worst))
        unit = None if worst < 0 else ACTIONS[worst // 2]
        sign = None if worst < 0 else SIGNS[worst % 2]
        count = 0 if worst < 0 else int(_eight_counts(counts)[worst])
        error_rows.append(
            (*key, n, errors, 1000.0 * errors / n, low, high, unit, sign, count, share)
        )
        conf_rows.extend(_confusion_rows(key, counts, n))
        teacher_boot = boot.reshape(n_boot, k, k).sum(axis=2)
        with np.errstate(invalid="ignore", divide="ignore"):
            rate_boot = boot.reshape(n_boot, k, k) / teacher_boot[:, :, None]
        p_low, p_high = _quantiles(1000.0 * boot / n, c)
        r_low, r_high = _quantiles(rate_boot.reshape(n_boot, k * k), c)
        conf_bounds.append(np.stack([p_low, p_high, r_low, r_high], axis=1))
    errors = pd.DataFrame(
        error_rows,
        columns=[
            *extra,
            "behaviour",
            "steps",
            "errors",
            "errors_per_1000",
            "errors_low",
            "errors_high",
            "worst_unit",
            "worst_sign",
            "worst_count",
            "worst_share",
        ],
    )
    columns = [*extra, "behaviour", "teacher_action", "student_action", "count", "steps"]
    confusion_table = _finish_action_confusion(pd.DataFrame(conf_rows, columns=columns), extra)
    bounds = np.concatenate(conf_bounds, axis=0)
    for j, name in enumerate(("per_1000_low", "per_1000_high", "rate_low", "rate_high")):
        confusion_table[name] = bounds[:, j]
    return errors, confusion_table


def recognition_error_tables(
    steps: pd.DataFrame,
    n_boot: int,
    rng: np.random.Generator,
    *,
    by: Sequence[str] | None = None,
    cluster: str | None = None,
    confidence: float = 0.95,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The recognition error table (true behaviour x recognised word) with bootstrap intervals.

    Within each group (``by`` + true behaviour) steps are resampled with replacement, or
    whole ``cluster`` units (e.g. ``'episode'``: steps of one episode are not independent);
    the ``'all'`` row sums the strata of one resample (a stratified bootstrap).

    Parameters
    ----------
    steps
        :func:`recognition_steps` output (``behaviour, recognised`` plus the ``by`` columns
        and ``cluster``).
    n_boot, rng, by, confidence
        As in :func:`table1_error_tables`.
    cluster
        Column whose values are resampled as wholes within a stratum, or None (steps).

    Returns
    -------
    (errors, confusion)
        ``errors``: ``by + [behaviour, n, errors, error_rate, error_low, error_high]`` per
        behaviour and ``'all'``; ``confusion``: ``by + [behaviour, recognised, count, n,
        fraction, fraction_low, fraction_high]`` (every ``WORDS`` pair, zeros too).
    """
    extra = _extra(by)
    n_boot = check_int(n_boot, "n_boot")
    rng = check_rng(rng)
    c = _check_confidence(confidence)
    needed = [*extra, "behaviour", "recognised", *([cluster] if cluster else [])]
    steps = check_table(steps, needed, "steps")
    _check_values(steps["behaviour"], "behaviour", WORDS)
    _check_values(steps["recognised"], "recognised", WORDS)
    index_of = {w: k for k, w in enumerate(WORDS)}
    k = len(WORDS)
    truth = steps["behaviour"].astype(str).map(index_of).to_numpy(np.int64)
    said = steps["recognised"].astype(str).map(index_of).to_numpy(np.int64)
    codes = truth * k + said
    clusters = None if cluster is None else steps[cluster].to_numpy()
    error_rows, conf_rows = [], []
    totals: dict[tuple, list] = {}
    for key, index in _strata(steps, [*extra, "behaviour"]):
        n = len(index)
        t = index_of[key[len(extra)]]
        sub = None if clusters is None else clusters[index]
        counts, boot = _bootstrap_cells(codes[index], k * k, n_boot, rng, sub)
        row_counts, row_boot = counts[t * k : (t + 1) * k], boot[:, t * k : (t + 1) * k]
        size_boot = row_boot.sum(axis=1)
        wrong, wrong_boot = n - int(row_counts[t]), size_boot - row_boot[:, t]
        low, high = _quantiles(wrong_boot / size_boot, c)
        error_rows.append((*key, n, wrong, wrong / n, low, high))
        f_low, f_high = _quantiles(row_boot / size_boot[:, None], c)
        for j, word in enumerate(WORDS):
            conf_rows.append(
                (*key, word, int(row_counts[j]), n, row_counts[j] / n, f_low[j], f_high[j])
            )
        acc = totals.setdefault(tuple(key[: len(extra)]), [0, 0, 0, 0])
        acc[0] += n
        acc[1] += wrong
        acc[2] = acc[2] + size_boot
        acc[3] = acc[3] + wrong_boot
    for key, (n, wrong, size_boot, wrong_boot) in totals.items():
        low, high = _quantiles(wrong_boot / size_boot, c)
        error_rows.append((*key, "all", n, wrong, wrong / n, low, high))
    cols = [*extra, "behaviour", "n", "errors", "error_rate", "error_low", "error_high"]
    errors = pd.DataFrame(error_rows, columns=cols)
    if extra:
        errors = errors.sort_values(extra, kind="stable").reset_index(drop=True)
    conf_cols = [
        *extra,
        "behaviour",
        "recognised",
        "count",
        "n",
        "fraction",
        "fraction_low",
        "fraction_high",
    ]
    return errors, pd.DataFrame(conf_rows, columns=conf_cols)


def worst_unit_agreement(
    errors: pd.DataFrame,
    *,
    by: Sequence[str] | None = None,
    seed: str = "seed",
    paper: Mapping[str, tuple[int, str, str, int]] = PAPER_TABLE1,
) -> pd.DataFrame:
    """How consistently the seeds' most failing motor unit (Table 1's braces) agrees.

    Parameters
    ----------
    errors
        One row per seed and behaviour with ``worst_unit, worst_sign, worst_count`` (e.g. the
        first table of :func:`table1_error_tables` or :func:`table1_counts` output).
    by
        Extra grouping columns (e.g. ``['condition']``).
    seed
        The column naming the seed (subject).
    paper
        The reference (default :data:`PAPER_TABLE1`).

    Returns
    -------
    pandas.DataFrame
        ``by + [behaviour, n_seeds, modal, modal_seeds, modal_share, modal_count,
        paper, paper_seeds, paper_share, per_seed]``: ``modal`` the most frequent
        ``unit sign`` over seeds (ties: the first in sorted order), ``modal_count`` its mean
        count over those seeds, ``paper`` the paper's cell, ``paper_seeds`` how many seeds
        fail most on exactly it and ``per_seed`` every seed's cell (``'none'`` without
        errors).
    """
    extra = _extra(by)
    errors = check_table(
        errors, [*extra, seed, "behaviour", "worst_unit", "worst_sign", "worst_count"], "errors"
    )
    _check_values(errors["behaviour"], "behaviour", WORDS)
    cell = [
        "none" if (u is None or pd.isna(u)) else f"{u} {s}"
        for u, s in zip(errors["worst_unit"], errors["worst_sign"], strict=True)
    ]
    frame = errors.assign(_cell=cell)
    rows = []
    for key, index in _strata(frame, [*extra, "behaviour"]):
        group = frame.iloc[index].sort_values(seed)
        cells = list(group["_cell"])
        modal = max(sorted(set(cells)), key=cells.count)
        counts = group.loc[group["_cell"] == modal, "worst_count"].astype(float)
        ref = paper.get(key[len(extra)])
        ref_cell = f"{ref[1]} {ref[2]}" if ref else "none"
        per_seed = ", ".join(f"{s}: {c}" for s, c in zip(group[seed], cells, strict=True))
        rows.append(
            (
                *key,
                len(cells),
                modal,
                cells.count(modal),
                cells.count(modal) / len(cells),
                float(counts.mean()),
                ref_cell,
                cells.count(ref_cell),
                cells.count(ref_cell) / len(cells),
                per_seed,
            )
        )
    columns = [
        *extra,
        "behaviour",
        "n_seeds",
        "modal",
        "modal_seeds",
        "modal_share",
        "modal_count",
        "paper",
        "paper_seeds",
        "paper_share",
        "per_seed",
    ]
    return pd.DataFrame(rows, columns=columns)
