"""Electrode-like stimulation of the trained hierarchy: dose-response, direct path vs loop, F6.

The paper (section 4) predicts that "if the visually related mirror neurons alone are
activated, e.g. by electrode stimulation, then neurons downstream would not be directly
excited and no motor action would take place", and likens the SOM area to F6, which "acts
as a switch ... but is itself unable to evoke reliable and fast motor responses". This
module measures what stimulation does to a :class:`~mirror_analysis.network.MirrorNetwork`
in performance (instruction + vision, no motor input):

- :func:`performance_context` / :func:`resting_context`: a batch of performance inputs and
  its unstimulated pass (trial states with their instructions; or the resting network,
  zero vision and zero language, an electrode in a quiet animal).
- :func:`stimulate`: one pass with ``units`` driven by ``dose`` at a site, through a
  :class:`~mirror_analysis.perturb.Perturbation` of mode ``'add'``. Sites:
  ``'HM.r2'`` (step 2, the direct path: ``motor = W_td[motor] r2``), ``'HM.r1'`` (step 1:
  it can act only by changing the SOM winner, the loop) and ``'SOM.distance'`` (F6: a
  positive dose *lowers* the units' distances, i.e. excites them).
- :func:`dose_response`: the measures of :data:`MEASURES` at each dose, long-form.
- :func:`electrode_survey`: every unit of a site stimulated alone (one state).
- :func:`output_gains` / :func:`direct_projection`: the analytic direct path, the
  output-potent projection ``W_td[motor, units]`` of a stimulation (Kaufman et al. 2014).
- :func:`fit_threshold` / :func:`dose_thresholds`: logistic dose-response fits with a
  threshold that is reported as not reached rather than extrapolated.
- :func:`sign_flip_test`: the exact paired randomisation test used across seeds.

Every function takes explicit unit index arrays (never a classifier) and returns pandas
DataFrames or numbers; the weights are never changed.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from scipy import optimize, stats

from ._validation import (
    as_batch,
    as_float_array,
    as_units,
    check_choice,
    check_int,
    check_rng,
    check_table,
)
from .encoding import ACTIONS, language_rows
from .network import MirrorNetwork, Performance
from .perturb import Perturbation
from .statistics import claim_row, seeds_needed

#: Where a stimulation can be applied in performance, in the order the pass reaches them.
STIM_SITES = ("HM.r1", "SOM.distance", "HM.r2")
#: The columns :func:`dose_response` measures at every dose.
MEASURES = (
    "motor_change",
    "action_change",
    "target_rate",
    "winner_change",
    "action_taken",
    "predicted_motor_change",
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
        The unstimulated :class:`~mirror_analysis.network.Performance` (batch form).
    """

    name: str
    language: np.ndarray
    base: Performance
    _terms: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def n(self) -> int:
        return len(self.base.action)

    def unstimulated(self, net: MirrorNetwork) -> Stimulated:
        """The unstimulated downstream signals, computed like every stimulated pass (memoised).

        Stimulated passes are compared with this rather than with ``base`` so that nothing
        that is unchanged differs by floating-point rounding (``base.motor`` comes from the
        full reconstruction ``W_td r2``, the stimulated passes from its motor rows).
        """
        if "unstimulated" not in self._terms:
            self._terms["unstimulated"] = _downstream(
                net, np.asarray(self.base.som_winner), np.asarray(self.base.hm_r2)
            )
        return self._terms["unstimulated"]

    def som_terms(self, net: MirrorNetwork) -> dict[str, np.ndarray]:
        """The unstimulated SOM input's terms of the squared distances (float64, memoised).

        ``x`` = [language, r1] of every state: ``cross = x W^T``, ``x2 = |x|^2``,
        ``w2 = |W|^2`` (so that ``d^2 = w2 - 2 cross + x2``).
        """
        if "cross" not in self._terms:
            W = np.asarray(net.som.W, dtype=np.float64)
            x = np.concatenate(
                [self.language, np.asarray(self.base.hm_r1, dtype=np.float64)], axis=1
            )
            self._terms.update(cross=x @ W.T, x2=(x * x).sum(axis=1), w2=(W * W).sum(axis=1))
        return {k: self._terms[k] for k in ("cross", "x2", "w2")}


