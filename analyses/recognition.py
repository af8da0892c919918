"""Recognition (language omitted): which word does the network report for an observed step?

Every step of held-out demonstrations (recorded in the arena from a seed stream the network
never saw) is given as vision + the teacher's motor command with the language input silent;
the SOM winner's language weights are compared with the three word patterns.
"""

from __future__ import annotations

import pandas as pd

from mirror_analysis.plots import plot_confusion
from mirror_analysis.reproduction.recognition import (
    accuracy_by_step,
    confusion,
    confusion_wide,
    recognition_accuracy,
    recognition_steps,
)

from .entries import cached_frame
from .entry import entry_points
from .report import Report
from .subjects import Subject
from .table1 import summarise_over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("reproduction", 20)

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
    (:func:`analyses.table1.summarise_over_seeds`, logit scale of [0, 1])."""
    import matplotlib.pyplot as plt
    import seaborn as sns

    summary = summarise_over_seeds(data, "accuracy", ["behaviour", "step_in_behaviour"], (0.0, 1.0))
    fig, ax = plt.subplots(figsize=(6, 3.5))
    palette = dict(zip(sorted(summary["behaviour"].unique()), sns.color_palette(), strict=False))
    for behaviour, part in summary.groupby("behaviour", sort=True):
        colour = palette[behaviour]
        ax.plot(part["step_in_behaviour"], part["mean"], marker="o", color=colour, label=behaviour)
        ax.fill_between(
            part["step_in_behaviour"], part["ci_low"], part["ci_high"], color=colour, alpha=0.2
        )
    ax.legend(title="behaviour", fontsize=8)
    ax.set_xlabel("step within the behaviour")
    ax.set_ylabel("recognition accuracy")
    ax.set_ylim(0, 1.02)
    fig.tight_layout()
    return fig


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    steps = frames["recognition_steps"]
    accuracy = by_seed(steps, recognition_accuracy)
    summary = summarise_over_seeds(accuracy, "accuracy", ["behaviour"], (0.0, 1.0))
    conf = by_seed(steps, confusion)
    by_step = by_seed(steps, accuracy_by_step, max_step=30)
    early = by_step[by_step["step_in_behaviour"] < EARLY_STEPS]["accuracy"].mean()
    late = by_step[by_step["step_in_behaviour"] >= EARLY_STEPS]["accuracy"].mean()
    overall = summary.set_index("behaviour").loc["all"]
    wide = confusion_wide(conf).reset_index()
    interval = (
        f"95 % interval over seeds {overall['ci_low']:.1%} - {overall['ci_high']:.1%}"
        if overall["n"] > 1
        else "one seed, so no interval"
    )
    interpretation = (
        f"Overall {overall['mean']:.1%} of held-out steps are recognised ({interval}; chance "
        f"is 33 %). In the "
        f"first {EARLY_STEPS} steps of a behaviour accuracy is {early:.1%}, later {late:.1%}: "
        + (
            "early steps are the more ambiguous ones, as the paper says."
            if early < late
            else "early steps are not harder here, unlike the paper's remark."
        )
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
                "Recognition confusion matrix (mean fraction over seeds)",
            ),
            report.figure(
                "recognition_by_step",
                plot_accuracy_by_step(by_step),
                "Recognition accuracy by step within a behaviour (mean over seeds, 95 % interval "
                "over seeds)",
            ),
            interpretation,
        ]
    )
    report.section(NAME, TITLE, body)
    return {"recognition_accuracy": summary.to_dict(orient="records")}


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
