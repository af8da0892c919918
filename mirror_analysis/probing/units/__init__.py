"""The classification of HM ("F5") units, as one namespace over its parts.

The classification is split by topic; this package is its entry point, so that ``from
mirror_analysis.probing import units as C`` reaches every public name of every part (the
report's ``probe_units`` section and the tests use it so). It holds no code of its own:

- :mod:`mirror_analysis.probing.units.modulation`: the tested conditions and their references,
  per-unit signed-rank tests, every unit tested in every behaviour x action cell;
- :mod:`mirror_analysis.probing.units.classes`: the field's classes (mirror, canonical,
  purely motor, visual, unmodulated) and the previous pooled definitions;
- :mod:`mirror_analysis.probing.units.tables`: class proportions, transitions between the
  definitions, the min-effect sweep, enrichment of a class in the motor fields;
- :mod:`mirror_analysis.probing.units.motor_fields`: the motor units' receptive fields and where
  recognition and performance differ on the sheet;
- :mod:`mirror_analysis.probing.units.congruence`: congruence of mirror units against a
  state-matched null.
"""

from __future__ import annotations

from mirror_analysis.probing.units.classes import (
    CLASSES,
    DEFINITIONS,
    PREVIOUS_CLASSES,
    classes_from_cells,
    classify_pooled,
    classify_units,
)
from mirror_analysis.probing.units.congruence import (
    CONGRUENCE,
    STATE_BINS,
    TUNING_LABELS,
    ambiguous_steps,
    congruence_counts,
    effective_sets,
    permute_within,
    state_bins,
)
from mirror_analysis.probing.units.modulation import (
    BASELINE,
    CELL_COLUMNS,
    CONDITION_TESTS,
    CONSTANT_SD,
    EXACT_MAX_EPISODES,
    EXECUTION,
    EXECUTION_MOTOR,
    MIN_TRIALS,
    OBSERVATION,
    TRIAL_NEEDS,
    VISION_ONLY,
    cell_modulation,
    episode_means,
    label_tuning,
    modulation,
    overlap_index,
    produced_actions,
)
from mirror_analysis.probing.units.motor_fields import (
    motor_receptive_fields,
    rf_columns,
    rf_localisation,
)
from mirror_analysis.probing.units.tables import (
    class_proportions,
    class_transitions,
    mirror_fraction,
    rf_enrichment,
    threshold_sweep,
)

__all__ = [
    "BASELINE",
    "CELL_COLUMNS",
    "CLASSES",
    "CONDITION_TESTS",
    "CONGRUENCE",
    "CONSTANT_SD",
    "DEFINITIONS",
    "EXACT_MAX_EPISODES",
    "EXECUTION",
    "EXECUTION_MOTOR",
    "MIN_TRIALS",
    "OBSERVATION",
    "PREVIOUS_CLASSES",
    "STATE_BINS",
    "TRIAL_NEEDS",
    "TUNING_LABELS",
    "VISION_ONLY",
    "ambiguous_steps",
    "cell_modulation",
    "class_proportions",
    "class_transitions",
    "classes_from_cells",
    "classify_pooled",
    "classify_units",
    "congruence_counts",
    "effective_sets",
    "episode_means",
    "label_tuning",
    "mirror_fraction",
    "modulation",
    "motor_receptive_fields",
    "overlap_index",
    "permute_within",
    "produced_actions",
    "rf_columns",
    "rf_enrichment",
    "rf_localisation",
    "state_bins",
    "threshold_sweep",
]
