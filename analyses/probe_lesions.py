"""Lesions: double dissociations, receptive-field lesions and ablation curves of the HM area.

A lesion silences HM units at every HM site (recognition and both performance steps). Each
lesion is measured by the Table 1 protocol (the reproduction's states of each behaviour;
errors per 1000 steps) and by recognition (the share of the steps of the probing trials,
held-out episodes from random starts, whose word is recognised), each as a *deficit*: the
share of the way from the intact score to chance that the lesion lost (0 intact, 1 chance),
so that the two tests are on one scale. A lesion's *dissociation* is its performance deficit
minus its recognition deficit. The classic double-dissociation design (Teuber 1955;
Shallice 1988) asks for a class x test interaction: does lesioning the motor units'
receptive fields (paper Fig. 4a), or the canonical class, move performance more than
recognition, beyond what size-matched random lesions (and, for canonical against mirror
units, size-matched mirror lesions) do? Lesioning one motor unit's field at a time asks
whether each field carries its own action (the 4 x 4 table of per-action deficits).
*Ablation curves* (Morcos et al. 2018) remove growing fractions of the units in random
orders (the null band) and in targeted orders; with every unit removed the network answers
a constant and scores the base rate of that answer (chance).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from mirror_analysis.plots.intervals import interval_note
from mirror_analysis.plots.lesions import (
    plot_ablation_curves,
    plot_class_lesions,
    plot_dissociation,
    plot_field_lesions,
)
from mirror_analysis.probing import lesions as L
from mirror_analysis.probing.units.motor_fields import motor_receptive_fields

from . import registry
from .entry import entry_points
from .lesion_tables import (
    CANONICAL,
    MATCHED,
    MIRROR,
    MOTOR_RF,
    PATH_SETS,
    RANDOM,
    auc_table,
    class_table,
    curves_text,
    dissociation_table,
    dissociation_text,
    field_table,
    field_table_per_seed,
    field_text,
    overall,
    path_sentence,
    path_table,
    set_effects,
)
from .probing import cached, class_units, probe_config, recording, trials
from .report import Report
from .subjects import Subject
from .table1 import states
from .wording import over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("probing", 60)

NAME = "probe_lesions"
TITLE = "Lesions: double dissociations, receptive-field lesions and ablation curves"


# -- what is lesioned ---------------------------------------------------------------------
def unit_sets(subject: Subject) -> dict[str, np.ndarray]:
    """The subject's lesion sets: the motor units' receptive fields (union of the four
    fields), the canonical class and the mirror class."""
    return {
        MOTOR_RF: np.flatnonzero(motor_receptive_fields(subject.network).any(axis=0)),
        CANONICAL: class_units(subject, CANONICAL),
        MIRROR: class_units(subject, MIRROR),
    }


def ablation_orders(
    subject: Subject, sets: dict[str, np.ndarray], rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """Random orders (``lesion_repeats``) and the targeted orders of the ablation curves.

    ``activity`` ranks units by their mean absolute execution activity (``HM.r2``) away from
    the resting level f(0) over the trials; ``selectivity`` by the class selectivity index
    of that activity over the teacher's action (Morcos et al. 2018); the class-first orders
    take the class in random order, then the rest in random order.
    """
    net = subject.network
    n = net.layout.n_hidden
    rec = recording(subject)
    r2 = np.asarray(rec.arrays[("execution", "HM.r2")], dtype=np.float64)
    rest = float(np.asarray(rec.arrays[("null", "HM.r1")], dtype=np.float64).mean())
    actions = rec.trials["action"].astype(str).to_numpy()
    return {
        RANDOM: L.random_orders(n, probe_config(subject).lesion_repeats, rng),
        "output-potent": L.ranked_order(L.output_potency(net)),
        "activity": L.ranked_order(np.abs(r2 - rest).mean(axis=0)),
        "selectivity": L.ranked_order(L.selectivity_index(r2, actions)),
        "canonical first": L.class_first_order(sets[CANONICAL], n, rng=rng),
        "mirror first": L.class_first_order(sets[MIRROR], n, rng=rng),
    }


def streams(subject: Subject) -> tuple[np.random.Generator, ...]:
    """Independent generators of the curves, the set-lesion controls (random sets, then
    size-matched subsets) and the random path controls (so a cached part never changes the
    draws of another)."""
    return tuple(subject.rng("probe-lesions").spawn(3))


# -- per seed -----------------------------------------------------------------------------
def class_lesion_steps(subject: Subject) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every Table 1 and recognition step, intact and under each set lesion (cached;
    :mod:`analyses.probe_errors` builds its error tables from them)."""
    memo = subject.memo.setdefault(NAME, {})

    def compute(which: int) -> pd.DataFrame:
        if "steps" not in memo:
            sets = {"intact": np.array([], dtype=np.int64), **unit_sets(subject)}
            memo["steps"] = L.lesion_steps(
                subject.network, sets, states(subject), subject.test_demonstrations
            )
        out = memo["steps"][which].copy()
        out.insert(0, "seed", subject.seed)
        return out

    perf = cached(subject, "probe-lesion-steps-performance", lambda: compute(0))
    rec = cached(subject, "probe-lesion-steps-recognition", lambda: compute(1))
    return perf, rec


