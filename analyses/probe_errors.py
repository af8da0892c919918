"""Error tables: Table 1 and recognition errors per seed and pooled, intact and under lesions.

Table 1 (the reproduction's 1000 random states per behaviour) is broken down into the
confusion over behaviour x motor unit: per behaviour, the teacher's action against the
student's, as counts, per 1000 steps and as rates (each teacher row sums to 1). Recognition
errors are tabulated as the true behaviour against the recognised word over every held-out
step. Per seed, a Table 1 error count over independent random states is one binomial count
and gets its Wilson interval; recognition errors, whose steps within an episode are not
independent, a percentile bootstrap over episodes (Efron & Tibshirani 1993). Over seeds,
every figure has the report's interval for a bounded quantity: Student-t over seeds on the
logit scale of its range, [0, 1000] for errors per 1000 steps (the same numbers as the
Table 1 section) and [0, 1] for rates and shares, so no interval leaves the range. The same
tables are given under each class lesion of the lesion experiment. The paper's braces
column (the most failing motor unit, '-' wrongly inactive, '+' wrongly active) is shown per
seed and pooled beside the paper's, with how often the seeds agree; the claims table tests,
over seeds, whether the paper's cell fails more than the other seven cells of its
behaviour.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.plots.intervals import mean_note
from mirror_analysis.plots.lesions import plot_action_confusion, plot_recognition_errors
from mirror_analysis.reproduction.error_tables import (
    recognition_error_tables,
    table1_error_tables,
    worst_unit_agreement,
)
from mirror_analysis.reproduction.table1 import PAPER_TABLE1, SIGNS, table1_counts
from mirror_analysis.stats.claims import format_estimate, format_interval

from . import registry
from .entry import entry_points
from .probe_lesions import class_lesion_steps
from .probing import cached_together, probe_config
from .report import Report
from .subjects import Subject
from .table1 import summarise_over_seeds
from .wording import of_seeds, over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("probing", 70)

NAME = "probe_errors"
TITLE = "Error tables: Table 1 and recognition, per seed and under lesions"
INTACT = "intact"
RATE = (0.0, 1.0)
#: Table 1's unit: errors per 1000 steps, a rate in [0, 1000].
PER_1000 = (0.0, 1000.0)
#: The cells of Table 1's braces column: 4 motor units x '-'/'+'.
N_CELLS = len(ACTIONS) * len(SIGNS)
FRAMES = ("table1", "actions", "recognition", "recognition_confusion")


def compute(subject: Subject) -> dict[str, pd.DataFrame]:
    """Every error table of one subject, from one ``probe-errors`` random stream."""
    perf, rec = class_lesion_steps(subject)
    n_boot = probe_config(subject).n_bootstrap
    rng = subject.rng("probe-errors")
    by = ["seed", "lesion"]
    t_errors, t_conf = table1_error_tables(perf, n_boot, rng, by=by)
    r_errors, r_conf = recognition_error_tables(rec, n_boot, rng, by=by, cluster="episode")
    return {
        "table1": t_errors,
        "actions": t_conf,
        "recognition": r_errors,
        "recognition_confusion": r_conf,
    }


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    out = cached_together(subject, NAME, FRAMES, lambda: compute(subject))
    out[f"{NAME}_settings"] = pd.DataFrame(
        {"seed": [subject.seed], "n_bootstrap": [probe_config(subject).n_bootstrap]}
    )
    return out


# -- one seed: a binomial count ------------------------------------------------------------
def wilson_interval(
    errors: Sequence[float] | np.ndarray,
    steps: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval of the proportions ``errors / steps`` (Wilson 1927).

    ``(p + z^2 / 2n -+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)``: inside [0, 1]
    for every count, a non-degenerate interval at 0 and n errors, and the interval of
    ``scipy.stats.binomtest(...).proportion_ci(method='wilson')``. Vectorised.
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    k = np.asarray(errors, dtype=np.float64)
    n = np.asarray(steps, dtype=np.float64)
    if np.any(n < 1) or np.any(k < 0) or np.any(k > n):
        raise ValueError("need 0 <= errors <= steps and steps >= 1 for a binomial interval")
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    low = np.where(k == 0, 0.0, np.clip(centre - half, 0.0, 1.0))  # exact at the bounds
    high = np.where(k == n, 1.0, np.clip(centre + half, 0.0, 1.0))
    return low, high


def with_wilson(errors: pd.DataFrame) -> pd.DataFrame:
    """The per-seed Table 1 rows with ``errors_low, errors_high`` the Wilson interval of each
    seed's error count over its steps (independent random states), per 1000 steps."""
    low, high = wilson_interval(errors["errors"], errors["steps"])
    return errors.assign(errors_low=1000.0 * low, errors_high=1000.0 * high)


