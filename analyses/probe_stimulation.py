"""Stimulation of F5: the paper's prediction, dose-response, the direct path vs the SOM loop.

The paper predicts that "if the visually related mirror neurons alone are activated, e.g. by
electrode stimulation, then neurons downstream would not be directly excited and no motor
action would take place". Here the visually related mirror units (class 'mirror' outside
every motor receptive field), the canonical units (class 'canonical' inside the field of
each motor unit), size-matched random sets and, as a positive control, every unit of each
motor field are stimulated during performance as an
electrode would do it: current injected into the units' net input, before the HM transfer
function, so that their output stays in its range. The current is applied tonically, to the
same units at both performance steps (``HM.both``), and per step: step 1 alone (``HM.r1``,
which acts only through the SOM winner: the loop) and step 2 alone (``HM.r2``, the direct
path to the motor units). Each set is also clamped to its units' observed maxima over the
trial states. Contexts: the trial states with their instructions and the resting network
(zero vision and language). An action is *evoked* when it becomes the motor unit the
stimulated set drives most; the *sham* is the same pass with no current.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mirror_analysis.model.encoding import encode_vision
from mirror_analysis.plots.intervals import interval_note
from mirror_analysis.plots.stimulation import plot_direct_vs_loop, plot_dose_response
from mirror_analysis.probing.stimulation import (
    Context,
    action_criterion,
    dose_thresholds,
    output_gains,
    performance_context,
    resting_context,
    set_curves,
    stimulation_sets,
)

from . import registry
from .entry import entry_points
from .probing import cached_together, class_units, probe_config, trials
from .report import Report
from .stimulation_tables import (
    RATE,
    classes_and_fields,
    direct_vs_loop,
    interpretation,
    mirror_per_seed,
    per_seed_means,
    readable,
    rows_at,
)
from .subjects import Subject
from .table1 import summarise_over_seeds
from .wording import of_seeds, over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("probing", 40)

NAME = "probe_stimulation"
TITLE = "Stimulation of F5: the paper's prediction, dose-response, direct path vs SOM loop"
#: Random draws per motor field of each size-matched control set.
REPEATS = 3
#: Level of the motor receptive fields (fraction of each motor unit's largest weight).
RF_LEVEL = 0.5
#: Where the HM units are stimulated: both steps (tonic), the loop, the direct path.
SITES = ("HM.both", "HM.r1", "HM.r2")
#: Clamp levels: quantiles of each unit's activations over the trial states (1 = maximum).
CLAMP_LEVELS = (1.0,)
#: The criterion for "an action takes place": this quantile of normal max motor output.
CRITERION_QUANTILE = 0.05
#: The paper's canonical neurons: the units of the motor receptive fields (section 4).
PAPER_CANONICAL = "motor-field unit (the paper's canonical)"
FRAMES = ("sets", "curves", "units")
#: The registry entries of the mirror "no motor action" claims: (site, context).
NO_ACTION_CLAIMS = {
    "stim_mirror_no_action": ("HM.both", "trials"),
    "stim_mirror_no_action_step1": ("HM.r1", "trials"),
    "stim_mirror_no_action_resting": ("HM.both", "rest"),
}


def trial_context(subject: Subject) -> Context:
    """The subject's trial states performed with their own instructions."""
    net, tr = subject.network, trials(subject)
    vision = encode_vision(
        tr["vision_x"].to_numpy(float),
        tr["vision_y"].to_numpy(float),
        tr["vision_phi"].to_numpy(float),
        net.config.codes,
    )
    return performance_context(net, vision, list(tr["behaviour"]), "trials")


def motor_fields(subject: Subject) -> np.ndarray:
    from mirror_analysis.probing.units.motor_fields import motor_receptive_fields

    return motor_receptive_fields(subject.network, level=RF_LEVEL)