def on_trials(steps: pd.DataFrame, subject: Subject) -> pd.DataFrame:
    """The rows of recognition steps that belong to the subject's probing trials."""
    keys = trials(subject)[["episode", "step"]]
    return steps.merge(keys, on=["episode", "step"], how="inner", sort=False)


def scorer(subject: Subject) -> L.Scorer:
    """Lesion scores on the Table 1 states and the probing trials, primed with the cached
    steps of the whole-set lesions (so those are not run again)."""
    score = L.Scorer(subject.network, states(subject), trials(subject))
    perf, rec = class_lesion_steps(subject)
    rec = on_trials(rec, subject)
    sets = {"intact": np.array([], dtype=np.int64), **unit_sets(subject)}
    for name, units in sets.items():
        p, r = perf[perf["lesion"] == name], rec[rec["lesion"] == name]
        score.add(units, L.lesion_scores(p, r, by=()))
    return score


def compute_classes(subject: Subject) -> pd.DataFrame:
    """Set lesions and their controls: per set ``lesion_repeats`` size-matched random sets;
    the larger of the canonical and mirror classes also in ``lesion_repeats`` random subsets
    of the smaller's size (kind ``'matched'``).

    Recognition is scored on the probing trials (as along the ablation curves), a subset of
    the held-out steps the error tables use.
    """
    out = L.set_lesions(
        scorer(subject),
        unit_sets(subject),
        subject.network.layout.n_hidden,
        n_random=probe_config(subject).lesion_repeats,
        rng=streams(subject)[1],
        matched=MATCHED,
    )
    out.insert(0, "seed", subject.seed)
    return out


def compute_fields(subject: Subject) -> pd.DataFrame:
    """Table 1 per teacher's action, intact and with each motor unit's field lesioned."""
    net = subject.network
    out = L.field_lesions(net, motor_receptive_fields(net), states(subject))
    out.insert(0, "seed", subject.seed)
    return out


def compute_curves(subject: Subject) -> pd.DataFrame:
    rng = streams(subject)[0]
    orders = ablation_orders(subject, unit_sets(subject), rng)
    cfg = probe_config(subject)
    out = L.ablation_curves(
        subject.network, orders, cfg.lesion_fractions, states(subject), trials(subject)
    )
    out.insert(1, "kind", np.where(out["order"] == RANDOM, "random", "targeted"))
    out.insert(0, "seed", subject.seed)
    return out


def compute_paths(subject: Subject) -> pd.DataFrame:
    """The motor-field and canonical lesions on the input or the output path alone."""
    sets = unit_sets(subject)
    chosen = {name: sets[name] for name in PATH_SETS if sets[name].size}
    if not chosen:
        return pd.DataFrame(columns=["seed", "kind", "lesion", "path", "repeat", "n_units"])
    out = L.path_lesions(
        subject.network,
        chosen,
        states(subject),
        n_random=probe_config(subject).lesion_repeats,
        rng=streams(subject)[2],
    )
    out.insert(0, "seed", subject.seed)
    return out


