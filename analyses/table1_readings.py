"""Table 1 under every reading of the paper's test, and under the SOM schedule read literally.

The paper counts errors "in 1000 cases where the robot has each time been placed in random
start positions", the behaviour held fixed, without saying where the robot is placed. The
same trained hierarchy faces the Table 1 protocol under every reading of that sentence
(`sim_bullet.placements.PLACEMENTS`), and a second hierarchy, sharing the first one's
trained HM area but with its SOM area trained with the paper's schedule sentence read
literally (`analyses.common.LITERAL_SIGMA_KNOTS`), faces it under the primary reading.
For each, the paper's facts are checked: the ordering 'lift' < 'go' < 'pick' and the most
failing unit of each behaviour ('go': forward -, 'pick': right -, 'lift': backward +).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.plots.intervals import interval_note
from mirror_analysis.plots.table1 import plot_table1_readings
from mirror_analysis.reproduction.table1 import (
    PAPER_TABLE1,
    SIGNS,
    count_column,
    mean_worst_unit,
    table1_counts,
    table1_protocol,
)
from mirror_analysis.stats.claims import format_estimate, interval
from sim_bullet.placements import PLACEMENTS

from . import table1
from .common import LITERAL_SIGMA_KNOTS
from .entries import cached_frame
from .entry import entry_points
from .report import Report
from .subjects import Subject
from .table1 import summarise_over_seeds
from .wording import compared, over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("reproduction", 40)

NAME = "table1_readings"
TITLE = "Table 1: the readings of the paper's test"
PRIMARY = table1.PRIMARY
#: The networks compared (the ``network`` column): the hierarchy under every reading; the
#: hierarchy with the literal SOM schedule under the primary reading.
HIERARCHY = "hierarchy"
LITERAL = "hierarchy, literal SOM schedule"
NETWORKS = (HIERARCHY, LITERAL)
LITERAL_KIND = "hierarchy-literal-som"
INPUTS = ("demonstrations", "hierarchy", LITERAL_KIND, "teacher")
#: What each reading places the robot at (the section's text).
READINGS: dict[str, str] = {
    "teacher_visits": "states the teacher visits while performing the behaviour (a held-out "
    "demonstration stream)",
    "episode_starts": "the behaviour's episode start states (`Teacher.sample_start_state`)",
    "authors_box": "the authors' placement routine with their docking experiment's values: "
    "x ~ U[0, 16), y ~ U[-12, 12), phi = 0",
    "authors_box_any_heading": "the same box with phi ~ U[-pi, pi)",
    "free_space": "uniform over the robot's free space, phi ~ U[-pi, pi)",
}
#: The paper's ordering of the behaviours by errors, best first.
PAPER_ORDER = tuple(sorted(PAPER_TABLE1, key=lambda w: PAPER_TABLE1[w][0]))
#: Table 1's unit, the paper's: errors per 1000 steps (a rate in [0, 1000]).
PER = 1000


#: The model kinds this experiment uses (``analyses.subjects.MODEL_KINDS``; trained before it
#: runs).
TRAINED_MODELS = ("hierarchy", "hierarchy-literal-som")


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    """Every Table 1 step of one subject: each reading with the hierarchy, and the primary
    reading with the literal-SOM hierarchy (columns ``seed, network, reading`` first)."""

    def compute() -> pd.DataFrame:
        runs = [(HIERARCHY, subject.network, r) for r in PLACEMENTS]
        runs.append((LITERAL, subject.hierarchy_literal_som, PRIMARY))
        parts = []
        for network, model, reading in runs:
            out = table1_protocol(model, table1.states(subject, reading))
            out.insert(0, "reading", reading)
            out.insert(0, "network", network)
            parts.append(out)
        out = pd.concat(parts, ignore_index=True)
        out.insert(0, "seed", subject.seed)
        return out

    entry = subject.result_entry(
        NAME,
        inputs=INPUTS,
        settings={"readings": list(PLACEMENTS), "primary": PRIMARY},
    )
    return {f"{NAME}_steps": cached_frame(entry, compute)}


# -- across seeds -------------------------------------------------------------------------
def per_1000(counts: pd.DataFrame) -> pd.DataFrame:
    """:func:`table1_counts` rows with ``errors`` and every unit's count rescaled to errors
    per 1000 steps, the paper's unit (``steps`` kept)."""
    cols = ["errors", *(count_column(u, s) for u in ACTIONS for s in SIGNS)]
    out = counts.copy()
    out[cols] = out[cols].astype(float).mul(PER).div(out["steps"], axis=0)
    return out


