"""Population analyses: do observation and execution share one population code?

The paper finds the activation patterns of recognition and performance "very similar",
which "suggests that most neurons display mirror neuron properties" (sec. 3). Three
population measures of a physiology experiment ask this of the HM area (F5: ``HM.r`` in
observation and vision only, ``HM.r2`` in execution) and the SOM area (F6: ``-distance``):
cross-condition decoding of the behaviour and of the action (PCA + shrinkage LDA,
cross-validated over whole episodes, trained on one condition and tested on the held-out
episodes of every condition; chance by label permutation), representational similarity
(Kriegeskorte et al. 2008: RDMs of the (behaviour, action) cells compared by Spearman's rho
against a cell-permutation null, and, because both conditions present the same visual
states, by the partial Spearman correlation with the RDM of the vision code partialled
out) and subspace alignment (Elsayed et al. 2016: the share of one condition's variance
captured by another's top-k principal subspace, against random subspaces drawn from the
data covariance, with the split-half alignment of the condition itself as the ceiling).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

from mirror_analysis.plots.population import plot_alignment, plot_decoding, plot_rdms
from mirror_analysis.probing.population.decoding import cross_decoding
from mirror_analysis.probing.population.rsa import condition_rdms, rdm_similarity
from mirror_analysis.probing.population.subspaces import subspace_alignment
from mirror_analysis.stats.claims import format_estimate, format_interval, interval

from . import registry
from .entry import entry_points
from .probing import cached, probe_config, recording
from .report import Report
from .subjects import Subject
from .table1 import summarise_over_seeds
from .wording import caveat, compared, over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("probing", 30)

NAME = "probe_population"
TITLE = "Population analyses: decoding, representational similarity, subspaces"
AREAS = ("HM", "SOM")
#: Settings the paper leaves open (docs/probe_population.md).
N_SPLITS = 5
N_COMPONENTS_DECODING = 50
N_COMPONENTS_ALIGNMENT = 10
MIN_CELL_STEPS = 5
FRAMES = ("decoding", "rdms", "rsa", "alignment")
RATE = (0.0, 1.0)
#: Correlations live in [-1, 1]: their intervals over seeds stay inside.
CORRELATION = (-1.0, 1.0)
#: The compared pair of the claims: performance (execution) against recognition.
CLAIM_PAIR = ("execution", "observation")


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    """The population tables of one subject (each cached, each with a ``seed`` column)."""
    n_perm = probe_config(subject).n_permutations
    rec = recording(subject)
    codes = subject.network.config.codes

    def streams(name: str) -> list[np.random.Generator]:
        # one independent child stream per area, the same whichever tables are cached
        return subject.rng(f"probe-population-{name}").spawn(len(AREAS))

    def decoding() -> pd.DataFrame:
        return pd.concat(
            [
                cross_decoding(
                    rec,
                    area,
                    n_splits=N_SPLITS,
                    n_components=N_COMPONENTS_DECODING,
                    n_permutations=n_perm,
                    rng=rng,
                )
                for area, rng in zip(AREAS, streams("decoding"), strict=True)
            ],
            ignore_index=True,
        )

    def rdms() -> pd.DataFrame:
        return pd.concat(
            [condition_rdms(rec, area, min_steps=MIN_CELL_STEPS, codes=codes) for area in AREAS],
            ignore_index=True,
        )

    def rsa() -> pd.DataFrame:
        table = tables["rdms"]()
        return pd.concat(
            [
                rdm_similarity(table[table["area"] == area], n_permutations=n_perm, rng=rng)
                for area, rng in zip(AREAS, streams("rsa"), strict=True)
            ],
            ignore_index=True,
        )

    def alignment() -> pd.DataFrame:
        return pd.concat(
            [
                subspace_alignment(
                    rec, area, n_components=N_COMPONENTS_ALIGNMENT, n_permutations=n_perm, rng=rng
                )
                for area, rng in zip(AREAS, streams("alignment"), strict=True)
            ],
            ignore_index=True,
        )

    compute: dict[str, Callable[[], pd.DataFrame]] = {
        "decoding": decoding,
        "rdms": rdms,
        "rsa": rsa,
        "alignment": alignment,
    }
    tables = {
        key: (lambda k=key, fn=fn: cached(subject, f"{NAME}-{k}", fn))
        for key, fn in compute.items()
    }
    return {f"{NAME}_{key}": get() for key, get in tables.items()}


# -- the section ----------------------------------------------------------------------------
def decoding_summary(decoding: pd.DataFrame) -> pd.DataFrame:
    """Accuracy and chance per (area, target, train, test) over seeds, with the transfer
    ratio (transfer accuracy / the test condition's within-condition accuracy)."""
    keys = ["area", "target", "train_condition", "test_condition"]
    on = ["seed", "area", "target", "test_condition"]
    within = decoding[decoding["kind"] == "within"].set_index(on)["accuracy"]
    d = decoding.join(within.rename("within_accuracy"), on=on)
    d = d.assign(transfer_ratio=d["accuracy"] / d["within_accuracy"])
    acc = summarise_over_seeds(d, "accuracy", keys, bounds=RATE)
    out = acc[[*keys, "mean", "ci_low", "ci_high"]].rename(columns={"mean": "accuracy"})
    extra = (
        d.groupby(keys, sort=True)
        .agg(
            chance=("chance_mean", "mean"),
            chance_q95=("chance_q95", "mean"),
            transfer_ratio=("transfer_ratio", "mean"),
            max_p=("p_value", "max"),
        )
        .reset_index()
    )
    return out.merge(extra, on=keys)


def claim_values(rsa: pd.DataFrame) -> pd.DataFrame:
    """The per-seed values of this section's registry entries (long form ``claim, seed,
    value``): execution against observation, ``rsa_hm`` / ``rsa_som`` the partial Spearman
    correlation with the vision code partialled out, ``rsa_hm_raw`` the raw rho minus its
    cell-permutation null mean. A seed without the pair has NaN values."""
    pair = rsa[(rsa["condition_a"] == CLAIM_PAIR[0]) & (rsa["condition_b"] == CLAIM_PAIR[1])]
    pair = pair.assign(raw_excess=pair["spearman"] - pair["null_mean"])
    seeds = sorted(int(s) for s in rsa["seed"].unique())
    rows = []
    for key, area, column in (
        ("rsa_hm", "HM", "partial_spearman"),
        ("rsa_som", "SOM", "partial_spearman"),
        ("rsa_hm_raw", "HM", "raw_excess"),
    ):
        per_seed = pair[pair["area"] == area].set_index("seed")[column]
        rows.extend(
            {"claim": key, "seed": seed, "value": float(per_seed.get(seed, np.nan))}
            for seed in seeds
        )
    return pd.DataFrame(rows, columns=["claim", "seed", "value"])


def rsa_summary(rsa: pd.DataFrame) -> pd.DataFrame:
    """Per (area, condition pair) over seeds: the raw rho, the partial rho with the vision
    code partialled out and each condition's rho with its vision RDM (mean and interval,
    bounded to [-1, 1]), the null's 95th percentile, the largest per-seed p and the cells."""
    keys = ["area", "condition_a", "condition_b"]
    out = None
    for value in ("spearman", "partial_spearman", "vision_a", "vision_b"):
        s = summarise_over_seeds(rsa, value, keys, bounds=CORRELATION)
        names = {"mean": value, "ci_low": f"{value}_low", "ci_high": f"{value}_high"}
        part = s.rename(columns=names)[[*keys, *names.values()]]
        out = part if out is None else out.merge(part, on=keys, how="outer")
    extra = (
        rsa.groupby(keys)
        .agg(
            null_mean=("null_mean", "mean"),
            null_q95=("null_q95", "mean"),
            max_p=("p_value", "max"),
            n_cells=("n_cells", "mean"),
            n_seeds=("seed", "nunique"),
        )
        .reset_index()
    )
    return out.merge(extra, on=keys)


def _effect(values: pd.Series, bounds: tuple[float, float] | None = None) -> str:
    return format_interval(values, bounds)


def _accuracy(dec: pd.DataFrame, target: str, train: str, test: str, area: str = "HM") -> float:
    row = dec[
        (dec["area"] == area)
        & (dec["target"] == target)
        & (dec["train_condition"] == train)
        & (dec["test_condition"] == test)
    ]
    return float(row["accuracy"].iloc[0]) if len(row) else float("nan")


def _transfer_gap(decoding: pd.DataFrame, target: str) -> str:
    """Execution-trained HM decoding of ``target``: transfer to observation minus transfer
    to vision alone, per seed, in percentage points, and how far the seeds carry it."""
    d = decoding[
        (decoding["area"] == "HM")
        & (decoding["target"] == target)
        & (decoding["train_condition"] == "execution")
    ]
    acc = d.groupby(["seed", "test_condition"])["accuracy"].mean().unstack()
    if not {"observation", "vision_only"} <= set(acc.columns):
        return ""
    x = 100 * (acc["observation"] - acc["vision_only"]).dropna().to_numpy(float)
    mean, low, high = interval(x)
    text = f"; observation minus vision alone {format_estimate(mean, low, high, '+.0f')}"
    if x.size > 1:
        text += " percentage points, the mean [95 % interval] of the per-seed differences"
    else:
        text += " percentage points"
    return (
        text
        + ": "
        + compared(
            x.size,
            mean,
            low,
            high,
            "the transfer to observation, which has the teacher's motor input, exceeds that "
            "to vision alone",
            "the transfer to vision alone exceeds that to observation",
        )
    )


def interpretation(
    dec: pd.DataFrame, rsa: pd.DataFrame, alignment: pd.DataFrame, decoding: pd.DataFrame
) -> str:
    """The section's reading of its numbers, as far as the seeds carry it (``decoding``: the
    per-seed decoding frame)."""
    n = int(decoding["seed"].nunique())
    lines = []
    for target in ("behaviour", "action"):
        within = _accuracy(dec, target, "execution", "execution")
        e2o = _accuracy(dec, target, "execution", "observation")
        e2v = _accuracy(dec, target, "execution", "vision_only")
        o2e = _accuracy(dec, target, "observation", "execution")
        article = "An" if target[0] in "aeiou" else "A"
        lines.append(
            f"{article} {target} decoder trained on HM execution activity reaches {within:.0%} "
            f"within execution and transfers to observation at {e2o:.0%} (observation to "
            f"execution {o2e:.0%}) and to vision alone at {e2v:.0%} ("
            + ("this seed" if n < 2 else f"means over {n} seeds")
            + _transfer_gap(decoding, target)
            + ")."
        )
    r = rsa[(rsa["condition_a"] == CLAIM_PAIR[0]) & (rsa["condition_b"] == CLAIM_PAIR[1])]
    parts = []
    for area in AREAS:
        part = r[r["area"] == area]
        if part.empty:
            continue
        parts.append(
            f"on the {area} area rho = {_effect(part['spearman'], CORRELATION)} "
            f"(cell-permutation null mean {part['null_mean'].mean():.2f}), with the vision "
            f"code partialled out {_effect(part['partial_spearman'], CORRELATION)}, each "
            f"RDM against its vision RDM {_effect(part['vision_a'], CORRELATION)} "
            f"(execution) and {_effect(part['vision_b'], CORRELATION)} (observation)"
        )
    if parts:
        lines.append(
            "Both conditions present the same visual states, so their RDMs can share the "
            "vision code's geometry, which the partial correlation removes. Execution against "
            f"observation ({over_seeds(n)}): "
            + "; ".join(parts)
            + ". The partial correlations (rsa_hm, rsa_som) and the raw rho minus its null "
            "(rsa_hm_raw) are tested in the claims table."
        )
    al = (
        alignment[(alignment["area"] == "HM")]
        .groupby(["condition", "subspace"])[["alignment", "null_q95", "within"]]
        .mean()
    )
    if ("observation", "execution") in al.index:
        o = al.loc[("observation", "execution")]
        v = (
            al.loc[("vision_only", "execution")]
            if ("vision_only", "execution") in al.index
            else None
        )
        k = N_COMPONENTS_ALIGNMENT
        text = (
            f"Execution's top-{k} HM subspace captures {o['alignment']:.0%} of the observation "
            f"activity's variance that its own top-{k} subspace captures (the alignment index; "
            f"random subspaces: 95th percentile {o['null_q95']:.0%}; split-half ceiling "
            f"{o['within']:.0%})"
        )
        if v is not None:
            text += (
                f", {v['alignment']:.0%} of the vision-only activity's (random 95th percentile "
                f"{v['null_q95']:.0%})"
            )
        lines.append(text + (" (this seed)." if n < 2 else f" (means over {n} seeds)."))
    return " ".join([*lines, caveat(n)]).strip()


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    decoding = frames[f"{NAME}_decoding"]
    rdms, rsa = frames[f"{NAME}_rdms"], frames[f"{NAME}_rsa"]
    alignment = frames[f"{NAME}_alignment"]
    dec = decoding_summary(decoding)
    rsa_table = rsa_summary(rsa)
    align_table = (
        alignment.groupby(["area", "condition", "subspace"], sort=False)
        .agg(
            alignment=("alignment", "mean"),
            null_mean=("null_mean", "mean"),
            null_q95=("null_q95", "mean"),
            within=("within", "mean"),
            variance_explained=("variance_explained", "mean"),
            max_p=("p_value", "max"),
        )
        .reset_index()
    )
    values = claim_values(rsa)
    body = "\n\n".join(
        [
            (__doc__ or "").split("\n\n", 1)[1].strip(),
            report.figure(
                "probe_population_decoding_hm",
                plot_decoding(decoding, area="HM"),
                "HM area: accuracy of decoding the behaviour (left) and the action (right) "
                "from the population's activation, a decoder (PCA, then shrinkage LDA) "
                "trained on one condition (colours) and tested on the held-out episodes of "
                "each condition (groups; cross-validated over whole episodes). Bars: "
                + (
                    "the seed's accuracy"
                    if decoding["seed"].nunique() < 2
                    else f"mean over {decoding['seed'].nunique()} seeds, dots: the seeds"
                )
                + "; black tick: chance, the mean accuracy against permuted labels; dotted "
                "grey tick: its 95th percentile",
            ),
            report.figure(
                "probe_population_decoding_som",
                plot_decoding(decoding, area="SOM"),
                "SOM area: the same decoding from the SOM's graded activation -distance "
                "(the negative distance of each unit's weights to its input); bars, dots and "
                "ticks as in the figure above",
            ),
            report.table("probe_population_decoding", dec),
            report.figure(
                "probe_population_rdms_hm",
                plot_rdms(rdms, area="HM"),
                "HM area: representational dissimilarity matrices of the (behaviour, action) "
                "cells (behaviour/action, e.g. go/forward), one per condition: the "
                "dissimilarity 1 - Pearson r between two cells' mean population activations "
                "(0 identical, 1 uncorrelated, 2 anticorrelated; "
                + (
                    "one seed"
                    if rdms["seed"].nunique() < 2
                    else f"mean over {rdms['seed'].nunique()} seeds"
                )
                + "). Last panel: the RDM of the vision code of the execution cells, which "
                "the partial RSA controls for",
            ),
            report.table("probe_population_rsa", rsa_table),
            report.figure(
                "probe_population_alignment_hm",
                plot_alignment(alignment, area="HM"),
                f"HM area: alignment index (Elsayed et al. 2016, k = {N_COMPONENTS_ALIGNMENT}): "
                "the share of one condition's variance that lies in another condition's top "
                "k principal components, relative to the variance of its own top k (1: the "
                "same subspace). Bars: "
                + (
                    "the seed's index"
                    if alignment["seed"].nunique() < 2
                    else f"mean over {alignment['seed'].nunique()} seeds, dots: the seeds"
                )
                + "; grey boxes: the 5-95 % range of random subspaces drawn from the data "
                "covariance; dashed: the split-half ceiling (the condition's two halves of "
                "episodes aligned with each other)",
            ),
            report.table("probe_population_alignment", align_table),
            interpretation(dec, rsa, alignment, decoding),
        ]
    )
    report.section(NAME, TITLE, body)
    return {
        f"claim_values_{NAME}": registry.section_values(NAME, values),
        "probe_population_decoding": dec.to_dict(orient="records"),
        "probe_population_rsa": rsa_table.to_dict(orient="records"),
        "probe_population_alignment": align_table.to_dict(orient="records"),
    }


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
