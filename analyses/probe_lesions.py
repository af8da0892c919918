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

from mirror_analysis.model.encoding import ACTIONS
from mirror_analysis.plots.lesions import (
    plot_ablation_curves,
    plot_class_lesions,
    plot_dissociation,
    plot_field_lesions,
)
from mirror_analysis.probing import lesions as L
from mirror_analysis.probing.classify import motor_receptive_fields
from mirror_analysis.stats.claims import format_interval
from mirror_analysis.stats.summary import summarise

from . import registry
from .common import Subject
from .entry import entry_points
from .probing import cached, class_units, probe_config, recording, trials
from .report import Report
from .table1 import states

NAME = "probe_lesions"
TITLE = "Lesions: double dissociations, receptive-field lesions and ablation curves"
#: The lesioned classes of the unit classification (defined here, not taken from the
#: classifier's list: the lesion experiment is about these two).
MIRROR = "mirror"
CANONICAL = "canonical"
#: The unit set of the motor units' receptive fields (the paper's "smaller regions").
MOTOR_RF = "motor_rf"
#: The sets lesioned whole, beside size-matched random sets.
LESION_SETS = (MOTOR_RF, CANONICAL, MIRROR)
#: Canonical against mirror units, compared at equal size.
MATCHED = (CANONICAL, MIRROR)
RANDOM = "random"
#: The sets whose lesion is also restricted to one path of performance.
PATH_SETS = (MOTOR_RF, CANONICAL)
#: How the report names the sets.
LABELS = {
    MOTOR_RF: "the motor units' receptive fields",
    CANONICAL: "the canonical class",
    MIRROR: "the mirror class",
}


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
def _all(frame: pd.DataFrame) -> pd.DataFrame:
    return frame[frame["behaviour"] == "all"]


def _finite(values: Sequence[float] | np.ndarray | pd.Series) -> np.ndarray:
    x = np.asarray(values, dtype=np.float64)
    return x[np.isfinite(x)]


def effect(
    values: Sequence[float] | np.ndarray | pd.Series,
    digits: int = 2,
    bounds: tuple[float, float] | None = None,
) -> str:
    """'mean [95 % interval]' over seeds (:func:`mirror_analysis.stats.claims.interval`; NaN
    seeds left out), '' with no value."""
    return format_interval(values, bounds, f".{digits}f", empty="")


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


def set_effects(deficits: pd.DataFrame) -> pd.DataFrame:
    """Per seed, set and kind of lesion: the raw scores, deficits and dissociation, random
    draws averaged (long-form ``seed, lesion, kind, n_units, measure, value``)."""
    measures = [*L.TESTS, *L.DEFICIT_COLUMNS]
    frame = deficits.copy()
    # an empty set has nothing to lesion: its rows say nothing about the set
    frame.loc[frame["n_units"] == 0, measures] = np.nan
    per = frame.groupby(["seed", "lesion", "kind"], sort=False)
    means = per[measures].mean().join(per["n_units"].first()).reset_index()
    return means.melt(
        id_vars=["seed", "lesion", "kind", "n_units"],
        value_vars=measures,
        var_name="measure",
    )


def dissociation_table(
    deficits: pd.DataFrame, effects: pd.DataFrame, values: pd.DataFrame
) -> pd.DataFrame:
    """One row per lesion set: deficits in both tests, the dissociation, that of the
    size-matched random controls and the difference; then the canonical class against the
    mirror class at equal size (mean over seeds [95 % t interval])."""
    rows = []
    for lesion in LESION_SETS:
        part = effects[effects["lesion"] == lesion]
        if len(part) == 0:
            continue

        def of(kind: str, measure: str, part: pd.DataFrame = part) -> pd.Series:
            return part[(part["kind"] == kind) & (part["measure"] == measure)]["value"]

        sizes = part[part["kind"] == "class"].drop_duplicates("seed")["n_units"]
        diff = L.control_difference(deficits, lesion, by=["seed"])
        rows.append(
            {
                "lesion": lesion,
                "control": "size-matched random",
                "units": f"{sizes.mean():.0f}",
                "performance deficit": effect(of("class", "performance_deficit")),
                "recognition deficit": effect(of("class", "recognition_deficit")),
                "dissociation": effect(of("class", "dissociation")),
                "control dissociation": effect(of("random", "dissociation")),
                "difference": effect(diff),
                "seeds": int(_finite(diff).size),
            }
        )
    can = values[values["claim"] == "lesion_canonical_dissociation"]["value"]
    matched = effects[effects["kind"] == "matched"]
    subsampled = matched.groupby("lesion")["seed"].nunique()
    note = ", ".join(f"{name} subsampled in {k} seed(s)" for name, k in subsampled.items())
    rows.append(
        {
            "lesion": CANONICAL,
            "control": f"size-matched {MIRROR}" + (f" ({note})" if note else ""),
            "units": "",
            "performance deficit": "",
            "recognition deficit": "",
            "dissociation": "",
            "control dissociation": "",
            "difference": effect(can),
            "seeds": int(_finite(can).size),
        }
    )
    return pd.DataFrame(rows)