def sensitivity(steps: pd.DataFrame) -> pd.DataFrame:
    """Errors per 1000 steps per reading x behaviour (mean over seeds, 95 % interval on the
    logit scale of [0, 1000], as Table 1 everywhere: :func:`analyses.table1.summarise_over_seeds`)
    and the most failing unit (largest mean count per 1000 steps over seeds; ties to the
    first unit, '-' before '+')."""
    by = ["network", "reading"]
    counts = per_1000(table1_counts(steps, by=[*by, "seed"]))
    summary = summarise_over_seeds(counts, "errors", [*by, "behaviour"], bounds=(0, PER))
    keys = [*by, "behaviour"]
    grouped = counts.groupby(keys, sort=False)
    steps_per = grouped["steps"].mean().rename("steps")
    worst = pd.DataFrame(
        [{**dict(zip(keys, k, strict=True)), **mean_worst_unit(g)} for k, g in grouped]
    )
    out = summary.merge(steps_per.reset_index(), on=keys).merge(worst, on=keys)
    out["paper_errors"] = out["behaviour"].map(lambda w: PAPER_TABLE1[w][0])
    out["paper_worst"] = out["behaviour"].map(lambda w: "{1} {2}{3}".format(*PAPER_TABLE1[w]))
    out = out.rename(columns={"mean": "errors", "ci_low": "errors_low", "ci_high": "errors_high"})
    out = out.rename(columns={"n": "seeds"})
    rank = {
        "network": {n: k for k, n in enumerate(NETWORKS)},
        "reading": {r: k for k, r in enumerate(PLACEMENTS)},
        "behaviour": {w: k for k, w in enumerate(WORDS)},
    }
    order = np.lexsort([out[c].map(rank[c]).to_numpy() for c in reversed(keys)])
    cols = [
        *keys,
        "steps",
        "seeds",
        "errors",
        "errors_low",
        "errors_high",
        "sd",
        "worst_unit",
        "worst_sign",
        "worst_count",
        "paper_errors",
        "paper_worst",
    ]
    return out.iloc[order][cols].reset_index(drop=True)


def facts(table: pd.DataFrame) -> pd.DataFrame:
    """Which of the paper's facts hold per network and reading, from :func:`sensitivity`.

    ``ordering``: the behaviours by mean errors, best first; ``ordering_as_paper``: strictly
    'lift' < 'go' < 'pick'; ``<word>_worst``: this model's most failing unit; ``<word>_as_paper``:
    it is the paper's (unit and sign); ``facts_held`` of ``facts``.
    """
    rows = []
    for (network, reading), group in table.groupby(["network", "reading"], sort=False):
        g = group.set_index("behaviour")
        mean = g["errors"]
        order = sorted(mean.index, key=lambda w: (mean[w], WORDS.index(w)))
        complete = set(PAPER_ORDER) <= set(mean.index)
        strict = complete and all(mean[a] < mean[b] for a, b in itertools.pairwise(PAPER_ORDER))
        row: dict[str, Any] = {
            "network": network,
            "reading": reading,
            "ordering": " < ".join(f"{w} ({mean[w]:.1f})" for w in order),
            "ordering_as_paper": bool(strict),
        }
        held = [row["ordering_as_paper"]]
        for word in WORDS:
            if word not in g.index:
                row[f"{word}_worst"], row[f"{word}_as_paper"] = "-", False
            else:
                unit, sign = g.at[word, "worst_unit"], g.at[word, "worst_sign"]
                has = isinstance(unit, str)
                row[f"{word}_worst"] = (
                    f"{unit} {sign}{g.at[word, 'worst_count']:.1f}" if has else "none"
                )
                ref = PAPER_TABLE1[word]
                row[f"{word}_as_paper"] = bool(has and (unit, sign) == (ref[1], ref[2]))
            held.append(row[f"{word}_as_paper"])
        row["facts_held"] = int(sum(held))
        row["facts"] = len(held)
        rows.append(row)
    return pd.DataFrame(rows)


def _overlaps(group: pd.DataFrame) -> str:
    """Over several seeds, which neighbours of the means' ranking have overlapping
    intervals (``group``: one network and reading of :func:`sensitivity`)."""
    g = group.set_index("behaviour")
    order = list(g["errors"].sort_values().index)
    pairs = [
        f"{a!r} and {b!r}"
        for a, b in itertools.pairwise(order)
        if not g.at[a, "errors_high"] < g.at[b, "errors_low"]
    ]
    if pairs:
        return f"; the intervals of {' and of '.join(pairs)} overlap"
    return "; the intervals of neighbouring behaviours do not overlap"


def _sentence(row: pd.Series, group: pd.DataFrame) -> str:
    units = "; ".join(
        f"'{w}' {row[f'{w}_worst']} "
        + (
            "(same as the paper)"
            if row[f"{w}_as_paper"]
            else f"(paper: {PAPER_TABLE1[w][1]} {PAPER_TABLE1[w][2]})"
        )
        for w in WORDS
    )
    order = "holds" if row["ordering_as_paper"] else "does not hold"
    if int(group["seeds"].min()) > 1:
        order += " for the means" + _overlaps(group)
    return (
        f"- `{row['reading']}` ({row['network']}): {row['ordering']}; the ordering "
        f"'lift' < 'go' < 'pick' {order}. Most failing units: {units}. "
        f"{row['facts_held']} of the paper's {row['facts']} facts "
        + ("holds." if row["facts_held"] == 1 else "hold.")
    )