def performance_context(
    net: MirrorNetwork,
    vision: np.ndarray,
    word: str | Sequence[str] | np.ndarray,
    name: str = "trials",
) -> Context:
    """States (vision codes ``(n, 96)``) performed with instructions ``word`` (one or per row)."""
    v, _ = as_batch(vision, "vision", net.layout.n_vision)
    lang = np.array(language_rows(word, len(v), net.config.codes), dtype=np.float64)
    return Context(str(name), lang, net.perform(v, lang))


def resting_context(net: MirrorNetwork) -> Context:
    """The resting network: zero vision and zero language (one state)."""
    lay = net.layout
    return performance_context(
        net, np.zeros((1, lay.n_vision)), np.zeros((1, lay.n_language)), "rest"
    )


# -- one stimulated pass ---------------------------------------------------------------------
class Stimulated(NamedTuple):
    """The downstream signals of a stimulated pass (batch form)."""

    winner: np.ndarray
    motor: np.ndarray
    action: np.ndarray


def _resume(
    net: MirrorNetwork, ctx: Context, site: str, transform: Callable[[np.ndarray], np.ndarray]
) -> Stimulated:
    """The performance pass of ``ctx`` resumed at ``site`` with ``transform`` applied there.

    The same equations as :meth:`MirrorNetwork.perform`, started from its unstimulated
    signals: nothing upstream of the site depends on the stimulation. ``transform`` may
    return more rows than the context has if the context has one row (a survey).
    """
    lay, base = net.layout, ctx.base
    if site == "HM.r1":
        r1 = transform(np.asarray(base.hm_r1))
        lang = np.broadcast_to(ctx.language, (len(r1), lay.n_language)).astype(r1.dtype)
        dist = net.som.distances(np.concatenate([lang, r1], axis=1))
        winner = np.argmin(dist, axis=1)
    elif site == "SOM.distance":
        winner = np.argmin(transform(np.asarray(base.som_distance)), axis=1)
    else:
        winner = np.asarray(base.som_winner)
    if site == "HM.r2":
        r2 = transform(np.asarray(base.hm_r2))
        winner = np.broadcast_to(winner, (len(r2),))
    else:
        r2 = net.som.W[winner, lay.hidden]
    return _downstream(net, winner, r2)


def _downstream(net: MirrorNetwork, winner: np.ndarray, r2: np.ndarray) -> Stimulated:
    """The motor rows of ``W_td r2`` and the most active motor unit."""
    motor = np.asarray(r2, dtype=net.hm.dtype) @ net.hm.W_td[net.layout.motor].T
    action = np.asarray(ACTIONS, dtype=object)[np.argmax(motor, axis=1)]
    return Stimulated(np.asarray(winner), motor, action)


def _r1_added(net: MirrorNetwork, ctx: Context, units: np.ndarray, dose: float) -> Stimulated:
    """Step 1 with ``dose`` added to ``units`` of ``r1``: the SOM search, expanded in the dose.

    With ``x' = x + dose e_U`` (``e_U`` the indicator of ``units`` in the ``r`` part of the
    SOM input), ``|w_k - x'|^2 = w2_k - 2 (x w_k + dose S_k) + x2 + 2 dose x_U + dose^2 |U|``
    with ``S_k = sum_{u in U} w_k[u]``: the stimulated SOM search costs ``O(n_states x
    n_som)`` instead of a full distance computation. Computed in float64 from the
    context's terms; the winner equals the network's float32 search but for ties within
    rounding (tested against :meth:`MirrorNetwork.perform`).
    """
    t = ctx.som_terms(net)
    cols = net.layout.n_language + units
    S = np.asarray(net.som.W[:, cols], dtype=np.float64).sum(axis=1)
    xu = np.asarray(ctx.base.hm_r1, dtype=np.float64)[:, units].sum(axis=1)
    own = t["x2"] + 2.0 * dose * xu + dose * dose * units.size
    sq = t["w2"][None, :] - 2.0 * (t["cross"] + dose * S[None, :]) + own[:, None]
    winner = np.argmin(sq, axis=1)
    return _downstream(net, winner, net.som.W[winner, net.layout.hidden])


