"""mirror-analysis: the HM (F5) / SOM (F6) hierarchy of Elshaw, Weber, Zochios & Wermter.

The subpackages state the architecture (docs/architecture.md):

- :mod:`mirror_analysis.model`: the network (codes, the HM area :class:`HMArea`, the SOM area
  :class:`SOMArea`, the hierarchy :class:`MirrorNetwork`, its passes, perturbations and model
  files), configured by typed dataclasses (:mod:`mirror_analysis.model.config`);
- :mod:`mirror_analysis.reproduction`: the paper's experiments and the one-step networks;
- :mod:`mirror_analysis.probing`: the trained network recorded and studied like a cortex;
- :mod:`mirror_analysis.stats`: statistics over seeds and the claims protocol;
- :mod:`mirror_analysis.plots`: the figures.

The model's public names are importable from here. This package never imports a physics
engine; a body reaches it through :mod:`mirror_analysis.embodiment`.
"""

from __future__ import annotations

from mirror_analysis._validation import NotFittedError
from mirror_analysis._version import __version__
from mirror_analysis.model import (
    ACTIONS,
    WORDS,
    CodeConfig,
    HMArea,
    HMConfig,
    InputLayout,
    MirrorNetwork,
    NetworkConfig,
    SigmaSchedule,
    SOMArea,
    SOMConfig,
    TrainingConfig,
    preset,
)

__all__ = [
    "ACTIONS",
    "WORDS",
    "CodeConfig",
    "HMArea",
    "HMConfig",
    "InputLayout",
    "MirrorNetwork",
    "NetworkConfig",
    "NotFittedError",
    "SOMArea",
    "SOMConfig",
    "SigmaSchedule",
    "TrainingConfig",
    "__version__",
    "preset",
]
