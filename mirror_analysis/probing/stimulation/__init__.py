"""Electrode-like stimulation of the trained hierarchy, as one namespace over its parts.

- :mod:`~mirror_analysis.probing.stimulation.electrode`: the sites and modes, contexts (a batch
  of performance inputs and its unstimulated pass) and one stimulated pass, the network's
  own (:mod:`mirror_analysis.model.passes`);
- :mod:`~mirror_analysis.probing.stimulation.doses`: dose-response curves, electrode surveys,
  the action criterion;
- :mod:`~mirror_analysis.probing.stimulation.output_potent`: the direct path analytically;
- :mod:`~mirror_analysis.probing.stimulation.thresholds`: logistic dose-response fits;
- :mod:`~mirror_analysis.probing.stimulation.sets`: the unit sets and their curves;
- :mod:`~mirror_analysis.probing.stimulation.f6_switch`: the SOM area (F6) as a switch.

Every public name of the parts is importable from here; the parts hold the code.
"""

from __future__ import annotations

from mirror_analysis.probing.stimulation.doses import (
    MEASURES,
    action_criterion,
    dose_columns,
    dose_response,
    electrode_survey,
)
from mirror_analysis.probing.stimulation.electrode import (
    HM_STEPS,
    SITE_LABELS,
    STIM_MODES,
    STIM_SITES,
    Context,
    Stimulated,
    check_doses,
    check_mode,
    clamp_levels,
    observed_quantile,
    performance_context,
    resting_context,
    site_size,
    stimulate,
    stimulate_checked,
    stimulated_pass,
    stimulation,
)
from mirror_analysis.probing.stimulation.f6_switch import (
    exclusive_winners,
    preferring_units,
    switch_margin,
    winner_margin,
)
from mirror_analysis.probing.stimulation.output_potent import (
    direct_projection,
    output_gains,
    target_action,
)
from mirror_analysis.probing.stimulation.sets import (
    set_curves,
    stimulation_sets,
)
from mirror_analysis.probing.stimulation.thresholds import (
    HALF_MAXIMAL,
    dose_thresholds,
    fit_threshold,
    logistic,
)

__all__ = [
    "HALF_MAXIMAL",
    "HM_STEPS",
    "MEASURES",
    "SITE_LABELS",
    "STIM_MODES",
    "STIM_SITES",
    "Context",
    "Stimulated",
    "action_criterion",
    "check_doses",
    "check_mode",
    "clamp_levels",
    "direct_projection",
    "dose_columns",
    "dose_response",
    "dose_thresholds",
    "electrode_survey",
    "exclusive_winners",
    "fit_threshold",
    "logistic",
    "observed_quantile",
    "output_gains",
    "performance_context",
    "preferring_units",
    "resting_context",
    "set_curves",
    "site_size",
    "stimulate",
    "stimulate_checked",
    "stimulated_pass",
    "stimulation",
    "stimulation_sets",
    "switch_margin",
    "target_action",
    "winner_margin",
]
