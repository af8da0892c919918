"""Recognition (language omitted): which word does the network report for an observed step?

Every step of held-out demonstrations (recorded in the arena from a seed stream the network
never saw) is given as vision + the teacher's motor command with the language input silent;
the SOM winner's language weights are compared with the three word patterns.
"""

from __future__ import annotations

import pandas as pd

from mirror_analysis.plots import interval_note, mean_note, plot_confusion
from mirror_analysis.reproduction.recognition import (
    accuracy_by_step,
    behaviour_step,
    confusion,
    confusion_wide,
    recognition_accuracy,
    recognition_steps,
)
from mirror_analysis.stats.claims import format_estimate

from .entries import cached_frame
from .entry import entry_points
from .report import Report
from .subjects import Subject
from .table1 import summarise_over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("reproduction", 20)
#: Where this experiment's headline stands in "What this run found".
HEADLINE_RANK = 2

NAME = "recognition"
TITLE = "Recognition"
EARLY_STEPS = 5


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    def compute() -> pd.DataFrame:
        out = recognition_steps(subject.network, subject.test_demonstrations)
        out.insert(0, "seed", subject.seed)
        return out

    return {"recognition_steps": cached_frame(subject.result_entry(NAME), compute)}


def by_seed(steps: pd.DataFrame, fn, **kwargs) -> pd.DataFrame:
    """Apply a per-table function to each seed's steps and stack the results."""
    parts = []
    for seed, rows in steps.groupby("seed"):
        part = fn(rows, **kwargs)
        part.insert(0, "seed", seed)
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def plot_accuracy_by_step(data: pd.DataFrame):
    """Mean accuracy per step within a behaviour with the report's 95 % interval over seeds
    (:func:`analyses.table1.summarise_over_seeds`, logit scale of [0, 1]; none for one seed),
    the chance level of three words dotted."""
    import matplotlib.pyplot as plt

    from mirror_analysis.model.encoding import WORDS
    from mirror_analysis.plots import BEHAVIOUR_COLOURS, draw_band

    summary = summarise_over_seeds(data, "accuracy", ["behaviour", "step_in_behaviour"], (0.0, 1.0))
    fig, ax = plt.subplots(figsize=(6, 3.6))
    present = set(summary["behaviour"])
    for behaviour in [w for w in WORDS if w in present] + sorted(present - set(WORDS)):
        part = summary[summary["behaviour"] == behaviour].sort_values("step_in_behaviour")
        colour = BEHAVIOUR_COLOURS.get(behaviour, "0.4")
        ax.plot(
            part["step_in_behaviour"],
            part["mean"],
            marker="o",
            ms=4,
            color=colour,
            label=f"'{behaviour}'",
        )
        draw_band(ax, part["step_in_behaviour"], part["ci_low"], part["ci_high"], color=colour)
    ax.axhline(1 / 3, color="0.4", ls=":", lw=1, label="chance (1 of 3 words)")
    n = int(summary["n"].max()) if len(summary) else 0
    ax.set_title(
        "one seed: no interval"
        if n < 2
        else f"mean over {n} seeds, bands: 95 % interval (logit scale of [0, 1])",
        fontsize=9,
    )
    ax.legend(title="demonstrated behaviour", fontsize=8, title_fontsize=8, loc="lower right")
    ax.set_xlabel("step since the behaviour's onset (0: its first step)")
    ax.set_ylabel("share of steps recognised")
    ax.set_ylim(0, 1.02)
    fig.tight_layout()
    return fig


def early_and_late(steps: pd.DataFrame) -> pd.DataFrame:
    """Per seed, the share of steps recognised in the first :data:`EARLY_STEPS` steps of a
    behaviour, in the later ones, and later minus early: ``seed, part, accuracy``.

    Every step counts once (the shares are over steps, not over step positions), so the
    overall accuracy lies between the two parts.
    """
    rows = []
    for seed, part in steps.groupby("seed", sort=True):
        early = behaviour_step(part) < EARLY_STEPS
        correct = part["correct"].to_numpy(bool)
        shares = {"early": correct[early].mean(), "later": correct[~early].mean()}
        shares["later minus early"] = shares["later"] - shares["early"]
        rows += [{"seed": seed, "part": k, "accuracy": v} for k, v in shares.items()]
    return pd.DataFrame(rows)


