"""The direct path of a stimulation, analytically: the output-potent projection of HM units.

``motor = W_td[motor] r2`` is linear in the step-2 activation, so what stimulating HM units
can do to the motor units through the direct path is read off the top-down weights: the
projection ``W_td[motor, units]`` (:func:`direct_projection`), the motor unit it drives most
(:func:`target_action`) and each unit's output-potent gain and share (:func:`output_gains`;
Kaufman et al. 2014). The weights are never changed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from mirror_analysis._validation import (
    as_units,
)
from mirror_analysis.model.encoding import ACTIONS
from mirror_analysis.model.network import MirrorNetwork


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