def class_table(effects: pd.DataFrame) -> pd.DataFrame:
    """Raw scores of the set lesions beside their random controls, per test (mean over
    seeds [95 % interval; logit for recognition accuracy])."""
    rows = []
    for test in L.TESTS:
        digits, bounds = (0, (0.0, 1000.0)) if test == "performance" else (3, (0.0, 1.0))
        for lesion in LESION_SETS:
            part = effects[(effects["lesion"] == lesion) & (effects["measure"] == test)]
            if len(part) == 0:
                continue
            row = {"test": test, "lesion": lesion}
            for kind, label in (("class", "set lesion"), ("random", "size-matched random")):
                row[label] = effect(part[part["kind"] == kind]["value"], digits, bounds)
            rows.append(row)
    return pd.DataFrame(rows)


def field_table(field_deficits: pd.DataFrame) -> pd.DataFrame:
    """The 4 x 4 table: lesioned field x teacher's action, 'mean [95 % t interval]' of the
    change in errors per 1000 steps of that action, over seeds."""
    rows = []
    for field in ACTIONS:
        row = {"lesioned field": field}
        for action in ACTIONS:
            cell = field_deficits[
                (field_deficits["field"] == field) & (field_deficits["action"] == action)
            ]
            row[action] = effect(cell["deficit"], 0)
        rows.append(row)
    return pd.DataFrame(rows)


def field_table_per_seed(field_deficits: pd.DataFrame) -> pd.DataFrame:
    """The 4 x 4 table of every seed (rows ``seed, lesioned field``, columns the actions)."""
    wide = field_deficits.pivot_table(
        index=["seed", "field"], columns="action", values="deficit", aggfunc="first"
    )
    wide = wide.reindex(columns=list(ACTIONS))
    order = {a: k for k, a in enumerate(ACTIONS)}
    wide = wide.reset_index().sort_values(
        ["seed", "field"], key=lambda s: s.map(order) if s.name == "field" else s
    )
    return wide.rename(columns={"field": "lesioned field"}).rename_axis(columns=None)


def auc_table(auc: pd.DataFrame) -> pd.DataFrame:
    """Mean height of each ablation curve across seeds: order x test, 'mean [interval]'."""
    per_seed = _all(auc).groupby(["seed", "order", "test"], sort=False)["auc"].mean()
    summary = summarise(per_seed.reset_index(), "auc", ["order", "test"])
    summary["cell"] = [
        _cell(r.mean, r.ci_low, r.ci_high, 0 if r.test == "performance" else 3)
        for r in summary.itertuples()
    ]
    wide = summary.pivot(index="order", columns="test", values="cell")
    order = [RANDOM, *[o for o in dict.fromkeys(auc["order"]) if o != RANDOM]]
    wide = wide.reindex([o for o in order if o in wide.index])
    return wide.rename(columns=lambda t: f"{t} ({L.METRICS[t]})").reset_index()


def _cell(mean: float, low: float, high: float, digits: int) -> str:
    if not np.isfinite(mean):
        return ""
    if not (np.isfinite(low) and np.isfinite(high)):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def path_table(paths: pd.DataFrame) -> pd.DataFrame:
    """Path lesions across seeds: lesion x path, set lesion beside its random controls."""
    rows = _all(paths)
    per_seed = rows.groupby(["seed", "kind", "lesion", "path"], sort=False)["value"].mean()
    summary = summarise(per_seed.reset_index(), "value", ["lesion", "path", "kind"])
    out = []
    for (lesion, path), group in summary.groupby(["lesion", "path"], sort=False):
        row = {
            "lesion": lesion,
            "path": path,
            "sites": ", ".join(L.PERFORMANCE_PATHS.get(path, ())),
        }
        for r in group.itertuples():
            row[f"{r.kind} (errors per 1000)"] = _cell(r.mean, r.ci_low, r.ci_high, 0)
        out.append(row)
    return pd.DataFrame(out)


