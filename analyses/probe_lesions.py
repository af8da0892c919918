"""Lesions: ablation curves and class lesions of the HM area ("F5").

A lesion silences HM units at every HM site (recognition and both performance steps). Each
lesion is measured by the Table 1 protocol (the reproduction's 1000 states per behaviour;
errors per 1000 steps) and by recognition (the share of the steps of the probing trials,
held-out episodes from random starts, whose word is recognised). *Ablation curves* (Morcos
et al. 2018) remove growing fractions of the units in random orders (the null band) and in
targeted orders: by output-potent weight (the norm of the unit's column of the motor rows of
``W_td``), by execution activity, by action selectivity, and with the canonical (motor) or
the mirror class first. *Class lesions* remove every unit of a class (vision-only
classification) or of the motor units' receptive fields (paper Fig. 4a) beside size-matched
random sets, and the last two also on one path of performance alone (step 1, the input to
the SOM; step 2, the output to the motor units). With every unit removed the network answers
a constant and scores the base rate of that answer (chance).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis import lesions as L
from mirror_analysis.classify import CLASSES, motor_receptive_fields
from mirror_analysis.plots.lesions import plot_ablation_curves, plot_class_lesions
from mirror_analysis.statistics import claim_row, summarise

from .common import Subject
from .entry import entry_points
from .probing import cached, class_units, probe_config, recording, trials
from .report import Report
from .table1 import states

NAME = "probe_lesions"
TITLE = "Lesions: ablation curves and class lesions"
#: The unit set of the motor units' receptive fields (the paper's "smaller regions").
MOTOR_RF = "motor_rf"
RANDOM = "random"
#: The sets whose lesion is also restricted to one path of performance.
PATH_SETS = (MOTOR_RF, "motor")
#: Level of the claim tests (one-sided, across seeds).
ALPHA = 0.05
#: The claim of the paper's discussion that this section tests.
CLAIM = (
    "The decisive influence on the motor action is localised on smaller regions on the HM "
    "area, as defined by the motor units' receptive fields"
)
CANONICAL_CLAIM = (
    "The units in these regions correspond to the canonical motor neurons, which do not "
    "have mirror neuron properties"
)


# -- what is lesioned ---------------------------------------------------------------------
def unit_sets(subject: Subject) -> dict[str, np.ndarray]:
    """The subject's lesion sets: each HM class and the motor units' receptive fields."""
    sets = {cls: class_units(subject, cls) for cls in CLASSES}
    sets[MOTOR_RF] = np.flatnonzero(motor_receptive_fields(subject.network).any(axis=0))
    return sets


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
        "motor first": L.class_first_order(sets["motor"], n, rng=rng),
        "mirror first": L.class_first_order(sets["mirror"], n, rng=rng),
    }


def streams(subject: Subject) -> tuple[np.random.Generator, ...]:
    """Independent generators of the curves, the random class controls and the random path
    controls (so a cached part never changes the draws of another)."""
    return tuple(subject.rng("probe-lesions").spawn(3))


# -- per seed -----------------------------------------------------------------------------
def class_lesion_steps(subject: Subject) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every Table 1 and recognition step, intact and under each class lesion (cached;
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


def compute_classes(subject: Subject) -> pd.DataFrame:
    """Class lesions (from the cached steps) and their size-matched random controls.

    Recognition is scored on the probing trials (as along the ablation curves), a subset of
    the held-out steps the error tables use.
    """
    perf, rec = class_lesion_steps(subject)
    scores = L.lesion_scores(perf, on_trials(rec, subject), by=["lesion", "n_units"])
    scores.insert(0, "kind", np.where(scores["lesion"] == "intact", "intact", "class"))
    scores.insert(2, "repeat", 0)
    sizes = perf.groupby("lesion", sort=False)["n_units"].first()
    sizes = {name: int(n) for name, n in sizes.items() if name != "intact"}
    cfg = probe_config(subject)
    random = L.random_lesions(
        subject.network,
        sizes,
        cfg.lesion_repeats,
        states(subject),
        trials(subject),
        streams(subject)[1],
    )
    random.insert(0, "kind", "random")
    columns = ["kind", "lesion", "repeat", "n_units", *L.SCORE_COLUMNS]
    out = pd.concat([scores[columns], random[columns]], ignore_index=True)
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


def paired_class_effects(classes: pd.DataFrame, chance: pd.DataFrame) -> pd.DataFrame:
    """Per seed, lesion and test: the class lesion's score, the mean of its size-matched
    random controls, the intact score, chance and both damages (0 intact, 1 chance)."""
    rows = _all(classes)
    cls = rows[rows["kind"] == "class"].set_index(["seed", "lesion", "test"])["value"]
    rnd = rows[rows["kind"] == "random"].groupby(["seed", "lesion", "test"])["value"].mean()
    size = rows[rows["kind"] == "class"].set_index(["seed", "lesion", "test"])["n_units"]
    intact = rows[rows["kind"] == "intact"].set_index(["seed", "test"])["value"]
    ch = _all(chance).set_index(["seed", "test"])["value"]
    out = pd.DataFrame({"n_units": size, "lesion_value": cls, "random_value": rnd}).reset_index()
    key = pd.MultiIndex.from_frame(out[["seed", "test"]])
    out["intact"] = intact.reindex(key).to_numpy()
    out["chance"] = ch.reindex(key).to_numpy()
    out["damage"] = L.damage(out["lesion_value"], out["intact"], out["chance"])
    out["random_damage"] = L.damage(out["random_value"], out["intact"], out["chance"])
    out["excess"] = out["lesion_value"] - out["random_value"]
    return out


def _claim(claim: str, test: str, result: dict[str, float], alpha: float) -> dict[str, Any]:
    return claim_row(
        claim,
        test,
        statistic=result["statistic"],
        p_value=result["p_value"],
        effect_size=result["effect_size"],
        effect_measure="Cohen's d_z (paired)",
        n=result["n"],
        alpha=alpha,
        supported=result["mean_difference"] != 0,
        min_n=2,  # a paired t-test needs two seeds
    )


#: The sets of the claim tests: name -> (how the claim names them, how the test does).
CLAIM_SETS = {
    MOTOR_RF: ("the motor units' receptive-field units", "the motor units' receptive fields"),
    "motor": ("the canonical (motor) class", "the canonical (motor) class"),
}


def claims(effects: pd.DataFrame, alpha: float) -> list[dict[str, Any]]:
    """The section's claims, for the motor-field units and for the canonical class: their
    lesion harms performance more than as many random units, and spares recognition (less
    of the way to chance in recognition than in performance)."""
    out = []
    perf = effects[effects["test"] == "performance"].set_index(["lesion", "seed"]).sort_index()
    rec = effects[effects["test"] == "recognition"].set_index(["lesion", "seed"]).sort_index()
    present = set(perf.index.get_level_values(0))
    for lesion, (name, label) in CLAIM_SETS.items():
        if lesion not in present:
            continue
        p, r = perf.loc[lesion], rec.loc[lesion]
        if len(p) < 2 or (p["n_units"] == 0).any():
            continue
        harm = (
            CLAIM
            if lesion == MOTOR_RF
            else f"{CANONICAL_CLAIM} ({name}: lesioning them harms performance)"
        )
        res = L.paired_test(p["lesion_value"], p["random_value"], "greater")
        test = (
            f"paired one-sided t-test across {len(p)} seeds: Table 1 errors per 1000 steps "
            f"after lesioning {label} ({p['n_units'].mean():.0f} units on average) minus after "
            "as many random units (mean of the random draws) > 0"
        )
        out.append(_claim(harm, test, res, alpha))
        test = (
            f"paired one-sided t-test across {len(p)} seeds: after lesioning {label}, the "
            "share of the way from intact to chance lost in recognition < the share lost "
            "in performance"
        )
        spared = f"{CANONICAL_CLAIM} ({name}: lesioning them spares recognition)"
        ok = np.isfinite(p["damage"].to_numpy()) & np.isfinite(r["damage"].to_numpy())
        if ok.sum() >= 2:
            res = L.paired_test(r["damage"].to_numpy()[ok], p["damage"].to_numpy()[ok], "less")
        else:
            nan = float("nan")
            res = {"statistic": nan, "p_value": nan, "effect_size": nan, "mean_difference": nan}
            res["n"] = int(ok.sum())
        if not ok.all():
            test += f" (undefined in {int((~ok).sum())} seed(s): intact already at chance)"
        out.append(_claim(spared, test, res, alpha))
    return out


def interpretation(
    curves: pd.DataFrame, effects: pd.DataFrame, chance: pd.DataFrame, auc: pd.DataFrame
) -> str:
    """Two or three sentences computed from the numbers."""
    perf = effects[effects["test"] == "performance"]
    rec = effects[effects["test"] == "recognition"]
    texts = []
    parts = []
    for lesion, label in (
        (MOTOR_RF, "the motor units' receptive fields"),
        ("motor", "the canonical (motor) class"),
    ):
        p = perf[perf["lesion"] == lesion]
        if len(p) == 0:
            continue
        before, after, rnd = p["intact"].mean(), p["lesion_value"].mean(), p["random_value"].mean()
        verb = (
            "raises" if after > 1.02 * before else ("lowers" if after < 0.98 * before else "leaves")
        )
        parts.append(
            f"lesioning {label} ({p['n_units'].mean():.0f} units) {verb} Table 1 errors "
            + (f"at {before:.0f}" if verb == "leaves" else f"from {before:.0f} to {after:.0f}")
            + f" per 1000 steps (as many random units: {rnd:.0f}; "
            + ("more" if after > rnd else "no more")
            + " than random)"
        )
    if parts:
        texts.append("Across seeds, " + "; ".join(parts) + ".")
    rec_parts = []
    for lesion, (name, _) in CLAIM_SETS.items():
        p, r = perf[perf["lesion"] == lesion], rec[rec["lesion"] == lesion]
        if len(r) == 0:
            continue
        spared = r["damage"].mean() < 0.5 * p["damage"].mean()
        rec_parts.append(
            f"after lesioning {name} it is {r['lesion_value'].mean():.1%} (random "
            f"{r['random_value'].mean():.1%}), {r['damage'].mean():.0%} of the way to chance "
            f"against {p['damage'].mean():.0%} for performance: "
            + ("spared" if spared else "not spared")
        )
    if rec_parts:
        intact = rec["intact"].mean()
        texts.append(f"Recognition is {intact:.1%} intact; " + "; ".join(rec_parts) + ".")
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


def _cell(mean: float, low: float, high: float, digits: int) -> str:
    if not np.isfinite(mean):
        return ""
    if not (np.isfinite(low) and np.isfinite(high)):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def _digits(test: str, measure: str = "value") -> int:
    return 2 if measure.endswith("damage") else (0 if test == "performance" else 3)


def class_table(effects: pd.DataFrame) -> pd.DataFrame:
    """Class lesions across seeds: one row per test and lesion, 'mean [95 % t interval]'."""
    measures = ["lesion_value", "random_value", "damage", "random_damage"]
    long = effects.melt(
        id_vars=["seed", "lesion", "test"], value_vars=measures, var_name="measure"
    ).dropna(subset=["value"])
    summary = summarise(long, "value", ["test", "lesion", "measure"])
    rows = []
    for (test, lesion), group in summary.groupby(["test", "lesion"], sort=False):
        row = {"test": test, "lesion": lesion}
        sizes = effects[(effects["test"] == test) & (effects["lesion"] == lesion)]["n_units"]
        row["units"] = f"{sizes.mean():.0f}"
        for r in group.itertuples():
            d = _digits(test, r.measure)
            row[r.measure] = _cell(r.mean, r.ci_low, r.ci_high, d)
        row["seeds"] = int(group["n"].max())
        rows.append(row)
    out = pd.DataFrame(rows)
    return out.rename(
        columns={
            "lesion_value": "class lesion",
            "random_value": "size-matched random",
            "damage": "damage (0 intact, 1 chance)",
            "random_damage": "random damage",
        }
    )


def auc_table(auc: pd.DataFrame) -> pd.DataFrame:
    """Mean height of each ablation curve across seeds: order x test, 'mean [interval]'."""
    per_seed = _all(auc).groupby(["seed", "order", "test"], sort=False)["auc"].mean()
    summary = summarise(per_seed.reset_index(), "auc", ["order", "test"])
    summary["cell"] = [
        _cell(r.mean, r.ci_low, r.ci_high, _digits(r.test)) for r in summary.itertuples()
    ]
    wide = summary.pivot(index="order", columns="test", values="cell")
    order = [RANDOM, *[o for o in dict.fromkeys(auc["order"]) if o != RANDOM]]
    wide = wide.reindex([o for o in order if o in wide.index])
    return wide.rename(columns=lambda t: f"{t} ({L.METRICS[t]})").reset_index()


def path_table(paths: pd.DataFrame) -> pd.DataFrame:
    """Path lesions across seeds: lesion x path, class lesion beside its random controls."""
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


def path_sentence(paths: pd.DataFrame, intact: float) -> str:
    """Where the lesions act, from the numbers (``intact``: the intact network's errors)."""
    rows = _all(paths)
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
    chance = frames["probe_lesions_chance"]
    paths = frames.get("probe_lesions_paths", pd.DataFrame())
    effects = paired_class_effects(classes, chance)
    auc = L.curve_auc(curves.drop(columns=["kind"]))
    classes_wide = class_table(effects)
    found = claims(effects, ALPHA)
    parts = [
        __doc__.split("\n\n", 1)[1].strip(),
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
        report.figure(
            "probe_lesions_classes",
            plot_class_lesions(classes, chance=chance),
            "Class lesions against size-matched random lesions (mean over seeds, 95 % t "
            "interval); dashed: intact, dotted: chance",
        ),
        "Class lesions (mean over seeds [95 % t interval]); the damage is the share of the way "
        "from the intact score to chance:",
        report.table("probe_lesions_classes", classes_wide),
    ]
    if len(paths) and "path" in paths.columns:
        parts += [
            "The motor-field and canonical lesions restricted to one path of performance "
            "(mean over seeds [95 % t interval]):",
            report.table("probe_lesions_paths", path_table(paths)),
        ]
    if found:
        parts.append(report.table("probe_lesions_claims", pd.DataFrame(found)))
    text = interpretation(curves, effects, chance, auc)
    intact = _all(classes[(classes["kind"] == "intact") & (classes["test"] == "performance")])
    paths_text = path_sentence(paths, float(intact["value"].mean()))
    parts.append(" ".join(t for t in (text, paths_text) if t))
    report.section(NAME, TITLE, "\n\n".join(parts))
    return {
        "probe_lesions_classes": classes_wide.to_dict(orient="records"),
        "probe_lesions_auc": auc_table(auc).to_dict(orient="records"),
        f"claims_{NAME}": found,
    }


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
