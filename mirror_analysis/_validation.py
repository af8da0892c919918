"""Input checks shared by every public entry point: one place, one wording."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import pandas as pd


class NotFittedError(ValueError, AttributeError):
    """A network asked to recognise, perform or act before it was trained or loaded.

    Subclasses both ``ValueError`` and ``AttributeError``, as scikit-learn's exception of
    the same name does, so code written for either keeps catching it.
    """


def check_fitted(model: object) -> None:
    """Refuse a model whose ``is_fitted_`` is not true (not trained, not loaded).

    Raises
    ------
    NotFittedError
        Naming the model's class and how to fit it.
    """
    if not getattr(model, "is_fitted_", False):
        raise NotFittedError(
            f"This {type(model).__name__} is not fitted yet; call fit() or load a trained "
            "model first"
        )


def as_float_array(
    value: object, name: str, *, shape: tuple[int | None, ...] | None = None
) -> np.ndarray:
    """Return ``value`` as a float64 array, refusing wrong shapes and non-finite entries.

    Parameters
    ----------
    value
        Anything ``np.asarray`` accepts.
    name
        The argument's name, used in the error message.
    shape
        Expected shape; ``None`` entries match any length.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {value!r:.80}") from exc
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            want is None or got == want for got, want in zip(arr.shape, shape, strict=True)
        )
        if not ok:
            want_txt = str(tuple("any" if s is None else s for s in shape)).replace("'", "")
            raise ValueError(f"{name} must have shape {want_txt}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        where = f" at index {tuple(int(k) for k in bad)}" if arr.ndim else ""
        raise ValueError(
            f"{name} contains a non-finite value ({float(arr[tuple(bad)])!r}{where}); "
            "expected finite numbers"
        )
    return arr


def check_positive(value: float, name: str, *, allow_zero: bool = False) -> float:
    """Refuse NaN, infinities and values <= 0 (or < 0 with ``allow_zero``)."""
    v = float(value)
    if not np.isfinite(v) or (v < 0 if allow_zero else v <= 0):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    return v


def check_choice(value: object, name: str, choices: Iterable[str]) -> str:
    """Refuse a string that is not one of ``choices``, listing the valid ones."""
    options = tuple(choices)
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"unknown {name} {value!r}; expected one of {options}")
    return value


def check_int(value: object, name: str, *, minimum: int = 1) -> int:
    """Refuse anything but an integer >= ``minimum`` (booleans included)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def as_batch(value: object, name: str, width: int) -> tuple[np.ndarray, bool]:
    """``(width,)`` or ``(n, width)`` as a 2-D array, and whether it was a single row."""
    arr = as_float_array(value, name)
    if arr.ndim not in (1, 2) or arr.shape[-1] != width:
        raise ValueError(f"{name} must have shape ({width},) or (n, {width}), got {arr.shape}")
    return np.atleast_2d(arr), arr.ndim == 1


def as_rows(value: object, name: str, width: int, n: int) -> np.ndarray:
    """One row for all ``n`` samples or one row each, as an ``(n, width)`` array."""
    arr = np.atleast_2d(as_float_array(value, name))
    if arr.shape[-1] != width or arr.ndim != 2 or len(arr) not in (1, n):
        raise ValueError(f"{name} must have shape ({width},) or ({n}, {width}), got {arr.shape}")
    return np.broadcast_to(arr, (n, width))


def check_rng(rng: object) -> np.random.Generator:
    """Refuse anything but a ``numpy.random.Generator`` (the only source of randomness)."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng)!r}")
    return rng


def check_table(data: object, columns: Sequence[str], what: str = "data") -> pd.DataFrame:
    """Refuse anything but a non-empty DataFrame with ``columns``, naming what it lacks."""
    if not isinstance(data, pd.DataFrame):
        raise ValueError(f"{what} must be a pandas DataFrame, got {type(data)!r}")
    missing = [c for c in columns if c not in data.columns]
    if missing:
        raise ValueError(f"{what} lacks columns {missing}; it has {list(data.columns)}")
    if len(data) == 0:
        raise ValueError(f"{what} has no rows")
    return data


def integer_array(value: object, name: str) -> np.ndarray:
    """``value`` as an ``int64`` array of unit indices (integer-valued floats accepted)."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:  # pragma: no cover - numpy accepts nearly all
        raise ValueError(f"{name} must be integer unit indices, got {value!r:.80}") from exc
    if arr.dtype == object:
        try:
            arr = arr.astype(np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name} must be integer unit indices, got {value!r:.80}") from exc
    if arr.size and arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains a non-finite value ({arr[~np.isfinite(arr)][0]!r})")
        if not np.all(arr == np.round(arr)):
            raise ValueError(f"{name} must be integer unit indices, got the value {arr.ravel()[0]}")
        arr = arr.astype(np.int64)
    elif arr.size and arr.dtype.kind not in "iu":
        raise ValueError(f"{name} must be integer unit indices, got dtype {arr.dtype}")
    return arr.astype(np.int64)


def as_units(
    units: object, n_units: int, name: str = "units", *, allow_empty: bool = True
) -> np.ndarray:
    """A unit set as sorted unique ``int64`` flat indices in ``0 .. n_units - 1``.

    A boolean mask of length ``n_units`` is accepted too; an empty set is refused unless
    ``allow_empty``.
    """
    raw = np.asarray(units)
    if raw.dtype == bool:
        if raw.shape != (n_units,):
            raise ValueError(f"{name} as a mask must have shape ({n_units},), got {raw.shape}")
        arr = np.flatnonzero(raw).astype(np.int64)
    else:
        arr = integer_array(units, name)
        if arr.ndim != 1:
            raise ValueError(f"{name} must be a 1-D array of unit indices, got shape {arr.shape}")
    if arr.size == 0 and not allow_empty:
        raise ValueError(f"{name} is an empty unit set: name at least one unit")
    if arr.size and (arr.min() < 0 or arr.max() >= n_units):
        bad = int(arr.min()) if arr.min() < 0 else int(arr.max())
        raise ValueError(
            f"unit index {bad} in {name} is out of range for {n_units} units (0 .. {n_units - 1})"
        )
    return np.unique(arr)