# -- prose ----------------------------------------------------------------------------------
def dissociation_text(effects: pd.DataFrame, values: pd.DataFrame) -> str:
    """The dissociations, from the numbers, with intervals over seeds."""
    texts = []

    def of(lesion: str, kind: str, measure: str) -> pd.Series:
        rows = effects[
            (effects["lesion"] == lesion)
            & (effects["kind"] == kind)
            & (effects["measure"] == measure)
        ]
        return rows["value"]

    def claim(key: str) -> pd.Series:
        return values[values["claim"] == key]["value"]

    for lesion in LESION_SETS:
        d = of(lesion, "class", "dissociation")
        if _finite(d).size == 0:
            texts.append(f"{LABELS[lesion].capitalize()} are empty in every seed: no lesion.")
            continue
        sizes = effects[(effects["lesion"] == lesion) & (effects["kind"] == "class")]
        text = (
            f"Lesioning {LABELS[lesion]} ({sizes.drop_duplicates('seed')['n_units'].mean():.0f} "
            f"units on average) costs {effect(of(lesion, 'class', 'performance_deficit'))} "
            f"of the way to chance in performance and "
            f"{effect(of(lesion, 'class', 'recognition_deficit'))} in recognition, a "
            f"dissociation of {effect(d)} against {effect(of(lesion, 'random', 'dissociation'))} "
            "for size-matched random lesions"
        )
        if lesion == MOTOR_RF:
            x = claim("lesion_rf_dissociation")
            text += (
                f" (difference {effect(x)}, {_finite(x).size} seeds; tested in the claims "
                "table as lesion_rf_dissociation)."
            )
        else:
            text += "."
        texts.append(text)
    x = claim("lesion_canonical_dissociation")
    n = _finite(x).size
    if n:
        texts.append(
            "At equal size (the larger class entering as the mean over random subsets of the "
            "smaller's size), the canonical lesion's dissociation minus the mirror lesion's is "
            f"{effect(x)} ({n} seeds; tested in the claims table as "
            "lesion_canonical_dissociation)."
        )
    else:
        texts.append(
            "The canonical or the mirror class is empty in every seed, so canonical and mirror "
            "lesions cannot be compared (lesion_canonical_dissociation is undefined)."
        )
    return " ".join(texts)


def field_text(field_deficits: pd.DataFrame, values: pd.DataFrame) -> str:
    """The receptive-field lesions, from the numbers."""
    spec = L.action_specificity(field_deficits, by=["seed"])
    if len(spec) == 0 or _finite(spec["value"]).size == 0:
        return "No motor unit has a receptive field to lesion."
    x = values[values["claim"] == "lesion_rf_action_specific"]["value"]
    mean = field_deficits.groupby(["field", "action"])["deficit"].mean().unstack()
    own = {
        a: mean.loc[a].idxmax() for a in ACTIONS if a in mean.index and mean.loc[a].notna().any()
    }
    hits = [a for a, b in own.items() if a == b]
    return (
        "Lesioning one motor unit's receptive field changes the errors on steps whose "
        f"teacher's action is that unit's by {effect(spec['diagonal'], 0)} per 1000 such "
        f"steps and on the other actions' steps by {effect(spec['off_diagonal'], 0)}; "
        "diagonal minus "
        f"off-diagonal {effect(x, 0)} ({_finite(x).size} seeds; tested in the claims table as "
        f"lesion_rf_action_specific). In the mean table {len(hits)} of {len(own)} fields harm "
        "their own action most" + (f" ({', '.join(repr(a) for a in hits)})." if hits else ".")
    )


def curves_text(curves: pd.DataFrame, chance: pd.DataFrame, auc: pd.DataFrame) -> str:
    """The ablation curves and chance, from the numbers."""
    texts = []
    a = _all(auc[auc["test"] == "performance"])
    rand = a[a["order"] == RANDOM]["auc"]
    targeted = a[a["order"] != RANDOM].groupby("order")["auc"].mean().sort_values()
    if len(targeted) and len(rand):
        worst = targeted.index[-1]
        above = [o for o, v in targeted.items() if v > rand.max()]
        texts.append(
            f"Along the ablation curves the mean Table 1 error is {rand.mean():.0f} per 1000 "
            f"steps for random orders (range {rand.min():.0f}-{rand.max():.0f} over orders and "
            f"seeds) and highest for the {worst!r} order ({targeted[worst]:.0f}); "
            + (
                f"{len(above)} of {len(targeted)} targeted orders lie above every random one "
                f"({', '.join(repr(o) for o in above)})."
                if above
                else "no targeted order lies above every random one."
            )
        )
    ch = _all(chance)
    end = _all(curves[curves["fraction"] == curves["fraction"].max()])
    if len(ch) and len(end):
        cp = ch[ch["test"] == "performance"]
        cr = ch[ch["test"] == "recognition"]
        both = end.merge(ch, on=["seed", "test", "behaviour"], suffixes=("", "_chance"))
        same = len(both) == len(end) and np.allclose(both["value"], both["value_chance"])

        def answers(frame: pd.DataFrame) -> str:
            counts = frame["answer"].value_counts()
            return ", ".join(f"{a!r} ({k} of {len(frame)} seeds)" for a, k in counts.items())

        texts.append(
            f"With every unit ablated the network answers the action {answers(cp)} and the "
            f"word {answers(cr)} whatever the input; chance is the base rate of those answers, "
            f"{cp['value'].mean():.0f} errors per 1000 steps and {cr['value'].mean():.1%} "
            "recognition (means over seeds), "
            + ("where every curve ends." if same else "yet the curves end elsewhere (a bug).")
        )
        rnd = _all(curves[(curves["order"] == RANDOM) & (curves["test"] == "performance")])
        if len(rnd):
            mean = rnd.groupby("fraction")["value"].mean()
            if mean.max() > 1.05 * cp["value"].mean():
                texts.append(
                    f"Partial lesions do worse than that constant answer: the random curves "
                    f"peak at {mean.max():.0f} errors per 1000 steps at {mean.idxmax():.0%} "
                    "ablated."
                )
    return " ".join(texts)


