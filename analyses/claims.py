"""The table of the paper's claims: the registry tested on the probing sections' values.

Every probing section reports its per-seed values of the claims it measures
(``claim_values_<section>`` in its findings); :func:`claims_section` tests the registered
claims (:mod:`analyses.registry`) of the sections that ran, with
:func:`mirror_analysis.stats.claims.evaluate`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis.stats.claims import (
    KINDS,
    VALUE_COLUMNS,
    evaluate,
    format_estimate,
    is_testable,
    seeds_needed,
)
from mirror_analysis.stats.claims import headline as claims_headline

from .registry import REGISTRY
from .report import Report
from .sections import CLAIMS

#: Family-wise level of each kind of the claims registry (Holm).
CLAIMS_ALPHA = 0.05


def claims_section(
    report: Report, findings: dict[str, Any], rng: np.random.Generator
) -> dict[str, Any]:
    """The registry of the paper's claims, tested on every probing section's per-seed values.

    Every section that ran contributes its ``claim_values_<section>``; the registered
    claims of sections that did not run are left out. One sign-flip test over seeds per
    row (equivalence tests for "no effect" claims), Holm-corrected within each kind. A
    family that these seeds cannot test shows its estimates, their direction and the
    seeds its test needs, and no p-values.
    """
    ran = [k.removeprefix("claim_values_") for k in findings if k.startswith("claim_values_")]
    if not ran:
        raise ValueError("no probing section reported claim values; run the probing experiments")
    values = pd.DataFrame(
        [row for key, rows in findings.items() if key.startswith("claim_values_") for row in rows],
        columns=list(VALUE_COLUMNS),
    )
    entries = [c for section in REGISTRY if section in ran for c in REGISTRY[section]]
    table = evaluate(entries, values, alpha=CLAIMS_ALPHA, rng=rng)
    parts = [
        "The registry of `analyses/registry.py`, declared before anything is computed: per "
        "row the paper's sentence, the per-seed quantity and its test. Seeds are subjects: "
        "each row is one exact sign-flip test over the seeds' values (an equivalence test, "
        "TOST, with the margin stated for the claims that something does not happen), "
        f"Holm-corrected within each kind at alpha = {CLAIMS_ALPHA:g}. The estimate is the "
        "mean over seeds with its 95 % interval (on the logit scale for rates and "
        "fractions); 'direction' says whether it points the way the claim predicts, which "
        "is all a family too small to test can show. 'seeds_needed' is the fewest seeds "
        "with which the row's family can pass its first Holm step; with fewer the result "
        "reads 'needs >= N seeds', neither pass nor fail, and the p-values are not shown.",
        claims_headline(table),
    ]
    titles = {
        "claim": "Claims the paper makes about its model (counted in the headline)",
        "consistency check": "Consistency checks: these follow from the architecture",
        "analogy": "Analogies: the paper's sentence is about primate cortex",
    }
    for kind in KINDS:
        rows = table[table["kind"] == kind].drop(columns=["kind"])
        if not len(rows):
            continue
        name = "claims" if kind == "claim" else f"claims_{kind.replace(' ', '_')}"
        shown = rows.assign(
            estimate=[
                format_estimate(*r, fmt=".3g")
                for r in zip(rows["estimate"], rows["ci_low"], rows["ci_high"], strict=True)
            ]
        )
        hidden = ["ci_low", "ci_high"]
        if not rows["result"].map(is_testable).any():
            hidden += ["p_value", "p_holm"]
        parts += [
            f"**{titles[kind]}**",
            report.table(name, rows, shown=shown.drop(columns=hidden)),
        ]
    report.section(CLAIMS, "The paper's claims, tested", "\n\n".join(parts))
    return {"claims": table.to_dict(orient="records")}


def claims_family_seeds() -> int:
    """The fewest seeds with which the family of the paper's claims can be tested."""
    size = sum(c.kind == "claim" for claims in REGISTRY.values() for c in claims)
    return seeds_needed(CLAIMS_ALPHA, size)
