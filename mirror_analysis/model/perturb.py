"""Stimulation and ablation: clamp, silence, scale, drive or inject current into any units.

A :class:`Perturbation` names a *site* of a pass through the hierarchy, the same
``area.signal`` names the probes record (:mod:`mirror_analysis.probing.probes`), a set of units and
what is done to them:

================  ===========================  ==========================================
site              pass                         what it is
================  ===========================  ==========================================
``HM.r``          recognition                  HM activation from vision + motor
``HM.r1``         performance, step 1          HM activation from vision alone
``SOM.distance``  recognition and performance  each SOM unit's distance to its input
``HM.r2``         performance, step 2          the SOM winner's HM weights
``motor.output``  performance                  the motor rows of ``W_td r2``
``language``      recognition                  the winner's language weights (top-down)
================  ===========================  ==========================================

Modes:

- ``current`` (HM sites only: :data:`CURRENT_SITES`): electrode-like current injected into
  the units' *net input*, before the HM transfer function ``f``, so the output stays in
  ``f``'s range ``(0, 1)``. At ``HM.r`` and ``HM.r1`` the net input is ``W_bu z``. At
  ``HM.r2`` the top-down drive has no explicit net input (the paper sets ``r2`` to the SOM
  winner's HM weights), so it is the net input that ``f`` maps to those weights,
  ``f^-1(r2)`` (:meth:`~mirror_analysis.model.hm.HMArea.inverse_transfer`): the driven unit's
  output becomes ``f(f^-1(r2) + value)``. Currents of several perturbations of one site add;
  a total current of 0 leaves a unit as it is.
- ``clamp`` sets the units' output to ``value``; ``silence`` sets it to the site's silent
  level (0 for activations; ``+inf`` for SOM distances, i.e. the unit can no longer win);
  ``scale`` multiplies it by ``value``; ``add`` adds ``value`` to the output, after ``f``
  (on SOM distances a *negative* value excites, since the smallest distance wins).

``value`` is one number or one number per unit (e.g. each unit clamped to its own observed
maximum). Currents act first (they change the net input); the other modes act on the
output, in the order given, so a clamp or a silence overrides a current. ``rows`` limits a
perturbation to some rows of a batch (trials interleaved with unperturbed ones, or one unit
per row in an electrode survey); the other rows keep their unperturbed value exactly.

The passes (:mod:`mirror_analysis.model.passes`) apply them at each site, so
:meth:`MirrorNetwork.recognise`, :meth:`~MirrorNetwork.perform` and
:meth:`~MirrorNetwork.act` take ``perturbations=``; the weights are never changed.
:func:`lesion` silences units at every site of an area (a lesion is permanent: it acts in
recognition and in both performance steps).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

MODES = ("clamp", "silence", "scale", "add", "current")
#: Perturbation sites per pass, in the order the pass reaches them.
RECOGNITION_SITES = ("HM.r", "SOM.distance", "language.top_down")
PERFORMANCE_SITES = ("HM.r1", "SOM.distance", "HM.r2", "motor.output")
SITES = tuple(dict.fromkeys(RECOGNITION_SITES + PERFORMANCE_SITES))
#: The sites whose units have a transfer function, where a current can be injected.
CURRENT_SITES = ("HM.r", "HM.r1", "HM.r2")
#: Sites of each area (for lesions).
AREA_SITES = {
    "HM": ("HM.r", "HM.r1", "HM.r2"),
    "SOM": ("SOM.distance",),
    "motor": ("motor.output",),
    "language": ("language.top_down",),
}


@dataclass(frozen=True, eq=False)
class Perturbation:
    """Do ``mode`` (with ``value``) to ``units`` of the signal at ``site``.

    Parameters
    ----------
    site
        One of :data:`SITES`, e.g. ``'HM.r2'``.
    units
        Flat unit indices on that site's sheet (``row * n_cols + col`` for HM and SOM).
    mode
        One of :data:`MODES`; ``'current'`` only at :data:`CURRENT_SITES`.
    value
        The clamp level, the scale factor, the added activation or the injected current
        (net-input units); ignored by ``silence``. One number, or a 1-D array of one number
        per unit in the order of ``units`` (then ``units`` must be distinct). Finite, except
        that a SOM distance may be clamped to ``-inf`` (the unit wins).
    rows
        None (every row of a batch), or a boolean array: ``(n_rows,)`` the rows it acts on,
        or ``(n_rows, len(units))`` the rows each unit is perturbed in (then ``units`` must be
        distinct). A pass refuses a batch of another number of rows.
    """

    site: str
    units: np.ndarray
    mode: str = "clamp"
    value: float | np.ndarray = 1.0
    rows: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.site not in SITES:
            raise ValueError(f"unknown perturbation site {self.site!r}; expected one of {SITES}")
        if self.mode not in MODES:
            raise ValueError(f"unknown perturbation mode {self.mode!r}; expected one of {MODES}")
        if self.mode == "current" and self.site not in CURRENT_SITES:
            raise ValueError(
                f"a current is injected before a transfer function, which {self.site} does not "
                f"have; expected one of {CURRENT_SITES}"
            )
        try:
            units = np.asarray(self.units)
        except (TypeError, ValueError) as exc:  # pragma: no cover - numpy accepts nearly all
            raise ValueError(f"units must be integer indices, got {self.units!r:.80}") from exc
        if units.dtype == bool:
            units = np.flatnonzero(units)
        if units.ndim != 1 or (units.size and not np.issubdtype(units.dtype, np.integer)):
            raise ValueError(
                f"units must be a 1-D array of integer indices, got {units.dtype} "
                f"of shape {units.shape}"
            )
        if units.size == 0:
            raise ValueError(f"perturbation of {self.site} names no units")
        if units.min() < 0:
            raise ValueError(f"unit index {int(units.min())} is negative")
        units = units.astype(np.int64)
        value = self._value(units)
        order = np.argsort(units, kind="stable")
        rows = self._rows(units)
        if isinstance(value, np.ndarray) or (rows is not None and rows.ndim == 2):
            if np.unique(units).size != units.size:
                raise ValueError(
                    "a perturbation with one value or one row mask per unit needs distinct "
                    f"units, got repeated unit indices in {self.site}"
                )
        if isinstance(value, np.ndarray):
            value = value[order]
            value.setflags(write=False)
        if rows is not None:
            rows = np.ascontiguousarray(rows[:, order] if rows.ndim == 2 else rows)
            rows.setflags(write=False)
        units = np.unique(units)
        units.setflags(write=False)
        object.__setattr__(self, "units", units)
        object.__setattr__(self, "value", value)
        object.__setattr__(self, "rows", rows)

    def _rows(self, units: np.ndarray) -> np.ndarray | None:
        """The row mask as a boolean array, checked against ``units``."""
        if self.rows is None:
            return None
        rows = np.asarray(self.rows)
        if (
            rows.dtype != bool
            or rows.ndim not in (1, 2)
            or (rows.ndim == 2 and rows.shape[1] != units.size)
        ):
            raise ValueError(
                f"rows must be a boolean array of shape (n_rows,) or (n_rows, {units.size}), "
                f"got {rows.dtype} of shape {rows.shape}"
            )
        return rows

    def _value(self, units: np.ndarray) -> float | np.ndarray:
        """The value as a float, or as a float64 array of one value per unit."""
        try:
            arr = np.array(self.value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"perturbation value must be a number or one number per unit, got "
                f"{self.value!r:.80}"
            ) from exc
        if arr.ndim > 1 or (arr.ndim == 1 and arr.shape != units.shape):
            raise ValueError(
                f"perturbation value must be one number or one per unit ({units.size}), got "
                f"shape {arr.shape}"
            )
        ok = np.isfinite(arr) | (
            (arr == -np.inf) & (self.site == "SOM.distance") & (self.mode == "clamp")
        )
        if not np.all(ok):
            raise ValueError(
                f"perturbation value must be a finite number (or -inf for clamping a SOM "
                f"distance), got {arr[~ok].ravel()[0]!r} in {self.value!r:.80}"
            )
        return float(arr) if arr.ndim == 0 else arr

    def check(self, size: int, n_rows: int | None = None) -> None:
        """Refuse unit indices beyond the site's ``size`` units, and a row mask of another
        number of rows than the batch's ``n_rows`` (None: not known yet)."""
        if self.units.max() >= size:
            raise ValueError(
                f"unit index {int(self.units.max())} is out of range for {self.site}, "
                f"which has {size} units (0 .. {size - 1})"
            )
        if self.rows is not None and n_rows is not None and len(self.rows) != n_rows:
            raise ValueError(
                f"the perturbation of {self.site} has a row mask of {len(self.rows)} rows, but "
                f"the batch has {n_rows}"
            )

    def mask(self) -> np.ndarray | None:
        """The row mask broadcastable to ``(n_rows, len(units))``, or None (every row)."""
        if self.rows is None:
            return None
        return self.rows if self.rows.ndim == 2 else self.rows[:, None]

    def apply(self, x: np.ndarray) -> np.ndarray:
        """``x`` ``(n, size)`` with the perturbation applied (a new array).

        ``x`` is the site's output (a current acts on the net input instead:
        :meth:`PerturbationSet.current`). With a row mask, the rows it leaves out keep ``x``.
        """
        cols = self.units
        mask = self.mask()
        if mask is None and self.mode == "silence" and self.site != "SOM.distance":
            # one multiply by a 0/1 mask: a new array without a copy and a scattered write
            keep = np.ones(x.shape[1], dtype=x.dtype)
            keep[cols] = 0
            return np.asarray(x) * keep
        out = np.array(x, copy=True)
        old = out[:, cols]
        new = self._acted(old)
        out[:, cols] = new if mask is None else np.where(mask, new, old)
        return out

    def _acted(self, x: np.ndarray) -> np.ndarray:
        """The mode done to ``x``, the perturbed units' output values ``(n, len(units))``."""
        if self.mode == "clamp":
            return np.broadcast_to(np.asarray(self.value, dtype=np.float64), x.shape)
        if self.mode == "silence":
            return np.full(x.shape, np.inf if self.site == "SOM.distance" else 0.0)
        if self.mode == "scale":
            return x * self.value
        return x + self.value

    def __repr__(self) -> str:
        value = (
            f"value={self.value:g}"
            if isinstance(self.value, float)
            else f"values {float(np.min(self.value)):g} .. {float(np.max(self.value)):g}"
        )
        return f"Perturbation({self.site!r}, {len(self.units)} units, {self.mode!r}, {value})"


