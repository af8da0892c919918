"""The architecture comparison of section 2.1 / Fig. 2a: one step versus the hierarchy.

The one-step network is trained on all three modalities at once, once as a winner-take-all
SOM and once as a Helmholtz machine, on the same demonstrations and with the same number of
examples as the hierarchy. All three face the same recognition and Table 1 tests, and the two
failure modes the paper names are measured: the SOM must spend separate units on every
word-situation pair, and the HM's language input adds the same bias to the hidden units in
every situation, so the word cannot select situation-dependent actions.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mirror_analysis.reproduction.language_bias import language_bias_summary, word_motor_effect
from mirror_analysis.reproduction.recognition import recognition_accuracy, recognition_steps
from mirror_analysis.reproduction.separate_units import units_per_word_situation
from mirror_analysis.reproduction.table1 import table1_counts, table1_protocol
from mirror_analysis.reproduction.word_sensitivity import word_sensitivity
from mirror_analysis.stats.claims import format_estimate

from . import table1
from .entries import cached_frames
from .entry import entry_points
from .report import Report
from .subjects import RESULT_INPUTS, Subject
from .table1 import summarise_over_seeds
from .wording import means

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("reproduction", 60)
#: Where this experiment's headline stands in "What this run found".
HEADLINE_RANK = 4

NAME = "architectures"
TITLE = "Architecture comparison (section 2.1, Fig. 2a)"
MODELS = ("hierarchy", "one-step SOM", "one-step HM")
N_STATES = 500
UNIT_ROWS = 50_000


def models(subject: Subject) -> dict[str, object]:
    return {
        "hierarchy": subject.network,
        "one-step SOM": subject.onestep_som,
        "one-step HM": subject.onestep_hm,
    }


def compute(subject: Subject) -> dict[str, pd.DataFrame]:
    states = table1.states(subject)
    fixed = states.sample(n=min(N_STATES, len(states)), random_state=derived(subject))
    vision = subject.network.encode_demonstrations(
        fixed.assign(action=fixed["teacher_action"])
    ).vision
    rec, t1, words, bias = [], [], [], []
    for name, model in models(subject).items():
        acc = recognition_accuracy(recognition_steps(model, subject.test_demonstrations))
        rec.append(acc.assign(model=name))
        t1.append(table1_counts(table1_protocol(model, states)).assign(model=name))
        ws = word_sensitivity(model, vision)
        words.append(
            pd.DataFrame(
                {
                    "model": [name],
                    "differs": [ws["differs"].mean()],
                    "motor_distance": [ws["motor_distance"].mean()],
                }
            )
        )
        bias.append(language_bias_summary(word_motor_effect(model, vision)).assign(model=name))
    demos = subject.demonstrations.iloc[:UNIT_ROWS]
    units = units_per_word_situation(subject.onestep_som, demos, hierarchy=subject.network)
    out = {
        "arch_recognition": pd.concat(rec, ignore_index=True),
        "arch_table1": pd.concat(t1, ignore_index=True),
        "arch_words": pd.concat(words, ignore_index=True),
        "arch_bias": pd.concat(bias, ignore_index=True),
        "arch_units": units,
    }
    for frame in out.values():
        frame.insert(0, "seed", subject.seed)
    return out


def derived(subject: Subject) -> int:
    return int(subject.rng("architectures").integers(2**31))


#: The model kinds this experiment uses (``analyses.subjects.MODEL_KINDS``; trained before it
#: runs).
TRAINED_MODELS = ("hierarchy", "onestep-som", "onestep-hm")


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    inputs = (*RESULT_INPUTS, "onestep-som", "onestep-hm")
    keys = ("arch_recognition", "arch_table1", "arch_words", "arch_bias", "arch_units")
    entries = {k: subject.result_entry(k, inputs=inputs) for k in keys}
    return cached_frames(entries, lambda: compute(subject))


#: Range of a rate or share (bounded intervals).
RATE = (0.0, 1.0)


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    rec = frames["arch_recognition"]
    rec_all = summarise_over_seeds(rec[rec["behaviour"] == "all"], "accuracy", ["model"], RATE)
    t1_steps = frames["arch_table1"]
    t1 = summarise_over_seeds(
        t1_steps.assign(errors_per_1000=1000.0 * t1_steps["errors"] / t1_steps["steps"]),
        "errors_per_1000",
        ["model", "behaviour"],
        (0, 1000),
    )
    t1_wide = t1.pivot(index="model", columns="behaviour", values="mean").reindex(MODELS)
    t1_wide = t1_wide[[c for c in ("go", "pick", "lift") if c in t1_wide.columns]].reset_index()
    words = pd.concat(
        [
            summarise_over_seeds(frames["arch_words"], v, ["model"], bounds).assign(measure=v)
            for v, bounds in (("differs", RATE), ("motor_distance", None))
        ],
        ignore_index=True,
    )
    bias = summarise_over_seeds(
        frames["arch_bias"], "direction_consistency", ["model", "word"], (-1.0, 1.0)
    )
    units = frames["arch_units"].groupby("model").mean(numeric_only=True).reset_index()
    units = units.drop(columns=["seed"], errors="ignore")
    d = words[words["measure"] == "differs"].set_index("model")["mean"]
    consistency = bias.groupby("model")["mean"].mean()

    def pct(model: str) -> str:
        return f"{d.get(model, np.nan):.0%}"

    seeds = int(rec["seed"].nunique())
    one_step, hierarchy = (
        consistency.get("one-step HM", np.nan),
        consistency.get("hierarchy", np.nan),
    )
    larger = "one-step HM" if one_step > hierarchy else "hierarchy"
    interpretation = (
        f"In a fixed visual state the word changes the chosen action in {pct('hierarchy')} of "
        f"states for the hierarchy, {pct('one-step HM')} for the one-step HM and "
        f"{pct('one-step SOM')} for the one-step SOM ({means(seeds, 'means over seeds')}). The "
        f"direction consistency of a word's effect on the motor units is {one_step:.2f} for "
        f"the one-step HM against {hierarchy:.2f} for the hierarchy (1 = the same direction "
        f"in every state; the paper expects the one-step HM's language bias not to depend on "
        f"the situation): the {larger}'s is the more consistent"
        + (
            " in this seed; one seed cannot tell whether that holds over seeds."
            if seeds == 1
            else f" in the mean over {seeds} seeds (intervals in the table above)."
        )
    )
    body = "\n\n".join(
        [
            __doc__.split("\n\n", 1)[1].strip(),
            "Recognition accuracy over all held-out steps:",
            report.table("arch_recognition", rec_all),
            "Table 1 errors per 1000 steps (mean over seeds, per behaviour):",
            report.table("arch_table1", t1_wide, digits=1),
            "Word sensitivity in fixed visual states (`differs`: share of states whose action "
            "depends on the word; `motor_distance`: mean L2 distance between the motor outputs "
            "under different words):",
            report.table("arch_words", words),
            "Direction consistency of each word's effect on the motor units across states:",
            report.table("arch_bias", bias),
            "Units per word-situation pair (one-step SOM against the hierarchy's SOM area, mean "
            "over seeds):",
            report.table("arch_units", units, digits=2),
            interpretation,
        ]
    )
    report.section(NAME, TITLE, body)
    return {
        "architectures_recognition": rec_all.to_dict(orient="records"),
        "architectures_words": words.to_dict(orient="records"),
        "architectures_bias": bias.to_dict(orient="records"),
    }


def headline(results: dict[str, object], seeds: int) -> list[str]:
    """The report's opening sentence on the architecture comparison (paper, sec. 2.1)."""
    differs = {r["model"]: r for r in results["architectures_words"] if r["measure"] == "differs"}
    bias = pd.DataFrame(results["architectures_bias"]).groupby("model")["mean"].mean()

    def pct(model: str) -> str:
        r = differs[model]
        return format_estimate(100 * r["mean"], 100 * r["ci_low"], 100 * r["ci_high"], ".0f")

    return [
        f"Against the one-step networks of the paper's section 2.1, the word changes the "
        f"action in a fixed visual state in {pct('hierarchy')} % of states for the "
        f"hierarchy and {pct('one-step HM')} % for the one-step Helmholtz machine; the "
        "direction of a word's effect on the motor units is consistent across states at "
        f"{bias.get('one-step HM', np.nan):.2f} for the one-step network against "
        f"{bias.get('hierarchy', np.nan):.2f} for the hierarchy (1 = the same direction in "
        "every state; the paper's reason for the hierarchy is a one-step language bias that "
        "does not depend on the situation)."
    ]


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
