"""Performance, Table 1 protocol: 1000 steps per behaviour, each from a random placement.

Each step: the robot placed at random by the authors' placement routine with the values of
their docking experiment (x ~ U[0, 16), y ~ U[-12, 12), phi = 0; states where the robot
cannot stand rejected), the behaviour held fixed, the action of a teacher that has just
started an episode of that behaviour there, and the student's action from the instruction
and its own vision alone; errors are counted per motor unit as '-' (the teacher's unit
wrongly inactive) and '+' (the student's unit wrongly active). The other readings of "placed
in random start positions" are compared in the section ``table1_readings``.
"""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd

from mirror_analysis.model.encoding import WORDS
from mirror_analysis.plots.intervals import interval_note
from mirror_analysis.plots.table1 import plot_table1_summary
from mirror_analysis.reproduction.table1 import (
    PAPER_TABLE1,
    format_table1,
    table1_counts,
    table1_protocol,
)
from mirror_analysis.stats.claims import format_estimate, interval
from mirror_analysis.stats.summary import SUMMARY_COLUMNS, summarise
from sim_bullet.placements import COLUMNS, PLACEMENTS, place

from .entries import cached_frame
from .entry import entry_points
from .report import Report
from .subjects import Subject

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("reproduction", 30)
#: Where this experiment's headline stands in "What this run found".
HEADLINE_RANK = 1

NAME = "table1"
TITLE = "Performance: Table 1"
#: The primary reading of the paper's placements: the authors' own placement routine, with
#: the only values they published (docs/reproduce.md, "Table 1: the readings").
PRIMARY = "authors_box"


def summarise_over_seeds(
    data: pd.DataFrame,
    value: str,
    by: list[str],
    bounds: tuple[float, float] | None = None,
) -> pd.DataFrame:
    """The report's interval over seeds of a per-seed ``value``, per group of ``by``.

    One value per seed and group (the mean of a seed's rows; NaN values are dropped, a
    group without any value gets NaN). Unbounded quantities get the Student-t interval of
    :func:`mirror_analysis.stats.summary.summarise`; a quantity in a bounded range (a rate,
    share or fraction: ``bounds=(0, 1)``; Table 1's errors per 1000 steps: ``(0, 1000)``)
    the Student-t interval on the logit scale of :func:`mirror_analysis.stats.claims.interval`,
    which stays inside the range. Every section that reports the same quantity uses this
    function with the same bounds, so the numbers agree across the report.

    Returns
    -------
    pandas.DataFrame
        ``by + [mean, ci_low, ci_high, sd, n]`` (``n`` seeds), groups in sorted order.
    """
    need = ["seed", value, *by]
    missing = [c for c in need if c not in data.columns]
    if missing:
        raise ValueError(f"data lacks columns {missing}; expected {need}")
    per_seed = data.groupby([*by, "seed"], sort=True, dropna=False)[value].mean().reset_index()
    per_seed = per_seed[np.isfinite(per_seed[value].to_numpy(np.float64))]
    if bounds is None and not per_seed.empty:
        out = summarise(per_seed, value, by)
    else:
        rows = []
        groups = per_seed.groupby(by, sort=True) if by else [((), per_seed)]
        for key, group in groups:
            key = key if isinstance(key, tuple) else (key,)
            x = group[value].to_numpy(np.float64)
            mean, low, high = interval(x, bounds)
            sd = float(x.std(ddof=1)) if x.size > 1 else float("nan")
            rows.append((*key, mean, low, high, sd, int(x.size)))
        out = pd.DataFrame(rows, columns=[*by, *SUMMARY_COLUMNS])
    everything = data[by].drop_duplicates() if by else None
    if everything is not None and len(everything) > len(out):
        out = everything.merge(out, on=by, how="left").sort_values(by).reset_index(drop=True)
        out["n"] = out["n"].fillna(0).astype(int)
    return out


def teacher_visits(subject: Subject) -> pd.DataFrame:
    """Reading ``teacher_visits``: ``table1_steps`` states of each behaviour the teacher visits.

    The states are drawn without replacement from a demonstration stream of its own (seed
    stream ``'table1'``, never trained on), so they cover every phase of each behaviour
    (e.g. both the backing-off and the turning phase of 'lift'). The recorded action is the
    teacher's action in that state, in its episode.
    """
    n = subject.config.table1_steps
    pool = subject.record(max(5_000, 20 * n), "table1")
    rng = subject.rng("table1")
    parts = []
    for behaviour in WORDS:
        rows = pool[pool["behaviour"] == behaviour]
        if len(rows) < n:
            raise ValueError(
                f"the Table 1 pool holds {len(rows)} '{behaviour}' steps, fewer than {n}"
            )
        parts.append(rows.iloc[np.sort(rng.choice(len(rows), size=n, replace=False))])
    out = pd.concat(parts, ignore_index=True)
    return out[[*COLUMNS[:-1], "action"]].rename(columns={"action": "teacher_action"})


