"""F5 units like recorded neurons: mirror, canonical, purely motor and visual HM units.

Each HM unit of each seed is tested as a physiologist tests a recorded neuron, in its
effective condition (docs/probe_units.md, section 2): per behaviour x action cell, with the episodes
of the behaviour as trials, in execution (performance step 2), execution without vision
(the instruction alone), scene presentation (vision only against the null input), the
action-specific observation increment (the paper's recognition minus vision only) and the
observed action without the scene (motor input only); one Benjamini-Hochberg family holds
every unit x cell x condition of a seed. Mirror units are motor-related and modulated by
the observation increment; canonical units are motor-related and answer the scene without
an observation increment; purely motor units answer execution only; visual units answer
the scene or the observed action but not execution without vision. The previous
definitions (one test on the median pooled over all behaviours) are reported beside the
new ones. Seeds are subjects: the claims are tested over them in the claims table.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis.plots.units import (
    plot_class_map,
    plot_class_proportions,
    plot_congruence,
    plot_overlap,
)
from mirror_analysis.probing import units as C
from mirror_analysis.stats.claims import format_interval, interval
from mirror_analysis.stats.summary import odds_ratio

from .entry import entry_points
from .probing import probe_config, recording, unit_cells, unit_classes
from .registry import section_values
from .report import Report
from .subjects import Subject
from .wording import means, of_seeds, over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("probing", 10)

NAME = "probe_units"
TITLE = "Probing: mirror, canonical, purely motor and visual units of the HM area (F5)"
#: Motor receptive field: W_td of the motor row >= this fraction of the row's maximum
#: (the default of ``classify.motor_receptive_fields``, as used by ``probing.unit_classes``).
RF_LEVEL = 0.5
#: A label is effective for congruence when its response reaches this fraction of the best.
CONGRUENCE_LEVEL = 0.5
#: Field levels of the localisation sensitivity table (the claim uses RF_LEVEL).
RF_LEVELS = (0.5, 0.25, 0.1)
#: Thresholds of the min_effect sweep.
THRESHOLDS = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
CONDITION_LABELS = {
    "execution": "execution (step 2)",
    "execution_dark": "execution without vision",
    "scene": "scene (vision only vs null)",
    "observation_increment": "observation increment (obs. - vision only)",
    "motor_only": "observed action without the scene",
}


# -- per seed ---------------------------------------------------------------------------------
def localisation_summary(steps: pd.DataFrame, rf_level: float = RF_LEVEL) -> pd.DataFrame:
    """Per seed and per teacher action (and ``'all'``): mean share of the recognition-
    performance difference in the active motor unit's field, its expectation, enrichment."""
    rows = []
    for seed, g in steps.groupby("seed", sort=True):
        for action, h in [("all", g), *g.groupby("action", sort=True)]:
            h = h.dropna(subset=["share"])
            share, expected = float(h["share"].mean()), float(h["expected"].mean())
            rows.append(
                {
                    "seed": seed,
                    "rf_level": rf_level,
                    "action": action,
                    "n_steps": len(h),
                    "share": share,
                    "expected": expected,
                    "enrichment": share / expected if expected > 0 else np.nan,
                    "other_share": float(h["other_share"].mean()),
                }
            )
    return pd.DataFrame(rows)