def stimulation(site: str, units: np.ndarray, dose: float) -> Perturbation:
    """The :class:`~mirror_analysis.perturb.Perturbation` of a dose: ``'add'``; negative on SOM."""
    value = -float(dose) if site == "SOM.distance" else float(dose)
    return Perturbation(site, units, "add", value)


def stimulate(
    net: MirrorNetwork,
    ctx: Context,
    site: str,
    units: Sequence[int] | np.ndarray,
    dose: float,
) -> Stimulated:
    """One pass over ``ctx`` with ``units`` at ``site`` driven by ``dose``.

    Equal to ``net.perform(..., perturbations=[stimulation(site, units, dose)])`` (tested),
    but computed from the context's unstimulated pass: stimulating step 2 or the SOM costs
    no SOM search, and step 1 a search expanded in the dose (:func:`_r1_added`).
    """
    site = check_choice(site, "stimulation site", STIM_SITES)
    units = as_units(units, site_size(net, site), allow_empty=False)
    dose = float(check_doses([dose], "dose")[0])
    at = net.perturbations([stimulation(site, units, dose)])  # checked like any perturbation
    if site == "HM.r1":
        return _r1_added(net, ctx, units, dose)
    return _resume(net, ctx, site, lambda x: at(site, x))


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
    """The output-potent projection of one unit of added ``r2`` at each of ``units``: ``(4,)``.

    ``W_td[motor, units].sum(axis=1)``: the change of every motor unit when ``units`` are
    driven by a dose of 1 at ``HM.r2`` (the direct path; exact, since ``motor = W_td r2``
    is linear).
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
        Increasing stimulation strengths >= 0 (added activation on HM sites; subtracted
        distance on ``'SOM.distance'``). A dose of 0 is the unstimulated pass.
    site
        One of :data:`STIM_SITES`.
    target
        The action the stimulation should evoke: one action (e.g. :func:`target_action`)
        or one per state (e.g. what another instruction would produce); None for none.
    criterion
        Max motor activation from which an action counts as taking place (see
        :func:`action_criterion`); NaN leaves ``action_taken`` NaN.

    Returns
    -------
    pandas.DataFrame
        One row per dose: ``context, site, n_units, n_states, n_eligible, dose`` and the
        :data:`MEASURES`: ``motor_change`` (mean over states of the largest absolute change
        of a motor unit), ``action_change`` (rate of states whose action differs from the
        unstimulated one), ``target_rate`` (among the ``n_eligible`` states whose
        unstimulated action is not the target, the rate whose action becomes it; NaN if
        none is eligible), ``winner_change`` (rate of changed SOM winners: the loop),
        ``action_taken`` (rate of states whose max motor activation reaches ``criterion``)
        and ``predicted_motor_change`` (the direct path's analytic motor change,
        ``dose * max |W_td[motor, units].sum(1)|``, for ``'HM.r2'``; NaN elsewhere).
    """
    site = check_choice(site, "stimulation site", STIM_SITES)
    units = as_units(units, site_size(net, site), allow_empty=False)
    doses = check_doses(doses)
    crit = float(criterion)
    if np.isinf(crit):
        raise ValueError(f"criterion must be finite or NaN, got {criterion!r}")
    base = ctx.unstimulated(net)
    tgt = _targets(target, ctx.n)
    eligible = None if tgt is None else base.action != tgt
    potent = float(np.abs(direct_projection(net, units)).max()) if site == "HM.r2" else float("nan")
    rows = []
    for dose in doses:
        out = base if dose == 0 else stimulate(net, ctx, site, units, dose)
        changed = out.action != base.action
        if eligible is None or not eligible.any():
            target_rate = float("nan")
        else:
            target_rate = float(np.mean(out.action[eligible] == tgt[eligible]))
        rows.append(
            {
                "dose": float(dose),
                "motor_change": float(np.abs(out.motor - base.motor).max(axis=1).mean()),
                "action_change": float(changed.mean()),
                "target_rate": target_rate,
                "winner_change": float(np.mean(out.winner != base.winner)),
                "action_taken": (
                    float(np.mean(out.motor.max(axis=1) >= crit))
                    if np.isfinite(crit)
                    else float("nan")
                ),
                "predicted_motor_change": float(dose) * potent,
            }
        )
    frame = pd.DataFrame(rows)
    frame.insert(0, "context", ctx.name)
    frame.insert(1, "site", site)
    frame.insert(2, "n_units", int(units.size))
    frame.insert(3, "n_states", ctx.n)
    frame.insert(4, "n_eligible", 0 if eligible is None else int(eligible.sum()))
    return frame


