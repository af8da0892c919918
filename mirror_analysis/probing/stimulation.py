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
- :func:`dose_response`: the measures of :data:`MEASURES` at each dose, long-form; the row of
  dose 0 is the *sham* (the same pass with no current).
- :func:`electrode_survey`: every unit of a site stimulated alone (one state).
- :func:`output_gains` / :func:`direct_projection`: the analytic direct path, the
  output-potent projection ``W_td[motor, units]`` of a stimulation (Kaufman et al. 2014).
- :func:`fit_threshold` / :func:`dose_thresholds`: logistic dose-response fits with a
  threshold that is reported as not reached rather than extrapolated.

Every function takes explicit unit index arrays (never a classifier) and returns pandas
DataFrames or numbers; the weights are never changed. Tests over seeds live in
:mod:`mirror_analysis.stats.claims`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from scipy import optimize

from mirror_analysis._validation import (
    as_batch,
    as_float_array,
    as_units,
    check_choice,
    check_int,
    check_rng,
    check_table,
)
from mirror_analysis.model.encoding import ACTIONS, language_rows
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
#: The columns :func:`dose_response` measures at every dose.
MEASURES = (
    "motor_change",
    "action_change",
    "target_rate",
    "winner_change",
    "action_taken",
    "direct_motor_change",
)
#: Default response level of a threshold: half of the largest possible rate (1).
HALF_MAXIMAL = 0.5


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


