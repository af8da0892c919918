"""mirror-analysis: the HM (F5) / SOM (F6) hierarchy of Elshaw, Weber, Zochios & Wermter.

The model core: input codes (:mod:`mirror_analysis.model.encoding`), the Helmholtz-machine area
(:class:`HMArea`), the self-organising map area (:class:`SOMArea`) and the hierarchy
(:class:`MirrorNetwork`), configured by typed dataclasses (:mod:`mirror_analysis.model.config`).
This package never imports a physics engine; see :mod:`mirror_analysis.embodiment`.
"""

from __future__ import annotations

from mirror_analysis._validation import NotFittedError
from mirror_analysis._version import __version__
from mirror_analysis.model.config import (
    CodeConfig,
    HMConfig,
    NetworkConfig,
    SOMConfig,
    TrainingConfig,
    preset,
)
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.model.hm import HMArea
from mirror_analysis.model.layout import InputLayout
from mirror_analysis.model.network import MirrorNetwork
from mirror_analysis.model.som import SigmaSchedule, SOMArea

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