class PerturbationSet:
    """Perturbations grouped by site, checked once against the network's sheet sizes (and,
    given ``n_rows``, their row masks against the batch)."""

    def __init__(
        self,
        perturbations: Iterable[Perturbation],
        sizes: dict[str, int],
        n_rows: int | None = None,
    ) -> None:
        if isinstance(perturbations, Perturbation):
            perturbations = [perturbations]
        self.by_site: dict[str, list[Perturbation]] = {}
        self.sizes = dict(sizes)
        for p in perturbations:
            if not isinstance(p, Perturbation):
                raise ValueError(f"perturbations must be Perturbation objects, got {p!r:.80}")
            p.check(sizes[p.site], n_rows)
            self.by_site.setdefault(p.site, []).append(p)

    def __call__(self, site: str, x: np.ndarray) -> np.ndarray:
        """Apply every perturbation of ``site`` but the currents to ``x``, in the order given."""
        for p in self.by_site.get(site, ()):
            if p.mode != "current":
                x = p.apply(x)
        return x

    def current(self, site: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
        """The driven units of ``site``, the total current each receives and where, or None.

        Currents add: ``(units, current, driven)`` with sorted unique ``units``. Without row
        masks ``current`` is one float64 value per unit and ``driven`` None; with them both
        are ``(n_rows, len(units))`` and ``driven`` says which unit is driven in which row. A
        unit whose currents add up to 0 (in a row) is not driven: it keeps its value exactly
        (at ``HM.r2`` no rounding through ``f^-1`` and ``f``), so a sham is the unstimulated
        pass.
        """
        currents = [p for p in self.by_site.get(site, ()) if p.mode == "current"]
        if all(p.rows is None for p in currents):
            total = np.zeros(self.sizes[site], dtype=np.float64)
            for p in currents:
                np.add.at(total, p.units, p.value)
            units = np.flatnonzero(total)
            return (units, total[units], None) if units.size else None
        n_rows = next(len(p.rows) for p in currents if p.rows is not None)
        total = np.zeros((n_rows, self.sizes[site]), dtype=np.float64)
        for p in currents:
            mask = np.ones((1, p.units.size), dtype=bool) if p.rows is None else p.mask()
            total[:, p.units] += np.where(mask, p.value, 0.0)
        units = np.flatnonzero(total.any(axis=0))
        if not units.size:
            return None
        total = total[:, units]
        return units, total, total != 0.0

    def units(self, site: str) -> np.ndarray | None:
        """Every unit a perturbation of ``site`` names (sorted), or None if there is none."""
        at = self.by_site.get(site)
        return None if not at else np.unique(np.concatenate([p.units for p in at]))

    def __bool__(self) -> bool:
        return bool(self.by_site)


def lesion(units: Sequence[int] | np.ndarray, area: str = "HM") -> list[Perturbation]:
    """Silence ``units`` at every site of ``area`` (see :data:`AREA_SITES`)."""
    if area not in AREA_SITES:
        raise ValueError(f"unknown area {area!r}; expected one of {tuple(AREA_SITES)}")
    return [Perturbation(site, units, "silence") for site in AREA_SITES[area]]


class Perturbed:
    """A network seen through fixed perturbations: a *model* for the experiment functions.

    ``Perturbed(net, lesion(units))`` answers :meth:`recognise`, :meth:`perform` and
    :meth:`act` like ``net`` with those perturbations, so Table 1, recognition and closed-loop
    protocols written for a network run unchanged on a stimulated or lesioned one.
    """

    def __init__(self, net: object, perturbations: Iterable[Perturbation]) -> None:
        self.net = net
        self.perturbations = list(perturbations)
        net.perturbations(self.perturbations)  # check once, against the network's sizes

    @property
    def config(self) -> object:
        return self.net.config

    def recognise(self, vision: np.ndarray, motor: np.ndarray | str):
        return self.net.recognise(vision, motor, perturbations=self.perturbations)

    def perform(self, vision: np.ndarray, word: str | list[str] | np.ndarray):
        return self.net.perform(vision, word, perturbations=self.perturbations)

    def act(self, x: float, y: float, phi: float, word: str) -> str:
        return self.net.act(x, y, phi, word, perturbations=self.perturbations)
