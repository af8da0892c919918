"""F5 units like recorded neurons: mirror, motor (canonical) and visual units of the HM area.

Each HM unit of each seed is tested against the explicit baseline f(0) = 1/65 in
observation and in execution (the performance pass's step 2, which drives the motor
output): episodes are trials, a two-sided Wilcoxon signed-rank test per unit and
condition, Benjamini-Hochberg over all units and both conditions of a seed. Modulated in
both -> mirror, in execution only -> motor (canonical), in observation only -> visual.
The primary observation is vision alone (what a watching monkey has); the paper's
recognition also feeds in the teacher's motor command, which builds overlap into the model.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis import classify as C
from mirror_analysis.plots.units import (
    plot_class_map,
    plot_class_proportions,
    plot_congruence,
    plot_overlap,
)
from mirror_analysis.statistics import (
    claim_row,
    mean_ci,
    odds_ratio,
    one_sample_test,
    summarise,
)

from .common import Subject
from .entry import entry_points
from .probing import PRIMARY_OBSERVATION, probe_config, recording, unit_classes
from .report import Report

NAME = "probe_units"
TITLE = "Probing: mirror, motor (canonical) and visual units of the HM area (F5)"
#: Motor receptive field: W_td of the motor row >= this fraction of the row's maximum
#: (the default of ``classify.motor_receptive_fields``, as used by ``probing.unit_classes``).
RF_LEVEL = 0.5
#: A label is effective for congruence when its response reaches this fraction of the best.
CONGRUENCE_LEVEL = 0.5
#: Field levels of the localisation sensitivity table (the claim uses RF_LEVEL).
RF_LEVELS = (0.5, 0.25, 0.1)
#: Thresholds of the min_effect sensitivity table.
THRESHOLDS = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
SECONDARY = "observation"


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


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    """Every table of this experiment for one subject (each with a ``seed`` column)."""
    cfg = probe_config(subject)
    rec = recording(subject)
    classes = unit_classes(subject)  # with the motor field columns (RF level 0.5)
    congruence = pd.concat(
        [
            C.congruence_counts(
                rec,
                classes,
                observation=obs,
                by=by,
                level=CONGRUENCE_LEVEL,
                n_shuffles=cfg.n_shuffles,
                rng=subject.rng(f"probe-units-congruence-{obs}-{by}"),
            )
            for obs in C.OBSERVATIONS
            for by in C.TUNING_LABELS
        ],
        ignore_index=True,
    )
    overlap = (
        classes.groupby(["seed", "observation", "cls"], sort=True)["overlap"]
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
        "probe_units_proportions": C.class_proportions(classes),
        "probe_units_transitions": C.class_transitions(classes),
        "probe_units_congruence": congruence,
        "probe_units_overlap": overlap,
        "probe_units_localisation": localisation,
        "probe_units_rf_enrichment": C.rf_enrichment(classes, "motor"),
        "probe_units_thresholds": C.threshold_sweep(classes, THRESHOLDS, cfg.alpha),
    }
    for frame in frames.values():
        frame["seed"] = subject.seed
    return frames


# -- the claims ------------------------------------------------------------------------------
def claim_mirror_majority(props: pd.DataFrame, observation: str, alpha: float) -> dict[str, Any]:
    """Claim 1: the mirror fraction among modulated units exceeds one half."""
    mf = props[(props["cls"] == "mirror") & (props["observation"] == observation)]
    frac = mf["fraction_modulated"].dropna().to_numpy()
    label = "vision only" if observation == "vision_only" else "with the teacher's motor input"
    claim = "most neurons display mirror neuron properties (sec. 3)"
    if observation != PRIMARY_OBSERVATION:
        claim += " [secondary: observation with the teacher's motor input]"
    res = one_sample_test(frac, 0.5, "greater") if len(frac) >= 2 else {}
    return claim_row(
        claim,
        f"one-sided one-sample t-test across {len(frac)} seeds of the mirror "
        f"fraction among modulated HM units > 0.5 (observation: {label})",
        statistic=res.get("t", np.nan),
        p_value=res.get("p_value", np.nan),
        effect_size=res.get("cohens_d", np.nan),
        effect_measure="Cohen's d of (fraction - 0.5)",
        n=len(frac),
        alpha=alpha,
        supported=len(frac) > 0 and float(np.mean(frac)) > 0.5,
        min_n=2,  # units of one seed are not replicates
    )


def claim_localised(loc: pd.DataFrame, alpha: float) -> dict[str, Any]:
    """Claim 2: recognition/performance differences sit in the active motor unit's field."""
    g = loc[(loc["action"] == "all") & (loc["rf_level"] == RF_LEVEL)]
    log_e = np.log2(g["enrichment"].to_numpy(float))
    claim = (
        "differences in HM activation during recognition and performance are localised "
        "at the RF site of the active motor unit (sec. 3)"
    )
    res = one_sample_test(log_e, 0.0, "greater") if len(log_e) >= 2 else {"t": np.nan}
    p = res.get("p_value", np.nan)
    return claim_row(
        claim,
        f"one-sided one-sample t-test across {len(log_e)} seeds of log2 enrichment > 0; "
        "enrichment = mean share of |r(observation) - r1(execution)| inside the teacher's "
        "active motor unit's RF / the RF's share of HM units",
        statistic=res["t"],
        p_value=p,
        effect_size=float(2 ** np.mean(log_e)) if len(log_e) else np.nan,
        effect_measure="enrichment ratio (geometric mean over seeds)",
        n=len(log_e),
        alpha=alpha,
        supported=len(log_e) > 0 and np.mean(log_e) > 0,
        min_n=2,
    )