def _check_mode(site: str, mode: str, doses: np.ndarray) -> str:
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
    language
        The instruction codes, ``(n, n_language)``.
    base
        The unstimulated :class:`~mirror_analysis.model.network.Performance` (batch form).
    net_input
        The step-1 HM net input ``W_bu [vision, 0]``, ``(n, n_hidden)`` (``base.hm_r1`` is
        ``f`` of it).
    """

    name: str
    language: np.ndarray
    base: Performance
    net_input: np.ndarray
    _terms: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def n(self) -> int:
        return len(self.base.action)

    def unstimulated(self, net: MirrorNetwork) -> Stimulated:
        """The unstimulated downstream signals, computed like every stimulated pass (memoised).

        Stimulated passes are compared with this rather than with ``base`` so that nothing
        that is unchanged differs by floating-point rounding (``base.motor`` comes from the
        network's float32 reconstruction ``W_td r2``, the stimulated passes from
        :meth:`motor_terms`).
        """
        if "unstimulated" not in self._terms:
            self._terms["unstimulated"] = _downstream(net, self, np.asarray(self.base.som_winner))
        return self._terms["unstimulated"]

    def som_terms(self, net: MirrorNetwork) -> dict[str, np.ndarray]:
        """The unstimulated SOM search (memoised), in the SOM's precision.

        ``sq`` the squared distance of every state's input ``x = [language, r1]`` to every
        SOM unit but for the term ``|x|^2``, which is the same for all units of a state:
        ``|w_k|^2 - 2 x . w_k``, ``(n, n_som)`` (computed in float64, stored in the SOM's
        dtype, the precision of the network's own search); ``W`` the SOM weights on the HM
        part, ``(n_som, n_hidden)``.
        """
        if "sq" not in self._terms:
            W = np.asarray(net.som.W, dtype=np.float64)
            x = np.concatenate(
                [self.language, np.asarray(self.base.hm_r1, dtype=np.float64)], axis=1
            )
            sq = (W * W).sum(axis=1)[None, :] - 2.0 * (x @ W.T)
            self._terms.update(
                sq=sq.astype(net.som.dtype),
                W=np.ascontiguousarray(net.som.W[:, net.layout.hidden]),
            )
        return {k: self._terms[k] for k in ("sq", "W")}

    def motor_terms(self, net: MirrorNetwork) -> dict[str, np.ndarray]:
        """The motor output of every SOM unit's ``r2`` and the motor weights, float64
        (memoised): ``P = W_som[:, hidden] W_td[motor]^T`` ``(n_som, 4)``, ``W_motor`` =
        ``W_td[motor]`` ``(4, n_hidden)``. The motor output of winner ``k`` with the step-2
        activation changed by ``delta`` on ``units`` is ``P[k] + delta W_motor[:, units]^T``.
        """
        if "P" not in self._terms:
            Wm = np.asarray(net.hm.W_td[net.layout.motor], dtype=np.float64)
            Wh = np.asarray(net.som.W[:, net.layout.hidden], dtype=np.float64)
            self._terms.update(P=Wh @ Wm.T, W_motor=Wm)
        return {k: self._terms[k] for k in ("P", "W_motor")}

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
    z1 = np.concatenate([v, np.zeros((len(v), net.layout.n_motor))], axis=1)
    return Context(str(name), lang, net.perform(v, lang), net.hm.net_input(z1))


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
    absolute motor change that the step-2 drive alone makes on top of the (possibly new)
    SOM winner's ``r2``, ``max_a |W_td[a, units] . delta r2|`` (0 without a step-2 drive).
    """

    winner: np.ndarray
    motor: np.ndarray
    action: np.ndarray
    direct: np.ndarray


def _downstream(
    net: MirrorNetwork,
    ctx: Context,
    winner: np.ndarray,
    units: np.ndarray | None = None,
    delta: np.ndarray | None = None,
) -> Stimulated:
    """The motor output and action of SOM winners ``winner``, with the step-2 activation of
    ``units`` changed by ``delta`` ``(n_rows, len(units))`` (None: unchanged)."""
    t = ctx.motor_terms(net)
    motor = t["P"][winner]
    direct = np.zeros(len(motor))
    if delta is not None:
        change = delta @ t["W_motor"][:, units].T
        motor = motor + change
        direct = np.abs(change).max(axis=1)
    action = np.asarray(ACTIONS, dtype=object)[np.argmax(motor, axis=1)]
    return Stimulated(np.asarray(winner), motor, action, direct)


def _resume(
    net: MirrorNetwork, ctx: Context, transform: Callable[[np.ndarray], np.ndarray]
) -> Stimulated:
    """The performance pass of ``ctx`` resumed at the SOM distances, ``transform`` applied.

    ``transform`` may return more rows than the context has if it has one (a survey).
    """
    winner = np.argmin(transform(np.asarray(ctx.base.som_distance)), axis=1)
    return _downstream(net, ctx, winner)


def _drive(
    net: MirrorNetwork, mode: str, r: np.ndarray, u: np.ndarray | None, value: Any
) -> np.ndarray:
    """The driven units' new output: ``f(u + value)``, ``value`` or ``r + value``.

    ``r`` is their output, ``u`` their net input (None: ``f^-1(r)``, the step-2 drive).
    """
    dtype = net.hm.dtype
    if mode == "current":
        u = net.hm.inverse_transfer(r) if u is None else np.asarray(u, dtype=dtype)
        return net.hm.transfer(u + np.asarray(value, dtype=np.float64).astype(dtype))
    value = np.asarray(value, dtype=np.float64).astype(dtype)
    if mode == "clamp":
        return np.broadcast_to(value, r.shape).astype(dtype)
    return (np.asarray(r, dtype=dtype) + value).astype(dtype)


def _hm_pass(
    net: MirrorNetwork,
    ctx: Context,
    units: np.ndarray,
    drives: Mapping[str, tuple[str, Any]],
    mask: np.ndarray | None = None,
) -> Stimulated:
    """The performance pass of ``ctx`` with ``units`` driven at the steps of ``drives``.

    ``drives`` maps ``'HM.r1'`` and/or ``'HM.r2'`` to ``(mode, value)``, ``value`` one
    number or one per unit. ``mask`` ``(n_rows, len(units))``, for a one-state context,
    names the units driven in each row (a survey); None drives all of them in every state.

    The same equations as :meth:`MirrorNetwork.perform`, started from its unstimulated
    signals and vectorised over the states. Step 1: with ``delta`` the change of the driven
    units' ``r1``, the squared SOM distances are ``|w_k - x|^2 - 2 delta . w_k[units] + 2
    delta . x[units] + |delta|^2``, whose last two terms are the same for every SOM unit;
    the winner is searched in the SOM's precision from the context's terms (the network's
    winner but for ties within rounding). A state whose ``r1`` is unchanged keeps its
    winner, and the winners of a drive are memoised in the context, so ``'HM.r1'`` and
    ``'HM.both'`` search once. Step 2: the new winner's HM weights with the driven units'
    drive applied, through the motor rows of ``W_td`` (:meth:`Context.motor_terms`).
    """
    lay, base = net.layout, ctx.base
    n_rows = ctx.n if mask is None else len(mask)
    winner = np.broadcast_to(np.asarray(base.som_winner), (n_rows,))
    if "HM.r1" in drives:
        mode, value = drives["HM.r1"]
        key = ("winner", units.tobytes(), mode, np.asarray(value, dtype=np.float64).tobytes())
        if mask is None and key in ctx._terms:
            winner = ctx._terms[key]
        else:
            r1 = np.asarray(base.hm_r1)[:, units]
            new = _drive(net, mode, r1, np.asarray(ctx.net_input)[:, units], value)
            if mask is not None:
                new = np.where(mask, new, r1)
            t = ctx.som_terms(net)
            delta = (new - r1).astype(t["sq"].dtype)
            moved = np.any(delta != 0.0, axis=1)
            score = delta @ t["W"][:, units].T
            score *= -2.0
            score += t["sq"]
            winner = np.where(moved, np.argmin(score, axis=1), winner)
            if mask is None:  # step 1 of 'HM.r1' and 'HM.both' alike: searched once
                ctx._terms[key] = winner
    if "HM.r2" not in drives:
        return _downstream(net, ctx, winner)
    mode, value = drives["HM.r2"]
    old = np.asarray(net.som.W[winner[:, None], lay.hidden.start + units], dtype=net.hm.dtype)
    new = _drive(net, mode, old, None, value)
    if mask is not None:
        new = np.where(mask, new, old)
    return _downstream(net, ctx, winner, units, new.astype(np.float64) - old.astype(np.float64))


def _som_dose(dose: float) -> float:
    return -float(dose) if dose else 0.0


def stimulation(
    site: str,
    units: Sequence[int] | np.ndarray,
    dose: float,
    mode: str = "current",
    levels: Mapping[str, np.ndarray] | None = None,
) -> list[Perturbation]:
    """The :class:`~mirror_analysis.model.perturb.Perturbation` list of one stimulation.

    ``'SOM.distance'``: ``'add'`` of ``-dose`` (a lowered distance excites). HM sites: one
    perturbation per performance step of the site (:data:`HM_STEPS`), of mode ``'current'``
    (``dose`` injected into the net input) or ``'add'`` (``dose`` added after f), or
    ``'clamp'`` to ``levels[step]``, one value per unit (see :func:`observed_quantile`).
    """
    site = check_choice(site, "stimulation site", STIM_SITES)
    mode = _check_mode(site, mode, np.zeros(1))
    if site == "SOM.distance":
        return [Perturbation(site, units, "add", _som_dose(dose))]
    if mode == "clamp":
        missing = [s for s in HM_STEPS[site] if levels is None or s not in levels]
        if missing:
            raise ValueError(f"a clamp at {site} needs levels for {missing}")
        return [Perturbation(s, units, "clamp", levels[s]) for s in HM_STEPS[site]]
    return [Perturbation(s, units, mode, float(dose)) for s in HM_STEPS[site]]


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

    Equal to ``net.perform(..., perturbations=stimulation(site, units, dose, mode, ...))``
    (tested), but computed from the context's unstimulated pass: stimulating step 2 or the
    SOM costs no SOM search, and step 1 a search expanded in the change of ``r1``.
    """
    site = check_choice(site, "stimulation site", STIM_SITES)
    units = as_units(units, site_size(net, site), allow_empty=False)
    dose = float(check_doses([dose], "dose")[0])
    mode = _check_mode(site, mode, np.array([dose]))
    return _stimulate(net, ctx, site, units, dose, mode, reference)


def _stimulate(
    net: MirrorNetwork,
    ctx: Context,
    site: str,
    units: np.ndarray,
    dose: float,
    mode: str,
    reference: Context | None,
) -> Stimulated:
    """:func:`stimulate` on checked arguments."""
    if site == "SOM.distance":
        value = _som_dose(dose)
        return _resume(net, ctx, lambda d: _add_columns(d, units, value))
    levels = clamp_levels(reference or ctx, site, units, dose) if mode == "clamp" else None
    drives = {s: (mode, dose if levels is None else levels[s]) for s in HM_STEPS[site]}
    return _hm_pass(net, ctx, units, drives)


def _add_columns(x: np.ndarray, units: np.ndarray, value: float) -> np.ndarray:
    out = np.array(x, copy=True)
    out[:, units] += value
    return out


# -- dose-response ---------------------------------------------------------------------------
def _targets(target: str | Sequence[str] | np.ndarray | None, n: int) -> np.ndarray | None:
    if target is None:
        return None
    if isinstance(target, str):
        check_choice(target, "target action", ACTIONS)
        return np.full(n, target, dtype=object)
    arr = np.asarray(target, dtype=object)
    if arr.shape != (n,):
        raise ValueError(f"target must be one action or one per state ({n}), got {arr.shape}")
    bad = sorted(set(map(str, arr)) - set(ACTIONS))
    if bad:
        raise ValueError(f"unknown target action(s) {bad}; expected one of {ACTIONS}")
    return arr


def direct_projection(net: MirrorNetwork, units: Sequence[int] | np.ndarray) -> np.ndarray:
    """The output-potent projection of one unit of step-2 activation at each of ``units``.

    ``W_td[motor, units].sum(axis=1)``, ``(4,)``: the change of every motor unit when the
    step-2 activation of every one of ``units`` rises by 1 (exact, since ``motor = W_td r2``
    is linear in ``r2``; a current raises each unit by ``f(f^-1(r2) + dose) - r2 < 1``).
    """
    units = as_units(units, net.layout.n_hidden, allow_empty=False)
    return net.hm.W_td[net.layout.motor][:, units].sum(axis=1).astype(np.float64)


def target_action(net: MirrorNetwork, units: Sequence[int] | np.ndarray) -> str:
    """The motor unit the HM ``units`` drive most through the direct path."""
    return str(ACTIONS[int(np.argmax(direct_projection(net, units)))])


def action_criterion(ctx: Context, quantile: float = 0.05) -> float:
    """The criterion for "an action takes place": a quantile of the max motor activation.

    Over the unstimulated passes of ``ctx`` (normal performance of trial states), the
    ``quantile`` (default 5th percentile) of each step's largest motor activation.
    """
    q = float(quantile)
    if not 0.0 < q < 1.0:
        raise ValueError(f"quantile must lie strictly between 0 and 1, got {quantile!r}")
    return float(np.quantile(np.asarray(ctx.base.motor).max(axis=1), q))


def dose_response(
    net: MirrorNetwork,
    ctx: Context,
    units: Sequence[int] | np.ndarray,
    doses: Sequence[float] | np.ndarray,
    site: str,
    *,
    target: str | Sequence[str] | np.ndarray | None = None,
    criterion: float = float("nan"),
    mode: str = "current",
    reference: Context | None = None,
) -> pd.DataFrame:
    """What driving ``units`` at ``site`` with each dose does, measured over ``ctx``.

    Parameters
    ----------
    net
        The trained network.
    ctx
        The states and instructions (:func:`performance_context`, :func:`resting_context`).
    units
        Flat unit indices on the site's sheet (HM: ``row * 32 + col``; SOM likewise).
    doses
        Increasing stimulation strengths >= 0 (see :func:`stimulate`). Every dose is a
        stimulated pass, dose 0 included: with a current it is the *sham*, the same pass
        with no current, whose changes should be 0 (up to the rounding of ``f(f^-1(r2))``
        at step 2).
    site
        One of :data:`STIM_SITES`.
    target
        The action the stimulation should evoke: one action (e.g. :func:`target_action`)
        or one per state (e.g. what another instruction would produce); None for none.
    criterion
        Max motor activation from which an action counts as taking place (see
        :func:`action_criterion`); NaN leaves ``action_taken`` NaN.
    mode, reference
        As in :func:`stimulate` (``'clamp'``: the doses are quantiles in [0, 1]).

    Returns
    -------
    pandas.DataFrame
        One row per dose: ``context, site, mode, n_units, n_states, n_eligible, dose`` and
        the :data:`MEASURES`: ``motor_change`` (mean over states of the largest absolute
        change of a motor unit), ``action_change`` (rate of states whose action differs
        from the unstimulated one), ``target_rate`` (among the ``n_eligible`` states whose
        unstimulated action is not the target, the rate whose action becomes it; NaN if
        none is eligible), ``winner_change`` (rate of changed SOM winners: the loop),
        ``action_taken`` (rate of states whose max motor activation reaches ``criterion``)
        and ``direct_motor_change`` (mean over states of the direct path's share of the
        motor change, :class:`Stimulated`'s ``direct``).
    """
    site = check_choice(site, "stimulation site", STIM_SITES)
    units = as_units(units, site_size(net, site), allow_empty=False)
    doses = check_doses(doses)
    mode = _check_mode(site, mode, doses)
    crit = float(criterion)
    if np.isinf(crit):
        raise ValueError(f"criterion must be finite or NaN, got {criterion!r}")
    net.perturbations(stimulation(site, units, 0.0, mode, _zero_levels(site, units)))
    return pd.DataFrame(_dose_columns(net, ctx, units, doses, site, target, crit, mode, reference))


def _dose_columns(
    net: MirrorNetwork,
    ctx: Context,
    units: np.ndarray,
    doses: np.ndarray,
    site: str,
    target: str | Sequence[str] | np.ndarray | None,
    crit: float,
    mode: str,
    reference: Context | None,
) -> dict[str, np.ndarray]:
    """:func:`dose_response` on checked arguments, as columns."""
    base = ctx.unstimulated(net)
    tgt = _targets(target, ctx.n)
    eligible = None if tgt is None else base.action != tgt
    cols: dict[str, list[float]] = {m: [] for m in MEASURES}
    for dose in doses:
        out = _stimulate(net, ctx, site, units, float(dose), mode, reference)
        if eligible is None or not eligible.any():
            target_rate = float("nan")
        else:
            target_rate = float(np.mean(out.action[eligible] == tgt[eligible]))
        cols["motor_change"].append(float(np.abs(out.motor - base.motor).max(axis=1).mean()))
        cols["action_change"].append(float(np.mean(out.action != base.action)))
        cols["target_rate"].append(target_rate)
        cols["winner_change"].append(float(np.mean(out.winner != base.winner)))
        cols["action_taken"].append(
            float(np.mean(out.motor.max(axis=1) >= crit)) if np.isfinite(crit) else float("nan")
        )
        cols["direct_motor_change"].append(float(np.mean(out.direct)))
    return _curve_columns(ctx, site, mode, units, eligible, doses, cols)


def _curve_columns(
    ctx: Context,
    site: str,
    mode: str,
    units: np.ndarray,
    eligible: np.ndarray | None,
    doses: np.ndarray,
    cols: dict[str, list[float]],
) -> dict[str, np.ndarray]:
    """The columns of :func:`dose_response`, as arrays of one entry per dose."""
    n = doses.size
    return {
        "context": np.full(n, ctx.name, dtype=object),
        "site": np.full(n, site, dtype=object),
        "mode": np.full(n, mode, dtype=object),
        "n_units": np.full(n, units.size, dtype=np.int64),
        "n_states": np.full(n, ctx.n, dtype=np.int64),
        "n_eligible": np.full(n, 0 if eligible is None else int(eligible.sum()), dtype=np.int64),
        "dose": doses,
        **{k: np.asarray(v, dtype=np.float64) for k, v in cols.items()},
    }


def _zero_levels(site: str, units: np.ndarray) -> dict[str, np.ndarray] | None:
    """Placeholder clamp levels, to check a stimulation's perturbations once."""
    if site == "SOM.distance":
        return None
    return {s: np.zeros(units.size) for s in HM_STEPS[site]}


def electrode_survey(
    net: MirrorNetwork,
    ctx: Context,
    site: str,
    doses: Sequence[float] | np.ndarray,
    units: Sequence[int] | np.ndarray | None = None,
    *,
    mode: str = "current",
) -> pd.DataFrame:
    """Every unit of ``site`` stimulated alone, at each dose, in a one-state context.

    A microstimulation map (Graziano et al. 2002): which single sites evoke a movement in
    the resting network. ``ctx`` must hold one state (e.g. :func:`resting_context`); all
    units of a dose are evaluated in one batch. ``mode`` ``'current'`` or ``'add'`` (a
    clamp needs a reference range: use :func:`stimulate`).

    Returns
    -------
    pandas.DataFrame
        One row per (unit, dose): ``context, site, unit, row, col, dose, action`` (the
        stimulated action), ``action_change`` (bool), ``motor_change`` (largest absolute
        change of a motor unit), ``max_motor``, ``winner``.
    """
    site = check_choice(site, "stimulation site", STIM_SITES)
    doses = check_doses(doses)
    mode = _check_mode(site, mode, doses)
    if mode == "clamp":
        raise ValueError("an electrode survey injects current or adds activation, not clamps")
    size = site_size(net, site)
    units = np.arange(size) if units is None else as_units(units, size, allow_empty=False)
    if ctx.n != 1:
        raise ValueError(f"an electrode survey needs a context of one state, got {ctx.n}")
    cols = (net.som if site == "SOM.distance" else net.hm).grid_shape[1]
    base = ctx.unstimulated(net)
    parts = []
    for dose in doses:
        if site == "SOM.distance":
            delta = np.zeros((units.size, size))
            delta[np.arange(units.size), units] = _som_dose(dose)

            def add(x: np.ndarray, delta: np.ndarray = delta) -> np.ndarray:
                return (x + delta).astype(x.dtype)

            out = _resume(net, ctx, add)
        else:
            drives = {s: (mode, float(dose)) for s in HM_STEPS[site]}
            out = _hm_pass(net, ctx, units, drives, mask=np.eye(units.size, dtype=bool))
        parts.append(
            pd.DataFrame(
                {
                    "unit": units,
                    "dose": float(dose),
                    "action": out.action.astype(str),
                    "action_change": out.action != base.action[0],
                    "motor_change": np.abs(out.motor - base.motor).max(axis=1),
                    "max_motor": out.motor.max(axis=1),
                    "winner": out.winner.astype(np.int64),
                }
            )
        )
    frame = pd.concat(parts, ignore_index=True)
    frame.insert(0, "context", ctx.name)
    frame.insert(1, "site", site)
    frame.insert(3, "row", frame["unit"] // cols)
    frame.insert(4, "col", frame["unit"] % cols)
    return frame


# -- the direct path, analytically ------------------------------------------------------------
def output_gains(net: MirrorNetwork) -> pd.DataFrame:
    """Every HM unit's output-potent gain: how strongly its activation reaches the motor units.

    Returns
    -------
    pandas.DataFrame
        One row per HM unit: ``unit, row, col``, ``gain`` (``||W_td[motor, u]||_2``: the
        size of the motor change per unit of added activation), ``max_weight``,
        ``preferred`` (the motor unit it drives most), ``selectivity`` (largest minus second
        largest motor weight) and ``potent_fraction`` (the share of a unit stimulation
        vector ``e_u`` that lies in the 4-D output-potent subspace, the row space of
        ``W_td[motor]``; Kaufman et al. 2014).
    """
    W = np.asarray(net.hm.W_td[net.layout.motor], dtype=np.float64)  # (4, n_hidden)
    Q, _ = np.linalg.qr(W.T)  # orthonormal basis of the row space, (n_hidden, 4)
    srt = np.sort(W, axis=0)
    n_cols = net.hm.grid_shape[1]
    unit = np.arange(W.shape[1])
    return pd.DataFrame(
        {
            "unit": unit,
            "row": unit // n_cols,
            "col": unit % n_cols,
            "gain": np.linalg.norm(W, axis=0),
            "max_weight": W.max(axis=0),
            "preferred": np.asarray(ACTIONS, dtype=object)[np.argmax(W, axis=0)].astype(str),
            "selectivity": srt[-1] - srt[-2],
            "potent_fraction": (Q * Q).sum(axis=1),
        }
    )


def winner_margin(ctx: Context) -> float:
    """The typical SOM winner margin: median over states of (runner-up - winner) distance."""
    d = np.sort(np.asarray(ctx.base.som_distance), axis=1)
    return float(np.median(d[:, 1] - d[:, 0]))


def switch_margin(ctx: Context, units: Sequence[int] | np.ndarray) -> float:
    """The distance a SOM unit set must make up: median over states of its gap to the winner.

    ``min_{k in units} d_k - d_winner`` per state (0 where one of ``units`` wins already):
    a dose of this size lets the set's best unit overtake the winner in half of the states.
    """
    d = np.asarray(ctx.base.som_distance)
    units = as_units(units, d.shape[1], allow_empty=False)
    return float(np.median(d[:, units].min(axis=1) - d.min(axis=1)))


# -- thresholds ------------------------------------------------------------------------------
def logistic(dose: np.ndarray, top: float, d50: float, width: float) -> np.ndarray:
    """``top / (1 + exp(-(dose - d50) / width))``."""
    with np.errstate(over="ignore"):
        return top / (1.0 + np.exp(-(np.asarray(dose, dtype=float) - d50) / width))


def fit_threshold(
    doses: Sequence[float] | np.ndarray,
    response: Sequence[float] | np.ndarray,
    *,
    level: float = HALF_MAXIMAL,
) -> dict[str, Any]:
    """Fit a logistic to a rate dose-response curve; its threshold, or why there is none.

    Parameters
    ----------
    doses
        Increasing doses (>= 3 with a finite response).
    response
        A rate in [0, 1] at each dose (NaN points are dropped).
    level
        The response that defines the threshold (default 0.5: half of the largest
        possible rate, a half-maximal response).

    Returns
    -------
    dict
        ``threshold`` (the dose at which the fitted curve reaches ``level``; NaN unless
        ``status == 'reached'``), ``ec50`` (the fit's own half-plateau dose, NaN if outside
        the doses), ``top``, ``width``, ``max_response``, ``dose_at_max`` and ``status``:
        ``'reached'`` (the fitted plateau exceeds ``level``, the crossing lies within the
        doses and some measured response reaches ``level``), ``'not reached'`` (no measured
        response reaches ``level``: nothing is extrapolated), ``'fit failed'`` or
        ``'too few points'``.
    """
    d = check_doses(doses)
    y = np.asarray(response, dtype=float)
    if y.shape != d.shape:
        raise ValueError(f"response must have one value per dose ({d.size}), got {y.shape}")
    lvl = float(level)
    if not 0.0 < lvl < 1.0:
        raise ValueError(f"level must lie strictly between 0 and 1, got {level!r}")
    ok = np.isfinite(y)
    if np.any((y[ok] < 0) | (y[ok] > 1)):
        raise ValueError(f"response must be rates in [0, 1], got {y[ok].tolist()}")
    d, y = d[ok], y[ok]
    nan = float("nan")
    out: dict[str, Any] = {
        "threshold": nan,
        "ec50": nan,
        "top": nan,
        "width": nan,
        "max_response": float(y.max()) if y.size else nan,
        "dose_at_max": float(d[np.argmax(y)]) if y.size else nan,
        "status": "too few points",
    }
    if y.size < 3:
        return out
    span = float(d[-1] - d[0])
    p0 = (max(float(y.max()), 1e-3), float(np.median(d)), span / 10.0)
    bounds = ([0.0, float(d[0]) - span, span * 1e-4], [1.0, float(d[-1]) + 10.0 * span, 10 * span])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optimize.OptimizeWarning)
            (top, d50, width), _ = optimize.curve_fit(
                logistic, d, y, p0=p0, bounds=bounds, maxfev=20000
            )
    except (RuntimeError, ValueError):
        out["status"] = "not reached" if y.max() < lvl else "fit failed"
        return out
    out.update(top=float(top), width=float(width))
    if d[0] <= d50 <= d[-1]:
        out["ec50"] = float(d50)
    crossing = d50 - width * np.log(top / lvl - 1.0) if top > lvl else np.inf
    if y.max() < lvl:
        out["status"] = "not reached"
    elif np.isfinite(crossing) and d[0] <= crossing <= d[-1]:
        out.update(threshold=float(crossing), status="reached")
    else:
        out["status"] = "fit failed"
    return out


def dose_thresholds(
    curves: pd.DataFrame,
    value: str = "target_rate",
    by: Sequence[str] = ("seed", "kind", "site", "context"),
    *,
    level: float = HALF_MAXIMAL,
) -> pd.DataFrame:
    """:func:`fit_threshold` per group of ``by``, on the mean of ``value`` at each dose.

    Several unit sets of a group (motor fields, random repeats) are averaged dose by dose
    before the fit. Returns one row per group: ``by`` + the fields of :func:`fit_threshold`.
    """
    by = list(by)
    check_table(curves, [*by, "dose", value], "curves")
    mean = curves.groupby([*by, "dose"], sort=True, observed=True)[value].mean().reset_index()
    rows = []
    for key, group in mean.groupby(by, sort=True, observed=True):
        key = key if isinstance(key, tuple) else (key,)
        g = group.sort_values("dose")
        rows.append(
            {**dict(zip(by, key, strict=True)), **fit_threshold(g["dose"], g[value], level=level)}
        )
    return pd.DataFrame(rows)


# -- unit sets -------------------------------------------------------------------------------
def stimulation_sets(
    mirror: Sequence[int] | np.ndarray,
    canonical: Sequence[int] | np.ndarray,
    fields: np.ndarray,
    *,
    repeats: int,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """The HM unit sets of the prediction test, one row per (set, unit).

    Parameters
    ----------
    mirror
        Units of class 'mirror'. The paper's "visually related mirror neurons" are those
        outside every motor field: it places "the decisive influence on the motor action"
        in the motor units' fields, whose units "correspond to the canonical motor neurons
        which do not have mirror neuron properties" (section 4).
    canonical
        Units of class 'canonical'; the canonical set of motor unit ``a`` is the canonical
        units inside the field of ``a`` (a unit in two fields belongs to both).
    fields
        Motor receptive fields, bool ``(4, n_hidden)`` (row ``a`` = the field of
        ``ACTIONS[a]``).
    repeats
        Random draws per motor field of each size-matched control.
    rng
        The only source of randomness.

    Returns
    -------
    pandas.DataFrame
        ``set_id, kind, field, repeat, unit``. Kinds: ``'canonical'`` (one set per motor
        field with canonical units in it), ``'mirror'`` (visually related mirror units
        drawn without replacement, as many as that field's canonical set, ``repeats``
        times), ``'random'`` (any HM units, same sizes), ``'mirror_all'`` (every visually
        related mirror unit at once, field ``'all'``), only when some mirror unit lies in a
        motor field ``'mirror_class'`` (every mirror unit, field ``'all'``), and ``'field'``
        (every unit of each motor field, whatever its class: the positive control; no
        random draw, so the other sets do not depend on it).
    """
    check_rng(rng)
    repeats = check_int(repeats, "repeats")
    fields = np.asarray(fields)
    if fields.dtype != bool or fields.ndim != 2 or fields.shape[0] != len(ACTIONS):
        raise ValueError(
            f"fields must be a bool array (4, n_hidden) of motor receptive fields, got "
            f"{fields.dtype} of shape {fields.shape}"
        )
    n_hidden = fields.shape[1]
    mirror = as_units(mirror, n_hidden, "mirror units")
    canonical = as_units(canonical, n_hidden, "canonical units")
    visual = mirror[~fields[:, mirror].any(axis=0)]
    rows: list[tuple[str, str, str, int, np.ndarray]] = []
    if visual.size:
        rows.append(("mirror_all", "mirror_all", "all", 0, visual))
    if visual.size < mirror.size:
        rows.append(("mirror_class", "mirror_class", "all", 0, mirror))
    for a, action in enumerate(ACTIONS):
        group = canonical[fields[a, canonical]]
        if group.size == 0:
            continue
        rows.append((f"canonical/{action}", "canonical", action, 0, group))
        for r in range(repeats):
            if visual.size:
                pick = rng.choice(visual, size=min(group.size, visual.size), replace=False)
                rows.append((f"mirror/{action}/{r}", "mirror", action, r, np.sort(pick)))
            pick = rng.choice(n_hidden, size=group.size, replace=False)
            rows.append((f"random/{action}/{r}", "random", action, r, np.sort(pick)))
    for a, action in enumerate(ACTIONS):  # the positive control: every unit of the field
        if fields[a].any():
            rows.append((f"field/{action}", "field", action, 0, np.flatnonzero(fields[a])))
    if not rows:
        raise ValueError(
            "no unit set to stimulate: no mirror unit, no canonical unit inside a motor field "
            "and no unit in any field"
        )
    return pd.DataFrame(
        [(sid, kind, field, rep, int(u)) for sid, kind, field, rep, us in rows for u in us],
        columns=["set_id", "kind", "field", "repeat", "unit"],
    )


def set_curves(
    net: MirrorNetwork,
    sets: pd.DataFrame,
    contexts: Mapping[str, Context],
    doses: Sequence[float] | np.ndarray,
    sites: Sequence[str] = ("HM.r1", "HM.r2"),
    *,
    criterion: float = float("nan"),
    targets: Mapping[str, Any] | None = None,
    mode: str = "current",
    reference: Context | None = None,
) -> pd.DataFrame:
    """:func:`dose_response` of every set of ``sets`` at every site in every context.

    ``sets`` is a membership table (``set_id, kind, field, repeat, unit``, as from
    :func:`stimulation_sets`). The target of an HM set is the motor unit it drives most
    (:func:`target_action`) unless ``targets`` maps a context name to a fixed target (one
    action or one per state of that context). ``mode`` and ``reference`` (the clamp
    levels' context, e.g. the trial states also for the resting network) as in
    :func:`stimulate`. Returns the rows of :func:`dose_response` with ``set_id, kind,
    field, repeat, target`` in front.
    """
    need = ["set_id", "kind", "field", "repeat", "unit"]
    check_table(sets, need, "sets")
    doses = check_doses(doses)
    sites = [check_choice(s, "stimulation site", STIM_SITES) for s in sites]
    modes = [_check_mode(site, mode, doses) for site in sites]
    crit = float(criterion)
    if np.isinf(crit):
        raise ValueError(f"criterion must be finite or NaN, got {criterion!r}")
    parts: list[dict[str, np.ndarray]] = []
    labels = []
    for set_id, members in sets.groupby("set_id", sort=False):
        first = members.iloc[0]
        for site, how in zip(sites, modes, strict=True):
            units = as_units(members["unit"].to_numpy(np.int64), site_size(net, site), "set")
            own = target_action(net, units) if site != "SOM.distance" else None
            for name, ctx in contexts.items():
                target = (targets or {}).get(name, own)
                parts.append(
                    _dose_columns(net, ctx, units, doses, site, target, crit, how, reference)
                )
                label = (
                    target
                    if isinstance(target, str)
                    else ("per state" if target is not None else "")
                )
                labels.append((set_id, first["kind"], first["field"], int(first["repeat"]), label))
    reps = np.full(len(parts), doses.size)
    front = {
        col: np.repeat(np.array([lab[i] for lab in labels], dtype=object), reps)
        for i, col in enumerate(("set_id", "kind", "field", "repeat", "target"))
    }
    front["repeat"] = front["repeat"].astype(np.int64)
    body = {k: np.concatenate([part[k] for part in parts]) for k in parts[0]}
    return pd.DataFrame({**front, **body})


# -- the F6 switch ---------------------------------------------------------------------------
def exclusive_winners(
    winners: Sequence[int] | np.ndarray, labels: Sequence[str] | np.ndarray, label: str
) -> np.ndarray:
    """SOM units that win in some state labelled ``label`` and in no state of another label.

    E.g. the 'go' SOM units: winners of the 'go' execution trials that never win during
    'pick' or 'lift'. Returns sorted unit indices (possibly empty).
    """
    w = np.asarray(winners).ravel()
    lab = np.asarray(labels, dtype=object).ravel()
    if w.shape != lab.shape:
        raise ValueError(
            f"winners and labels must have the same length, got {w.shape}, {lab.shape}"
        )
    if label not in set(lab):
        raise ValueError(
            f"label {label!r} labels no state; labels are {sorted(set(map(str, lab)))}"
        )
    own = np.unique(w[lab == label])
    other = np.unique(w[lab != label])
    return np.setdiff1d(own, other).astype(np.int64)


def preferring_units(
    activity: np.ndarray, labels: Sequence[str] | np.ndarray, label: str, n: int
) -> np.ndarray:
    """The ``n`` units most active in states labelled ``label`` relative to the other states.

    ``activity`` is ``(n_states, n_units)``; the score of a unit is its mean activity in the
    ``label`` states minus its mean in all other states. Returns sorted unit indices.
    """
    a = as_float_array(activity, "activity")
    if a.ndim != 2:
        raise ValueError(f"activity must be (n_states, n_units), got {a.shape}")
    lab = np.asarray(labels, dtype=object).ravel()
    if lab.shape != (len(a),):
        raise ValueError(f"labels must have one entry per state ({len(a)}), got {lab.shape}")
    mine = lab == label
    if not mine.any() or mine.all():
        raise ValueError(f"label {label!r} must label some but not all states")
    n = check_int(n, "n")
    if n > a.shape[1]:
        raise ValueError(f"n must be at most the number of units ({a.shape[1]}), got {n}")
    score = a[mine].mean(axis=0) - a[~mine].mean(axis=0)
    return np.sort(np.argsort(-score, kind="stable")[:n]).astype(np.int64)