def early_sentence(parts: pd.DataFrame) -> str:
    """The early-versus-later comparison in words, as far as the seeds carry it."""
    summary = {
        row.part: row
        for row in summarise_over_seeds(parts, "accuracy", ["part"]).itertuples(index=False)
    }
    early, later, diff = (summary[k] for k in ("early", "later", "later minus early"))
    text = (
        f"Over the first {EARLY_STEPS} steps of a behaviour {early.mean:.1%} of steps are "
        f"recognised, over the later steps {later.mean:.1%}"
    )
    if diff.n < 2:
        return text + " (one seed: whether early steps are harder cannot be told)."
    text += (
        f" (later minus early {diff.mean:+.1%}, 95 % interval {diff.ci_low:+.1%} to "
        f"{diff.ci_high:+.1%})"
    )
    if diff.ci_low > 0:
        return text + ": early steps are the harder ones, as the paper says of ambiguous steps."
    if diff.ci_high < 0:
        return text + ": early steps are the easier ones here, unlike the paper's remark."
    return text + f": {diff.n} seeds do not resolve a difference."


def headline(results: dict[str, object], seeds: int) -> list[str]:
    """The report's opening sentence on recognition."""
    overall = next(r for r in results["recognition_accuracy"] if r["behaviour"] == "all")
    estimate = format_estimate(
        100 * overall["mean"], 100 * overall["ci_low"], 100 * overall["ci_high"], ".1f"
    )
    return [
        f"Recognition (language omitted, the word read back from the SOM winner) is right on "
        f"{estimate} % of held-out steps (chance 33 %; the paper gives no figure, only that "
        "early steps of a behaviour are ambiguous)."
    ]


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    steps = frames["recognition_steps"]
    accuracy = by_seed(steps, recognition_accuracy)
    summary = summarise_over_seeds(accuracy, "accuracy", ["behaviour"], (0.0, 1.0))
    conf = by_seed(steps, confusion)
    by_step = by_seed(steps, accuracy_by_step, max_step=30)
    overall = summary.set_index("behaviour").loc["all"]
    wide = confusion_wide(conf).reset_index()
    interval = (
        f"95 % interval over seeds {overall['ci_low']:.1%} - {overall['ci_high']:.1%}"
        if overall["n"] > 1
        else "one seed, so no interval"
    )
    interpretation = (
        f"Overall {overall['mean']:.1%} of held-out steps are recognised ({interval}; chance "
        f"is 33 %). " + early_sentence(early_and_late(steps))
    )
    body = "\n\n".join(
        [
            __doc__.split("\n\n", 1)[1].strip(),
            report.table("recognition_accuracy", summary),
            "Confusion (rows: the behaviour performed; columns: the word recognised; mean "
            "fraction over seeds):",
            report.table("recognition_confusion", wide),
            report.figure(
                "recognition_confusion",
                plot_confusion(conf),
                "Recognition confusion matrix: rows, the demonstrated behaviour; columns, the "
                "word the network recognises with the language input omitted; each cell the "
                "share of the row's held-out steps (rows sum to 1; "
                f"{mean_note(steps['seed'].nunique())}; darker: larger share)",
            ),
            report.figure(
                "recognition_by_step",
                plot_accuracy_by_step(by_step),
                "Recognition accuracy by step since the onset of a behaviour (language "
                "omitted; held-out demonstrations; colours: the demonstrated behaviour): the "
                "share of the steps at that position recognised as the right word ("
                + interval_note(
                    steps["seed"].nunique(),
                    "mean over seeds; bands: 95 % interval over seeds on the logit scale of [0, 1]",
                )
                + "); dotted: chance, one of three words",
            ),
            interpretation,
        ]
    )
    report.section(NAME, TITLE, body)
    return {"recognition_accuracy": summary.to_dict(orient="records")}


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