def compute_chance(subject: Subject) -> pd.DataFrame:
    """Chance of the fully ablated network on the Table 1 states and the probing trials."""
    action, word = L.ablated_answers(subject.network)
    out = L.chance_levels(states(subject), trials(subject), action, word)
    out.insert(0, "seed", subject.seed)
    return out


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    return {
        "probe_lesions_curves": cached(
            subject, "probe-lesion-curves", lambda: compute_curves(subject)
        ),
        "probe_lesions_classes": cached(
            subject, "probe-lesion-classes", lambda: compute_classes(subject)
        ),
        "probe_lesions_fields": cached(
            subject, "probe-lesion-fields", lambda: compute_fields(subject)
        ),
        "probe_lesions_paths": cached(
            subject, "probe-lesion-paths", lambda: compute_paths(subject)
        ),
        "probe_lesions_chance": cached(
            subject, "probe-lesion-chance", lambda: compute_chance(subject)
        ),
    }


# -- across seeds -------------------------------------------------------------------------
def claim_values(
    deficits: pd.DataFrame, field_deficits: pd.DataFrame, seeds: Sequence[int]
) -> pd.DataFrame:
    """The section's per-seed registry values (long-form ``claim, seed, value``).

    - ``lesion_rf_dissociation``: dissociation of the lesion of the motor units' receptive
      fields minus the mean dissociation of its size-matched random lesions;
    - ``lesion_canonical_dissociation``: dissociation of the canonical lesion minus that of
      the mirror lesion at equal size (the larger class enters as the mean over its random
      subsets of the smaller's size; NaN if a class is empty);
    - ``lesion_rf_action_specific``: mean of the diagonal of the 4 x 4 field-lesion table
      minus the mean of its off-diagonal cells.
    """
    index = pd.Index(sorted({int(s) for s in seeds}), name="seed")
    rf = L.control_difference(deficits, MOTOR_RF, by=["seed"]).reindex(index)
    canonical = L.matched_difference(deficits, CANONICAL, MIRROR, by=["seed"]).reindex(index)
    spec = L.action_specificity(field_deficits, by=["seed"]).set_index("seed")["value"]
    parts = {
        "lesion_rf_dissociation": rf,
        "lesion_canonical_dissociation": canonical,
        "lesion_rf_action_specific": spec.reindex(index),
    }
    rows = [
        {"claim": key, "seed": int(seed), "value": float(value)}
        for key, series in parts.items()
        for seed, value in series.items()
    ]
    return pd.DataFrame(rows, columns=["claim", "seed", "value"])


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    curves = frames["probe_lesions_curves"]
    classes = frames["probe_lesions_classes"]
    fields = frames["probe_lesions_fields"]
    chance = frames["probe_lesions_chance"]
    paths = frames.get("probe_lesions_paths", pd.DataFrame())
    deficits = L.lesion_deficits(classes, chance, by=["seed"])
    n_seeds = int(classes["seed"].nunique())
    field_deficits = L.action_deficits(fields, by=["seed"])
    values = claim_values(deficits, field_deficits, classes["seed"].unique())
    effects = set_effects(deficits)
    auc = L.curve_auc(curves.drop(columns=["kind"]))
    dissociations = dissociation_table(deficits, effects, values)
    classes_wide = class_table(effects)
    fields_wide = field_table(field_deficits)
    parts = [
        __doc__.split("\n\n", 1)[1].strip(),
        report.figure(
            "probe_lesions_dissociation",
            plot_dissociation(deficits),
            "Deficits in performance and in recognition, the score's change from the intact "
            "network scaled so that 0 is intact and 1 is chance (the score of a network "
            "answering one constant action and word), after lesioning each set whole "
            "(solid), after size-matched random sets (dashed) and, for the larger of the "
            "canonical and mirror classes, after random subsets of it to the smaller's size "
            "(dotted; random draws averaged per seed first). Lines crossing between the "
            "two tests are a double dissociation ("
            + interval_note(
                n_seeds, "mean over seeds; error bars: 95 % Student-t interval over seeds"
            )
            + ")",
        ),
        "Dissociations (performance deficit minus recognition deficit; "
        + over_seeds(n_seeds, "95 % t interval")
        + "). 'difference' is the set's dissociation minus its control's; the last "
        "row compares the canonical with the mirror class at equal size:",
        report.table("probe_lesions_dissociation", dissociations),
        dissociation_text(effects, values, deficits),
        report.figure(
            "probe_lesions_fields",
            plot_field_lesions(field_deficits),
            "Receptive-field lesions: the change in Table 1 errors per 1000 steps of each "
            "teacher's action (columns) after lesioning the HM units of one motor unit's "
            "receptive field (rows), lesioned minus intact (red: more errors, blue: fewer; "
            + ("one seed" if n_seeds < 2 else f"mean over {n_seeds} seeds")
            + ", the intervals are in the table below)",
        ),
        "Receptive-field lesions (change in errors per 1000 steps of each teacher's action, "
        + over_seeds(n_seeds, "95 % t interval")
        + (
            "; every seed's table: `tables/probe_lesions_fields_per_seed.csv`"
            if n_seeds > 1
            else ""
        )
        + "):",
        report.table("probe_lesions_fields", fields_wide),
        field_text(field_deficits, values),
        "Per seed, the mean of the diagonal, of the off-diagonal cells and their difference "
        "(errors per 1000 steps):",
        report.table(
            "probe_lesions_fields_specificity",
            L.action_specificity(field_deficits, by=["seed"]).round(1),
        ),
    ]
    report.table("probe_lesions_fields_per_seed", field_table_per_seed(field_deficits))
    parts += [
        report.figure(
            "probe_lesions_classes",
            plot_class_lesions(classes[classes["kind"] != "matched"], chance=chance),
            "Set lesions against size-matched random lesions, raw scores: Table 1 errors "
            "per 1000 steps (left) and recognition accuracy (right) after lesioning every "
            "unit of each set (dark) or as many random HM units (light; random draws "
            "averaged per seed first) ("
            + interval_note(
                n_seeds,
                "mean over seeds; error bars: 95 % interval over seeds on the logit scale of "
                "the score's range, [0, 1000] and [0, 1], as in the table",
            )
            + "); dashed blue: the intact network; dotted black: chance, the score of a "
            "network answering one constant action and word",
        ),
        "Raw scores of the set lesions ("
        + over_seeds(
            n_seeds,
            "95 % interval, on the logit scale: errors per 1000 steps and accuracies are rates",
        )
        + "):",
        report.table("probe_lesions_classes", classes_wide),
        report.figure(
            "probe_lesions_curves",
            plot_ablation_curves(curves, chance=chance),
            "Ablation curves: Table 1 errors per 1000 steps (left) and recognition accuracy "
            "(right) against the fraction of HM units ablated, in random orders (grey band: "
            "the range over the orders and seeds; grey line: their mean) and in targeted "
            "orders ("
            + ("one seed" if n_seeds < 2 else f"mean over {n_seeds} seeds")
            + "): the largest output-potent weight onto the motor units first, the largest "
            "mean execution activity above rest first, the most action-selective first, "
            "the canonical or the mirror class first (then the rest in random order); "
            "dashed black: chance, the score of a network answering one constant action "
            "and word",
        ),
        "Mean height of each ablation curve over the fractions ("
        + over_seeds(n_seeds, "95 % t interval")
        + "):",
        report.table("probe_lesions_auc", auc_table(auc)),
    ]
    if len(paths) and "path" in paths.columns:
        parts += [
            "The motor-field and canonical lesions restricted to one path of performance "
            f"({over_seeds(n_seeds, '95 % t interval')}):",
            report.table("probe_lesions_paths", path_table(paths)),
        ]
    intact = overall(classes[(classes["kind"] == "intact") & (classes["test"] == "performance")])
    text = curves_text(curves, chance, auc)
    paths_text = path_sentence(paths, intact.groupby("seed")["value"].mean())
    parts.append(" ".join(t for t in (text, paths_text) if t))
    report.section(NAME, TITLE, "\n\n".join(p for p in parts if p))
    return {
        "probe_lesions_dissociation": dissociations.to_dict(orient="records"),
        "probe_lesions_fields": fields_wide.to_dict(orient="records"),
        "probe_lesions_classes": classes_wide.to_dict(orient="records"),
        "probe_lesions_auc": auc_table(auc).to_dict(orient="records"),
        f"claim_values_{NAME}": registry.section_values(NAME, values),
    }


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