def cell_summary(cells: pd.DataFrame, alpha: float, min_effect: float) -> pd.DataFrame:
    """Per condition x behaviour x action cell: trials, modulated units and their effects."""
    hit = (cells["q"] < alpha) & (cells["change"].abs() >= min_effect)
    frame = cells.assign(hit=hit, abs_change=cells["change"].abs())
    keys = ["seed", "condition", "behaviour", "action"]
    g = frame.groupby(keys, sort=False)
    out = g.agg(n_trials=("n_trials", "first"), n_modulated=("hit", "sum")).reset_index()
    mod = frame[frame["hit"]].groupby(keys, sort=False)
    effects = mod.agg(
        median_change=("change", "median"),
        median_abs_change=("abs_change", "median"),
        median_effect=("effect", "median"),
    ).reset_index()
    return out.merge(effects, on=keys, how="left")


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    """Every table of this experiment for one subject (each with a ``seed`` column)."""
    cfg = probe_config(subject)
    rec = recording(subject)
    cells = unit_cells(subject)
    classes = unit_classes(subject)  # both definitions, with the motor field columns
    field = classes[classes["definition"] == "field"]
    congruence = pd.concat(
        [
            C.congruence_counts(
                rec,
                field,
                by=by,
                level=CONGRUENCE_LEVEL,
                n_shuffles=cfg.n_shuffles,
                rng=subject.rng(f"probe-units-congruence-{by}"),
            )
            for by in C.TUNING_LABELS
        ],
        ignore_index=True,
    )
    overlap = (
        field.groupby(["seed", "cls"], sort=True)["overlap"]
        .agg(n="size", n_defined="count", mean="mean", median="median")
        .reset_index()
    )
    localisation = pd.concat(
        [
            localisation_summary(
                C.rf_localisation(rec, C.motor_receptive_fields(subject.network, level)), level
            )
            for level in RF_LEVELS
        ],
        ignore_index=True,
    )
    frames = {
        "probe_classes": classes,
        "probe_units_cells": cell_summary(cells, cfg.alpha, cfg.min_effect),
        "probe_units_proportions": C.class_proportions(classes),
        "probe_units_transitions": C.class_transitions(classes),
        "probe_units_congruence": congruence,
        "probe_units_overlap": overlap,
        "probe_units_localisation": localisation,
        "probe_units_rf_enrichment": C.rf_enrichment(classes, "canonical"),
        "probe_units_thresholds": C.threshold_sweep(cells, THRESHOLDS, cfg.alpha),
    }
    for frame in frames.values():
        frame["seed"] = subject.seed
    return frames


# -- the claims' per-seed values ---------------------------------------------------------------
def claim_values(
    props: pd.DataFrame, loc: pd.DataFrame, enr: pd.DataFrame
) -> list[dict[str, object]]:
    """One value per seed for each registered claim of this section."""
    mirror = props[(props["definition"] == "field") & (props["cls"] == "mirror")]
    loc = loc[(loc["action"] == "all") & (loc["rf_level"] == RF_LEVEL)]
    tables = enr[["a", "b", "c", "d"]].to_numpy(float).reshape(-1, 2, 2)
    parts = [
        pd.DataFrame(
            {"claim": "most_mirror", "seed": mirror["seed"], "value": mirror["fraction_modulated"]}
        ),
        pd.DataFrame(
            {"claim": "rf_localisation", "seed": loc["seed"], "value": np.log2(loc["enrichment"])}
        ),
        pd.DataFrame(
            {
                "claim": "rf_canonical",
                "seed": enr["seed"],
                "value": np.log([odds_ratio(t) for t in tables]),
            }
        ),
    ]
    return section_values(NAME, pd.concat(parts, ignore_index=True))


# -- section ----------------------------------------------------------------------------------
def _ci(values: np.ndarray, bounds: tuple[float, float] | None = None, fmt: str = ".3f") -> str:
    return format_interval(values, bounds, fmt)


