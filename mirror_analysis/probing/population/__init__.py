"""Population analyses of the HM and SOM areas, as one namespace over their parts.

- :mod:`~mirror_analysis.probing.population.common`: the conditions they compare and the
  permutation p-value they share;
- :mod:`~mirror_analysis.probing.population.decoding`: cross-condition decoding;
- :mod:`~mirror_analysis.probing.population.rsa`: representational similarity;
- :mod:`~mirror_analysis.probing.population.subspaces`: subspace alignment.

Every public name of the parts is importable from here; the parts hold the code.
"""

from __future__ import annotations

from mirror_analysis.probing.population.common import (
    POPULATION_CONDITIONS,
)
from mirror_analysis.probing.population.decoding import (
    cross_decoding,
    episode_folds,
)
from mirror_analysis.probing.population.rsa import (
    PATTERNS,
    condition_rdms,
    partial_spearman,
    rdm_similarity,
    vision_codes,
)
from mirror_analysis.probing.population.subspaces import (
    alignment_index,
    random_alignment,
    subspace_alignment,
)

__all__ = [
    "PATTERNS",
    "POPULATION_CONDITIONS",
    "alignment_index",
    "condition_rdms",
    "cross_decoding",
    "episode_folds",
    "partial_spearman",
    "random_alignment",
    "rdm_similarity",
    "subspace_alignment",
    "vision_codes",
]