# -- across seeds -------------------------------------------------------------------------
def table1_beside_paper(errors: pd.DataFrame, confusion: pd.DataFrame) -> pd.DataFrame:
    """The intact Table 1 over seeds beside the paper's, with the braces column.

    Errors per 1000 steps: the mean over seeds with the interval of the Table 1 section
    (:func:`analyses.table1.summarise_over_seeds`, inside [0, 1000]). ``pooled_worst`` is the most
    failing unit of the steps of all seeds together (the confusion counts summed over
    seeds).
    """
    intact = errors[errors["lesion"] == INTACT]
    pooled = summarise_over_seeds(intact, "errors_per_1000", ["behaviour"], bounds=PER_1000)
    agree = worst_unit_agreement(intact)
    out = pooled.drop(columns=["sd", "n"]).merge(agree, on="behaviour")
    out = out.set_index("behaviour").reindex([w for w in WORDS if w in set(out["behaviour"])])
    out = out.reset_index()
    conf = confusion[confusion["lesion"] == INTACT]
    steps = conf.loc[conf.index.repeat(conf["count"])]
    counts = table1_counts(steps[["behaviour", "teacher_action", "student_action"]])
    cell = {
        r.behaviour: "none" if pd.isna(r.worst_unit) else f"{r.worst_unit} {r.worst_sign}"
        for r in counts.itertuples()
    }
    out["pooled_worst"] = out["behaviour"].map(cell)
    out["paper_errors"] = out["behaviour"].map({w: v[0] for w, v in PAPER_TABLE1.items()})
    out["paper_count"] = out["behaviour"].map({w: v[3] for w, v in PAPER_TABLE1.items()})
    return out.rename(columns={"mean": "errors_per_1000"})


def cell_rates(confusion: pd.DataFrame) -> pd.DataFrame:
    """Table 1's eight (motor unit, sign) error cells per seed and behaviour, per 1000 steps.

    From the behaviour x motor-unit confusion (``seed, behaviour, teacher_action,
    student_action, count, steps``): a step whose teacher used unit u and the student
    another is a '-' error of u; one where the student used u and the teacher another a '+'
    error of u. Returns ``seed, behaviour, unit, sign, count, steps, per_1000``.
    """
    need = ["seed", "behaviour", "teacher_action", "student_action", "count", "steps"]
    missing = [c for c in need if c not in confusion.columns]
    if missing:
        raise ValueError(f"confusion lacks columns {missing}; expected {need}")
    wrong = confusion[confusion["teacher_action"] != confusion["student_action"]]
    keys = ["seed", "behaviour"]
    steps = confusion.groupby(keys)["steps"].first()
    parts = []
    for sign, column in (("-", "teacher_action"), ("+", "student_action")):
        grouped = wrong.groupby([*keys, column])["count"].sum()
        full = pd.MultiIndex.from_product([*steps.index.levels, ACTIONS], names=[*keys, column])
        grouped = grouped.reindex(full, fill_value=0).rename("count").reset_index()
        parts.append(grouped.rename(columns={column: "unit"}).assign(sign=sign))
    out = pd.concat(parts, ignore_index=True)
    out = out.merge(steps.rename("steps").reset_index(), on=keys)  # drops absent pairs
    out["per_1000"] = 1000.0 * out["count"] / out["steps"]
    return out[["seed", "behaviour", "unit", "sign", "count", "steps", "per_1000"]]


