"""Lesions of the HM area: the one public entry point of the lesion analyses.

A lesion silences HM units at every HM site (:func:`mirror_analysis.model.perturb.lesion`);
the weights are never changed. Every lesion is measured by the two tests of the paper, Table 1
performance and recognition, and each kind of lesion asks one question, in its own module:

- :mod:`~mirror_analysis.probing.lesions.scoring`: both tests under a lesion
  (:func:`lesion_steps`, :func:`lesion_scores`, :class:`Scorer`) and their chance levels, the
  scores of the fully lesioned network (:func:`ablated_answers`, :func:`chance_levels`);
- :mod:`~mirror_analysis.probing.lesions.curves`: ablation curves (Morcos et al. 2018) along
  random and targeted orders of the units (:func:`ablation_curves`, :func:`curve_auc`,
  :func:`random_orders`, :func:`ranked_order`, :func:`class_first_order`,
  :func:`output_potency`, :func:`selectivity_index`);
- :mod:`~mirror_analysis.probing.lesions.dissociation`: set lesions beside size-matched random
  controls and the double dissociation of their deficits (:func:`set_lesions`,
  :func:`class_lesions`, :func:`lesion_deficits`, :func:`control_difference`,
  :func:`matched_difference`);
- :mod:`~mirror_analysis.probing.lesions.performance`: where a lesion acts in performance, per
  motor field (:func:`field_lesions`, :func:`action_deficits`, :func:`action_specificity`)
  and per path of the pass (:func:`path_lesions`).

The package's ``__init__`` holds no code of its own: it gathers the public names of those
four, so the analyses use the lesion toolkit as one namespace (``from mirror_analysis.probing
import lesions as L``).
"""

from __future__ import annotations

from mirror_analysis.probing.lesions.curves import (
    CURVE_COLUMNS,
    ablation_curves,
    check_fractions,
    check_order,
    class_first_order,
    curve_auc,
    n_ablated,
    output_potency,
    random_orders,
    ranked_order,
    selectivity_index,
)
from mirror_analysis.probing.lesions.dissociation import (
    DEFICIT_COLUMNS,
    KINDS,
    SET_COLUMNS,
    class_lesions,
    control_difference,
    damage,
    draw_lesions,
    lesion_deficits,
    matched_difference,
    random_lesions,
    set_lesions,
)
from mirror_analysis.probing.lesions.performance import (
    FIELD_COLUMNS,
    PERFORMANCE_HM_SITES,
    PERFORMANCE_PATHS,
    action_deficits,
    action_errors,
    action_specificity,
    field_lesions,
    path_lesions,
)
from mirror_analysis.probing.lesions.scoring import (
    METRICS,
    SCORE_COLUMNS,
    TESTS,
    Scorer,
    ablated_answers,
    chance_levels,
    lesion_scores,
    lesion_steps,
)

__all__ = [
    "CURVE_COLUMNS",
    "DEFICIT_COLUMNS",
    "FIELD_COLUMNS",
    "KINDS",
    "METRICS",
    "PERFORMANCE_HM_SITES",
    "PERFORMANCE_PATHS",
    "SCORE_COLUMNS",
    "SET_COLUMNS",
    "TESTS",
    "Scorer",
    "ablated_answers",
    "ablation_curves",
    "action_deficits",
    "action_errors",
    "action_specificity",
    "chance_levels",
    "check_fractions",
    "check_order",
    "class_first_order",
    "class_lesions",
    "control_difference",
    "curve_auc",
    "damage",
    "draw_lesions",
    "field_lesions",
    "lesion_deficits",
    "lesion_scores",
    "lesion_steps",
    "matched_difference",
    "n_ablated",
    "output_potency",
    "path_lesions",
    "random_lesions",
    "random_orders",
    "ranked_order",
    "selectivity_index",
    "set_lesions",
]
