"""Selectivity maps of F5 (the HM area) and F6 (the SOM area), and the SOM's bindings.

Mapped onto a single-unit recording experiment: every HM unit (32 x 32) in observation
(recognition input, with the teacher's motor command), vision only (motor silenced) and
execution (performance step 2, ``r2``), and every SOM unit (24 x 24; graded activation
``-distance``) in observation and execution, is characterised like a recorded neuron's
tuning: its preferred behaviour (word) and preferred motor unit (action: the teacher's in
observation, the produced one in execution), a preference index on baseline-subtracted
means (baseline: every input silent) and the eta-squared of a one-way ANOVA by label on
trial means (behaviour over episodes, action over episode x action means, never over the
autocorrelated steps; Benjamini-Hochberg q over units). The SOM is also labelled the usual
way, by winner hits. Map quality (quantisation and topographic error) is measured on the
SOM inputs the trials produce, and the role of the instruction by removing it from the
performance input. Two of the paper's statements give per-seed quantities for the claims
table: SOM units establish behaviour-specific bindings (the purity of their wins minus its
episode-label-shuffle null mean, in execution and without language in observation), and
neighbouring SOM units are connected to the same motor unit (Fig. 4b: neighbour agreement
of the preferred action minus its null mean, labels shuffled among units preferring the
same behaviour).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

from mirror_analysis.plots.maps import plot_eta_map, plot_preference_map
from mirror_analysis.probing.maps.bindings import (
    action_topography,
    behaviour_purity_test,
    som_preferences,
)
from mirror_analysis.probing.maps.quality import som_quality, winner_stability
from mirror_analysis.probing.maps.selectivity import unit_selectivity
from mirror_analysis.stats.claims import format_estimate, format_interval, interval

from . import registry
from .entry import entry_points
from .probing import cached, probe_config, recording
from .report import Report
from .subjects import Subject
from .table1 import summarise_over_seeds
from .wording import caveat, compared

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("probing", 20)

NAME = "probe_selectivity"
TITLE = "Selectivity maps of F5 (HM) and F6 (SOM)"
#: A unit is called selective for a label when q < ALPHA and eta-squared >= LARGE_ETA
#: (Cohen's "large" effect).
ALPHA = 0.05
LARGE_ETA = 0.14
SOM_CONDITIONS = ("execution", "observation")
FRAMES = ("units", "som", "quality", "stability", "purity", "topography")
RATE = (0.0, 1.0)


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    """The selectivity tables of one subject (each cached, each with a ``seed`` column)."""
    cfg = probe_config(subject)
    net, rec = subject.network, recording(subject)

    def units() -> pd.DataFrame:
        return pd.concat(
            [unit_selectivity(rec, "HM"), unit_selectivity(rec, "SOM")], ignore_index=True
        )

    def som() -> pd.DataFrame:
        return pd.concat([som_preferences(rec, c) for c in SOM_CONDITIONS], ignore_index=True)

    def purity() -> pd.DataFrame:
        rng = subject.rng("probe-selectivity-purity")
        return pd.concat(
            [
                behaviour_purity_test(rec, c, n_permutations=cfg.n_permutations, rng=rng)
                for c in SOM_CONDITIONS
            ],
            ignore_index=True,
        )

    def topography() -> pd.DataFrame:
        rng = subject.rng("probe-selectivity-topography")
        return pd.concat(
            [
                action_topography(
                    som_preferences(rec, c), n_permutations=cfg.n_permutations, rng=rng
                )
                for c in SOM_CONDITIONS
            ],
            ignore_index=True,
        )

    compute: dict[str, Callable[[], pd.DataFrame]] = {
        "units": units,
        "som": som,
        "quality": lambda: som_quality(net, rec),
        "stability": lambda: winner_stability(net, rec),
        "purity": purity,
        "topography": topography,
    }
    return {f"{NAME}_{key}": cached(subject, f"{NAME}-{key}", fn) for key, fn in compute.items()}


# -- the section ----------------------------------------------------------------------------
def selectivity_summary(units: pd.DataFrame) -> pd.DataFrame:
    """Per (area, condition, label): mean eta-squared, preference index and the fraction of
    selective units, each as mean and interval over seeds (all three live in [0, 1]: the
    interval is bounded, :func:`analyses.table1.summarise_over_seeds`)."""
    per_seed = (
        units.assign(selective=(units["q_value"] < ALPHA) & (units["eta_squared"] >= LARGE_ETA))
        .groupby(["seed", "area", "condition", "label"], sort=False)
        .agg(
            eta_squared=("eta_squared", "mean"),
            preference_index=("preference_index", "mean"),
            selective=("selective", "mean"),
        )
        .reset_index()
    )
    keys = ["area", "condition", "label"]
    parts = []
    for value in ("selective", "eta_squared", "preference_index"):
        s = summarise_over_seeds(per_seed, value, keys, bounds=RATE)
        names = {"mean": value, "ci_low": f"{value}_low", "ci_high": f"{value}_high"}
        parts.append(s.rename(columns=names)[[*keys, *names.values()]])
    out = parts[0]
    for p in parts[1:]:
        out = out.merge(p, on=keys)
    return out


def preference_agreement(units: pd.DataFrame, a: str, b: str, label: str) -> pd.DataFrame:
    """Per seed: the fraction of HM units selective in both conditions whose preferred
    ``label`` is the same in both, and that fraction expected from the marginals."""
    rows = []
    hm = units[(units["area"] == "HM") & (units["label"] == label)]
    for seed, part in hm.groupby("seed"):
        values = ["preferred", "q_value", "eta_squared"]
        wide = part.pivot(index="unit", columns="condition", values=values)
        sel = np.ones(len(wide), bool)
        for c in (a, b):
            sel &= (wide[("q_value", c)] < ALPHA).to_numpy()
            sel &= (wide[("eta_squared", c)] >= LARGE_ETA).to_numpy()
        pa, pb = wide[("preferred", a)][sel], wide[("preferred", b)][sel]
        if not sel.any():
            continue
        chance = sum(np.mean(pa == lv) * np.mean(pb == lv) for lv in np.unique([*pa, *pb]))
        rows.append(
            {
                "seed": seed,
                "label": label,
                "conditions": f"{a} vs {b}",
                "n_units": int(sel.sum()),
                "agreement": float(np.mean(pa.to_numpy() == pb.to_numpy())),
                "chance": float(chance),
            }
        )
    return pd.DataFrame(rows)


def test_summary(purity: pd.DataFrame, topography: pd.DataFrame) -> pd.DataFrame:
    """The permutation tests per (test, condition, units), over seeds: mean observed value,
    mean null mean and 95th percentile, the largest per-seed p and the mean z."""
    tests = pd.concat(
        [
            purity.assign(test="behaviour purity", units="all"),
            topography.assign(test="action neighbour agreement"),
        ],
        ignore_index=True,
    )
    return (
        tests.groupby(["test", "condition", "units"], sort=False)
        .agg(
            observed=("observed", "mean"),
            null_mean=("null_mean", "mean"),
            null_q95=("null_q95", "mean"),
            max_p=("p_value", "max"),
            mean_z=("z", "mean"),
            n_seeds=("seed", "nunique"),
        )
        .reset_index()
    )


def claim_values(purity: pd.DataFrame, topography: pd.DataFrame) -> pd.DataFrame:
    """The per-seed values of this section's registry entries (long form ``claim, seed,
    value``): the behaviour purity of the SOM units' wins minus its episode-label-shuffle
    null mean in execution (``som_bindings``; the word is part of the SOM input there) and in
    observation (``som_bindings_observation``; no language input), and the neighbour
    agreement of the SOM units' preferred produced action minus its within-behaviour
    shuffle null mean (``som_topography``, execution, all labelled units). NaN for a seed
    whose statistic is undefined."""
    top = topography[topography["units"] == "all"]
    sources = {
        "som_bindings": purity[purity["condition"] == "execution"],
        "som_bindings_observation": purity[purity["condition"] == "observation"],
        "som_topography": top[top["condition"] == "execution"],
    }
    seeds = sorted(int(s) for s in pd.concat([purity["seed"], topography["seed"]]).unique())
    rows = []
    for key, part in sources.items():
        excess = (part["observed"] - part["null_mean"]).groupby(part["seed"]).mean()
        rows.extend(
            {"claim": key, "seed": seed, "value": float(excess.get(seed, np.nan))} for seed in seeds
        )
    return pd.DataFrame(rows, columns=["claim", "seed", "value"])


def _effect(values: pd.DataFrame, key: str) -> str:
    return format_interval(values.loc[values["claim"] == key, "value"], fmt="+.2f")


def _fraction(summary: pd.DataFrame, area: str, condition: str, label: str, col: str) -> float:
    row = summary[
        (summary["area"] == area)
        & (summary["condition"] == condition)
        & (summary["label"] == label)
    ]
    return float(row[col].iloc[0]) if len(row) else float("nan")


def _difference(per_seed: pd.Series, what: str, more: str, less: str) -> str:
    """The per-seed difference ``what`` of two shares in percentage points (mean and
    interval over seeds) and how far the seeds carry it (:func:`analyses.wording.compared`)."""
    x = 100 * per_seed.dropna().to_numpy(float)
    mean, low, high = interval(x)
    points = format_estimate(mean, low, high, "+.0f") + " percentage points"
    if x.size > 1:
        points += ", the mean [95 % interval] of the per-seed differences"
    return f"{what} {points}: {compared(x.size, mean, low, high, more, less)}"


def interpretation(
    summary: pd.DataFrame,
    agreement: pd.DataFrame,
    purity: pd.DataFrame,
    topography: pd.DataFrame,
    stability: pd.DataFrame,
    values: pd.DataFrame,
    units: pd.DataFrame,
) -> str:
    """The section's reading of its numbers, as far as the seeds carry it (``agreement``:
    :func:`preference_agreement` per seed)."""
    n = int(units["seed"].nunique())
    hm = {
        c: _fraction(summary, "HM", c, "behaviour", "selective")
        for c in ("observation", "vision_only", "execution")
    }
    act = {
        c: _fraction(summary, "HM", c, "action", "selective")
        for c in ("observation", "vision_only", "execution")
    }
    hm_units = units[(units["area"] == "HM") & (units["label"] == "action")]
    selective = (
        hm_units.assign(
            selective=(hm_units["q_value"] < ALPHA) & (hm_units["eta_squared"] >= LARGE_ETA)
        )
        .groupby(["seed", "condition"])["selective"]
        .mean()
        .unstack()
    )
    cost = _difference(
        selective["observation"] - selective["vision_only"],
        "observation minus vision alone",
        "fewer units are action-selective without the teacher's motor input",
        "more units are action-selective without the teacher's motor input",
    )
    lines = [
        f"On the HM sheet {hm['execution']:.0%} of the units are strongly behaviour-selective "
        f"in execution, {hm['observation']:.0%} in observation and {hm['vision_only']:.0%} "
        f"with vision alone (q < {ALPHA}, eta-squared >= {LARGE_ETA}; "
        f"{'this seed' if n < 2 else f'means over {n} seeds'}); for the motor unit the "
        f"fractions are {act['execution']:.0%}, {act['observation']:.0%} and "
        f"{act['vision_only']:.0%} ({cost})."
    ]
    if not agreement.empty and (agreement["label"] == "behaviour").any():
        rows = agreement[agreement["label"] == "behaviour"]
        by_seed = rows.set_index("seed")
        excess = _difference(
            by_seed["agreement"] - by_seed["chance"],
            "agreement minus chance",
            "the preferences agree more often than chance"
            + (", a mirror-like congruence" if n > 1 else ""),
            "the preferences agree less often than chance",
        )
        lines.append(
            f"Units selective in both observation and execution prefer the same behaviour in "
            f"{rows['agreement'].mean():.0%} of cases (chance from the marginals "
            f"{rows['chance'].mean():.0%}; {excess})."
        )
    pur = purity.groupby("condition")[["observed", "null_mean"]].mean()
    top = (
        topography[topography["units"] == "all"]
        .groupby("condition")[["observed", "null_mean"]]
        .mean()
    )
    lines.append(
        "The share of a SOM unit's wins that fall in its most frequent behaviour, averaged "
        f"over the units that win, is {pur.loc['execution', 'observed']:.2f} in execution "
        f"(episode-shuffle null mean {pur.loc['execution', 'null_mean']:.2f}; excess "
        f"{_effect(values, 'som_bindings')}) and {pur.loc['observation', 'observed']:.2f} in "
        f"observation without any language (null mean "
        f"{pur.loc['observation', 'null_mean']:.2f}; excess "
        f"{_effect(values, 'som_bindings_observation')}). Neighbouring SOM units share "
        f"their produced action in {top.loc['execution', 'observed']:.0%} of neighbour pairs "
        f"against {top.loc['execution', 'null_mean']:.0%} on average under the "
        f"within-behaviour shuffle (excess {_effect(values, 'som_topography')}). "
        + (
            "Excesses are this seed's statistic minus its null mean"
            if n < 2
            else f"Excesses are the mean over {n} seeds [95 % interval] of each seed's "
            "statistic minus its null mean"
        )
        + "; they are tested over seeds in the claims table."
    )
    st = stability[stability["measure"].isin(["same_winner", "same_action"])]
    per_seed = st.pivot_table(index=["seed", "behaviour"], columns="measure", values="value")
    st = per_seed.groupby("behaviour").mean()
    same = st["same_action"].drop("all", errors="ignore").sort_values()
    text = (
        f"Without the instruction the SOM winner stays the same in "
        f"{st.loc['all', 'same_winner']:.0%} of execution steps and the action in "
        f"{st.loc['all', 'same_action']:.0%} ({'this seed' if n < 2 else f'means over {n} seeds'}"
        f"); {same.index[0]!r} keeps its action least often ({same.iloc[0]:.0%})"
    )
    if len(same) > 1:
        actions = per_seed["same_action"].unstack("behaviour")
        first, second = same.index[0], same.index[1]
        text += "; " + _difference(
            actions[second] - actions[first],
            f"{second!r} minus {first!r}",
            f"{first!r} depends most on the word",
            f"{second!r} depends more on the word",
        )
    lines.append(text + ".")
    return " ".join([*lines, caveat(n)]).strip()


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    units = frames[f"{NAME}_units"]
    som = frames[f"{NAME}_som"]
    quality, stability = frames[f"{NAME}_quality"], frames[f"{NAME}_stability"]
    purity, topography = frames[f"{NAME}_purity"], frames[f"{NAME}_topography"]
    first = int(units["seed"].min())
    summary = selectivity_summary(units)
    agreement_seeds = pd.concat(
        [
            preference_agreement(units, "observation", "execution", label)
            for label in ("behaviour", "action")
        ],
        ignore_index=True,
    )
    agreement = (
        agreement_seeds.groupby(["label", "conditions"], sort=False)[
            ["n_units", "agreement", "chance"]
        ]
        .mean()
        .reset_index()
    )
    som_used = som[som["n_wins"] > 0]
    som_table = pd.concat(
        [
            summarise_over_seeds(som_used, value, ["condition"], bounds=RATE).assign(measure=value)
            for value in ("behaviour_purity", "action_purity")
        ]
        + [
            summarise_over_seeds(
                som_used.groupby(["seed", "condition"]).size().rename("used_units").reset_index(),
                "used_units",
                ["condition"],
            ).assign(measure="used_units")
        ],
        ignore_index=True,
    )
    quality_table = pd.concat(
        [
            summarise_over_seeds(
                quality, value, ["condition"], bounds=RATE if value == "topographic_error" else None
            ).assign(measure=value)
            for value in ("quantisation_error", "qe_language", "qe_hidden", "topographic_error")
        ],
        ignore_index=True,
    )
    stability_table = summarise_over_seeds(
        stability, "value", ["behaviour", "measure"], bounds=RATE
    )
    tests = test_summary(purity, topography)
    values = claim_values(purity, topography)
    hm = units[units["area"] == "HM"]
    sm = units[units["area"] == "SOM"]
    som_first = som[som["seed"] == first]
    body = "\n\n".join(
        [
            (__doc__ or "").split("\n\n", 1)[1].strip(),
            report.figure(
                "probe_selectivity_hm_behaviour",
                plot_preference_map(hm, label="behaviour", seed=first),
                f"HM sheet (F5), seed {first}, one panel per condition: each unit's preferred "
                "behaviour (colour: the largest mean response over the episodes) and its "
                "preference index (opacity: (R_pref - mean R_other) / (R_pref + mean "
                "R_other), R a behaviour's mean response above the null input; 0 equal "
                "responses, 1 a response to one behaviour only; key at the right)",
            ),
            report.figure(
                "probe_selectivity_hm_action",
                plot_preference_map(hm, label="action", seed=first),
                f"HM sheet (F5), seed {first}: each unit's preferred action (colour; the "
                "teacher's action in observation and vision only, the produced action in "
                "execution) and its preference index (opacity, defined as in the figure "
                "above, over the episode x action means)",
            ),
            report.figure(
                "probe_selectivity_hm_eta",
                plot_eta_map(hm, label="behaviour", seed=first),
                f"HM sheet, seed {first}: eta squared of behaviour, the share of the "
                "variance of each unit's episode-mean responses that lies between the three "
                "behaviours (one-way ANOVA; 0 none, 1 all); grey: undefined (no variance)",
            ),
            report.table("probe_selectivity_summary", summary),
            report.table("probe_selectivity_agreement", agreement),
            report.figure(
                "probe_selectivity_som_behaviour",
                plot_preference_map(som_first, label="behaviour", seed=first),
                f"SOM sheet (F6), seed {first}: the usual labelling by winner hits, each "
                "unit's preferred behaviour (colour: the behaviour it wins most for) and its "
                "index (opacity: (n_pref - mean n_other) / (n_pref + mean n_other), n the "
                "wins per behaviour); white units never win",
            ),
            report.figure(
                "probe_selectivity_som_action",
                plot_preference_map(som_first, label="action", seed=first),
                f"SOM sheet (F6), seed {first}: preferred action by winner hits (colour: the "
                "action at the steps it wins most; opacity: its index, as in the figure "
                "above); white units never win",
            ),
            report.figure(
                "probe_selectivity_som_eta",
                plot_eta_map(sm, label="behaviour", seed=first),
                f"SOM sheet, seed {first}: eta squared of behaviour (as for the HM sheet) on "
                "the graded activation -distance (the negative distance of a unit's weights "
                "to the input); grey: undefined",
            ),
            report.table("probe_selectivity_som", som_table),
            report.table("probe_selectivity_quality", quality_table),
            report.table("probe_selectivity_stability", stability_table),
            report.table("probe_selectivity_tests", tests),
            interpretation(summary, agreement_seeds, purity, topography, stability, values, units),
        ]
    )
    report.section(NAME, TITLE, body)
    return {
        f"claim_values_{NAME}": registry.section_values(NAME, values),
        "probe_selectivity_summary": summary.to_dict(orient="records"),
        "probe_selectivity_quality": quality_table.to_dict(orient="records"),
        "probe_selectivity_stability": stability_table.to_dict(orient="records"),
    }


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