def claim_canonical_in_fields(enr: pd.DataFrame, alpha: float) -> dict[str, Any]:
    """Claim 3: canonical (motor) units are enriched in the union of the motor fields.

    Seeds are the replicates, not units: each seed gives one log odds ratio of canonical vs
    other modulated units inside vs outside the fields (Haldane-corrected when a cell is
    empty), tested > 0 across seeds.
    """
    g = enr[enr["observation"] == PRIMARY_OBSERVATION].sort_values("seed")
    tables = g[["a", "b", "c", "d"]].to_numpy(float).reshape(-1, 2, 2)
    log_or = np.log([odds_ratio(t) for t in tables])
    res = one_sample_test(log_or, 0.0, "greater") if len(log_or) >= 2 else {}
    ratio = float(np.exp(np.mean(log_or))) if len(log_or) else float("nan")
    return claim_row(
        "the units in the motor units' RFs correspond to the canonical motor "
        "neurons, which do not have mirror properties (sec. 4)",
        f"one-sided one-sample t-test across {len(tables)} seeds of the log odds ratio > 0 "
        "of canonical ('motor') vs other modulated units inside vs outside the union of "
        "the motor RFs (W_td >= 0.5 max; Haldane-corrected where a cell is empty); per "
        "seed Fisher's exact test in the table",
        statistic=res.get("t", np.nan),
        p_value=res.get("p_value", np.nan),
        effect_size=ratio,
        effect_measure="odds ratio (geometric mean over seeds)",
        n=len(tables),
        alpha=alpha,
        supported=ratio > 1,
        min_n=2,  # a seed's units are not replicates
    )