def most_failing_values(confusion: pd.DataFrame) -> pd.DataFrame:
    """The per-seed values of the ``table1_most_failing_<word>`` registry entries.

    For each behaviour of :data:`~mirror_analysis.reproduction.table1.PAPER_TABLE1` and each
    seed:
    the errors per 1000 steps at the paper's most failing cell (e.g. 'go': forward, '-'
    wrongly inactive) minus the mean of the other seven (motor unit, sign) cells of that
    behaviour (:func:`cell_rates`, intact network). Positive when the paper's cell fails
    more than the others; NaN for a seed without steps of the behaviour. Long form
    ``claim, seed, value``.
    """
    frame = confusion[confusion["lesion"] == INTACT] if "lesion" in confusion else confusion
    cells = cell_rates(frame)
    seeds = sorted(int(s) for s in frame["seed"].unique())
    rows = []
    for word, (_, unit, sign, _) in PAPER_TABLE1.items():
        part = cells[cells["behaviour"] == word]
        for seed in seeds:
            one = part[part["seed"] == seed]
            paper = (one["unit"] == unit) & (one["sign"] == sign)
            value = (
                float(one.loc[paper, "per_1000"].sum() - one.loc[~paper, "per_1000"].mean())
                if len(one) == N_CELLS
                else float("nan")
            )
            rows.append({"claim": f"table1_most_failing_{word}", "seed": seed, "value": value})
    return pd.DataFrame(rows, columns=["claim", "seed", "value"])


def _cell(mean: float, low: float, high: float, digits: int) -> str:
    if not np.isfinite(mean):
        return ""
    if not (np.isfinite(low) and np.isfinite(high)):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{low:.{digits}f}-{high:.{digits}f}]"


def wide_cells(
    pooled: pd.DataFrame, index: list[str], column: str, columns: list[str], digits: int
) -> pd.DataFrame:
    """A pooled table (``mean, ci_low, ci_high``) as ``index`` rows x ``column`` values,
    each cell 'mean (low-high)'; rows without any value are dropped."""
    frame = pooled.assign(
        cell=[
            _cell(m, lo, hi, digits)
            for m, lo, hi in zip(pooled["mean"], pooled["ci_low"], pooled["ci_high"], strict=True)
        ]
    )
    wide = frame.pivot(index=index, columns=column, values="cell")
    wide = wide.reindex(columns=[c for c in columns if c in wide.columns])
    wide = wide[(wide.fillna("") != "").any(axis=1)]
    order = frame[index].drop_duplicates()
    wide = wide.reindex(pd.MultiIndex.from_frame(order) if len(index) > 1 else order[index[0]])
    return wide.dropna(how="all").fillna("").reset_index()


def lesion_table1(
    lesioned: pd.DataFrame, confusion: pd.DataFrame, order: list[str]
) -> pd.DataFrame:
    """Table 1 in the paper's format under every lesion: per lesion and behaviour the mean
    errors per 1000 steps over seeds (interval) and the most failing unit of the steps of
    all seeds together, with its mean count per seed."""
    n_seeds = confusion.groupby("lesion")["seed"].nunique()
    steps = confusion.loc[confusion.index.repeat(confusion["count"])]
    counts = table1_counts(
        steps[["lesion", "behaviour", "teacher_action", "student_action"]], by=["lesion"]
    )
    worst = counts.set_index(["lesion", "behaviour"])
    cells = {}
    for row in lesioned.itertuples():
        text = f"{row.mean:.0f}"
        if np.isfinite(row.ci_low) and np.isfinite(row.ci_high):
            text += f" [{row.ci_low:.0f}-{row.ci_high:.0f}]"
        w = worst.loc[(row.lesion, row.behaviour)]
        if not pd.isna(w["worst_unit"]):
            per_seed = w["worst_count"] / n_seeds[row.lesion]
            text += f" ({w['worst_unit']}, {w['worst_sign']}{per_seed:.0f})"
        cells[(row.lesion, row.behaviour)] = text
    rows = [
        {"lesion": lesion, **{b: cells.get((lesion, b), "") for b in WORDS}} for lesion in order
    ]
    return pd.DataFrame(rows)