def electrode_survey(
    net: MirrorNetwork,
    ctx: Context,
    site: str,
    doses: Sequence[float] | np.ndarray,
    units: Sequence[int] | np.ndarray | None = None,
) -> pd.DataFrame:
    """Every unit of ``site`` stimulated alone, at each dose, in a one-state context.

    A microstimulation map (Graziano et al. 2002): which single sites evoke a movement in
    the resting network. ``ctx`` must hold one state (e.g. :func:`resting_context`); all
    units of a dose are evaluated in one batch.

    Returns
    -------
    pandas.DataFrame
        One row per (unit, dose): ``context, site, unit, row, col, dose, action`` (the
        stimulated action), ``action_change`` (bool), ``motor_change`` (largest absolute
        change of a motor unit), ``max_motor``, ``winner``.
    """
    site = check_choice(site, "stimulation site", STIM_SITES)
    doses = check_doses(doses)
    size = site_size(net, site)
    units = np.arange(size) if units is None else as_units(units, size, allow_empty=False)
    if ctx.n != 1:
        raise ValueError(f"an electrode survey needs a context of one state, got {ctx.n}")
    cols = (net.som if site == "SOM.distance" else net.hm).grid_shape[1]
    sign = -1.0 if site == "SOM.distance" else 1.0
    base = ctx.unstimulated(net)
    parts = []
    for dose in doses:
        delta = np.zeros((units.size, size))
        delta[np.arange(units.size), units] = sign * dose

        def add(x: np.ndarray, delta: np.ndarray = delta) -> np.ndarray:
            return (x + delta).astype(x.dtype)

        out = _resume(net, ctx, site, add)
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


# -- statistics across seeds -----------------------------------------------------------------
def sign_flip_test(
    differences: Sequence[float] | np.ndarray, alternative: str = "greater"
) -> tuple[float, float]:
    """Exact paired randomisation (sign-flip) test of a mean difference; ``(t, p)``.

    Under the null hypothesis every difference is as likely positive as negative; ``p`` is
    the share of the ``2^n`` sign patterns whose mean is at least as extreme as the observed
    one (``alternative='greater'``, ``'less'`` or ``'two-sided'``). Exact and free of any
    normality assumption, so it stays valid when every seed gives the same value; with
    ``n`` seeds the smallest attainable p-value is ``2^-n`` (1/32 for 5 seeds). ``t`` is the
    paired t statistic (``inf`` when all differences are equal and non-zero). Above 20
    values the p-value is the t distribution's.
    """
    check_choice(alternative, "alternative", ("greater", "less", "two-sided"))
    x = as_float_array(differences, "differences").ravel()
    n = x.size
    if n == 0:
        raise ValueError("differences is empty: need at least one value")
    mean = float(x.mean())
    sd = float(x.std(ddof=1)) if n > 1 else float("nan")
    if n > 1 and sd > 0:
        t = mean / (sd / np.sqrt(n))
    else:
        t = 0.0 if mean == 0 else float(np.sign(mean) * np.inf)
    if n > 20:
        res = stats.ttest_1samp(x, 0.0, alternative=alternative)
        return float(t), float(res.pvalue)
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
    means = (signs * x).mean(axis=1)
    tol = 1e-12 * max(1.0, float(np.abs(x).max()))
    if alternative == "greater":
        p = np.mean(means >= mean - tol)
    elif alternative == "less":
        p = np.mean(means <= mean + tol)
    else:
        p = np.mean(np.abs(means) >= abs(mean) - tol)
    return float(t), float(p)