# -- section ----------------------------------------------------------------------------------
def _ci(values: np.ndarray, fmt: str = ".3f") -> str:
    m, lo, hi = mean_ci(values)
    return f"{m:{fmt}}" + ("" if np.isnan(lo) else f" ({lo:{fmt}}-{hi:{fmt}})")


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, Any]:
    classes = frames["probe_classes"]
    props = frames["probe_units_proportions"]
    trans = frames["probe_units_transitions"]
    cong = frames["probe_units_congruence"]
    loc = frames["probe_units_localisation"]
    enr = frames["probe_units_rf_enrichment"]
    thresholds = frames["probe_units_thresholds"]
    alpha = 0.05
    n_seeds = classes["seed"].nunique()

    claims = [
        claim_mirror_majority(props, PRIMARY_OBSERVATION, alpha),
        claim_mirror_majority(props, SECONDARY, alpha),
        claim_localised(loc, alpha),
        claim_canonical_in_fields(enr, alpha),
    ]

    # class proportions with and without the teacher's motor input
    summary = summarise(props, "fraction", ["observation", "cls"])
    summary = summary.sort_values(
        ["observation", "cls"],
        key=lambda col: col.map({k: i for i, k in enumerate((*C.OBSERVATIONS, *C.CLASSES))}),
    ).reset_index(drop=True)
    mirror = props[props["cls"] == "mirror"].pivot(
        index="seed", columns="observation", values="fraction_modulated"
    )
    delta = (mirror[SECONDARY] - mirror[PRIMARY_OBSERVATION]).to_numpy()
    moved = trans[(trans["before"] == "motor") & (trans["after"] == "mirror")].set_index("seed")
    motor_before = trans[trans["before"] == "motor"].groupby("seed")["n"].sum().reindex(moved.index)
    moved_n = moved["n"].to_numpy(float)
    moved_frac = moved_n / np.maximum(motor_before.to_numpy(float), 1)
    built_in = pd.DataFrame(
        {
            "seed": mirror.index,
            "mirror_fraction_vision_only": mirror[PRIMARY_OBSERVATION].to_numpy(),
            "mirror_fraction_with_motor": mirror[SECONDARY].to_numpy(),
            "delta": delta,
            "motor_to_mirror": moved_n.astype(int),
            "motor_to_mirror_fraction": moved_frac,
        }
    )

    # congruence (primary observation, by action and by behaviour)
    cg = cong.groupby(["observation", "by", "category"], sort=False)
    cong_table = cg.agg(
        count=("count", "mean"),
        chance=("chance_mean", "mean"),
        fraction=("fraction", "mean"),
        p_max=("p_value", "max"),
    ).reset_index()
    strict = cong[
        (cong["observation"] == PRIMARY_OBSERVATION)
        & (cong["by"] == "action")
        & (cong["category"] == "strictly")
    ]

    # overlap index
    ov = classes.groupby(["observation", "cls"], sort=False)["overlap"]
    ov_table = ov.agg(n_defined="count", median="median", mean="mean").reset_index()
    med = classes[classes["observation"] == PRIMARY_OBSERVATION].groupby("cls")["overlap"].median()

    loc_all = loc[(loc["action"] == "all") & (loc["rf_level"] == RF_LEVEL)]
    loc_wide = loc[loc["action"] == "all"].groupby("rf_level")["share"].mean()
    enr_p = enr[enr["observation"] == PRIMARY_OBSERVATION]
    sweep = (
        thresholds[thresholds["observation"] == PRIMARY_OBSERVATION]
        .groupby("min_effect")[["n_modulated", "mirror_fraction"]]
        .mean()
        .reset_index()
    )

    # interpretation, computed
    c1, _, c2, c3 = claims
    mf_v, mf_o = mirror[PRIMARY_OBSERVATION].to_numpy(), mirror[SECONDARY].to_numpy()
    text1 = (
        f"Without the motor input, {_ci(mf_v)} of the modulated HM units are mirror units "
        f"(mean over {n_seeds} seed(s), 95 % t interval), so the claim that most units are "
        f"mirror-like {'holds' if c1['result'] == 'pass' else 'is not supported'} "
        f"(p = {c1['p_value']:.2g}). Feeding in the teacher's motor command, as the paper's "
        f"recognition does, raises the mirror fraction to {_ci(mf_o)} (change "
        f"{_ci(delta, '+.3f')}): on average {np.mean(moved_n):.0f} units "
        f"({100 * np.mean(moved_frac):.0f} % of the motor-only units) turn from 'motor' to "
        "'mirror', which is overlap the model's recognition builds in by construction."
    )
    lowest = min(RF_LEVELS)
    rf_is_canonical = float(enr_p["frac_rf_is_cls"].mean())
    canonical_in_rf = float(enr_p["frac_cls_in_rf"].mean())
    text2 = (
        f"The recognition-performance difference is "
        f"{'localised' if c2['result'] == 'pass' else 'not localised'} at the active motor "
        f"unit's RF: {100 * loc_all['share'].mean():.0f} % of |r - r1| falls inside it, "
        f"while it holds {100 * loc_all['expected'].mean():.1f} % of the units (enrichment "
        f"{c2['effect_size']:.1f}x, p = {c2['p_value']:.2g}); widening the RF to "
        f"{lowest:g} of the maximal weight raises the share to "
        f"{100 * loc_wide.get(lowest, np.nan):.0f} %, and only "
        f"{100 * loc_all['other_share'].mean():.1f} % falls in the other motor units' RFs. "
        f"Of the modulated units inside the motor RFs, {100 * rf_is_canonical:.0f} % are "
        f"canonical ('motor') units (odds ratio {c3['effect_size']:.3g}, "
        f"p = {c3['p_value']:.2g}, {c3['result']})"
        + (", as the paper says" if rf_is_canonical > 0.5 and c3["result"] == "pass" else "")
        + (
            f"; but the canonical class is wider than the RFs: only "
            f"{100 * canonical_in_rf:.0f} % of canonical units lie inside one."
            if canonical_in_rf < 0.5
            else f"; {100 * canonical_in_rf:.0f} % of canonical units lie inside one."
        )
    )
    strict_frac = strict["fraction"].mean() if len(strict) else np.nan
    strict_chance = (strict["chance_mean"] / strict["n_units"]).mean() if len(strict) else np.nan
    text3 = (
        f"{100 * strict_frac:.0f} % of the mirror units are strictly congruent over actions "
        f"against {100 * strict_chance:.0f} % expected by chance"
        + (
            " (above chance in every seed)"
            if len(strict) and (strict["p_greater"] < alpha).all()
            else ""
        )
        + f". The overlap index is high for mirror units (median "
        f"{med.get('mirror', np.nan):.2f}) and lower for motor units "
        f"({med.get('motor', np.nan):.2f}). Modulation is facilitation only: the sheet's "
        "weights and inputs are non-negative, and suppression below f(0) = 1/65 can never "
        "reach the min_effect threshold."
    )

    claims_frame = pd.DataFrame(claims)
    body = "\n\n".join(
        [
            __doc__.split("\n\n", 1)[1].strip(),
            report.figure(
                "probe_units_map",
                plot_class_map(classes),
                "Unit classes on the HM sheet per seed, without (top) and with (bottom) the "
                "teacher's motor input; motor RFs outlined",
            ),
            report.figure(
                "probe_units_proportions",
                plot_class_proportions(props),
                "Class proportions with and without the teacher's motor input (bars: mean "
                "over seeds; dots: seeds)",
            ),
            report.table("probe_units_proportions", summary),
            report.table("probe_units_motor_input", built_in),
            text1,
            report.table("probe_units_claims", claims_frame),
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
                "Congruence of mirror units over actions and behaviours against the "
                "label-shuffle chance level (diamonds: mean and 95 % range)",
            ),
            report.table("probe_units_congruence", cong_table),
            report.figure(
                "probe_units_overlap",
                plot_overlap(classes),
                "Overlap index (correlation over steps of observation r and execution r2) "
                "per unit, by class",
            ),
            report.table("probe_units_overlap", ov_table),
            text3,
            report.table("probe_units_thresholds", sweep),
            f"Sensitivity to the effect threshold: for min_effect from "
            f"{sweep['min_effect'].min():g} to {sweep['min_effect'].max():g} the mirror "
            f"fraction (vision only, mean over seeds) ranges from "
            f"{sweep['mirror_fraction'].min():.2f} to {sweep['mirror_fraction'].max():.2f}"
            + (
                ", above one half throughout."
                if sweep["mirror_fraction"].min() > 0.5
                else "; below one half for some thresholds."
            ),
        ]
    )
    report.section(NAME, TITLE, body)
    return {
        "claims_probe_units": claims,
        "probe_units": {
            "mirror_fraction_vision_only": mean_ci(mf_v),
            "mirror_fraction_with_motor": mean_ci(mf_o),
            "motor_to_mirror_mean": float(np.mean(moved_n)),
            "localised_share": float(loc_all["share"].mean()),
            "strictly_congruent_fraction": float(strict_frac),
        },
    }


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
