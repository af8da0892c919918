"""Input codes of paper section 2.4 and decoders back from them.

- Vision: x and y on 36-unit arrays, phi on a 24-unit circular array, each a Gaussian hill
  of activation (a neural population code) with peak 2.
- Motor: 4 units, the active one at 4.
- Language: 4 rows x 20 phonological features, one row per phoneme, every word scaled to
  one common Euclidean length so its ON values lie between 2 and about 2.4.

All encoders accept scalars or 1-D arrays (one code per row) and return float64 arrays.
"""

from __future__ import annotations

import csv
import functools
from importlib import resources

import numpy as np

from mirror_analysis._validation import as_float_array, as_rows, check_choice, check_positive
from mirror_analysis.model.config import CodeConfig
from mirror_analysis.model.layout import N_LANGUAGE, N_MOTOR, N_PHONEME_FEATURES, N_PHONEME_ROWS

ACTIONS: tuple[str, ...] = ("forward", "backward", "right", "left")
WORDS: tuple[str, ...] = ("go", "pick", "lift")
#: Phoneme transcriptions of the three words (SAMPA-style symbols of the shipped table).
WORD_PHONEMES: dict[str, tuple[str, ...]] = {
    "go": ("g", "@", "U"),
    "pick": ("p", "I", "k"),
    "lift": ("l", "I", "f", "t"),
}

_DEFAULT_CODES = CodeConfig()


def population_code(
    value: float | np.ndarray,
    n_units: int,
    low: float,
    high: float,
    *,
    sigma: float,
    peak: float = 2.0,
    circular: bool = False,
) -> np.ndarray:
    """A Gaussian hill of activation centred on ``value``.

    Parameters
    ----------
    value
        The coded value(s); shape ``()`` or ``(n,)``.
    n_units
        Number of units in the array.
    low, high
        The coded range. Non-circular: unit centres at ``linspace(low, high, n_units)``
        and values outside ``[low, high]`` are refused. Circular: the range is one period,
        centres at ``low + k (high - low) / n_units`` and values are wrapped.
    sigma
        Width of the hill in units of the array spacing.
    peak
        Activation of a unit exactly at the value.
    circular
        Wrap distances around the period (for angles).

    Returns
    -------
    numpy.ndarray
        Shape ``(n_units,)`` or ``(n, n_units)``.
    """
    if isinstance(n_units, bool) or not isinstance(n_units, (int, np.integer)) or n_units < 2:
        raise ValueError(f"n_units must be an integer >= 2, got {n_units!r}")
    check_positive(sigma, "sigma")
    check_positive(peak, "peak")
    low, high = float(low), float(high)
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise ValueError(f"need finite low < high, got low={low!r}, high={high!r}")
    v = as_float_array(value, "value")
    if v.ndim > 1:
        raise ValueError(f"value must be a scalar or 1-D array, got shape {v.shape}")
    if circular:
        period = high - low
        spacing = period / n_units
        centres = low + spacing * np.arange(n_units)
        diff = np.subtract.outer(v, centres)
        diff = (diff + period / 2) % period - period / 2
    else:
        if np.any((v < low) | (v > high)):
            bad = v[(v < low) | (v > high)].flat[0]
            raise ValueError(f"value {bad!r} lies outside the coded range [{low}, {high}]")
        spacing = (high - low) / (n_units - 1)
        centres = np.linspace(low, high, n_units)
        diff = np.subtract.outer(v, centres)
    d = diff / spacing
    return peak * np.exp(-(d * d) / (2.0 * sigma * sigma))