def _in_order(frame: pd.DataFrame, lesions: dict[str, int]) -> pd.DataFrame:
    """Rows in the lesion order (intact first), then the paper's behaviour order ('all'
    and anything else last)."""
    keys = {}
    if "lesion" in frame:
        keys["_lesion"] = frame["lesion"].map(lesions).fillna(len(lesions))
    if "behaviour" in frame:
        keys["_behaviour"] = (
            frame["behaviour"].map({w: k for k, w in enumerate(WORDS)}).fillna(len(WORDS))
        )
    if not keys:
        return frame
    ranked = frame.assign(**keys).sort_values(list(keys), kind="stable")
    return ranked.drop(columns=list(keys)).reset_index(drop=True)


def _lesion_order(frame: pd.DataFrame) -> list[str]:
    names = list(dict.fromkeys(frame["lesion"]))
    return [INTACT, *[n for n in names if n != INTACT]] if INTACT in names else names


def action_shift(confusion: pd.DataFrame) -> str:
    """The largest change of the student's action shares (over all behaviours and seeds)
    that any lesion makes, as a sentence."""
    counts = confusion.groupby(["lesion", "student_action"])["count"].sum().unstack(fill_value=0)
    if INTACT not in counts.index or len(counts) < 2:
        return ""
    shares = counts.div(counts.sum(axis=1), axis=0)
    change = (shares - shares.loc[INTACT]).drop(INTACT)
    lesion, action = change.abs().stack().idxmax()
    pooled = "this seed" if confusion["seed"].nunique() < 2 else "all seeds' steps pooled"
    return (
        f"The largest shift of the student's choices ({pooled}) is after the {lesion!r} "
        f"lesion: '{action}' goes from {shares.loc[INTACT, action]:.0%} of all performed "
        f"actions to {shares.loc[lesion, action]:.0%}."
    )


def _excess(values: pd.DataFrame, word: str) -> str:
    x = values.loc[values["claim"] == f"table1_most_failing_{word}", "value"]
    return format_interval(x, fmt="+.0f")


def _largest(summary: pd.DataFrame) -> tuple[str, str]:
    """The lesion with the largest mean of ``summary`` (``lesion, mean, ci_low, ci_high,
    n``; intact left out) and how far the seeds single it out: ``''`` with one seed, else
    whether its interval lies above every other lesion's (non-overlapping intervals)."""
    rows = summary[summary["lesion"] != INTACT].set_index("lesion")
    worst = str(rows["mean"].idxmax())
    others = rows.drop(worst)
    if int(rows["n"].min()) < 2 or others.empty:
        return worst, ""
    if (rows.at[worst, "ci_low"] > others["ci_high"]).all():
        return worst, "its interval lies above every other lesion's"
    near = [repr(o) for o in others.index[others["ci_high"] >= rows.at[worst, "ci_low"]]]
    which = f"that of {near[0]}" if len(near) == 1 else f"those of {', '.join(near)}"
    return worst, f"its interval overlaps {which}: the seeds do not single it out"