def sample_states(subject: Subject, reading: str = PRIMARY) -> pd.DataFrame:
    """``table1_steps`` random states of each behaviour under ``reading``, with the teacher's
    action in each (columns of :data:`sim_bullet.placements.COLUMNS`).

    ``reading`` is one of :data:`sim_bullet.placements.PLACEMENTS`; ``teacher_visits`` comes
    from a demonstration stream (:func:`teacher_visits`), the others from
    :func:`sim_bullet.placements.place` with the seed stream ``'table1-<reading>'``.
    """
    if reading not in PLACEMENTS:
        raise ValueError(f"unknown placement reading {reading!r}; expected one of {PLACEMENTS}")
    if reading == "teacher_visits":
        return teacher_visits(subject)
    n = subject.config.table1_steps
    rng = subject.rng(f"table1-{reading}")
    teacher = subject.teacher
    parts = [place(reading, b, n, rng, teacher, teacher.geometry) for b in WORDS]
    return pd.concat(parts, ignore_index=True)


def states(subject: Subject, reading: str = PRIMARY) -> pd.DataFrame:
    """The Table 1 states of ``reading`` (default the primary), computed once and cached."""
    entry = subject.result_entry(
        "table1-states", inputs=("teacher",), settings={"placement": reading}
    )
    return cached_frame(entry, lambda: sample_states(subject, reading))


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    def compute() -> pd.DataFrame:
        out = table1_protocol(subject.network, states(subject))
        out.insert(0, "seed", subject.seed)
        return out

    entry = subject.result_entry(NAME, settings={"placement": PRIMARY})
    return {"table1_steps": cached_frame(entry, compute)}


def ordering_sentence(summary: pd.DataFrame) -> str:
    """How the behaviours rank by errors per 1000 steps, beside the paper's ranking, as far
    as the seeds carry it (``summary``: :func:`summarise_over_seeds` per behaviour)."""
    rows = summary.set_index("behaviour")
    order = list(rows["mean"].sort_values().index)
    paper = sorted(PAPER_TABLE1, key=lambda b: PAPER_TABLE1[b][0])
    text = "The means rank " + " < ".join(repr(b) for b in order)
    text += (
        ", as in the paper"
        if order == paper
        else f"; the paper ranks {' < '.join(map(repr, paper))}"
    )
    if int(rows["n"].min()) < 2:
        return text + " (one seed: whether this ranking holds over seeds cannot be told)."
    overlapping = [
        f"{a!r} and {b!r}"
        for a, b in itertools.pairwise(order)
        if rows.loc[a, "ci_high"] >= rows.loc[b, "ci_low"]
    ]
    if overlapping:
        return text + f"; the intervals of {' and of '.join(overlapping)} overlap."
    return text + "; the intervals of neighbouring behaviours do not overlap."


def headline(results: dict[str, object], seeds: int) -> list[str]:
    """The report's opening sentences on Table 1."""
    rows = {r["behaviour"]: r for r in results["table1_errors"]}
    cells = ", ".join(
        f"{b!r} {format_estimate(rows[b]['mean'], rows[b]['ci_low'], rows[b]['ci_high'], '.0f')}"
        f" (paper {PAPER_TABLE1[b][0]})"
        for b in WORDS
    )
    return [
        f"Table 1, performance from the instruction and the robot's own vision at random "
        f"placements (the primary reading, the authors' placement box): errors per 1000 "
        f"steps {cells}.",
        ordering_sentence(pd.DataFrame(results["table1_errors"])),
    ]


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    steps = frames["table1_steps"]
    counts = table1_counts(steps, by=["seed"])
    n_steps = int(counts["steps"].max())
    # errors per 1000 steps, the paper's unit: a rate, whose interval stays in [0, 1000]
    summary = summarise_over_seeds(
        counts.assign(errors_per_1000=1000.0 * counts["errors"] / counts["steps"]),
        "errors_per_1000",
        ["behaviour"],
        bounds=(0, 1000),
    )
    units = [c for c in counts.columns if c.startswith(("minus_", "plus_"))]
    per_unit = counts.groupby("behaviour", sort=False)[units].mean().reset_index()
    interpretation = (
        f"Placements: reading {PRIMARY!r} (the primary; every reading in the section "
        f"'table1_readings'); {n_steps} steps per behaviour and seed, errors per 1000 "
        f"steps in the table above. " + ordering_sentence(summary)
    )
    body = "\n\n".join(
        [
            __doc__.split("\n\n", 1)[1].strip(),
            format_table1(counts),
            "Errors per 1000 steps (mean over seeds):",
            report.table("table1_errors", summary),
            f"Errors per motor unit and sign, counts in {n_steps} steps (mean over seeds):",
            report.table("table1_units_mean", per_unit, digits=1),
            report.figure(
                "table1",
                plot_table1_summary(summary),
                "Table 1: errors per 1000 steps of each instructed behaviour (an error: a "
                "step at which the student's action differs from the teacher's). Grey bars: "
                "this model ("
                + interval_note(
                    steps["seed"].nunique(),
                    "mean over seeds; error bars: 95 % Student-t interval on the logit scale "
                    "of [0, 1000], as in the table",
                )
                + "); red diamonds: the paper's Table 1",
            ),
            interpretation,
        ]
    )
    report.section(NAME, TITLE, body)
    return {"table1_errors": summary.to_dict(orient="records")}


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
