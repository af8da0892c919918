"""Time-resolved views of the recordings: what the units do step by step within a trial.

The tables of the other probing sections average over steps; a physiologist looks at the
activity in time first. Here the HM units of each class (the field's definitions) are
aligned to the onset of a behaviour and to the steps where the teacher's action changes
(PSTH-like time courses, observation against execution), shown as heatmaps over the steps
of typical trials, projected into one principal-component space shared by observation and
execution (mean trajectories per behaviour, HM and SOM), binned over the robot's x, y and
phi (tuning curves, scene presentation and execution), and compared unit by unit
(observation increment against execution response). The model has rates, not spikes: every
view shows activations. This section describes; it tests no claim.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mirror_analysis.plots.intervals import interval_note
from mirror_analysis.plots.views import (
    plot_observation_execution,
    plot_raster,
    plot_time_courses,
    plot_trajectories,
    plot_tuning_curves,
)
from mirror_analysis.probing import views as V
from mirror_analysis.probing.probes import Recording
from mirror_analysis.probing.units.classes import CLASSES
from mirror_analysis.stats.claims import format_interval
from sim_bullet.geometry import DEFAULT_GEOMETRY

from .entry import entry_points
from .probing import cached_together, recording, unit_classes
from .report import Report
from .subjects import Subject
from .table1 import summarise_over_seeds
from .wording import counted, means, over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("probing", 80)

NAME = "probe_views"
TITLE = "Time-resolved views: time courses, rasters, trajectories, tuning curves"
#: Settings the paper leaves open (docs/probe_views.md).
CONDITIONS = ("observation", "execution")
AREAS = ("HM", "SOM")
LAGS = V.LAGS
#: Units per modulated class in the unit raster (the most strongly modulated ones).
RASTER_UNITS = 8
#: The raster's trials: the typical episode of each behaviour, its first steps.
RASTER_STEPS = 40
#: Tuning curves: each condition's HM array, the robot's state, equal bins over the arena.
TUNING = (("vision_only", "HM.r"), ("execution", "HM.r2"))
TUNING_FEATURES = ("x", "y", "phi")
TUNING_BINS = 12
#: Fewest steps in a bin for it to enter a unit's tuning depth.
TUNING_MIN_STEPS = 5
#: HM activations lie in (0, 1) (f(x) = 1 / (1 + 64 exp(-x))): bounded intervals.
ACTIVITY = (0.0, 1.0)
RATE = (0.0, 1.0)
CORRELATION = (-1.0, 1.0)
FRAMES = (
    "time_courses",
    "rasters",
    "class_rasters",
    "trajectories",
    "tuning",
    "tuning_depth",
    "responses",
)


def tuning_edges() -> dict[str, np.ndarray]:
    """The same bins for every seed: ``TUNING_BINS`` equal bins over the arena's x (depth),
    y (width) and phi (a full turn), so that curves can be averaged over seeds."""
    g = DEFAULT_GEOMETRY
    return {
        "x": np.linspace(0.0, g.depth, TUNING_BINS + 1),
        "y": np.linspace(-g.half_width, g.half_width, TUNING_BINS + 1),
        "phi": np.linspace(-np.pi, np.pi, TUNING_BINS + 1),
    }


def raster_units(classes: pd.DataFrame, per_class: int = RASTER_UNITS) -> np.ndarray:
    """Per modulated class, the ``per_class`` units with the largest absolute median change
    in any of the conditions they were tested in (ties: the lower unit index)."""
    changes = [c for c in classes.columns if c.endswith("_change")]
    strength = classes[changes].abs().max(axis=1).fillna(0.0)
    frame = classes.assign(strength=strength).sort_values(
        ["strength", "unit"], ascending=[False, True]
    )
    chosen = frame[frame["cls"].isin(CLASSES[:-1])].groupby("cls", sort=False).head(per_class)
    return np.sort(chosen["unit"].to_numpy(np.int64))


def compute(rec: Recording, field: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Every table of the section for one recording and its field classes."""
    episodes = V.typical_episodes(rec)
    units = raster_units(field)
    window = {"episodes": episodes, "max_steps": RASTER_STEPS}
    edges = tuning_edges()
    curves = pd.concat(
        [
            V.tuning_curves(rec, f, c, probe, bins=edges[f])
            for c, probe in TUNING
            for f in TUNING_FEATURES
        ],
        ignore_index=True,
    )
    curves["cls"] = curves["unit"].map(field.set_index("unit")["cls"]).astype(str)
    keys = ["seed", "area", "signal", "condition", "feature", "cls"]
    tuning = (
        curves.groupby([*keys, "bin", "left", "right", "centre"], sort=False, observed=True)
        .agg(n=("n", "first"), value=("value", "mean"), n_units=("unit", "size"))
        .reset_index()
    )
    filled = curves[curves["n"] >= TUNING_MIN_STEPS]
    per_unit = filled.groupby([*keys, "unit"], sort=False, observed=True)["value"]
    depth = (
        (per_unit.max() - per_unit.min())
        .groupby(keys, sort=False, observed=True)
        .agg(["mean", "size"])
        .rename(columns={"mean": "depth", "size": "n_units"})
        .reset_index()
    )
    return {
        "time_courses": V.time_courses(rec, field, conditions=CONDITIONS, lags=LAGS),
        "rasters": pd.concat(
            [V.unit_raster(rec, c, units=units, classes=field, **window) for c in CONDITIONS],
            ignore_index=True,
        ),
        "class_rasters": pd.concat(
            [V.class_raster(rec, field, c, **window) for c in CONDITIONS], ignore_index=True
        ),
        "trajectories": pd.concat(
            [V.population_trajectories(rec, area=a, conditions=CONDITIONS) for a in AREAS],
            ignore_index=True,
        ),
        "tuning": tuning,
        "tuning_depth": depth,
        "responses": V.observation_execution(rec, field),
    }


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    """The views of one subject (each cached, each with a ``seed`` column)."""

    def run() -> dict[str, pd.DataFrame]:
        classes = unit_classes(subject)
        return compute(recording(subject), classes[classes["definition"] == "field"])

    return cached_together(subject, NAME, FRAMES, run)


