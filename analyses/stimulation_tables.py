"""The stimulation section across seeds: per-seed means, its tables and its interpretation.

Means over the sets of a kind per seed (:func:`per_seed_means`), the mirror units' rates
per seed, the direct path against the SOM loop, the classes and fields of the stimulated
units, the readable table of the rates and the prose that reads them, each over seeds with
its 95 % interval (:func:`effect`). The experiment is :mod:`analyses.probe_stimulation`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mirror_analysis.probing.stimulation import (
    MEASURES,
    SITE_LABELS,
)
from mirror_analysis.stats.claims import format_estimate, interval

from .wording import of_seeds, over_seeds

RATE = (0.0, 1.0)


def per_seed_means(curves: pd.DataFrame) -> pd.DataFrame:
    """Means over the sets of a kind (motor fields, random repeats): one row per seed."""
    keys = ["seed", "kind", "mode", "site", "context", "dose"]
    return curves.groupby(keys, sort=True, observed=True)[list(MEASURES)].mean().reset_index()


def rows_at(
    means: pd.DataFrame, kind: str, site: str, context: str, dose: float, mode: str = "current"
) -> pd.DataFrame:
    """The per-seed means of one kind, mode, site, context and dose, indexed by seed."""
    rows = means[
        (means["kind"] == kind)
        & (means["mode"] == mode)
        & (means["site"] == site)
        & (means["context"] == context)
        & np.isclose(means["dose"], dose)
    ]
    return rows.set_index("seed")


def mirror_per_seed(curves: pd.DataFrame) -> pd.DataFrame:
    """Per seed and context, the visually related mirror units' action-change rate at the top
    current dose at step 1, step 2 and both steps, and the sham's (both steps, dose 0)."""
    cur = curves[(curves["mode"] == "current") & (curves["kind"] == "mirror_all")]
    if cur.empty:
        return pd.DataFrame(columns=["seed", "context", "units"])
    top, sham = float(cur["dose"].max()), float(cur["dose"].min())
    at = cur[np.isclose(cur["dose"], top)]
    wide = at.pivot_table(
        index=["seed", "context"], columns="site", values="action_change", aggfunc="mean"
    )
    wide = wide.reindex(columns=["HM.r1", "HM.r2", "HM.both"])
    wide.columns = [SITE_LABELS[s] for s in wide.columns]
    shams = (
        cur[np.isclose(cur["dose"], sham) & (cur["site"] == "HM.both")]
        .set_index(["seed", "context"])["action_change"]
        .rename("sham (both steps, dose 0)")
    )
    n = at.groupby(["seed", "context"])["n_units"].first().rename("units")
    return pd.concat([n, wide, shams], axis=1).reset_index()


def direct_vs_loop(means: pd.DataFrame, top: float) -> pd.DataFrame:
    """Motor change per unit dose at the top current dose: each site, and the direct path's
    share of the tonic stimulation, per seed and set kind (trial states)."""
    parts = []
    for path, site, col in (
        ("direct path (step 2 only)", "HM.r2", "motor_change"),
        ("loop (step 1 only)", "HM.r1", "motor_change"),
        ("tonic (both steps)", "HM.both", "motor_change"),
        ("tonic: its direct share", "HM.both", "direct_motor_change"),
    ):
        rows = means[
            (means["mode"] == "current")
            & (means["site"] == site)
            & (means["context"] == "trials")
            & np.isclose(means["dose"], top)
        ]
        parts.append(
            pd.DataFrame(
                {
                    "seed": rows["seed"],
                    "kind": rows["kind"],
                    "path": path,
                    "per_dose": rows[col] / top,
                }
            )
        )
    return pd.concat(parts, ignore_index=True)


def effect(
    values: pd.Series | np.ndarray,
    bounds: tuple[float, float] | None = RATE,
    *,
    percent: bool = True,
) -> str:
    """'mean [low, high]' over seeds, the 95 % interval of
    :func:`mirror_analysis.stats.claims.interval` (bounded for a rate, Student-t for
    ``bounds=None``), in percent or to two decimals; only the mean with one seed (the
    sentence says once what its numbers are: :func:`analyses.wording.over_seeds`)."""
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return "undefined"
    return format_estimate(*interval(x, bounds), fmt=".1%" if percent else ".2f")


def classes_and_fields(units: pd.DataFrame) -> pd.DataFrame:
    """Per seed, the mirror and canonical units inside and outside the motor fields."""
    rows = []
    for seed, u in units.groupby("seed", sort=True):
        field = u["in_field"].to_numpy(bool)
        mirror = (u["cls"] == "mirror").to_numpy()
        canonical = (u["cls"] == "canonical").to_numpy()
        rows.append(
            {
                "seed": seed,
                "units in a motor field": int(field.sum()),
                "mirror outside the fields (stimulated)": int((mirror & ~field).sum()),
                "mirror in a field": int((mirror & field).sum()),
                "canonical in a field": int((canonical & field).sum()),
                "canonical outside the fields": int((canonical & ~field).sum()),
            }
        )
    return pd.DataFrame(rows)