def proportion_table(props: pd.DataFrame) -> pd.DataFrame:
    """Mean class fractions over seeds with bounded (logit) 95 % intervals, both
    denominators, both definitions."""
    rows = []
    for definition in C.DEFINITIONS:
        for cls in C.CLASSES if definition == "field" else C.PREVIOUS_CLASSES:
            g = props[(props["definition"] == definition) & (props["cls"] == cls)]
            if g.empty:
                continue
            row = {"definition": definition, "cls": cls, "n_seeds": len(g)}
            for col, name in (("fraction", "of_all"), ("fraction_modulated", "of_modulated")):
                v = g[col].dropna().to_numpy(float)
                m, lo, hi = interval(v, (0.0, 1.0)) if v.size else (np.nan,) * 3
                row.update({name: m, f"{name}_low": lo, f"{name}_high": hi})
            rows.append(row)
    return pd.DataFrame(rows)


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, Any]:
    classes = frames["probe_classes"]
    field = classes[classes["definition"] == "field"]
    cells = frames["probe_units_cells"]
    props = frames["probe_units_proportions"]
    trans = frames["probe_units_transitions"]
    cong = frames["probe_units_congruence"]
    loc = frames["probe_units_localisation"]
    enr = frames["probe_units_rf_enrichment"]
    sweep = frames["probe_units_thresholds"]
    n_seeds = classes["seed"].nunique()
    values = claim_values(props, loc, enr)

    table = proportion_table(props)
    moved = (
        trans.groupby(["before", "after"], sort=False)["n"].mean().unstack("after")[list(C.CLASSES)]
    )
    moved = moved.reindex(C.PREVIOUS_CLASSES).reset_index()
    cell_table = (
        cells.groupby(["condition", "behaviour", "action"], sort=False)[
            ["n_trials", "n_modulated", "median_abs_change", "median_effect"]
        ]
        .mean()
        .reset_index()
    )
    cell_table["condition"] = cell_table["condition"].map(CONDITION_LABELS)
    sweep_table = (
        sweep.groupby(["min_effect", "cls"], sort=False)[["fraction", "fraction_modulated"]]
        .mean()
        .reset_index()
        .pivot(index="min_effect", columns="cls", values="fraction")[list(C.CLASSES)]
        .reset_index()
    )
    sweep_mirror = (
        sweep[sweep["cls"] == "mirror"].groupby("min_effect")["fraction_modulated"].mean()
    )
    cong_table = (
        cong.assign(null_fraction=cong["null_mean"] / cong["n_units"].where(cong["n_units"] > 0))
        .groupby(["by", "states", "category"], sort=False)
        .agg(
            fraction=("fraction", "mean"),
            null_fraction=("null_fraction", "mean"),
            seeds_above_null=("p_greater", lambda p: int((p < 0.05).sum())),
            n_seeds=("p_greater", "size"),
        )
        .reset_index()
    )
    ov_table = field.groupby("cls", sort=False)["overlap"].agg(
        n_defined="count", median="median", mean="mean"
    )
    ov_table = ov_table.reset_index()

    # interpretation, computed
    mirror = props[(props["definition"] == "field") & (props["cls"] == "mirror")]
    old_mirror = props[(props["definition"] == "previous") & (props["cls"] == "mirror")]
    canon = props[(props["definition"] == "field") & (props["cls"] == "canonical")]
    rate = (0.0, 1.0)
    which = "this seed's" if n_seeds < 2 else "the mean"
    text1 = (
        f"Under the field's definitions mirror units make up "
        f"{_ci(mirror['fraction_modulated'], rate)} of the modulated HM units and "
        f"{_ci(mirror['fraction'], rate)} of all units, canonical units "
        f"{_ci(canon['fraction_modulated'], rate)} of the modulated units; under the previous "
        f"pooled definitions mirror units make up {_ci(old_mirror['fraction_modulated'], rate)} "
        f"of the modulated units ({over_seeds(n_seeds, '95 % interval, logit scale')}). "
        "Whether most units are mirror units is tested over seeds in the claims table. Across "
        f"the min-effect sweep ({min(THRESHOLDS):g} to {max(THRESHOLDS):g}) {which} share "
        f"of mirror units among the modulated units ranges from {sweep_mirror.min():.2f} to "
        f"{sweep_mirror.max():.2f}."
    )
    loc_all = loc[(loc["action"] == "all") & (loc["rf_level"] == RF_LEVEL)]
    log_or = np.log(
        [odds_ratio(t) for t in enr[["a", "b", "c", "d"]].to_numpy(float).reshape(-1, 2, 2)]
    )
    text2 = (
        f"The recognition-performance difference |r(observation) - r1(execution)| puts "
        f"{_ci(loc_all['share'], rate)} of its mass inside the active motor unit's field, "
        f"which holds {100 * loc_all['expected'].mean():.1f} % of the units (log2 "
        f"enrichment {_ci(np.log2(loc_all['enrichment']), None, '.2f')}). The log odds "
        "ratio of a canonical unit, against the other units, lying in the union of the motor "
        f"fields is {_ci(log_or, None, '.2f')} (positive: canonical units are enriched there, "
        "as the paper's canonical neurons, the field units, would be; negative: depleted) "
        f"({over_seeds(n_seeds)}); both are tested over seeds in the claims table."
    )
    strict = cong[(cong["by"] == "action") & (cong["category"] == "strictly")]
    mod_cols = [c for c in C.CONDITION_TESTS if f"{c}_modulated" in field.columns]
    flags = np.concatenate([field[f"{c}_modulated"].to_numpy(bool) for c in mod_cols])
    signs = np.concatenate([field[f"{c}_change"].to_numpy(float) for c in mod_cols])
    suppressed = float(np.mean(signs[flags] < 0)) if flags.any() else float("nan")
    text3 = (
        "Congruence is measured against a state-matched null (observation labels permuted "
        f"within {C.STATE_BINS} x {C.STATE_BINS} x {C.STATE_BINS} quantile bins of x, y, "
        "phi), since the teacher's action is a function of the state: "
        + ", ".join(
            f"{states} states: {_ci(g['fraction'], rate)} of the mirror units strictly "
            "congruent over actions against a null mean share of "
            f"{np.nanmean(g['null_mean'] / g['n_units'].where(g['n_units'] > 0)):.2f} (above "
            f"the null, p < 0.05, in {of_seeds(int((g['p_greater'] < 0.05).sum()), len(g))})"
            for states, g in strict.groupby("states", sort=False)
        )
        + f" ({over_seeds(n_seeds, '95 % interval, logit scale')}). Of the unit x condition "
        f"pairs where a unit is modulated ({'this seed' if n_seeds < 2 else 'all seeds pooled'}"
        f"), {suppressed:.0%} are suppressions "
        "(the best cell's median change below the reference; a rate cannot fall below f(0) = "
        "1/65 against the null input, so suppression shows mainly in the observation "
        "increment)."
    )

    body = "\n\n".join(
        [
            (__doc__ or "").split("\n\n", 1)[1].strip(),
            report.figure(
                "probe_units_map",
                plot_class_map(classes),
                "Unit classes on the HM sheet, one panel per seed (at most 5): the field's "
                "definitions, tested per behaviour x action cell (top), and the previous "
                "definitions, one test per condition on all episodes pooled (bottom). Field's "
                "classes: mirror (motor-related, with an observation increment), canonical "
                "(motor-related, answering the scene without an observation increment), "
                "purely_motor (motor-related, neither), visual (answering the scene or the "
                "observed action, not motor-related), unmodulated (none). Previous classes: "
                "modulated in both observation and execution (mirror), in one only "
                "(execution_only, observation_only), or in neither. Outlines: each motor "
                "unit's receptive field (level 0.5).",
            ),
            report.figure(
                "probe_units_proportions",
                plot_class_proportions(props),
                "Class proportions of all HM units under the field's definitions (dark) and "
                "the previous pooled ones (light); a class missing from one definition has "
                "no bar there ("
                + (
                    "one seed: bar and dot are its value"
                    if n_seeds < 2
                    else f"bars: mean over {n_seeds} seeds; dots: the seeds"
                )
                + ")",
            ),
            report.table("probe_units_proportions", table),
            text1,
            "How units classed by the previous definitions are classed now ("
            + ("mean count over seeds" if n_seeds > 1 else "this seed's counts")
            + "; rows: previous class, columns: field class):",
            report.table("probe_units_transitions", moved, digits=1),
            "Modulated units and their effect sizes per behaviour x action cell ("
            + means(n_seeds)
            + "; effect: rank-biserial correlation of the episode-mean changes):",
            report.table("probe_units_cells", cell_table),
            f"Class fractions of all units over the min-effect sweep (field's definitions; "
            f"{means(n_seeds)}):",
            report.table("probe_units_thresholds", sweep_table),
            report.table(
                "probe_units_localisation",
                loc.groupby(["rf_level", "action"], sort=False)[
                    ["share", "expected", "enrichment", "other_share"]
                ]
                .mean()
                .reset_index(),
            ),
            report.table("probe_units_rf_enrichment", enr),
            text2,
            report.figure(
                "probe_units_congruence",
                plot_congruence(cong),
                "Congruence of mirror units (Gallese et al. 1996) over actions (top) and "
                "behaviours (bottom), in all states and in the ambiguous states where the "
                "action is not a function of the robot's state (columns): the mirror units "
                "whose effective labels in observation and execution are identical "
                "(strictly), share a label (broadly) or are disjoint (non-congruent). Bars: "
                + ("this seed's count" if n_seeds < 2 else f"mean count over {n_seeds} seeds")
                + "; black diamonds with error bars: the mean and the 2.5-97.5 percentile "
                "range of the state-matched null (observation labels permuted within bins of "
                "the state)",
            ),
            report.table("probe_units_congruence", cong_table),
            text3,
            report.figure(
                "probe_units_overlap",
                plot_overlap(field),
                "Overlap index of each HM unit: the Pearson correlation over steps of its "
                "observation activation r and its execution (step 2) activation r2; stacked "
                "histogram, coloured by the unit's class under the field's definitions"
                + ("" if n_seeds < 2 else f", the units of all {n_seeds} seeds pooled"),
            ),
            report.table("probe_units_overlap", ov_table),
        ]
    )
    report.section(NAME, TITLE, body)
    return {
        f"claim_values_{NAME}": values,
        "probe_units": {
            "mirror_fraction_of_modulated": interval(
                mirror["fraction_modulated"].dropna().to_numpy(float), rate
            ),
            "localised_share": float(loc_all["share"].mean()),
            "strictly_congruent_fraction": float(strict["fraction"].mean()),
        },
    }


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