def decode_population(
    code: np.ndarray, low: float, high: float, *, circular: bool = False
) -> np.ndarray | float:
    """The value a population code stands for.

    Circular codes: the angle of the population vector (the activation-weighted sum of
    the units' unit vectors). Non-circular codes: the vertex of the parabola through the
    log activations of the peak unit and its two neighbours, which is exact for a
    Gaussian hill even where the hill is cut by the end of the array (a plain population
    vector is biased there); codes with non-positive values there fall back to the
    activation-weighted mean of the unit centres.
    """
    a = as_float_array(code, "code")
    if a.ndim not in (1, 2):
        raise ValueError(f"code must be 1-D or 2-D, got shape {a.shape}")
    n_units = a.shape[-1]
    total = a.sum(axis=-1)
    if np.any(total <= 0):
        raise ValueError("code has no positive activation to decode")
    if circular:
        period = high - low
        angles = 2 * np.pi * np.arange(n_units) / n_units
        c = (a * np.cos(angles)).sum(axis=-1)
        s = (a * np.sin(angles)).sum(axis=-1)
        out = low + (np.arctan2(s, c) % (2 * np.pi)) / (2 * np.pi) * period
        out = np.where(out >= high, out - period, out)
    else:
        centres = np.linspace(low, high, n_units)
        mean = (a * centres).sum(axis=-1) / total
        mid = np.clip(np.argmax(a, axis=-1), 1, n_units - 2)
        three = np.take_along_axis(
            np.atleast_2d(a), np.atleast_1d(mid)[:, None] + np.array([-1, 0, 1]), axis=-1
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            lg = np.log(three)
            curvature = lg[:, 0] - 2 * lg[:, 1] + lg[:, 2]
            shift = 0.5 * (lg[:, 0] - lg[:, 2]) / curvature
        spacing = (high - low) / (n_units - 1)
        vertex = low + (np.atleast_1d(mid) + shift) * spacing
        ok = np.all(three > 0, axis=-1) & (curvature < 0) & np.isfinite(vertex)
        out = np.where(ok, vertex, np.atleast_1d(mean)).reshape(np.shape(mean))
    return float(out) if np.ndim(out) == 0 else out


def _wrap_angle(phi: np.ndarray) -> np.ndarray:
    """Wrap to (-pi, pi]."""
    return np.pi - (np.pi - phi) % (2 * np.pi)


def encode_vision(
    x: float | np.ndarray,
    y: float | np.ndarray,
    phi: float | np.ndarray,
    config: CodeConfig = _DEFAULT_CODES,
) -> np.ndarray:
    """The high-level vision code ``[x (36), y (36), phi (24)]``, peak 2.

    ``phi`` is an angle in radians (any real value; it is wrapped).

    Raises
    ------
    ValueError
        If an argument is not numeric or not finite (naming it), or the shapes of ``x``,
        ``y`` and ``phi`` do not broadcast together.
    """
    c = config
    arrays = as_float_array(x, "x"), as_float_array(y, "y"), as_float_array(phi, "phi")
    try:
        xa, ya, phia = np.broadcast_arrays(*arrays)
    except ValueError as exc:
        raise ValueError(f"x, y and phi must have matching shapes: {exc}") from exc
    px = population_code(xa, c.n_x, *c.x_range, sigma=c.sigma_x, peak=c.vision_peak)
    py = population_code(ya, c.n_y, *c.y_range, sigma=c.sigma_y, peak=c.vision_peak)
    pphi = population_code(
        _wrap_angle(phia),
        c.n_phi,
        -np.pi,
        np.pi,
        sigma=c.sigma_phi,
        peak=c.vision_peak,
        circular=True,
    )
    return np.concatenate([px, py, pphi], axis=-1)


def decode_vision(
    code: np.ndarray, config: CodeConfig = _DEFAULT_CODES
) -> tuple[np.ndarray | float, np.ndarray | float, np.ndarray | float]:
    """(x, y, phi) back from a vision code of shape ``(96,)`` or ``(n, 96)``."""
    c = config
    n = c.n_x + c.n_y + c.n_phi
    a = as_float_array(code, "vision code")
    if a.shape[-1] != n:
        raise ValueError(f"vision code must have {n} units in its last axis, got {a.shape}")
    x = decode_population(a[..., : c.n_x], *c.x_range)
    y = decode_population(a[..., c.n_x : c.n_x + c.n_y], *c.y_range)
    phi = decode_population(a[..., c.n_x + c.n_y :], -np.pi, np.pi, circular=True)
    return x, y, phi


def _as_names(value: str | object, name: str, choices: tuple[str, ...]) -> list[str]:
    names = [value] if isinstance(value, str) else list(value)  # type: ignore[call-overload]
    for v in names:
        check_choice(v, name, choices)
    return names


def encode_motor(
    action: str | list[str] | np.ndarray, config: CodeConfig = _DEFAULT_CODES
) -> np.ndarray:
    """The 4 motor units (forward, backward, right, left), the active one at 4."""
    names = _as_names(action, "action", ACTIONS)
    idx = np.array([ACTIONS.index(a) for a in names])
    out = np.zeros((len(names), N_MOTOR))
    out[np.arange(len(names)), idx] = config.motor_value
    return out[0] if isinstance(action, str) else out


def decode_motor(motor: np.ndarray) -> str | np.ndarray:
    """The action of the winning (most active) motor unit."""
    a = as_float_array(motor, "motor")
    if a.shape[-1] != N_MOTOR:
        raise ValueError(f"motor activations need {N_MOTOR} units in the last axis, got {a.shape}")
    idx = np.argmax(a, axis=-1)
    names = np.asarray(ACTIONS, dtype=object)[idx]
    return str(names) if np.ndim(idx) == 0 else names


@functools.cache
def phoneme_table() -> dict[str, np.ndarray]:
    """The 46-phoneme x 20-feature table shipped as package data (see data/README.md)."""
    text = resources.files("mirror_analysis").joinpath("data/phoneme_features.csv").read_text()
    rows = list(csv.reader(text.splitlines()))
    header, body = rows[0], rows[1:]
    if len(header) != N_PHONEME_FEATURES + 1:
        raise ValueError(f"phoneme table must have {N_PHONEME_FEATURES} features, got {header}")
    table = {row[0]: np.array([float(v) for v in row[1:]]) for row in body}
    for arr in table.values():
        arr.setflags(write=False)
    return table


@functools.cache
def _word_patterns(word_on_min: float) -> np.ndarray:
    table = phoneme_table()
    raw = np.zeros((len(WORDS), N_PHONEME_ROWS, N_PHONEME_FEATURES))
    for w, word in enumerate(WORDS):
        for row, phoneme in enumerate(WORD_PHONEMES[word]):
            raw[w, row] = table[phoneme]
    raw = raw.reshape(len(WORDS), N_LANGUAGE)
    n_on = raw.sum(axis=1)
    length = word_on_min * np.sqrt(n_on.max())
    patterns = raw * (length / np.linalg.norm(raw, axis=1))[:, None]
    patterns.setflags(write=False)
    return patterns


def word_patterns(config: CodeConfig = _DEFAULT_CODES) -> np.ndarray:
    """The (3, 80) language codes of ``WORDS``, all of one Euclidean length.

    The common length is ``word_on_min * sqrt(max ON count)``: the word with most ON
    features gets ON values of exactly ``word_on_min`` (2), shorter words larger ones.
    """
    return _word_patterns(float(config.word_on_min))


def encode_word(
    word: str | list[str] | np.ndarray, config: CodeConfig = _DEFAULT_CODES
) -> np.ndarray:
    """The 80-unit language code (4 rows x 20 features, row-major) of a word or words."""
    names = _as_names(word, "word", WORDS)
    out = word_patterns(config)[[WORDS.index(w) for w in names]].copy()
    return out[0] if isinstance(word, str) else out


def word_distances(language: np.ndarray, config: CodeConfig = _DEFAULT_CODES) -> np.ndarray:
    """Euclidean distance of language activations ``(..., 80)`` to each word pattern."""
    a = as_float_array(language, "language")
    if a.shape[-1] != N_LANGUAGE:
        raise ValueError(f"language code needs {N_LANGUAGE} units in the last axis, got {a.shape}")
    diff = a[..., None, :] - word_patterns(config)
    return np.sqrt((diff * diff).sum(axis=-1))


def decode_word(language: np.ndarray, config: CodeConfig = _DEFAULT_CODES) -> str | np.ndarray:
    """The nearest word pattern (Euclidean) to language activations."""
    idx = np.argmin(word_distances(language, config), axis=-1)
    names = np.asarray(WORDS, dtype=object)[idx]
    return str(names) if np.ndim(idx) == 0 else names


def _are_names(value: object) -> bool:
    if isinstance(value, str):
        return True
    return (
        isinstance(value, (list, tuple, np.ndarray))
        and len(value) > 0
        and all(isinstance(v, str) for v in value)
    )


def motor_rows(
    motor: str | list[str] | np.ndarray, n: int, config: CodeConfig = _DEFAULT_CODES
) -> np.ndarray:
    """Motor input for ``n`` samples from action name(s) or motor codes, ``(n, 4)``."""
    if _are_names(motor):
        motor = encode_motor(motor, config)  # type: ignore[arg-type]
    return as_rows(motor, "motor", N_MOTOR, n)


def language_rows(
    word: str | list[str] | np.ndarray, n: int, config: CodeConfig = _DEFAULT_CODES
) -> np.ndarray:
    """Language input for ``n`` samples from word(s) or language codes, ``(n, 80)``."""
    if _are_names(word):
        word = encode_word(word, config)  # type: ignore[arg-type]
    return as_rows(word, "language", N_LANGUAGE, n)