# -- the section ----------------------------------------------------------------------------
def time_course_summary(tc: pd.DataFrame) -> pd.DataFrame:
    """Mean activity over seeds per event, behaviour, condition, population and lag, with
    the report's bounded 95 % interval and the mean number of events per seed."""
    keys = ["event", "behaviour", "condition", "cls", "lag"]
    out = summarise_over_seeds(tc, "value", keys, bounds=ACTIVITY)
    events = tc.groupby(keys, sort=True, observed=True)["n_events"].mean().rename("n_events")
    return out.merge(events.reset_index(), on=keys, how="left")


def peak_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Per event, condition and population (every behaviour): the activity at the event,
    the lag of the largest mean activity at or after it, and that activity."""
    rows = []
    pooled = summary[(summary["behaviour"] == V.ALL) & (summary["lag"] >= 0)]
    for (event, condition, cls), g in pooled.groupby(
        ["event", "condition", "cls"], sort=False, observed=True
    ):
        g = g.dropna(subset=["mean"]).sort_values("lag")
        if g.empty:
            continue
        at = g[g["lag"] == 0]
        best = g.loc[g["mean"].idxmax()]
        rows.append(
            {
                "event": event,
                "condition": condition,
                "cls": cls,
                "at_event": float(at["mean"].iloc[0]) if len(at) else np.nan,
                "peak_lag": int(best["lag"]),
                "peak": float(best["mean"]),
                "n_events": float(at["n_events"].iloc[0]) if len(at) else np.nan,
            }
        )
    order = {c: i for i, c in enumerate((V.ALL, *CLASSES))}
    out = pd.DataFrame(rows)
    return out.sort_values(
        ["event", "condition", "cls"], key=lambda s: s.map(order) if s.name == "cls" else s
    ).reset_index(drop=True)


def response_table(responses: pd.DataFrame) -> pd.DataFrame:
    """Mean response per class and test over seeds (each seed's mean over its units)."""
    keys = ["test", "cls"]
    return summarise_over_seeds(responses.dropna(subset=["cls"]), "value", keys)


def response_correlation(responses: pd.DataFrame) -> pd.DataFrame:
    """Per seed, Pearson's r over units of the execution response and the observation
    increment (units of both with a defined value)."""
    wide = responses.pivot_table(
        index=["seed", "unit"], columns="test", values="value", observed=True
    )
    rows = []
    for seed, g in wide.groupby(level="seed"):
        g = g[["execution", "observation_increment"]].dropna()
        sd = g.std().to_numpy()
        r = float(np.corrcoef(g.to_numpy().T)[0, 1]) if len(g) > 2 and np.all(sd > 0) else np.nan
        rows.append({"seed": seed, "r": r, "n_units": len(g)})
    return pd.DataFrame(rows)


def first_seed(frame: pd.DataFrame) -> pd.DataFrame:
    return frame[frame["seed"] == frame["seed"].min()]


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    tc = frames[f"{NAME}_time_courses"]
    rasters, class_rasters = frames[f"{NAME}_rasters"], frames[f"{NAME}_class_rasters"]
    trajectories = frames[f"{NAME}_trajectories"]
    tuning, depth = frames[f"{NAME}_tuning"], frames[f"{NAME}_tuning_depth"]
    responses = frames[f"{NAME}_responses"]
    n_seeds = tc["seed"].nunique()
    seed0 = int(tc["seed"].min())

    tc_summary = time_course_summary(tc)
    peaks = peak_table(tc_summary)
    tuning_summary = summarise_over_seeds(
        tuning, "value", ["condition", "feature", "cls", "bin", "centre"], bounds=ACTIVITY
    )
    # too long to show: written as CSV files only, named in the text
    report.table(f"{NAME}_time_courses", tc_summary)
    report.table(f"{NAME}_tuning", tuning_summary)
    depth_table = summarise_over_seeds(
        depth, "depth", ["condition", "feature", "cls"], bounds=ACTIVITY
    )
    explained = summarise_over_seeds(
        trajectories.drop_duplicates(["seed", "area", "component"]),
        "explained",
        ["area", "component"],
        bounds=RATE,
    )
    resp_table = response_table(responses)
    corr = response_correlation(responses)

    onset = peaks[(peaks["event"] == "onset") & (peaks["cls"] == V.ALL)].set_index("condition")
    lines = [
        "Aligned to the onset of a behaviour, the mean HM activity of all units peaks "
        + "; ".join(
            f"in {c} {counted(int(r['peak_lag']), 'step')} after it ({r['peak']:.3f}; "
            f"{r['at_event']:.3f} at the onset)"
            for c, r in onset.iterrows()
        )
        + (
            " (this seed; every population and lag in "
            if n_seeds < 2
            else f" (the curve of the means over {n_seeds} seeds; every population and lag "
            "with its 95 % interval in "
        )
        + f"`tables/{NAME}_time_courses.csv`, per behaviour too; lags outside an episode are "
        "not filled, so late lags rest on the longer episodes: `n_events`).",
    ]
    hm = explained[explained["area"] == "HM"].set_index("component")["mean"]
    som = explained[explained["area"] == "SOM"].set_index("component")["mean"]
    lines.append(
        f"One PCA space per seed and area, fitted on observation and execution together: the "
        f"first {len(hm)} components hold {hm.sum():.0%} of the HM variance and "
        f"{som.sum():.0%} of the SOM variance ({means(n_seeds)})."
    )
    lines.append(
        "Over units, the execution response and the observation increment correlate with "
        f"r = {format_interval(corr['r'], CORRELATION)} ({over_seeds(n_seeds)}); "
        "each response is the mean over every trial step of the change from its reference "
        "(execution: null input; observation increment: vision only)."
    )

    body = "\n\n".join(
        [
            (__doc__ or "").split("\n\n", 1)[1].strip(),
            report.figure(
                f"{NAME}_time_courses",
                plot_time_courses(tc_summary),
                "HM activation aligned to the onset of a behaviour (top) and to the teacher's "
                "action changes (bottom; steps from the event, dotted at 0), the mean over "
                "all units and over each class (field's definitions), in observation (solid) "
                "and execution (dashed; performance step 2) ("
                + interval_note(
                    n_seeds,
                    "mean over seeds; bands: 95 % interval over seeds on the logit scale of [0, 1]",
                )
                + "); each panel has its own y scale",
            ),
            report.table(f"{NAME}_time_courses_peaks", peaks),
            report.figure(
                f"{NAME}_class_raster",
                plot_raster(first_seed(class_rasters)),
                f"Seed {seed0}: the mean HM activation of all units and of each class "
                "(rows; darker: higher, colour bars) at each step (columns) of a typical "
                "episode of each behaviour (the episode of median length, its first "
                f"{RASTER_STEPS} steps at most; red lines separate the episodes, labelled "
                "with their behaviour), in observation (left) and execution (right)",
            ),
            report.figure(
                f"{NAME}_unit_raster",
                plot_raster(first_seed(rasters)),
                f"Seed {seed0}: the HM activation (darker: higher) of the {RASTER_UNITS} most "
                "strongly modulated units of each modulated class (rows) over the same steps "
                "and episodes, grouped by class and sorted by the behaviour they prefer in "
                "execution; the strips at the left give each unit's class ('class') and "
                "preferred behaviour ('pref.'), keyed below",
            ),
            report.figure(
                f"{NAME}_trajectories",
                plot_trajectories(first_seed(trajectories)),
                f"Seed {seed0}: the mean population trajectory of each behaviour (colours) "
                "over the steps since its onset, in the plane of the first two principal "
                "components of observation and execution together (the share of variance "
                "each explains on its axis), observation solid, execution dashed; HM "
                "activation (left) and SOM -distance (right); dot: the onset, cross: the "
                f"last step drawn, the last one reached by at least {V.MIN_EPISODES} episodes",
            ),
            report.table(f"{NAME}_explained", explained),
            report.figure(
                f"{NAME}_tuning",
                plot_tuning_curves(tuning_summary),
                "Class-mean tuning curves: the mean HM activation of each class's units "
                f"against the robot's x, y and phi ({TUNING_BINS} equal bins over the arena; "
                "1 unit = 3 cm, phi = 0 faces the front wall) in scene presentation (vision "
                "only, HM.r; top) and execution (HM.r2; bottom) ("
                + interval_note(
                    n_seeds,
                    "mean over seeds; bands: 95 % interval over seeds on the logit scale of [0, 1]",
                )
                + ")",
            ),
            "Tuning depth (a unit's largest minus smallest bin mean over bins of at least "
            f"{TUNING_MIN_STEPS} steps), averaged over the units of each class ("
            + ("this seed" if n_seeds < 2 else "mean over seeds with its 95 % interval")
            + f"; every class curve: `tables/{NAME}_tuning.csv`):",
            report.table(f"{NAME}_tuning_depth", depth_table),
            report.figure(
                f"{NAME}_scatter",
                plot_observation_execution(responses),
                "Each HM unit's observation increment (its observation response minus its "
                "vision-only response) against its execution response (execution step 2 "
                "minus the null input), "
                + ("one seed" if n_seeds < 2 else f"the units of all {n_seeds} seeds")
                + ", coloured by class (field's definitions); dashed: equal responses; grey "
                "lines: zero",
            ),
            report.table(f"{NAME}_responses", resp_table),
            " ".join(lines),
        ]
    )
    report.section(NAME, TITLE, body)
    return {
        "probe_views_explained": explained.to_dict(orient="records"),
        "probe_views_response_correlation": corr.to_dict(orient="records"),
    }


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
