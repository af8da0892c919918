"""The registry of the paper's claims, declared before anything is computed.

Each probing section computes one value per seed for each of its entries here (the
``claim_values_<section>`` finding: long-form ``claim, seed, value``); the claims section
tests them all with :func:`mirror_analysis.stats.claims.evaluate`: one sign-flip test over seeds
per row (equivalence tests for "no effect" claims), Holm-corrected within each kind. The
kinds (docs/probes.md, claims protocol): a *claim* the paper makes about its model; a *consistency
check* that follows from the architecture (reported, not counted); an *analogy* whose
sentence is about primate cortex. ``docs/paper_to_code.md`` lists every entry.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_table
from mirror_analysis.stats.claims import VALUE_COLUMNS, Claim, check_registry, check_values

RATE = (0.0, 1.0)
#: Equivalence margin of the "no motor action" claims: an action-change rate (over the
#: trial states) within 0.05 of the sham rate, the 5 % that Table 1's own errors reach.
NO_ACTION_MARGIN = 0.05

REGISTRY: dict[str, tuple[Claim, ...]] = {
    "probe_units": (
        Claim(
            "most_mirror",
            "most neurons display mirror neuron properties (sec. 3)",
            "share of mirror units among the modulated HM units",
            "claim",
            "share of mirror units among modulated units",
            null_value=0.5,
            bounds=RATE,
        ),
        Claim(
            "rf_localisation",
            "differences in HM activation during recognition and performance are localised "
            "at the RF site of the active motor unit (sec. 3)",
            "log2 enrichment of |r(observation) - r1(execution)| inside the teacher's active "
            "motor unit's receptive field over the field's share of HM units",
            "claim",
            "log2 enrichment",
        ),
        Claim(
            "rf_canonical",
            "the units in the motor units' RFs correspond to the canonical motor neurons, which "
            "do not have mirror properties (sec. 4)",
            "log odds ratio of canonical vs other modulated units inside vs outside the union "
            "of the motor receptive fields (the field's classes)",
            "claim",
            "log odds ratio",
        ),
    ),
    "probe_selectivity": (
        Claim(
            "som_bindings",
            "Different SOM units establish different bindings and thereby mediate "
            "behaviour-modulated state-action pairings (sec. 3)",
            "behaviour purity of the SOM units' execution wins minus its episode-label-shuffle "
            "null mean",
            "consistency check",
            "purity minus null",
            why="in execution the word is an input of the SOM: purity follows from the input",
        ),
        Claim(
            "som_bindings_observation",
            "Different SOM units establish different bindings and thereby mediate "
            "behaviour-modulated state-action pairings (sec. 3), without the word as input",
            "behaviour purity of the SOM units' observation wins (no language input) minus "
            "its episode-label-shuffle null mean",
            "claim",
            "purity minus null",
        ),
        Claim(
            "som_topography",
            "As one progresses along the SOM area the units' RFs change from the 'left' to the "
            "'forward' motor unit (Fig. 4b)",
            "neighbour agreement of the SOM units' preferred produced action minus its null "
            "mean (labels shuffled among units of the same preferred behaviour)",
            "consistency check",
            "agreement minus null",
            why="a SOM is topographic by construction: neighbours share inputs, so actions",
        ),
    ),
    "probe_population": (
        Claim(
            "rsa_hm",
            "The activation patterns on the HM area are very similar between recognition and "
            "performance (sec. 3)",
            "partial Spearman correlation of the HM RDMs of execution and observation with "
            "the RDMs of the vision code (of each condition's cells) partialled out",
            "claim",
            "partial Spearman rho",
            bounds=(-1.0, 1.0),
        ),
        Claim(
            "rsa_som",
            "The activation patterns on the SOM area are very similar between recognition and "
            "performance (sec. 3)",
            "partial Spearman correlation of the SOM RDMs of execution and observation with "
            "the RDMs of the vision code (of each condition's cells) partialled out",
            "claim",
            "partial Spearman rho",
            bounds=(-1.0, 1.0),
        ),
        Claim(
            "rsa_hm_raw",
            "HM RDMs of execution and observation agree (without controlling for vision)",
            "Spearman correlation of the HM RDMs of execution and observation minus its "
            "cell-permutation null mean",
            "consistency check",
            "rho minus null",
            why="both conditions present the same visual states, so their RDMs share the "
            "vision code's geometry",
        ),
    ),
    "probe_stimulation": (
        Claim(
            "stim_mirror_no_action",
            "if the visually related mirror neurons alone are activated ... no motor action "
            "would take place (sec. 4)",
            "action-change rate when the top current is injected into every visually related "
            "mirror unit (class 'mirror' outside every motor receptive field) at both "
            "performance steps, trial states, minus the sham rate",
            "claim",
            "action-change rate minus sham",
            test="equivalence",
            margin=NO_ACTION_MARGIN,
        ),
        Claim(
            "stim_mirror_no_action_step1",
            "no motor action would take place (current at performance step 1, through the SOM "
            "loop)",
            "action-change rate when the top current is injected into every visually related "
            "mirror unit at step 1 only, trial states, minus the sham rate",
            "claim",
            "action-change rate minus sham",
            test="equivalence",
            margin=NO_ACTION_MARGIN,
        ),
        Claim(
            "stim_mirror_no_action_resting",
            "no motor action would take place (the resting network)",
            "action-change rate of the resting network when the top current is injected into "
            "every visually related mirror unit at both steps, minus the sham rate",
            "claim",
            "action-change rate",
            test="equivalence",
            margin=NO_ACTION_MARGIN,
        ),
        Claim(
            "stim_canonical_vs_mirror",
            "mirror stimulation evokes no motor action where stimulation of the canonical "
            "neurons (the units of the motor receptive fields, sec. 4) does",
            "evoked-action rate of the motor-field sets minus that of size-matched visually "
            "related mirror sets (trial states, top current at both steps, means over sets)",
            "consistency check",
            "difference in evoked-action rate",
            why="the fields are the units whose W_td weights onto a motor row are large, so "
            "current into them drives that motor unit by construction: a positive control",
        ),
        Claim(
            "stim_gain_ratio",
            "neurons downstream would not be directly excited (per unit)",
            "log ratio of the mean output-potent gain ||W_td[motor, u]|| of the motor-field "
            "units over the visually related mirror units (outside every motor field)",
            "consistency check",
            "log gain ratio",
            why="the gain is computed from the W_td that defines the receptive fields and so "
            "the canonical sets",
        ),
        Claim(
            "stim_involuntary",
            "F5: stimulation of neurons leads to involuntary limb movements (sec. 4)",
            "rate at which current into a motor-field set evokes the set's own motor unit in "
            "the resting network (current at both steps; sets whose motor unit is already the "
            "resting action are not counted)",
            "analogy",
            "evoked-action rate",
            null_value=0.5,
            bounds=RATE,
            why="the sentence reports microstimulation of monkey F5",
        ),
    ),
    "probe_switch": (
        Claim(
            "f6_switch_word",
            "F6 rather acts as a switch, facilitating or suppressing the effects of F5 unit "
            "activations (sec. 4)",
            "rate of switching to the 'go' action when the 'go' SOM units are excited during "
            "'pick' trial states",
            "analogy",
            "switch rate",
            null_value=0.5,
            bounds=RATE,
            why="the sentence describes monkey F6; in the model the SOM winner sets r2, so a "
            "SOM unit switches the action by construction",
        ),
        Claim(
            "f6_switch_closed_loop",
            "F6 acts as a switch (closed loop in the arena)",
            "rate of reaching 'go''s end condition in 'pick' episodes with the 'go' SOM units "
            "excited minus unstimulated",
            "analogy",
            "difference in end-condition rate",
            why="as for the switch in trial states: a statement about monkey F6",
        ),
        Claim(
            "f6_no_fast_response",
            "F6 is itself unable to evoke reliable and fast motor responses (sec. 4)",
            "fraction of SOM units that change the resting action when excited alone",
            "analogy",
            "fraction of SOM units evoking an action",
            test="equivalence",
            margin=NO_ACTION_MARGIN,
            why="the sentence describes monkey F6; the model's SOM reaches the motor units "
            "only through HM",
        ),
    ),
    "probe_lesions": (
        Claim(
            "lesion_rf_dissociation",
            "The decisive influence on the motor action is localised on smaller regions on "
            "the HM area, as defined by the motor units' receptive fields (sec. 4)",
            "(performance deficit - recognition deficit) after lesioning the union of the "
            "motor units' receptive fields minus the mean of the same over size-matched random "
            "lesions; each deficit is the share of the way from the intact score to chance lost",
            "claim",
            "difference of dissociations",
        ),
        Claim(
            "lesion_canonical_dissociation",
            "The units in these regions correspond to the canonical motor neurons, which do "
            "not have mirror neuron properties (sec. 4)",
            "(performance deficit - recognition deficit) of the canonical lesion minus that of "
            "the mirror lesion at equal size: the larger class enters as the mean over random "
            "subsets of the smaller's size; NaN if either class is empty",
            "claim",
            "difference of dissociations",
        ),
        Claim(
            "lesion_rf_action_specific",
            "HM area is directly linked to the motor output and identifiable groups of neurons "
            "activate specific motor units (sec. 4)",
            "mean over the 4 fields of the change (lesioned - intact) in errors per 1000 steps "
            "whose teacher's action is the field's own motor unit, minus the mean of the same "
            "change over the 12 (field, other action) cells",
            "claim",
            "diagonal minus off-diagonal deficit",
        ),
    ),
    "probe_errors": tuple(
        Claim(
            f"table1_most_failing_{word}",
            f"Table 1: the most failing motor unit of '{word}' is '{action}' ({sign}, "
            f"{'wrongly inactive' if sign == '-' else 'wrongly active'})",
            f"errors per 1000 steps at '{action}' {sign} minus the mean over the other seven "
            f"(motor unit, sign) cells of '{word}'",
            "claim",
            "errors per 1000 steps above the other cells",
        )
        for word, action, sign in (
            ("go", "forward", "-"),
            ("pick", "right", "-"),
            ("lift", "backward", "+"),
        )
    ),
}


def registry() -> tuple[Claim, ...]:
    """Every entry, in the order of the probing sections."""
    return check_registry(c for claims in REGISTRY.values() for c in claims)


def section_keys(section: str) -> tuple[str, ...]:
    """The claim keys a probing section computes values for."""
    if section not in REGISTRY:
        raise ValueError(
            f"no claims registered for section {section!r}; expected one of {list(REGISTRY)}"
        )
    return tuple(c.key for c in REGISTRY[section])


def section_values(section: str, values: pd.DataFrame) -> list[dict[str, object]]:
    """A probing section's ``claim_values_<section>`` finding, checked against the registry.

    ``values`` is long-form ``claim, seed, value`` (NaN where a seed's quantity is
    undefined) holding every key of the section's entries and no other.
    """
    keys = section_keys(section)
    table = check_values(check_table(values, VALUE_COLUMNS, f"{section} claim values"), registry())
    have = set(table["claim"].astype(str))
    missing, foreign = sorted(set(keys) - have), sorted(have - set(keys))
    if missing or foreign:
        raise ValueError(
            f"section {section!r} must give values for exactly its registered claims; "
            f"missing {missing}, not its own {foreign}"
        )
    out = table[list(VALUE_COLUMNS)].astype({"claim": str, "seed": np.int64, "value": np.float64})
    return out.to_dict(orient="records")


def markdown() -> str:
    """The registry as the Markdown table of ``docs/paper_to_code.md`` (kept in sync by a test)."""
    lines = [
        "| key | section | kind | the paper (or the statement) | per-seed quantity | test |",
        "|---|---|---|---|---|---|",
    ]
    for section, claims in REGISTRY.items():
        for c in claims:
            cells = (c.key, section, c.kind, c.sentence, c.quantity, c.describe_test())
            lines.append("| " + " | ".join(x.replace("|", "/") for x in cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown())
