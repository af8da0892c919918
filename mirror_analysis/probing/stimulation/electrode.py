"""Electrode-like stimulation of the trained hierarchy: dose-response, direct path vs loop, F6.

The paper (section 4) predicts that "if the visually related mirror neurons alone are
activated, e.g. by electrode stimulation, then neurons downstream would not be directly
excited and no motor action would take place", and likens the SOM area to F6, which "acts
as a switch ... but is itself unable to evoke reliable and fast motor responses". This
module measures what stimulation does to a :class:`~mirror_analysis.model.network.MirrorNetwork`
in performance (instruction + vision, no motor input), as an electrode would do it:

- **current** (mode ``'current'``, the default): the dose is injected into the HM units'
  net input, *before* the transfer function ``f``, so their output stays in ``f``'s range
  ``(0, 1)``. At step 1 the net input is ``W_bu [vision, 0]``; at step 2 it is the net
  input that ``f`` maps to the SOM winner's HM weights, ``f^-1(r2)``
  (:mod:`mirror_analysis.model.perturb`). A dose is in net-input units: ``f(0) = 1/65``, and a
  resting unit reaches ``f = 0.5`` at ``log(64) / 2 = 2.08``.
- **clamp** (mode ``'clamp'``): the units' output is set to a quantile ``q`` in ``[0, 1]``
  of their own activations over a reference context (``q = 1``: each unit's observed
  maximum over the trial states), so it never leaves the range the unit was seen in.
- ``'add'``: the dose added to the output, after ``f`` (the previous design, kept for
  comparison; its output can leave ``f``'s range).

Sites (:data:`STIM_SITES`): ``'HM.r1'`` (step 1 only: it can act only by changing the SOM
winner, the loop), ``'HM.r2'`` (step 2 only, the direct path: ``motor = W_td[motor] r2``),
``'HM.both'`` (tonic: the same units receive the same drive at step 1 and step 2, as an
electrode would) and ``'SOM.distance'`` (F6: a dose *lowers* the units' distances, i.e.
excites them; the SOM has no transfer function to inject before).

- :func:`performance_context` / :func:`resting_context`: a batch of performance inputs and
  its unstimulated pass (trial states with their instructions; or the resting network,
  zero vision and zero language, an electrode in a quiet animal).
- :func:`stimulate`: one pass with ``units`` driven by ``dose``; :func:`stimulation` the
  equivalent :class:`~mirror_analysis.model.perturb.Perturbation` list.
- :func:`observed_quantile`: each unit's observed activation quantile (the clamp levels).

Every stimulated pass is the network's own performance pass
(:mod:`mirror_analysis.model.passes`) with the stimulation's perturbations, resumed from the
context's unstimulated pass (:func:`stimulated_pass`). Beside this module:
:mod:`~mirror_analysis.probing.stimulation.doses` (dose-response curves, electrode surveys),
:mod:`~mirror_analysis.probing.stimulation.output_potent` (the direct path analytically),
:mod:`~mirror_analysis.probing.stimulation.thresholds` (dose-response fits),
:mod:`~mirror_analysis.probing.stimulation.sets` (unit sets and their curves) and
:mod:`~mirror_analysis.probing.stimulation.f6_switch` (the SOM area as a switch).

Every function takes explicit unit index arrays (never a classifier) and returns pandas
DataFrames or numbers; the weights are never changed. Tests over seeds live in
:mod:`mirror_analysis.stats.claims`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np

from mirror_analysis._validation import (
    as_batch,
    as_float_array,
    as_units,
    check_choice,
)
from mirror_analysis.model.encoding import language_rows
from mirror_analysis.model.network import MirrorNetwork, Performance
from mirror_analysis.model.perturb import Perturbation

#: Where a stimulation can be applied in performance.
STIM_SITES = ("HM.r1", "SOM.distance", "HM.r2", "HM.both")
#: The HM stimulation sites and the performance-step sites each drives.
HM_STEPS = {"HM.r1": ("HM.r1",), "HM.r2": ("HM.r2",), "HM.both": ("HM.r1", "HM.r2")}
#: What each site is, in words (for tables).
SITE_LABELS = {
    "HM.r1": "step 1 (SOM loop)",
    "HM.r2": "step 2 (direct path)",
    "HM.both": "both steps (tonic)",
    "SOM.distance": "SOM units (F6)",
}
#: How an HM unit is driven: current before f, clamp within its observed range, add after f.
STIM_MODES = ("current", "clamp", "add")


# -- inputs ----------------------------------------------------------------------------------
def check_doses(doses: Sequence[float] | np.ndarray, name: str = "doses") -> np.ndarray:
    """Doses as a 1-D float array: finite, >= 0 and strictly increasing.

    A dose is a stimulation strength; it always means excitation (on SOM distances it is
    subtracted, since the smallest distance wins).
    """
    arr = as_float_array(doses, name)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence of numbers, got {arr.shape}")
    if np.any(arr < 0):
        raise ValueError(f"{name} must be >= 0 (a dose is an excitation), got {arr.tolist()}")
    if np.any(np.diff(arr) <= 0):
        raise ValueError(f"{name} must be strictly increasing, got {arr.tolist()}")
    return arr


def check_mode(site: str, mode: str, doses: np.ndarray) -> str:
    mode = check_choice(mode, "stimulation mode", STIM_MODES)
    if site == "SOM.distance" and mode == "clamp":
        raise ValueError(
            "SOM.distance cannot be clamped within an observed range; stimulate it with "
            "mode 'current' (lowered distances)"
        )
    if mode == "clamp" and np.any(doses > 1):
        raise ValueError(
            f"a clamp's dose is a quantile of the observed activations, in [0, 1]; got "
            f"{doses.tolist()}"
        )
    return mode


def site_size(net: MirrorNetwork, site: str) -> int:
    """Number of units at a stimulation site."""
    check_choice(site, "stimulation site", STIM_SITES)
    return net.som.n_units if site == "SOM.distance" else net.layout.n_hidden


# -- contexts --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Context:
    """A batch of performance inputs and the unstimulated pass over them.

    Attributes
    ----------
    name
        A label (``'trials'``, ``'rest'``, ...), copied into result tables.
    vision
        The vision codes, ``(n, n_vision)``.
    language
        The instruction codes, ``(n, n_language)``.
    base
        The unstimulated :class:`~mirror_analysis.model.passes.Performance` (batch form):
        every stimulated pass over the context resumes from it
        (:mod:`mirror_analysis.model.passes`, ``start=``).
    """

    name: str
    vision: np.ndarray
    language: np.ndarray
    base: Performance
    _terms: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def n(self) -> int:
        return len(self.base.action)

    def unstimulated(self, net: MirrorNetwork) -> Stimulated:
        """The unstimulated pass's downstream signals (no direct-path share).

        ``net`` is the network the context was made with (its sheet sizes are checked).
        """
        width = np.shape(self.base.hm_r1)[1]
        if width != net.layout.n_hidden:
            raise ValueError(
                f"the context {self.name!r} was made with a {width}-unit HM area; this network "
                f"has {net.layout.n_hidden}"
            )
        base = self.base
        return Stimulated(
            np.asarray(base.som_winner), np.asarray(base.motor), base.action, np.zeros(self.n)
        )

    def repeated(self, n_rows: int) -> Context:
        """A one-state context as ``n_rows`` copies of its state (an electrode survey)."""
        if self.n != 1:
            raise ValueError(f"only a context of one state repeats, got {self.n} states")
        rows = np.zeros(n_rows, dtype=np.int64)
        base = Performance(
            **{f.name: getattr(self.base, f.name)[rows] for f in fields(Performance)}
        )
        return Context(self.name, self.vision[rows], self.language[rows], base, self._terms)

    def quantile(self, step: str, q: float) -> np.ndarray:
        """:func:`observed_quantile` of every HM unit (memoised)."""
        key = ("quantile", step, float(q))
        if key not in self._terms:
            self._terms[key] = observed_quantile(self, step, q)
        return self._terms[key]


def performance_context(
    net: MirrorNetwork,
    vision: np.ndarray,
    word: str | Sequence[str] | np.ndarray,
    name: str = "trials",
) -> Context:
    """States (vision codes ``(n, 96)``) performed with instructions ``word`` (one or per row)."""
    v, _ = as_batch(vision, "vision", net.layout.n_vision)
    lang = np.array(language_rows(word, len(v), net.config.codes), dtype=np.float64)
    return Context(str(name), v, lang, net.perform(v, lang))


def resting_context(net: MirrorNetwork) -> Context:
    """The resting network: zero vision and zero language (one state)."""
    lay = net.layout
    return performance_context(
        net, np.zeros((1, lay.n_vision)), np.zeros((1, lay.n_language)), "rest"
    )


def observed_quantile(ctx: Context, step: str, q: float) -> np.ndarray:
    """Each HM unit's ``q``-quantile of its activation over the states of ``ctx``.

    ``step`` is ``'HM.r1'`` or ``'HM.r2'``; ``q = 0`` is the observed minimum, ``q = 1``
    the observed maximum. Returns ``(n_hidden,)`` float64: a clamp level within the range
    each unit was observed in.
    """
    check_choice(step, "performance step", ("HM.r1", "HM.r2"))
    q = float(q)
    if not 0.0 <= q <= 1.0:
        raise ValueError(f"q must be a quantile in [0, 1], got {q!r}")
    r = np.asarray(ctx.base.hm_r1 if step == "HM.r1" else ctx.base.hm_r2, dtype=np.float64)
    return np.quantile(r, q, axis=0)


# -- one stimulated pass ---------------------------------------------------------------------
class Stimulated(NamedTuple):
    """The downstream signals of a stimulated pass (batch form).

    ``direct`` is the direct path's share of the motor change per state: the largest
    absolute change of a motor unit that the step-2 drive alone makes on top of the
    (possibly new) SOM winner's ``r2`` (0 without a step-2 drive).
    """

    winner: np.ndarray
    motor: np.ndarray
    action: np.ndarray
    direct: np.ndarray


def stimulated_pass(
    net: MirrorNetwork, ctx: Context, perturbations: Sequence[Perturbation]
) -> Stimulated:
    """The network's performance pass over ``ctx`` with a stimulation's ``perturbations``
    (sites ``HM.r1``, ``SOM.distance``, ``HM.r2``), computed from the context's
    unstimulated pass (:mod:`mirror_analysis.model.passes`, ``start=``).

    In two steps, as the pass runs: the loop (the step-1 and SOM perturbations) from the
    unstimulated pass, then the step-2 drive from the loop's pass; the direct path's share
    is the motor change the second step makes.
    """
    perturbations = list(perturbations)
    step2 = [p for p in perturbations if p.site == "HM.r2"]
    loop = [p for p in perturbations if p.site != "HM.r2"]
    base = ctx.base
    if loop:
        base = net.perform(ctx.vision, ctx.language, perturbations=loop, start=base)
    if not step2:
        return Stimulated(
            np.asarray(base.som_winner), np.asarray(base.motor), base.action, np.zeros(ctx.n)
        )
    out = net.perform(ctx.vision, ctx.language, perturbations=step2, start=base)
    change = np.asarray(out.motor, dtype=np.float64) - np.asarray(base.motor, np.float64)
    direct = np.abs(change).max(axis=1)
    return Stimulated(np.asarray(out.som_winner), np.asarray(out.motor), out.action, direct)


def _som_dose(dose: float) -> float:
    return -float(dose) if dose else 0.0


def stimulation(
    site: str,
    units: Sequence[int] | np.ndarray,
    dose: float,
    mode: str = "current",
    levels: Mapping[str, np.ndarray] | None = None,
    rows: np.ndarray | None = None,
) -> list[Perturbation]:
    """The :class:`~mirror_analysis.model.perturb.Perturbation` list of one stimulation.

    ``'SOM.distance'``: ``'add'`` of ``-dose`` (a lowered distance excites). HM sites: one
    perturbation per performance step of the site (:data:`HM_STEPS`), of mode ``'current'``
    (``dose`` injected into the net input) or ``'add'`` (``dose`` added after f), or
    ``'clamp'`` to ``levels[step]``, one value per unit (see :func:`observed_quantile`).
    ``rows`` (a row mask, :class:`~mirror_analysis.model.perturb.Perturbation`) limits it to
    some rows of a batch.
    """
    site = check_choice(site, "stimulation site", STIM_SITES)
    mode = check_mode(site, mode, np.zeros(1))
    if site == "SOM.distance":
        return [Perturbation(site, units, "add", _som_dose(dose), rows)]
    if mode == "clamp":
        missing = [s for s in HM_STEPS[site] if levels is None or s not in levels]
        if missing:
            raise ValueError(f"a clamp at {site} needs levels for {missing}")
        return [Perturbation(s, units, "clamp", levels[s], rows) for s in HM_STEPS[site]]
    return [Perturbation(s, units, mode, float(dose), rows) for s in HM_STEPS[site]]


def clamp_levels(
    reference: Context, site: str, units: np.ndarray, q: float
) -> dict[str, np.ndarray]:
    """Per driven step of ``site``, the ``q``-quantile of each of ``units`` over ``reference``."""
    return {s: reference.quantile(s, q)[units] for s in HM_STEPS[site]}


def stimulate(
    net: MirrorNetwork,
    ctx: Context,
    site: str,
    units: Sequence[int] | np.ndarray,
    dose: float,
    *,
    mode: str = "current",
    reference: Context | None = None,
) -> Stimulated:
    """One pass over ``ctx`` with ``units`` at ``site`` driven by ``dose``.

    Parameters
    ----------
    site
        One of :data:`STIM_SITES`; ``'HM.both'`` drives the units at both steps.
    dose
        The injected current (``mode='current'``, net-input units), the added activation
        (``'add'``), or the quantile in [0, 1] of each unit's activations over ``reference``
        that it is clamped to (``'clamp'``). On ``'SOM.distance'``: the lowered distance.
    reference
        The context whose observed activations set the clamp levels (default ``ctx``).

    The network's own pass, ``net.perform(..., perturbations=stimulation(site, units, dose,
    mode, ...))``, resumed from the context's unstimulated pass (:func:`stimulated_pass`).
    """
    site = check_choice(site, "stimulation site", STIM_SITES)
    units = as_units(units, site_size(net, site), allow_empty=False)
    dose = float(check_doses([dose], "dose")[0])
    mode = check_mode(site, mode, np.array([dose]))
    return stimulate_checked(net, ctx, site, units, dose, mode, reference)


def stimulate_checked(
    net: MirrorNetwork,
    ctx: Context,
    site: str,
    units: np.ndarray,
    dose: float,
    mode: str,
    reference: Context | None,
) -> Stimulated:
    """:func:`stimulate` on checked arguments."""
    levels = clamp_levels(reference or ctx, site, units, dose) if mode == "clamp" else None
    return stimulated_pass(net, ctx, stimulation(site, units, dose, mode, levels))