def stimulation_frames(
    net,
    ctx: Context,
    mirror: np.ndarray,
    canonical: np.ndarray,
    fields: np.ndarray,
    doses: tuple[float, ...],
    *,
    field_canonical: np.ndarray | None = None,
    rng: np.random.Generator,
    seed: int,
) -> dict[str, pd.DataFrame]:
    """The unit sets, their dose-response curves and every HM unit's output gain.

    ``mirror`` are the units of class 'mirror'; ``canonical`` the paper's canonical neurons,
    the units of the motor receptive fields ``fields`` ``(4, n_hidden)`` ("the units in these
    regions would correspond to the canonical motor neurons", section 4), each field's set
    stimulated against size-matched visually related mirror sets; ``field_canonical`` the
    units of the field's class 'canonical' (reported beside, in the ``cls`` column of the
    gains; default ``canonical``); ``ctx`` the trial states. The curves hold
    the currents (``mode == 'current'``, one pass per dose, all states at once; dose 0 is
    the sham) and the clamps to :data:`CLAMP_LEVELS` (``mode == 'clamp'``, the dose column
    holding the quantile), both contexts, every site of :data:`SITES`.
    """
    if float(np.min(doses)) != 0.0:
        raise ValueError(
            f"the doses must include 0, the sham (the same pass with no current); got {doses}"
        )
    sets = stimulation_sets(mirror, canonical, fields, repeats=REPEATS, rng=rng)
    rest = resting_context(net)
    criterion = action_criterion(ctx, CRITERION_QUANTILE)
    contexts = {"trials": ctx, "rest": rest}
    curves = pd.concat(
        [
            set_curves(net, sets, contexts, doses, SITES, criterion=criterion),
            set_curves(
                net,
                sets,
                contexts,
                CLAMP_LEVELS,
                SITES,
                criterion=criterion,
                mode="clamp",
                reference=ctx,
            ),
        ],
        ignore_index=True,
    )
    curves["criterion"] = criterion
    curves["rest_action"] = str(rest.base.action[0])
    curves["rest_max_motor"] = float(np.asarray(rest.base.motor).max())
    units = output_gains(net)
    unit = units["unit"].to_numpy()
    field_canonical = canonical if field_canonical is None else field_canonical
    units["cls"] = np.select(
        [np.isin(unit, mirror), np.isin(unit, field_canonical)], ["mirror", "canonical"], "other"
    )
    units["in_field"] = fields.any(axis=0)
    units["stimulated_as"] = np.select(
        [(units["cls"] == "mirror") & ~units["in_field"], np.isin(unit, canonical)],
        ["visually related mirror", PAPER_CANONICAL],
        default="other",
    )
    out = {"sets": sets, "curves": curves, "units": units}
    for frame in out.values():
        frame.insert(0, "seed", seed)
    return out


def compute(subject: Subject) -> dict[str, pd.DataFrame]:
    """:func:`stimulation_frames` of the subject: the field's mirror class, the paper's
    canonical neurons (the units of the motor fields)."""
    fields = motor_fields(subject)
    return stimulation_frames(
        subject.network,
        trial_context(subject),
        class_units(subject, "mirror"),
        np.flatnonzero(fields.any(axis=0)),
        fields,
        probe_config(subject).doses,
        field_canonical=class_units(subject, "canonical"),
        rng=subject.rng("probe-stimulation"),
        seed=subject.seed,
    )


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    return cached_together(subject, NAME, FRAMES, lambda: compute(subject))


