"""Error tables: Table 1 and recognition errors per seed and pooled, intact and under lesions.

Table 1 (the reproduction's 1000 random states per behaviour) is broken down into the
confusion over behaviour x motor unit: per behaviour, the teacher's action against the
student's, as counts, per 1000 steps and as rates (each teacher row sums to 1). Recognition
errors are tabulated as the true behaviour against the recognised word over every held-out
step. Intervals per seed are percentile bootstraps (Efron & Tibshirani 1993): over the
Table 1 steps (independent random states) and over the episodes of the recognition steps
(steps of one episode are not independent); pooled intervals are bootstraps over seeds.
The same tables are given under each class lesion of the lesion experiment. The paper's
braces column (the most failing motor unit, '-' wrongly inactive, '+' wrongly active) is
shown per seed and pooled beside the paper's, with how often the seeds agree.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from mirror_analysis.encoding import ACTIONS, WORDS
from mirror_analysis.experiments import (
    PAPER_TABLE1,
    SIGNS,
    pool_over_seeds,
    recognition_error_tables,
    table1_counts,
    table1_error_tables,
    worst_unit_agreement,
)
from mirror_analysis.plots.lesions import plot_action_confusion, plot_recognition_errors
from mirror_analysis.statistics import claim_row, seeds_needed

from .common import Subject, derived_seed
from .entry import entry_points
from .probe_lesions import class_lesion_steps
from .probing import cached_together, probe_config
from .report import Report

NAME = "probe_errors"
TITLE = "Error tables: Table 1 and recognition, per seed and under lesions"
INTACT = "intact"
#: Level of the claim tests (one-sided, across seeds).
ALPHA = 0.05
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


# -- across seeds -------------------------------------------------------------------------
def pooled_rng(seeds: pd.Series) -> np.random.Generator:
    """The generator of the pooled (over seeds) intervals: fixed by the set of seeds."""
    return np.random.default_rng(derived_seed(int(seeds.nunique()), "probe-errors-pooled"))


def table1_beside_paper(
    errors: pd.DataFrame, confusion: pd.DataFrame, n_boot: int, rng: np.random.Generator
) -> pd.DataFrame:
    """The intact Table 1 pooled over seeds beside the paper's, with the braces column.

    ``pooled_worst`` is the most failing unit of the steps of all seeds together (the
    confusion counts summed over seeds).
    """
    intact = errors[errors["lesion"] == INTACT]
    pooled = pool_over_seeds(intact, "errors_per_1000", ["behaviour"], n_boot, rng)
    agree = worst_unit_agreement(intact)
    out = pooled.merge(agree, on="behaviour")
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


def braces_claims(agreement: pd.DataFrame) -> list[dict[str, Any]]:
    """Per behaviour: do the seeds fail most on the paper's unit more often than chance?"""
    out = []
    p0 = 1.0 / N_CELLS
    for row in agreement.itertuples():
        if row.behaviour not in PAPER_TABLE1:
            continue
        _, unit, sign, _ = PAPER_TABLE1[row.behaviour]
        wrong = "wrongly inactive" if sign == "-" else "wrongly active"
        k, n = int(row.paper_seeds), int(row.n_seeds)
        res = stats.binomtest(k, n, p0, alternative="greater")
        h = 2 * np.arcsin(np.sqrt(k / n)) - 2 * np.arcsin(np.sqrt(p0))
        out.append(
            claim_row(
                f"Table 1: the most failing motor unit of '{row.behaviour}' is "
                f"'{unit}' ({sign}, {wrong})",
                f"exact one-sided binomial test: {k} of {n} seeds fail most on "
                f"'{unit}' {sign} against 1 in {N_CELLS} cells by chance",
                statistic=k,
                p_value=res.pvalue,
                effect_size=h,
                effect_measure="Cohen's h (share of seeds vs 1/8)",
                n=n,
                alpha=ALPHA,
                min_n=seeds_needed(ALPHA, p0),
            )
        )
    return out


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
    return (
        f"The largest shift of the student's choices is after the {lesion!r} lesion: "
        f"'{action}' goes from {shares.loc[INTACT, action]:.0%} of all performed actions to "
        f"{shares.loc[lesion, action]:.0%}."
    )


