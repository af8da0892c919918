"""Dose-response curves and electrode surveys: what each dose of a stimulation does.

- :func:`dose_response`: the measures of :data:`MEASURES` at each dose, long-form; the row of
  dose 0 is the *sham* (the same pass with no current).
- :func:`electrode_survey`: every unit of a site stimulated alone (one state), a
  microstimulation map.
- :func:`action_criterion`: the motor activation from which an action counts as taking place.

Each dose is one stimulated pass, the network's own
(:func:`~mirror_analysis.probing.stimulation.electrode.stimulated_pass`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from mirror_analysis._validation import (
    as_units,
    check_choice,
)
from mirror_analysis.model.encoding import ACTIONS
from mirror_analysis.model.network import MirrorNetwork
from mirror_analysis.probing.stimulation.electrode import (
    HM_STEPS,
    STIM_SITES,
    Context,
    check_doses,
    check_mode,
    site_size,
    stimulate_checked,
    stimulated_pass,
    stimulation,
)

#: The columns :func:`dose_response` measures at every dose.
MEASURES = (
    "motor_change",
    "action_change",
    "target_rate",
    "winner_change",
    "action_taken",
    "direct_motor_change",
)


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
    mode = check_mode(site, mode, doses)
    crit = float(criterion)
    if np.isinf(crit):
        raise ValueError(f"criterion must be finite or NaN, got {criterion!r}")
    net.perturbations(stimulation(site, units, 0.0, mode, _zero_levels(site, units)))
    return pd.DataFrame(dose_columns(net, ctx, units, doses, site, target, crit, mode, reference))


def dose_columns(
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
        out = stimulate_checked(net, ctx, site, units, float(dose), mode, reference)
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
    mode = check_mode(site, mode, doses)
    if mode == "clamp":
        raise ValueError("an electrode survey injects current or adds activation, not clamps")
    size = site_size(net, site)
    units = np.arange(size) if units is None else as_units(units, size, allow_empty=False)
    if ctx.n != 1:
        raise ValueError(f"an electrode survey needs a context of one state, got {ctx.n}")
    cols = (net.som if site == "SOM.distance" else net.hm).grid_shape[1]
    base = ctx.unstimulated(net)
    survey = ctx.repeated(units.size)
    alone = np.eye(units.size, dtype=bool)  # row i stimulates units[i] alone
    parts = []
    for dose in doses:
        out = stimulated_pass(net, survey, stimulation(site, units, float(dose), mode, rows=alone))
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