# -- the section -----------------------------------------------------------------------------
def claim_values(curves: pd.DataFrame, units: pd.DataFrame) -> pd.DataFrame:
    """The per-seed values of this section's registry entries (long form ``claim, seed,
    value``), all at the top current dose.

    - ``stim_mirror_no_action`` (both steps, trial states), ``..._step1`` (step 1 only,
      trial states), ``..._resting`` (both steps, resting network): the action-change rate
      of the visually related mirror units (kind ``'mirror_all'``) minus the sham's (dose 0,
      the same pass without current).
    - ``stim_canonical_vs_mirror``: the evoked-action rate of the canonical sets minus that
      of the size-matched mirror sets (both steps, trial states; means over the sets).
    - ``stim_gain_ratio``: the log ratio of the mean output-potent gain of canonical units
      in a motor field over that of the visually related mirror units.
    - ``stim_involuntary``: the evoked-action rate of the canonical sets in the resting
      network (both steps); a set whose own motor unit is the resting action already is not
      counted (its rate is undefined).

    A seed without the sets a value needs has NaN.
    """
    means = per_seed_means(curves[curves["mode"] == "current"])
    seeds = sorted(int(s) for s in curves["seed"].unique())
    top = float(curves.loc[curves["mode"] == "current", "dose"].max())
    sham = float(curves.loc[curves["mode"] == "current", "dose"].min())

    def value(kind: str, site: str, context: str, col: str, dose: float = top) -> pd.Series:
        return rows_at(means, kind, site, context, dose)[col].reindex(seeds)

    out: dict[str, pd.Series] = {}
    for key, (site, context) in NO_ACTION_CLAIMS.items():
        rate = value("mirror_all", site, context, "action_change")
        out[key] = rate - value("mirror_all", site, context, "action_change", sham)
    out["stim_canonical_vs_mirror"] = value("canonical", "HM.both", "trials", "target_rate") - (
        value("mirror", "HM.both", "trials", "target_rate")
    )
    gains = (
        units[units["stimulated_as"] != "other"]
        .pivot_table(index="seed", columns="stimulated_as", values="gain", aggfunc="mean")
        .reindex(seeds)
    )
    nan = pd.Series(np.nan, index=gains.index)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.log(gains.get(PAPER_CANONICAL, nan) / gains.get("visually related mirror", nan))
    out["stim_gain_ratio"] = ratio.where(np.isfinite(ratio))
    out["stim_involuntary"] = value("canonical", "HM.both", "rest", "target_rate")
    rows = [
        {"claim": key, "seed": seed, "value": float(series.get(seed, np.nan))}
        for key in registry.section_keys(NAME)
        for series in [out[key]]
        for seed in seeds
    ]
    return pd.DataFrame(rows, columns=["claim", "seed", "value"])


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    curves, units, sets = (frames[f"{NAME}_{w}"] for w in ("curves", "units", "sets"))
    currents = curves[curves["mode"] == "current"]
    top = float(currents["dose"].max())
    means = per_seed_means(curves)
    thresholds = dose_thresholds(currents, "target_rate", ("seed", "kind", "site", "context"))
    values = claim_values(curves, units)
    at_top = means[
        ((means["mode"] == "current") & np.isclose(means["dose"], top)) | (means["mode"] == "clamp")
    ]
    table = []
    for col in ("target_rate", "action_change", "winner_change"):
        s = summarise_over_seeds(at_top, col, ["kind", "mode", "site", "context"], bounds=RATE)
        s.insert(4, "measure", col)
        table.append(s)
    table = pd.concat(table, ignore_index=True)
    wide = readable(table)
    status = (
        thresholds.groupby(["kind", "site", "context"], observed=True)
        .agg(
            reached=("status", lambda s: int((s == "reached").sum())),
            seeds=("status", "size"),
            median_threshold=("threshold", "median"),
            median_ec50=("ec50", "median"),
        )
        .reset_index()
    )
    dvl = direct_vs_loop(means, top)
    dvl_table = summarise_over_seeds(dvl.dropna(subset=["per_dose"]), "per_dose", ["kind", "path"])
    sizes = (
        sets.groupby(["seed", "kind"])["set_id"]
        .nunique()
        .rename("sets")
        .reset_index()
        .merge(
            sets.groupby(["seed", "kind", "set_id"])
            .size()
            .groupby(["seed", "kind"])
            .mean()
            .rename("mean_units")
            .reset_index()
        )
    )
    per_seed_mirror = mirror_per_seed(curves)
    cur_means = means[means["mode"] == "current"]
    fig_curves = plot_dose_response(
        cur_means,
        value="target_rate",
        thresholds=thresholds,
        title="Evoked-action rate (current injected before f)",
        ylabel="evoked-action rate",
        xlabel="injected current (net-input units)",
    )
    fig_change = plot_dose_response(
        cur_means,
        value="action_change",
        title="Action-change rate (current injected before f)",
        ylabel="action-change rate",
        xlabel="injected current (net-input units)",
    )
    fig_dvl = plot_direct_vs_loop(dvl)
    rest = curves.drop_duplicates("seed")[["seed", "rest_action", "rest_max_motor", "criterion"]]
    acts = int((rest["rest_max_motor"] >= rest["criterion"]).sum())
    body = "\n\n".join(
        [
            (__doc__ or "").split("\n\n", 1)[1].strip(),
            f"Doses are currents in net-input units (f(0) = 1/65; a resting unit reaches f = "
            f"0.5 at log(64)/2 = 2.08 and f({top:g}) = {1 / (1 + 64 * np.exp(-2 * top)):.2f}); "
            "clamps set each unit to its observed maximum over the trial states. Unit sets per "
            "seed (number of sets and mean units per set):",
            report.table("probe_stimulation_sets", sizes, digits=1),
            "The classes and the motor receptive fields (level 0.5) per seed:",
            report.table("probe_stimulation_classes", classes_and_fields(units)),
            f"The visually related mirror units, per seed: action-change rate at the top "
            f"current ({top:g}) injected at step 1 only, step 2 only and both steps, and the "
            "sham (the same pass with no current, which should change nothing):",
            report.table("probe_stimulation_mirror_per_seed", per_seed_mirror),
            report.figure(
                "probe_stimulation_dose_response",
                fig_curves,
                "Evoked-action rate against the current injected into each stimulated HM "
                "unit's net input (before f, the HM units' transfer function): among the "
                "states whose unstimulated action is not the one the set drives most, the "
                "share whose action becomes it. Columns: the site (both performance steps, "
                "step 1 only, step 2 only); rows: the context (the resting network with zero "
                "vision and language; the trial states with their instructions). Lines: "
                "unit sets ("
                + interval_note(
                    curves["seed"].nunique(),
                    "mean over seeds; bands: 95 % interval over seeds on the logit scale of [0, 1]",
                )
                + "); sets of the same units are one line with both names. Dotted vertical "
                "lines: the median, over the seeds that reach it, of the current at which a "
                "logistic fit to the seed's curve reaches a rate of 0.5 (no line: no seed "
                "reaches it).",
            ),
            report.figure(
                "probe_stimulation_action_change",
                fig_change,
                "Action-change rate against the injected current (before f, the HM units' "
                "transfer function): the share of states whose action differs from the "
                "unstimulated one, whatever it becomes. Panels and lines as in the figure "
                "above ("
                + interval_note(curves["seed"].nunique(), "bands: 95 % interval over seeds")
                + ").",
            ),
            "At the top current and at the clamp to the observed maximum ("
            + over_seeds(curves["seed"].nunique(), "95 % interval, bounded to [0, 1]")
            + "):",
            report.table("probe_stimulation_top_dose", wide),
            report.table("probe_stimulation_thresholds", status),
            report.figure(
                "probe_stimulation_direct_vs_loop",
                fig_dvl,
                f"Motor change per unit of current at the top current ({top:g}), trial "
                "states: the mean over states of the largest absolute change of a motor "
                "unit's activation, divided by the current, per unit set (x) and path "
                "(colours): current at step 2 only (the direct path to the motor units), at "
                "step 1 only (the loop through the SOM winner), at both steps (tonic), and "
                "the direct path's share of the tonic change ("
                + interval_note(
                    curves["seed"].nunique(),
                    "bars: mean over seeds; error bars: 95 % Student-t interval over seeds, "
                    "as in the table",
                )
                + "); sets of the same units are drawn once with both names.",
            ),
            report.table("probe_stimulation_direct_vs_loop", dvl_table),
            f"The resting network (zero vision and language) still has a SOM winner, whose "
            f"HM weights drive the motor units; its largest motor activation reaches the "
            f"action criterion (the {CRITERION_QUANTILE:.0%} quantile of normal performance) "
            f"in {of_seeds(acts, len(rest))}.",
            interpretation(means, values, thresholds),
        ]
    )
    report.section(NAME, TITLE, body)
    return {
        f"claim_values_{NAME}": registry.section_values(NAME, values),
        "probe_stimulation_top_dose": table.to_dict(orient="records"),
        "probe_stimulation_thresholds": status.to_dict(orient="records"),
        "probe_stimulation_mirror_per_seed": per_seed_mirror.to_dict(orient="records"),
    }


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
