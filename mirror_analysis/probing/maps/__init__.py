"""The SOM area's (F6) maps: what each SOM unit is selective for, as one namespace over its parts.

- :mod:`~mirror_analysis.probing.maps.selectivity`: selectivity maps (ANOVA by label,
  preferences, trial and episode means);
- :mod:`~mirror_analysis.probing.maps.bindings`: the SOM's bindings read from its winners
  (preferences, win counts, behaviour purity, neighbours, action topography);
- :mod:`~mirror_analysis.probing.maps.quality`: the map on the trials' inputs (quantisation,
  topography, winner stability).

Every public name of the parts is importable from here; the parts hold the code.
"""

from __future__ import annotations

from mirror_analysis.probing.maps.bindings import (
    action_topography,
    behaviour_purity_test,
    neighbour_pairs,
    som_preferences,
    win_counts,
)
from mirror_analysis.probing.maps.quality import (
    STABILITY_MEASURES,
    som_inputs,
    som_quality,
    winner_stability,
)
from mirror_analysis.probing.maps.selectivity import (
    DEFAULT_CONDITIONS,
    anova_by_label,
    episode_label_means,
    preference,
    trial_means,
    unit_selectivity,
)

__all__ = [
    "DEFAULT_CONDITIONS",
    "STABILITY_MEASURES",
    "action_topography",
    "anova_by_label",
    "behaviour_purity_test",
    "episode_label_means",
    "neighbour_pairs",
    "preference",
    "som_inputs",
    "som_preferences",
    "som_quality",
    "trial_means",
    "unit_selectivity",
    "win_counts",
    "winner_stability",
]