def literal_sentence(counts: pd.DataFrame) -> str:
    """The literal SOM schedule against the default under the primary reading, errors per
    1000 steps, with the per-seed difference as far as the seeds carry it (``counts``:
    :func:`table1_counts` by network, reading and seed)."""
    rows = per_1000(counts[counts["reading"] == PRIMARY])
    wide = rows.pivot_table(index=["behaviour", "seed"], columns="network", values="errors")
    if not set(NETWORKS) <= set(wide.columns):
        return ""
    n = int(rows["seed"].nunique())
    parts = []
    for w in WORDS:
        if w not in wide.index.get_level_values("behaviour"):
            continue
        one = wide.loc[w]
        x = (one[LITERAL] - one[HIERARCHY]).dropna().to_numpy(float)
        m, lo, hi = interval(x)
        text = (
            f"'{w}' {one[LITERAL].mean():.0f} against {one[HIERARCHY].mean():.0f} (literal "
            f"minus default {format_estimate(m, lo, hi, '+.0f')}"
        )
        if n > 1:
            text += ": " + compared(
                x.size,
                m,
                lo,
                hi,
                "more errors with the literal schedule",
                "fewer errors with the literal schedule",
            )
        parts.append(text + ")")
    which = (
        "this seed"
        if n < 2
        else f"means over {n} seeds; literal minus default: the mean [95 % interval] of the "
        "per-seed differences"
    )
    return (
        "Under the primary reading, errors per 1000 steps with the literal SOM schedule "
        f"against the default schedule ({which}): " + ", ".join(parts) + "."
    )


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    steps = frames[f"{NAME}_steps"]
    table = sensitivity(steps)
    checks = facts(table)
    counts = table1_counts(steps, by=["network", "reading", "seed"])
    literal = counts["network"] == LITERAL
    counts["reading"] = counts["reading"].where(~literal, counts["reading"] + ", literal SOM")
    order = [*PLACEMENTS, f"{PRIMARY}, literal SOM"]
    order = [c for c in order if c in set(counts["reading"])]
    n_steps = int(table["steps"].iloc[0])
    readings = "\n".join(
        f"- `{r}`{' (primary)' if r == PRIMARY else ''}: {READINGS[r]}" for r in PLACEMENTS
    )
    primary = (
        f"The primary reading is `{PRIMARY}`: it is the authors' own placement routine (their "
        "simulator draws x ~ U[x_min, x_max), y ~ U[-w/2, w/2) and phi fixed or uniform), "
        "with the only values they published (their docking experiment: x < 16, |y| < 12, "
        "phi = 0); the imitation script's values are not published. Every reading rejects "
        "states where the robot cannot stand (a wall or the table under its footprint). "
        "The literal SOM schedule is "
        + ", ".join(f"({f:.9g}, {s:g})" for f, s in LITERAL_SIGMA_KNOTS)
        + " (fraction of training, sigma): 12 -> 0.1 over the first 10 % of the steps, back "
        "to 1, then 1 -> 0.01; the default reads the sentence as 12 -> 1 -> 0.01."
    )
    sentences = "\n".join(
        _sentence(r, table[(table["network"] == r["network"]) & (table["reading"] == r["reading"])])
        for _, r in checks.iterrows()
    )
    n_seeds = int(table["seeds"].max())
    literal_txt = literal_sentence(table1_counts(steps, by=["network", "reading", "seed"]))
    body = "\n\n".join(
        [
            __doc__.split("\n\n", 1)[1].strip(),
            readings,
            primary,
            f"Errors per 1000 steps per behaviour, the paper's unit (measured on {n_steps:,} "
            + ("steps per behaviour; " if n_steps == PER else "steps per behaviour and rescaled; ")
            + over_seeds(
                n_seeds,
                "95 % interval, Student-t on the logit scale of [0, 1000], as everywhere in "
                "the report",
            )
            + "), and the most failing unit ("
            + ("its" if n_seeds < 2 else "the largest mean")
            + " count per 1000 steps; '-' wrongly inactive, '+' wrongly active):",
            report.table("table1_sensitivity", table, digits=1),
            report.table("table1_sensitivity_facts", checks, digits=1),
            report.figure(
                "table1_readings",
                plot_table1_readings(data=counts, hue="reading", order=order, bounded=True),
                "Table 1 under each reading of the paper's placements (bar colours; the "
                "readings are listed above, 'authors_box, literal SOM' is the primary reading "
                "with the SOM schedule read literally): errors per 1000 steps of each "
                "instructed behaviour ("
                + interval_note(
                    counts["seed"].nunique(),
                    "mean over seeds; error bars: 95 % Student-t interval on the logit scale "
                    "of [0, 1000]",
                )
                + "; a '0' marks a bar of no error at all). Red diamond and dashed line: the "
                "paper's Table 1",
            ),
            "Which of the paper's facts hold under each reading, "
            + ("in this seed" if n_seeds < 2 else f"for the means over {n_seeds} seeds")
            + " (one seed cannot tell whether they hold over seeds)" * (n_seeds < 2)
            + ":\n\n"
            + sentences,
            literal_txt,
        ]
    )
    report.section(NAME, TITLE, body)
    return {
        "table1_sensitivity": table.to_dict(orient="records"),
        "table1_sensitivity_facts": checks.to_dict(orient="records"),
    }


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
