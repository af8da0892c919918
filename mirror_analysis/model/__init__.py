"""The model: the HM (F5) / SOM (F6) hierarchy of Elshaw, Weber, Zochios & Wermter.

- :mod:`~mirror_analysis.model.config`: typed configuration, the paper's values as defaults,
  and the presets (``paper``, ``quick``).
- :mod:`~mirror_analysis.model.encoding` and :mod:`~mirror_analysis.model.layout`: the input
  codes (vision, motor, language) and where each sits in the layers' input vectors.
- :mod:`~mirror_analysis.model.hm`: the Helmholtz-machine area (wake-sleep).
- :mod:`~mirror_analysis.model.som`: the self-organising map area.
- :mod:`~mirror_analysis.model.kernels`: the compiled training loops of both areas.
- :mod:`~mirror_analysis.model.demonstrations`: demonstration tables as training codes, checked
  whole and encoded a chunk at a time.
- :mod:`~mirror_analysis.model.network`: the hierarchy (training, model files).
- :mod:`~mirror_analysis.model.passes`: the recognition and performance passes, stage by
  stage, with the perturbation sites and hooks every probe and perturbation runs through.
- :mod:`~mirror_analysis.model.perturb`: stimulation and ablation at those sites.
- :mod:`~mirror_analysis.model.modelfile`: ``.npz`` + JSON model files.

The model imports nothing from :mod:`mirror_analysis.probing` or
:mod:`mirror_analysis.reproduction` (``tests/test_architecture.py``).
"""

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
    "SOMArea",
    "SOMConfig",
    "SigmaSchedule",
    "TrainingConfig",
    "preset",
]
