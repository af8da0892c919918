"""Figures: the paper's (Fig. 3-6, Table 1) in :mod:`.paper`; the probing toolkit's
in :mod:`.units`, :mod:`.maps`, :mod:`.population`, :mod:`.stimulation`, :mod:`.lesions`
and :mod:`.views`; intervals over seeds as every figure draws them (the report's bounded
method, none for one seed) in :mod:`.intervals`.

Every function returns a :class:`matplotlib.figure.Figure` and never shows it; the caller
chooses the backend (scripts and tests use Agg). :func:`save_figure` writes a PNG
atomically and closes the figure. Plot functions of the probing analyses take their
long-form table as ``data=`` (seaborn style) and live in one module per analysis.
"""

from __future__ import annotations

from mirror_analysis.plots.intervals import (
    draw_band,
    draw_errorbars,
    interval_note,
    mean_note,
    seed_intervals,
)
from mirror_analysis.plots.lesions import (
    plot_ablation_curves,
    plot_action_confusion,
    plot_class_lesions,
    plot_recognition_errors,
)
from mirror_analysis.plots.maps import (
    ACTION_COLOURS,
    BEHAVIOUR_COLOURS,
    plot_eta_map,
    plot_preference_map,
)
from mirror_analysis.plots.paper import (
    CMAP,
    motor_fields,
    plot_activation_sequence,
    plot_confusion,
    plot_input_codes,
    plot_motor_fields,
    plot_som_fields,
    plot_table1,
    recognition_heatmap,
    save_figure,
    sheet,
)
from mirror_analysis.plots.population import plot_alignment, plot_decoding, plot_rdms
from mirror_analysis.plots.stimulation import (
    plot_closed_loop_paths,
    plot_direct_vs_loop,
    plot_dose_response,
    plot_survey_maps,
    plot_switch_curves,
)
from mirror_analysis.plots.units import (
    CLASS_COLOURS,
    plot_class_map,
    plot_class_proportions,
    plot_congruence,
    plot_overlap,
)
from mirror_analysis.plots.views import (
    plot_observation_execution,
    plot_raster,
    plot_time_courses,
    plot_trajectories,
    plot_tuning_curves,
)

__all__ = [
    "ACTION_COLOURS",
    "BEHAVIOUR_COLOURS",
    "CLASS_COLOURS",
    "CMAP",
    "draw_band",
    "draw_errorbars",
    "interval_note",
    "mean_note",
    "motor_fields",
    "plot_ablation_curves",
    "plot_action_confusion",
    "plot_activation_sequence",
    "plot_alignment",
    "plot_class_lesions",
    "plot_class_map",
    "plot_class_proportions",
    "plot_closed_loop_paths",
    "plot_confusion",
    "plot_congruence",
    "plot_decoding",
    "plot_direct_vs_loop",
    "plot_dose_response",
    "plot_eta_map",
    "plot_input_codes",
    "plot_motor_fields",
    "plot_observation_execution",
    "plot_overlap",
    "plot_preference_map",
    "plot_raster",
    "plot_rdms",
    "plot_recognition_errors",
    "plot_som_fields",
    "plot_survey_maps",
    "plot_switch_curves",
    "plot_table1",
    "plot_time_courses",
    "plot_trajectories",
    "plot_tuning_curves",
    "recognition_heatmap",
    "save_figure",
    "seed_intervals",
    "sheet",
]