def interpretation(
    beside: pd.DataFrame, lesioned: pd.DataFrame, rec: pd.DataFrame, confusion: pd.DataFrame
) -> str:
    """Two or three sentences computed from the numbers."""
    texts = []
    n_seeds = int(beside["n_seeds"].max())
    parts = []
    for row in beside.itertuples():
        parts.append(
            f"'{row.behaviour}' fails most on {row.modal} in {row.modal_seeds} of {n_seeds} "
            f"seeds (paper: {row.paper}; {row.paper_seeds} of {n_seeds} seeds agree)"
        )
    texts.append("Table 1's braces column: " + "; ".join(parts) + ".")
    wide = lesioned.pivot(index="lesion", columns="behaviour", values="mean")
    if INTACT in wide.index and len(wide) > 1:
        total = wide.mean(axis=1)
        worst = total.drop(INTACT).idxmax()
        texts.append(
            f"Under lesions the mean Table 1 error over behaviours goes from "
            f"{total[INTACT]:.0f} (intact) up to {total[worst]:.0f} per 1000 steps after "
            f"lesioning the {worst!r} units, whose worst behaviour is "
            f"'{wide.loc[worst].idxmax()}' ({wide.loc[worst].max():.0f})."
        )
    allrec = rec[rec["behaviour"] == "all"].set_index("lesion")["mean"]
    if INTACT in allrec.index and len(allrec) > 1:
        worst = allrec.drop(INTACT).idxmax()
        texts.append(
            f"Recognition errs on {allrec[INTACT]:.1%} of held-out steps intact and on "
            f"{allrec[worst]:.1%} after the {worst!r} lesion, the most damaging one for "
            "recognition."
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
    n_boot = int(frames[f"{NAME}_settings"]["n_bootstrap"].max())
    rng = pooled_rng(t_errors["seed"])
    beside = table1_beside_paper(t_errors, t_conf, n_boot, rng)
    lesioned = pool_over_seeds(t_errors, "errors_per_1000", ["lesion", "behaviour"], n_boot, rng)
    order = {name: k for k, name in enumerate(_lesion_order(t_errors))}
    lesioned = lesioned.sort_values("lesion", key=lambda s: s.map(order), kind="stable")
    rec_pooled = pool_over_seeds(r_errors, "error_rate", ["lesion", "behaviour"], n_boot, rng)
    rec_pooled = rec_pooled.sort_values("lesion", key=lambda s: s.map(order), kind="stable")
    conf_pooled = pool_over_seeds(
        t_conf[t_conf["lesion"] == INTACT],
        "rate",
        ["behaviour", "teacher_action", "student_action"],
        n_boot,
        rng,
    )
    intact_seed = t_errors[t_errors["lesion"] == INTACT].drop(columns="lesion")
    found = braces_claims(beside)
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
            "Table 1 pooled over seeds beside the paper (errors per 1000 steps, 95 % "
            "bootstrap interval over seeds; most failing unit per seed):",
            report.table("probe_errors_table1", beside[beside_cols], digits=1),
            "Table 1 per seed (95 % bootstrap interval over steps; `worst_share`: share of "
            "resamples with the same most failing unit):",
            report.table("probe_errors_table1_per_seed", intact_seed, digits=2),
            report.figure(
                "probe_errors_actions",
                plot_action_confusion(t_conf[t_conf["lesion"] == INTACT], value="rate"),
                "Behaviour x motor unit: the share of the teacher's action performed as each "
                "action by the student (mean over seeds, intact network)",
            ),
            report.table(
                "probe_errors_actions",
                wide_cells(
                    conf_pooled, ["behaviour", "teacher_action"], "student_action", list(ACTIONS), 2
                ),
            ),
            "Table 1 under each class lesion, in the paper's format: errors per 1000 steps "
            "(mean over seeds, 95 % bootstrap interval over seeds); the most failing unit of "
            "all seeds' steps with its count per seed:",
            report.table(
                "probe_errors_table1_lesions",
                lesion_table1(lesioned, t_conf, _lesion_order(t_errors)),
            ),
            report.figure(
                "probe_errors_actions_lesions",
                plot_action_confusion(t_conf, value="rate", by="lesion"),
                "Behaviour x motor unit under each class lesion (share of the teacher's action "
                "performed as each action, mean over seeds)",
            ),
            report.figure(
                "probe_errors_recognition",
                plot_recognition_errors(r_conf, value="fraction", by="lesion"),
                "Recognition error tables: share of each behaviour's held-out steps "
                "recognised as each word (mean over seeds), intact and under each lesion",
            ),
            "Recognition error rate per behaviour (mean over seeds, 95 % bootstrap interval "
            "over seeds):",
            report.table(
                "probe_errors_recognition",
                wide_cells(rec_pooled, ["lesion"], "behaviour", [*WORDS, "all"], 3),
            ),
            interpretation(beside, lesioned, rec_pooled, t_conf),
        ]
    )
    report.section(NAME, TITLE, body)
    return {
        "probe_errors_table1": beside[beside_cols].to_dict(orient="records"),
        "probe_errors_lesions": lesioned.to_dict(orient="records"),
        f"claims_{NAME}": found,
    }


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
