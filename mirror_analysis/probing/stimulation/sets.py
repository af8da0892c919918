"""Unit sets to stimulate and their dose-response curves: mirror, canonical, fields, controls.

:func:`stimulation_sets` draws the membership table of the sets (the mirror units, the
canonical units of each motor field, the units of each field, random controls of the same
sizes); :func:`set_curves` runs :func:`~mirror_analysis.probing.stimulation.doses.dose_response`
of every set at every site in every context.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import (
    as_units,
    check_choice,
    check_int,
    check_rng,
    check_table,
)
from mirror_analysis.model.encoding import ACTIONS
from mirror_analysis.model.network import MirrorNetwork
from mirror_analysis.probing.stimulation.doses import dose_columns
from mirror_analysis.probing.stimulation.electrode import (
    STIM_SITES,
    Context,
    check_doses,
    check_mode,
    site_size,
)
from mirror_analysis.probing.stimulation.output_potent import target_action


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
    modes = [check_mode(site, mode, doses) for site in sites]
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
                    dose_columns(net, ctx, units, doses, site, target, crit, how, reference)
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
