"""The lesion section across seeds: the lesioned sets, their tables and their sentences.

The names of the lesioned sets (the motor units' receptive fields, the canonical and the
mirror class) and of the random controls; the report's tables of dissociations, set
lesions, receptive-field lesions, ablation-curve heights and single-path lesions, each a
mean over seeds with its 95 % interval; and the prose that reads them. The experiment is
:mod:`analyses.probe_lesions`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from mirror_analysis.model.encoding import ACTIONS
from mirror_analysis.probing import lesions as L
from mirror_analysis.stats.claims import format_estimate, format_interval, interval
from mirror_analysis.stats.summary import summarise

from .wording import caveat, compared, means, of_seeds, over_seeds, seeds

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


def overall(frame: pd.DataFrame) -> pd.DataFrame:
    """The rows of the behaviours together (``behaviour == 'all'``)."""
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
    note = ", ".join(f"{name} subsampled in {seeds(k)}" for name, k in subsampled.items())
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
    per_seed = overall(auc).groupby(["seed", "order", "test"], sort=False)["auc"].mean()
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
    rows = overall(paths)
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
def dissociation_text(effects: pd.DataFrame, values: pd.DataFrame, deficits: pd.DataFrame) -> str:
    """The dissociations, from the numbers, with intervals over seeds (``deficits``:
    :func:`mirror_analysis.probing.lesions.lesion_deficits` per seed)."""
    n_all = int(effects["seed"].nunique())
    texts: list[str] = []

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
        units = f"{sizes.drop_duplicates('seed')['n_units'].mean():.0f} units"
        units += "" if n_all < 2 else " on average"
        if not texts:  # the first sentence says what the paragraph's numbers are
            units += f"; {over_seeds(n_all)}"
        text = (
            f"Lesioning {LABELS[lesion]} ({units}) costs "
            f"{effect(of(lesion, 'class', 'performance_deficit'))} "
            f"of the way to chance in performance and "
            f"{effect(of(lesion, 'class', 'recognition_deficit'))} in recognition, a "
            f"dissociation of {effect(d)} against {effect(of(lesion, 'random', 'dissociation'))} "
            "for size-matched random lesions"
        )
        if lesion == MOTOR_RF:
            x = claim("lesion_rf_dissociation")
            text += (
                f" (difference {effect(x)}, {seeds(_finite(x).size)}; tested in the claims "
                "table as lesion_rf_dissociation)."
            )
        else:
            x = _finite(L.control_difference(deficits, lesion, by=["seed"]))
            m, lo, hi = interval(x) if x.size else (np.nan,) * 3
            text += f" (difference {format_estimate(m, lo, hi)}" + (
                ": "
                + compared(
                    x.size,
                    m,
                    lo,
                    hi,
                    "the set's dissociation is larger than its controls'",
                    "the set's dissociation is smaller than its controls'",
                )
                + ")."
                if x.size > 1
                else ")."
            )
        texts.append(text)
    x = claim("lesion_canonical_dissociation")
    n = _finite(x).size
    if n:
        texts.append(
            "At equal size (the larger class entering as the mean over random subsets of the "
            "smaller's size), the canonical lesion's dissociation minus the mirror lesion's is "
            f"{effect(x)} ({seeds(n)}; tested in the claims table as "
            "lesion_canonical_dissociation)."
        )
    else:
        texts.append(
            "The canonical or the mirror class is empty in every seed, so canonical and mirror "
            "lesions cannot be compared (lesion_canonical_dissociation is undefined)."
        )
    return " ".join([*texts, caveat(n_all)]).strip()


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
        f"off-diagonal {effect(x, 0)} ({over_seeds(_finite(x).size)}; tested in the claims "
        f"table as lesion_rf_action_specific). In "
        + ("this seed's table" if field_deficits["seed"].nunique() < 2 else "the mean table")
        + f" {len(hits)} of {len(own)} fields harm their own action most"
        + (f" ({', '.join(repr(a) for a in hits)})." if hits else ".")
    )


def curves_text(curves: pd.DataFrame, chance: pd.DataFrame, auc: pd.DataFrame) -> str:
    """The ablation curves and chance, from the numbers."""
    texts = []
    a = overall(auc[auc["test"] == "performance"])
    rand = a[a["order"] == RANDOM]["auc"]
    targeted = a[a["order"] != RANDOM].groupby("order")["auc"].mean().sort_values()
    if len(targeted) and len(rand):
        worst = targeted.index[-1]
        above = [o for o, v in targeted.items() if v > rand.max()]
        n = int(a["seed"].nunique())
        texts.append(
            "Averaged over the ablated fractions, the Table 1 error is "
            f"{rand.mean():.0f} per 1000 steps for random orders (mean; range "
            f"{rand.min():.0f}-{rand.max():.0f} over orders"
            + (" and seeds" if n > 1 else "")
            + f") and highest for the {worst!r} order ({targeted[worst]:.0f}"
            + ("" if n < 2 else f", mean over {n} seeds")
            + "); "
            + (
                f"{len(above)} of {len(targeted)} targeted orders lie above every random one "
                f"({', '.join(repr(o) for o in above)})."
                if above
                else "no targeted order lies above every random one."
            )
        )
    ch = overall(chance)
    end = overall(curves[curves["fraction"] == curves["fraction"].max()])
    if len(ch) and len(end):
        cp = ch[ch["test"] == "performance"]
        cr = ch[ch["test"] == "recognition"]
        both = end.merge(ch, on=["seed", "test", "behaviour"], suffixes=("", "_chance"))
        same = len(both) == len(end) and np.allclose(both["value"], both["value_chance"])

        def answers(frame: pd.DataFrame) -> str:
            counts = frame["answer"].value_counts()
            return ", ".join(f"{a!r} ({of_seeds(k, len(frame))})" for a, k in counts.items())

        texts.append(
            f"With every unit ablated the network answers the action {answers(cp)} and the "
            f"word {answers(cr)} whatever the input; chance is the base rate of those answers, "
            f"{cp['value'].mean():.0f} errors per 1000 steps and {cr['value'].mean():.1%} "
            f"recognition ({means(len(cp))}), "
            + ("where every curve ends." if same else "yet the curves end elsewhere (a bug).")
        )
        rnd = overall(curves[(curves["order"] == RANDOM) & (curves["test"] == "performance")])
        if len(rnd):
            mean = rnd.groupby("fraction")["value"].mean()
            if mean.max() > 1.05 * cp["value"].mean():
                texts.append(
                    f"Partial lesions do worse than that constant answer: the random curves "
                    f"peak at {mean.max():.0f} errors per 1000 steps at {mean.idxmax():.0%} "
                    "ablated."
                )
    return " ".join(texts)


def path_sentence(paths: pd.DataFrame, intact: pd.Series) -> str:
    """Where the lesions act, from the numbers, as far as the seeds carry it (``intact``:
    the intact network's errors per 1000 steps per seed)."""
    rows = overall(paths) if len(paths) and "behaviour" in paths.columns else paths.iloc[0:0]
    if len(rows) == 0 or "path" not in rows.columns:
        return ""
    per_seed = rows[rows["kind"] == "class"].groupby(["lesion", "path", "seed"])["value"].mean()
    base = float(intact.mean())
    parts = []
    for lesion in dict.fromkeys(rows["lesion"]):
        if not all((lesion, p) in per_seed.index for p in ("input", "output")):
            continue
        i, o = per_seed[(lesion, "input")], per_seed[(lesion, "output")]
        x = (i - o).dropna().to_numpy(float)
        m, lo, hi = interval(x)
        text = (
            f"the {lesion!r} lesion gives {i.mean():.0f} errors per 1000 steps on the input "
            f"path (step 1) and {o.mean():.0f} on the output path (step 2), input minus output "
            f"{format_estimate(m, lo, hi, '+.0f')}: "
        )
        if x.size < 2 and max(i.mean(), o.mean()) < 1.1 * base:
            text += "in this seed it changes the errors little on either path"
        else:
            text += compared(
                x.size,
                m,
                lo,
                hi,
                "it raises the errors more on the input path",
                "it raises the errors more on the output path",
            )
        parts.append(text)
    if not parts:
        return ""
    n = int(rows["seed"].nunique())
    return (
        f"Restricted to one path (intact: {base:.0f}; {over_seeds(n)}), " + "; ".join(parts) + "."
    )