def readable(table: pd.DataFrame) -> pd.DataFrame:
    """The top-dose summary (long: one row per kind, mode, site, context and measure) as one
    row per kind, mode, site and context with 'mean [low, high]' per measure; currents
    before clamps."""
    keys = ["kind", "mode", "site", "context"]
    cell = table.assign(
        text=[
            ""
            if not np.isfinite(m)
            else f"{m:.3f} [{lo:.3f}, {hi:.3f}]"
            if np.isfinite(lo)
            else f"{m:.3f}"
            for m, lo, hi in zip(table["mean"], table["ci_low"], table["ci_high"], strict=True)
        ]
    )
    wide = cell.pivot_table(index=keys, columns="measure", values="text", aggfunc="first")
    wide = wide.reindex(columns=["target_rate", "action_change", "winner_change"]).reset_index()
    wide = wide.rename(
        columns={
            "target_rate": "evoked-action rate",
            "action_change": "action-change rate",
            "winner_change": "SOM winner-change rate",
        }
    )
    order = {"current": 0, "clamp": 1}
    return wide.sort_values(
        ["kind", "mode", "site", "context"], key=lambda c: c.map(order) if c.name == "mode" else c
    ).reset_index(drop=True)


def interpretation(means: pd.DataFrame, values: pd.DataFrame, thresholds: pd.DataFrame) -> str:
    top = float(means.loc[means["mode"] == "current", "dose"].max())
    sham = float(means.loc[means["mode"] == "current", "dose"].min())
    n = int(means["seed"].nunique())

    def col(kind: str, site: str, context: str, name: str, dose: float = top) -> pd.Series:
        return rows_at(means, kind, site, context, dose)[name]

    def claim(key: str) -> pd.Series:
        return values.loc[values["claim"] == key, "value"]

    def threshold(kind: str) -> str:
        th = thresholds[
            (thresholds["kind"] == kind)
            & (thresholds["site"] == "HM.both")
            & (thresholds["context"] == "trials")
        ]
        reached = th[th["status"] == "reached"]["threshold"]
        if len(reached):
            at = "a current of" if len(reached) == 1 else "a median current of"
            return (
                f"the threshold (evoked-action rate 50 %) is reached in "
                f"{of_seeds(len(reached), len(th))}, at {at} {reached.median():.2f}"
            )
        return "the threshold (evoked-action rate 50 %) is not reached within the doses in " + (
            "this seed" if len(th) == 1 else f"any of the {len(th)} seeds"
        )

    def field(states: str) -> str:
        return (
            "Current into every unit of a motor field (the positive control, whatever the "
            "units' classes) evokes the field's action in "
            f"{effect(col('field', 'HM.both', 'trials', 'target_rate'))} of {states}; "
            f"{threshold('field')}."
        )

    eligible = "the trial states whose unstimulated action is another"
    if col("canonical", "HM.both", "trials", "target_rate").notna().any():
        first = (
            f"At the top current ({top:g}, both steps; rates: {over_seeds(n)}) the paper's "
            "canonical sets (the units of each motor field) evoke their motor unit's action "
            f"in {effect(col('canonical', 'HM.both', 'trials', 'target_rate'))} of {eligible}, "
            "and size-matched visually related "
            f"mirror sets in {effect(col('mirror', 'HM.both', 'trials', 'target_rate'))} "
            "(their difference is tested in the claims table as stim_canonical_vs_mirror); "
            f"for the canonical sets {threshold('canonical')}. {field('those states')}"
        )
    else:
        first = (
            "No seed has a canonical unit inside a motor field (table above), so there are no "
            "canonical sets and no mirror sets matched to them: 'stim_canonical_vs_mirror' "
            f"and 'stim_involuntary' have no value. At the top current ({top:g}, both steps; "
            f"rates: {over_seeds(n)}): {field(eligible)}"
        )
    step2 = col("mirror_all", "HM.r2", "trials", "action_change") - col(
        "mirror_all", "HM.r2", "trials", "action_change", sham
    )
    second = (
        "Current into all visually related mirror units at once changes the action, minus "
        f"the sham, in {effect(claim('stim_mirror_no_action'), None)} of the trial states "
        f"with both steps, {effect(claim('stim_mirror_no_action_step1'), None)} with step 1 "
        f"alone (the SOM winner changes in "
        f"{effect(col('mirror_all', 'HM.r1', 'trials', 'winner_change'))}) and "
        f"{effect(step2, None)} with step 2 alone; "
        f"in the resting network, {effect(claim('stim_mirror_no_action_resting'), None)} "
        "with both steps (per seed and step in the table above). The 'no motor action' "
        "claims are equivalence tests with a 0.05 margin, tested in the claims table."
    )
    return " ".join([first, second])
