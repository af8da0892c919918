"""mirror-analysis: the HM (F5) / SOM (F6) hierarchy of Elshaw, Weber, Zochios & Wermter.

The subpackages state the architecture (docs/architecture.md):

- :mod:`mirror_analysis.model`: the network (codes, the HM area :class:`HMArea`, the SOM area
  :class:`SOMArea`, the hierarchy :class:`MirrorNetwork`, its passes, perturbations and model
  files), configured by typed dataclasses (:mod:`mirror_analysis.model.config`);
- :mod:`mirror_analysis.reproduction`: the paper's experiments and the one-step networks;
- :mod:`mirror_analysis.probing`: the trained network recorded and studied like a cortex;
- :mod:`mirror_analysis.stats`: statistics over seeds and the claims protocol;
- :mod:`mirror_analysis.plots`: the figures.

The model's public names are importable from here; they are loaded when first used (PEP 562),
so that importing the package (the ``mirror-analysis`` command, ``--help``) loads neither the
model, nor numba, nor pandas. This package never imports a physics engine; a body reaches it
through :mod:`mirror_analysis.embodiment`.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

from mirror_analysis._version import __version__

if TYPE_CHECKING:
    from mirror_analysis._validation import NotFittedError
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

#: The module each public name (but ``__version__``) comes from, imported on first use.
_LAZY = {
    "NotFittedError": "mirror_analysis._validation",
    **{
        name: "mirror_analysis.model"
        for name in (
            "ACTIONS",
            "WORDS",
            "CodeConfig",
            "HMArea",
            "HMConfig",
            "InputLayout",
            "MirrorNetwork",
            "NetworkConfig",
            "SigmaSchedule",
            "SOMArea",
            "SOMConfig",
            "TrainingConfig",
            "preset",
        )
    },
}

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


def __getattr__(name: str) -> Any:
    """A public name of :data:`__all__`, imported from its module on first use (then kept);
    or a subpackage or module (``mirror_analysis.model``), imported as ``import`` would."""
    module = _LAZY.get(name)
    if module is not None:
        value = getattr(importlib.import_module(module), name)
    elif not name.startswith("__") and importlib.util.find_spec(f"{__name__}.{name}"):
        value = importlib.import_module(f"{__name__}.{name}")
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