def sign_flip_claim(
    claim: str,
    test: str,
    differences: Sequence[float] | np.ndarray,
    *,
    effect_size: float,
    effect_measure: str,
    alpha: float,
    alternative: str = "greater",
) -> dict[str, Any]:
    """One row of the claims table from per-seed differences (:func:`sign_flip_test`).

    ``differences`` holds one value per seed, oriented so that the claim predicts
    ``alternative``; NaN values (a seed where the measure is undefined) are dropped. With
    fewer values than the exact test needs to reach ``alpha`` (5 one-sided at 0.05, 6
    two-sided) the row says so (``'needs >= N seeds'``) instead of failing.
    """
    x = np.asarray(differences, dtype=float).ravel()
    x = x[np.isfinite(x)]
    if x.size == 0:
        t = p = float("nan")
    else:
        t, p = sign_flip_test(x, alternative)
    return claim_row(
        claim,
        test,
        statistic=t,
        p_value=p,
        effect_size=effect_size,
        effect_measure=effect_measure,
        n=x.size,
        alpha=alpha,
        min_n=seeds_needed(alpha, 0.5, 2.0 if alternative == "two-sided" else 1.0),
    )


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
        Units of class 'mirror'; only those outside every motor field are stimulated (the
        *visually related* mirror units).
    canonical
        Units of class 'motor' (canonical); the canonical set of motor unit ``a`` is the
        canonical units inside the field of ``a`` (a unit in two fields belongs to both).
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
        related mirror unit at once, field ``'all'``).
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
    if not rows:
        raise ValueError(
            "no unit set to stimulate: no visually related mirror unit and no canonical unit "
            "inside a motor field"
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
) -> pd.DataFrame:
    """:func:`dose_response` of every set of ``sets`` at every site in every context.

    ``sets`` is a membership table (``set_id, kind, field, repeat, unit``, as from
    :func:`stimulation_sets`). The target of an HM set is the motor unit it drives most
    (:func:`target_action`) unless ``targets`` maps a context name to a fixed target (one
    action or one per state of that context). Returns the rows of :func:`dose_response`
    with ``set_id, kind, field, repeat, target`` in front.
    """
    need = ["set_id", "kind", "field", "repeat", "unit"]
    check_table(sets, need, "sets")
    doses = check_doses(doses)
    sites = [check_choice(s, "stimulation site", STIM_SITES) for s in sites]
    parts = []
    for set_id, members in sets.groupby("set_id", sort=False):
        units = members["unit"].to_numpy(np.int64)
        first = members.iloc[0]
        for site in sites:
            own = target_action(net, units) if site != "SOM.distance" else None
            for name, ctx in contexts.items():
                target = (targets or {}).get(name, own)
                frame = dose_response(
                    net, ctx, units, doses, site, target=target, criterion=criterion
                )
                label = (
                    target
                    if isinstance(target, str)
                    else ("per state" if target is not None else "")
                )
                frame.insert(0, "set_id", set_id)
                frame.insert(1, "kind", first["kind"])
                frame.insert(2, "field", first["field"])
                frame.insert(3, "repeat", int(first["repeat"]))
                frame.insert(4, "target", label)
                parts.append(frame)
    return pd.concat(parts, ignore_index=True)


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
