"""Typed, validated configuration: the paper's values are the defaults.

Every parameter of sections 2.2-2.4 of the paper has one home here (see
``docs/paper_to_code.md``). Validation happens in ``__post_init__`` and nowhere else, so an
impossible configuration is refused the moment it is built. A *preset* names a whole
configuration: ``paper`` (the defaults) and ``quick`` (a small run for smoke tests).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mirror_analysis._validation import check_choice, check_int, check_positive

ENGINES = ("numba", "numpy")
DTYPES = ("float32", "float64")


def _check_range(value: tuple[float, float], name: str) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}") from exc
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise ValueError(f"{name} must be finite with low < high, got {value!r}")
    return (low, high)


@dataclass(frozen=True)
class CodeConfig:
    """Input codes of paper section 2.4 (``mirror_analysis.model.encoding``).

    Widths ``sigma_*`` are in units of the array spacing. The ranges are those of the
    nearest-wall vision frame that ``sim_bullet`` guarantees (x up to half the arena depth,
    y along the longest wall); see ``docs/paper_to_code.md``.
    """

    n_x: int = 36
    n_y: int = 36
    n_phi: int = 24
    x_range: tuple[float, float] = (0.0, 33.0)
    y_range: tuple[float, float] = (-33.0, 33.0)
    sigma_x: float = 3.0
    sigma_y: float = 3.0
    sigma_phi: float = 2.0
    vision_peak: float = 2.0
    motor_value: float = 4.0
    word_on_min: float = 2.0

    def __post_init__(self) -> None:
        for name in ("n_x", "n_y", "n_phi"):
            check_int(getattr(self, name), name, minimum=2)
        for name in (
            "sigma_x",
            "sigma_y",
            "sigma_phi",
            "vision_peak",
            "motor_value",
            "word_on_min",
        ):
            check_positive(getattr(self, name), name)
        object.__setattr__(self, "x_range", _check_range(self.x_range, "x_range"))
        object.__setattr__(self, "y_range", _check_range(self.y_range, "y_range"))


@dataclass(frozen=True)
class HMConfig:
    """The HM area (paper 2.2; docs/paper_to_code.md).

    ``sleep_draws`` is the number of points of each sleep code's blob: None (default) draws
    it per code from Binomial(N, 1/11), as the authors' simulator does
    (:func:`mirror_analysis.model.hm.sleep_draw_counts`); an integer fixes it.
    """

    n_rows: int = 32
    n_cols: int = 32
    beta: float = 2.0
    n_sparse: float = 64.0
    eta: float = 0.001
    epsilon: float = 0.01
    decay: float = 0.015
    direction_change_boost: float = 5.0
    init_scale: float = 0.01
    sleep_value: float = 0.75
    sleep_draws: int | None = None
    sleep_sigma: float = 1.0

    def __post_init__(self) -> None:
        check_int(self.n_rows, "n_rows")
        check_int(self.n_cols, "n_cols")
        for name in ("beta", "n_sparse", "eta", "epsilon", "sleep_value", "sleep_sigma"):
            check_positive(getattr(self, name), name)
        for name in ("decay", "init_scale"):
            check_positive(getattr(self, name), name, allow_zero=True)
        check_positive(self.direction_change_boost, "direction_change_boost")
        if self.sleep_draws is not None:
            check_int(self.sleep_draws, "sleep_draws")

    @property
    def n_units(self) -> int:
        return self.n_rows * self.n_cols


@dataclass(frozen=True)
class SOMConfig:
    """The SOM area (paper 2.3; docs/paper_to_code.md).

    ``sigma_knots`` are (fraction of training, sigma) pairs of a piecewise-linear schedule.
    ``neighbourhood_cutoff`` truncates the Gaussian neighbourhood where it falls below that
    value (an explicit, documented truncation; 0 gives the untruncated Gaussian).
    """

    n_rows: int = 24
    n_cols: int = 24
    alpha: float = 0.01
    sigma_knots: tuple[tuple[float, float], ...] = ((0.0, 12.0), (0.1, 1.0), (1.0, 0.01))
    init_scale: float = 0.1
    neighbourhood_cutoff: float = 1e-9

    def __post_init__(self) -> None:
        check_int(self.n_rows, "n_rows")
        check_int(self.n_cols, "n_cols")
        check_positive(self.alpha, "alpha")
        check_positive(self.init_scale, "init_scale", allow_zero=True)
        cutoff = float(self.neighbourhood_cutoff)
        if not (0.0 <= cutoff < 1.0):
            raise ValueError(f"neighbourhood_cutoff must lie in [0, 1), got {cutoff!r}")
        object.__setattr__(self, "sigma_knots", validate_knots(self.sigma_knots))

    @property
    def n_units(self) -> int:
        return self.n_rows * self.n_cols


def validate_knots(knots: object) -> tuple[tuple[float, float], ...]:
    """Check a piecewise-linear schedule: fractions rise from 0 to 1, every sigma > 0."""
    try:
        pairs = tuple((float(f), float(s)) for f, s in knots)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"sigma_knots must be (fraction, sigma) pairs, got {knots!r}") from exc
    if len(pairs) < 2:
        raise ValueError(f"sigma_knots needs at least two knots, got {pairs!r}")
    fractions = [f for f, _ in pairs]
    if fractions[0] != 0.0 or fractions[-1] != 1.0 or any(np.diff(fractions) <= 0):
        raise ValueError(
            f"sigma_knots fractions must increase strictly from 0.0 to 1.0, got {fractions}"
        )
    for _, sigma in pairs:
        check_positive(sigma, "sigma in sigma_knots")
    return pairs


@dataclass(frozen=True)
class TrainingConfig:
    """How many examples each layer sees (paper: about 500,000) and how they are computed.

    Samples are taken in stream order, cycling through the data when it is shorter.
    ``engine`` picks the compiled (numba) loop or the plain numpy loop over the public
    one-step functions; both compute the same equations. ``dtype`` is the precision of the
    weights and of every computation on them (float32 by default: it halves the memory
    traffic that bounds the speed, and its 7 significant digits resolve the smallest update
    of the paper's rules, a decay of eta * 0.015 = 1.5e-5 of a weight).
    """

    hm_samples: int = 500_000
    som_samples: int = 500_000
    engine: str = "numba"
    dtype: str = "float32"
    chunk_size: int = 4096

    def __post_init__(self) -> None:
        check_int(self.hm_samples, "hm_samples")
        check_int(self.som_samples, "som_samples")
        check_int(self.chunk_size, "chunk_size")
        check_choice(self.engine, "engine", ENGINES)
        check_choice(self.dtype, "dtype", DTYPES)

    @property
    def loop_options(self) -> dict[str, Any]:
        """The keyword arguments every ``fit`` loop takes from this configuration."""
        return {"engine": self.engine, "chunk_size": self.chunk_size}


@dataclass(frozen=True)
class NetworkConfig:
    """The whole hierarchy: codes, both areas, training and the one seed."""

    codes: CodeConfig = field(default_factory=CodeConfig)
    hm: HMConfig = field(default_factory=HMConfig)
    som: SOMConfig = field(default_factory=SOMConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        for name, cls in (
            ("codes", CodeConfig),
            ("hm", HMConfig),
            ("som", SOMConfig),
            ("training", TrainingConfig),
        ):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {getattr(self, name)!r}")
        check_int(self.seed, "seed", minimum=0)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dictionary (tuples become lists)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NetworkConfig:
        """Rebuild a configuration from :meth:`to_dict` output, refusing unknown keys."""
        parts: dict[str, Any] = {}
        sections = {"codes": CodeConfig, "hm": HMConfig, "som": SOMConfig}
        sections["training"] = TrainingConfig
        for key, value in data.items():
            if key in sections:
                sub = sections[key]
                names = {f.name for f in dataclasses.fields(sub)}
                unknown = set(value) - names
                if unknown:
                    raise ValueError(f"unknown {key} configuration keys {sorted(unknown)}")
                kwargs = {k: _untuple(v) for k, v in value.items()}
                parts[key] = sub(**kwargs)
            elif key == "seed":
                parts[key] = value
            else:
                raise ValueError(f"unknown configuration key {key!r}")
        return cls(**parts)

    def replace(self, **changes: Any) -> NetworkConfig:
        """A copy with some fields changed (and validated again)."""
        return dataclasses.replace(self, **changes)

    def hash(self) -> str:
        """A stable short hash of the whole configuration (cache keys, reports)."""
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _untuple(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_untuple(v) for v in value)
    return value


def _quick() -> NetworkConfig:
    return NetworkConfig(training=TrainingConfig(hm_samples=40_000, som_samples=40_000))


PRESETS = {"paper": NetworkConfig, "quick": _quick}


def preset(name: str) -> NetworkConfig:
    """The configuration named ``name``: ``'paper'`` (the defaults) or ``'quick'``."""
    check_choice(name, "preset", PRESETS)
    return PRESETS[name]()