def path_sentence(paths: pd.DataFrame, intact: float) -> str:
    """Where the lesions act, from the numbers (``intact``: the intact network's errors)."""
    rows = _all(paths) if len(paths) and "behaviour" in paths.columns else paths.iloc[0:0]
    if len(rows) == 0 or "path" not in rows.columns:
        return ""
    mean = rows.groupby(["kind", "lesion", "path"])["value"].mean()
    parts = []
    for lesion in dict.fromkeys(rows["lesion"]):
        keys = [("class", lesion, "input"), ("class", lesion, "output")]
        if not all(k in mean.index for k in keys):
            continue
        i, o = mean[keys[0]], mean[keys[1]]
        if max(i, o) < 1.1 * intact:
            where = "changes little on either path"
        else:
            where = f"acts mainly on the {'output' if o > i else 'input'} path"
        parts.append(
            f"the {lesion!r} lesion gives {i:.0f} errors per 1000 steps on the input path (step "
            f"1) and {o:.0f} on the output path (step 2), so it {where}"
        )
    if not parts:
        return ""
    return f"Restricted to one path (intact: {intact:.0f}), " + "; ".join(parts) + "."


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    curves = frames["probe_lesions_curves"]
    classes = frames["probe_lesions_classes"]
    fields = frames["probe_lesions_fields"]
    chance = frames["probe_lesions_chance"]
    paths = frames.get("probe_lesions_paths", pd.DataFrame())
    deficits = L.lesion_deficits(classes, chance, by=["seed"])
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
            "Deficits (0 intact, 1 chance) in performance and in recognition after lesioning "
            "each set whole, after size-matched random sets and, for the larger of the "
            "canonical and mirror classes, after random subsets to the smaller's size (mean "
            "over seeds, 95 % t interval)",
        ),
        "Dissociations (performance deficit minus recognition deficit; mean over seeds [95 % "
        "t interval]). 'difference' is the set's dissociation minus its control's; the last "
        "row compares the canonical with the mirror class at equal size:",
        report.table("probe_lesions_dissociation", dissociations),
        dissociation_text(effects, values),
        report.figure(
            "probe_lesions_fields",
            plot_field_lesions(field_deficits),
            "Receptive-field lesions: errors per 1000 steps of each teacher's action (columns) "
            "after lesioning one motor unit's field (rows), minus intact; mean over seeds",
        ),
        "Receptive-field lesions (change in errors per 1000 steps of each teacher's action, "
        "mean over seeds [95 % t interval]; every seed's table: "
        "`tables/probe_lesions_fields_per_seed.csv`):",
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
            "Set lesions against size-matched random lesions, raw scores (mean over seeds, "
            "95 % t interval); dashed: intact, dotted: chance",
        ),
        "Raw scores of the set lesions (mean over seeds [95 % interval, on the logit scale: "
        "errors per 1000 steps and accuracies are rates]):",
        report.table("probe_lesions_classes", classes_wide),
        report.figure(
            "probe_lesions_curves",
            plot_ablation_curves(curves, chance=chance),
            "Ablation curves: Table 1 errors per 1000 steps and recognition accuracy "
            "against the fraction of HM units ablated; grey band: random orders (range "
            "over orders and seeds), lines: targeted orders (mean over seeds), dashed: "
            "chance",
        ),
        "Mean height of each ablation curve over the fractions (mean over seeds [95 % t "
        "interval]):",
        report.table("probe_lesions_auc", auc_table(auc)),
    ]
    if len(paths) and "path" in paths.columns:
        parts += [
            "The motor-field and canonical lesions restricted to one path of performance "
            "(mean over seeds [95 % t interval]):",
            report.table("probe_lesions_paths", path_table(paths)),
        ]
    intact = _all(classes[(classes["kind"] == "intact") & (classes["test"] == "performance")])
    text = curves_text(curves, chance, auc)
    paths_text = path_sentence(paths, float(intact["value"].mean()))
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
