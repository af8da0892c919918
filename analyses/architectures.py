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

from . import table1
from .entries import cached_frames
from .entry import entry_points
from .report import Report
from .subjects import RESULT_INPUTS, Subject
from .table1 import summarise_over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("reproduction", 60)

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
    t1 = summarise_over_seeds(
        frames["arch_table1"],
        "errors",
        ["model", "behaviour"],
        (0, int(frames["arch_table1"]["steps"].max())),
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

    interpretation = (
        f"In a fixed visual state the word changes the chosen action in {pct('hierarchy')} of "
        f"states for the hierarchy, {pct('one-step HM')} for the one-step HM and "
        f"{pct('one-step SOM')} for the one-step SOM. The one-step HM's word effect on the motor "
        "units points the same way across situations (direction consistency "
        f"{consistency.get('one-step HM', np.nan):.2f}, 1 = identical in every state) against "
        f"{consistency.get('hierarchy', np.nan):.2f} for the hierarchy: the paper's "
        "situation-independent language bias, measured."
    )
    body = "\n\n".join(
        [
            __doc__.split("\n\n", 1)[1].strip(),
            "Recognition accuracy over all held-out steps:",
            report.table("arch_recognition", rec_all),
            "Table 1 errors (mean over seeds, per behaviour):",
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
    return {"architectures_recognition": rec_all.to_dict(orient="records")}


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
