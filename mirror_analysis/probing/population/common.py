"""What the population analyses share: the conditions they compare and their permutation p.

Do observation and execution share one population code, as mirror neurons would have it?
Three analyses of the recorded areas ask it, each in its module:

- :mod:`mirror_analysis.probing.population.decoding`: behaviour or action decoded from one
condition's
  population and tested on every condition;
- :mod:`mirror_analysis.probing.population.rsa`: representational dissimilarity matrices of the
  (behaviour, action) cells per condition, compared between conditions with and without the
  vision code partialled out;
- :mod:`mirror_analysis.probing.population.subspaces`: the alignment index of Elsayed et al. (2016),
  one condition's variance in another condition's top-k principal subspace.

All three compare :data:`POPULATION_CONDITIONS` by default, check the conditions they are
given alike and score an observed value against its permutation null alike. Responses and
labels are those of :mod:`mirror_analysis.probing.responses` (HM activations, SOM
``-distance``; actions are the teacher's in recognition, the produced ones in performance).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mirror_analysis._validation import check_choice
from mirror_analysis.probing.responses import AREAS, RESPONSE_SIGNALS

#: The compared conditions: execution (HM.r2) and the two observations (HM.r).
POPULATION_CONDITIONS = ("execution", "observation", "vision_only")


def _conditions(area: str, conditions: Sequence[str], minimum: int) -> list[str]:
    check_choice(area, "area", AREAS)
    conditions = list(conditions)
    if len(conditions) < minimum:
        raise ValueError(
            f"need at least {minimum} condition(s), got {conditions}; expected some of "
            f"{tuple(RESPONSE_SIGNALS[area])}"
        )
    if len(set(conditions)) != len(conditions):
        raise ValueError(f"conditions must be distinct, got {conditions}")
    for c in conditions:
        check_choice(c, f"condition for area {area}", tuple(RESPONSE_SIGNALS[area]))
    return conditions


def _permutation_p(observed: float, null: np.ndarray) -> float:
    return float((1 + np.sum(null >= observed - 1e-12)) / (1 + null.size))