def interpretation(
    beside: pd.DataFrame,
    errors: pd.DataFrame,
    rec: pd.DataFrame,
    confusion: pd.DataFrame,
    values: pd.DataFrame,
) -> str:
    """Two or three sentences computed from the numbers (``errors``: the per-seed Table 1
    rows under every lesion; ``rec``: recognition errors over seeds)."""
    texts = []
    n_seeds = int(beside["n_seeds"].max())
    parts = []
    for row in beside.itertuples():
        agree = (
            f"{row.paper_seeds} of {n_seeds} seeds agree"
            if n_seeds > 1
            else ("this seed agrees" if row.paper_seeds else "this seed does not agree")
        )
        parts.append(
            f"'{row.behaviour}' fails most on {row.modal} in "
            f"{of_seeds(row.modal_seeds, n_seeds)} (paper: {row.paper}; {agree}; the "
            f"paper's cell minus the mean of the other seven: "
            f"{_excess(values, row.behaviour)} errors per 1000 steps)"
        )
    texts.append(
        "Table 1's braces column: "
        + "; ".join(parts)
        + f" ({over_seeds(n_seeds)}; tested over seeds in the claims table)."
    )
    per_seed = errors.groupby(["lesion", "seed"])["errors_per_1000"].mean().reset_index()
    total = summarise_over_seeds(per_seed, "errors_per_1000", ["lesion"], bounds=PER_1000)
    if INTACT in set(total["lesion"]) and len(total) > 1:
        worst, single = _largest(total)
        at = total.set_index("lesion")[["mean", "ci_low", "ci_high"]]
        wide = errors[errors["lesion"] == worst].groupby("behaviour")["errors_per_1000"].mean()
        texts.append(
            "Under lesions the Table 1 error averaged over behaviours ("
            + ("this seed" if n_seeds < 2 else f"mean over {n_seeds} seeds [95 % interval]")
            + f") goes from {format_estimate(*at.loc[INTACT], fmt='.0f')} per 1000 steps "
            f"intact to at most {format_estimate(*at.loc[worst], fmt='.0f')} after lesioning "
            f"the {worst!r} units"
            + (f" ({single})" if single else "")
            + f", whose worst behaviour is '{wide.idxmax()}' ({wide.max():.0f})."
        )
    allrec = rec[rec["behaviour"] == "all"]
    if INTACT in set(allrec["lesion"]) and len(allrec) > 1:
        worst, single = _largest(allrec)
        rate = allrec.set_index("lesion")[["mean", "ci_low", "ci_high"]]
        texts.append(
            f"Recognition errs on {format_estimate(*rate.loc[INTACT], fmt='.1%')} of held-out "
            f"steps intact and on at most {format_estimate(*rate.loc[worst], fmt='.1%')}, after "
            f"the {worst!r} lesion" + (f" ({single})" if single else "") + "."
        )
    shift = action_shift(confusion)
    if shift:
        texts.append(shift)
    return " ".join(texts)


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    t_errors = frames[f"{NAME}_table1"]
    t_conf = frames[f"{NAME}_actions"]
    r_errors = frames[f"{NAME}_recognition"]
    r_conf = frames[f"{NAME}_recognition_confusion"]
    beside = table1_beside_paper(t_errors, t_conf)
    order = {name: k for k, name in enumerate(_lesion_order(t_errors))}
    lesioned = _in_order(
        summarise_over_seeds(t_errors, "errors_per_1000", ["lesion", "behaviour"], bounds=PER_1000),
        order,
    )
    rec_pooled = _in_order(
        summarise_over_seeds(r_errors, "error_rate", ["lesion", "behaviour"], bounds=RATE), order
    )
    conf_pooled = _in_order(
        summarise_over_seeds(
            t_conf[t_conf["lesion"] == INTACT],
            "rate",
            ["behaviour", "teacher_action", "student_action"],
            bounds=RATE,
        ),
        order,
    )
    intact_seed = with_wilson(t_errors[t_errors["lesion"] == INTACT].drop(columns="lesion"))
    n, steps = int(t_errors["seed"].nunique()), int(t_errors["steps"].max())
    values = most_failing_values(t_conf)
    beside_cols = [
        "behaviour",
        "errors_per_1000",
        "ci_low",
        "ci_high",
        "paper_errors",
        "modal",
        "modal_seeds",
        "modal_count",
        "paper",
        "paper_count",
        "paper_seeds",
        "pooled_worst",
        "per_seed",
    ]
    body = "\n\n".join(
        [
            __doc__.split("\n\n", 1)[1].strip(),
            "Table 1 beside the paper (errors per 1000 steps; "
            + over_seeds(n, "95 % Student-t interval on the logit scale of [0, 1000]")
            + f"; as in the Table 1 section; most failing unit per seed, `modal_count` its "
            f"mean count of a seed's {steps:,} steps per behaviour, `paper_count` the "
            "paper's of 1000):",
            report.table("probe_errors_table1", beside[beside_cols], digits=1),
            "Table 1 per seed (`errors_low`-`errors_high`: the 95 % Wilson interval of the "
            "seed's error count over its independent random states, per 1000 steps; "
            "`worst_share`: share of bootstrap resamples of the steps with the same most "
            "failing unit):",
            report.table("probe_errors_table1_per_seed", intact_seed, digits=2),
            report.figure(
                "probe_errors_actions",
                plot_action_confusion(t_conf[t_conf["lesion"] == INTACT], value="rate"),
                "Behaviour x motor unit, intact network, Table 1 states: for each behaviour "
                "(panels) and teacher's action (rows), the share of those steps the student "
                "performs as each action (columns; rows sum to 1; "
                f"{mean_note(t_conf['seed'].nunique())}; darker: larger share, colour bar). Blank "
                "rows: the teacher never takes that action in that behaviour.",
            ),
            report.table(
                "probe_errors_actions",
                wide_cells(
                    conf_pooled, ["behaviour", "teacher_action"], "student_action", list(ACTIONS), 2
                ),
            ),
            "Table 1 under each class lesion, in the paper's format: errors per 1000 steps ("
            + over_seeds(n, "95 % interval as above")
            + "); the most failing unit of "
            + ("the seed's" if n < 2 else "all seeds'")
            + f" steps with its mean count per seed (of {steps:,} steps per behaviour):",
            report.table(
                "probe_errors_table1_lesions",
                lesion_table1(lesioned, t_conf, _lesion_order(t_errors)),
            ),
            report.figure(
                "probe_errors_actions_lesions",
                plot_action_confusion(t_conf, value="rate", by="lesion"),
                "Behaviour x motor unit, intact (top row) and with every unit of one set "
                "lesioned (one row per set: the canonical units, the mirror units, every unit "
                "in a motor unit's receptive field): the share of each teacher's action "
                "(rows) performed as each action (columns), as in the figure above ("
                f"{mean_note(t_conf['seed'].nunique())}).",
            ),
            report.figure(
                "probe_errors_recognition",
                plot_recognition_errors(r_conf, value="fraction", by="lesion"),
                "Recognition error tables: the share of each demonstrated behaviour's "
                "held-out steps (rows) recognised as each word (columns; language omitted; "
                "rows sum to 1), intact (first) and with each set lesioned ("
                f"{mean_note(r_conf['seed'].nunique())}; darker: larger share).",
            ),
            "Recognition error rate per behaviour ("
            + over_seeds(n, "95 % Student-t interval on the logit scale, inside [0, 1]")
            + "):",
            report.table(
                "probe_errors_recognition",
                wide_cells(rec_pooled, ["lesion"], "behaviour", [*WORDS, "all"], 3),
            ),
            interpretation(beside, t_errors, rec_pooled, t_conf, values),
        ]
    )
    report.section(NAME, TITLE, body)
    return {
        "probe_errors_table1": beside[beside_cols].to_dict(orient="records"),
        "probe_errors_lesions": lesioned.to_dict(orient="records"),
        f"claim_values_{NAME}": registry.section_values(NAME, values),
    }


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
