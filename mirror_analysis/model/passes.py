"""The recognition and performance passes, stage by stage: the one definition of both tests.

Every test of the network, every probe, stimulation and lesion runs through these two
functions (``MirrorNetwork.recognise`` and ``MirrorNetwork.perform`` call them); nothing else
in the package computes a pass (docs/architecture.md).

A pass is a sequence of named *stages* (:data:`RECOGNITION_STAGES`,
:data:`PERFORMANCE_STAGES`), the sites of :mod:`mirror_analysis.model.perturb`, plus the SOM
winner. At each stage, in this order:

1. the stage's value is computed from the stages before it;
2. the perturbations of that site act on it
   (:class:`~mirror_analysis.model.perturb.PerturbationSet`; a current acts inside the HM
   transfer function, before the other modes);
3. the stage's *hook*, if any, is called with the value (in the manner of PyTorch's forward
   hooks and nengo's probes): it may record it (return None) or replace it (return an array
   of the same shape), and what it returns is what the later stages see.

``start``: an earlier pass of the same inputs (e.g. a context's unperturbed baseline, or a
stimulation's step-1 pass before its step-2 drive), which holds none of this pass's
perturbations. The pass then computes only what this pass changes: a stage whose inputs equal
``start``'s takes ``start``'s value as it is; where they differ in a few rows and columns
(the driven units), it is updated from ``start``'s value rather than computed again: a
current at an HM site acts on the net input read back from ``start``'s activation
(``f^-1``), the squared SOM distances change by the terms of the changed HM units, the
reconstruction by the changed units' columns of ``W_td`` (float64), and a new winner's
reconstruction is read from every SOM unit's. Each row is then computed alone, whatever the
batch, and a stimulation costs no search of the SOM and no product with the whole of
``W_td``; what it leaves unchanged keeps ``start``'s value bit for bit, and what it changes
equals a full pass's value within float rounding (a SOM winner can differ from a full pass's
only between units that tie within rounding).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from mirror_analysis._validation import as_batch, check_fitted
from mirror_analysis.model.encoding import ACTIONS, WORDS, language_rows, motor_rows, word_distances
from mirror_analysis.model.perturb import Perturbation, PerturbationSet

if TYPE_CHECKING:
    from mirror_analysis.model.network import MirrorNetwork

#: A stage hook: called with the stage's value (batch-first), returns None or a replacement.
Hook = Callable[[np.ndarray], "np.ndarray | None"]
#: The stages of recognition (language omitted), in the order the pass reaches them.
RECOGNITION_STAGES = ("HM.r", "SOM.distance", "SOM.winner", "language.top_down")
#: The stages of performance (motor omitted), in the order the pass reaches them.
PERFORMANCE_STAGES = ("HM.r1", "SOM.distance", "SOM.winner", "HM.r2", "motor.output")


@dataclass(frozen=True)
class Recognition:
    """Every activation of a recognition pass (batch-first; 1-D input gives 1-D fields).

    Fields: ``hm_r`` HM activation; ``som_distance`` distance of every SOM unit;
    ``som_winner``; ``language`` the winner's language weights; ``word_distance`` distance
    of that to each of ``WORDS``; ``word`` the recognised word.
    """

    hm_r: np.ndarray
    som_distance: np.ndarray
    som_winner: np.ndarray
    language: np.ndarray
    word_distance: np.ndarray
    word: np.ndarray


@dataclass(frozen=True)
class Performance:
    """Every activation of a performance pass (batch-first; 1-D input gives 1-D fields).

    Fields: ``hm_r1`` step-1 HM activation from vision alone; ``som_distance``;
    ``som_winner``; ``hm_r2`` step-2 HM activation (the winner's HM weights);
    ``reconstruction`` ``W_td r2`` over all of ``z``; ``motor`` its motor rows; ``action``
    the most active motor unit.
    """

    hm_r1: np.ndarray
    som_distance: np.ndarray
    som_winner: np.ndarray
    hm_r2: np.ndarray
    reconstruction: np.ndarray
    motor: np.ndarray
    action: np.ndarray


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def _finish(cls: type, single: bool, **values: np.ndarray):
    out = {}
    for f in fields(cls):
        v = np.asarray(values[f.name])
        if not single:
            out[f.name] = _readonly(v)
        elif v.ndim > 1:
            out[f.name] = _readonly(v[0].copy())
        else:
            out[f.name] = v[0].item() if v.dtype != object else v[0]
    return cls(**out)


class _Run:
    """One pass's stages: each one's perturbations, then its hook."""

    def __init__(
        self,
        stages: tuple[str, ...],
        at: PerturbationSet,
        hooks: Mapping[str, Hook] | None,
        start: object | None,
        start_type: type,
        n: int,
    ) -> None:
        hooks = dict(hooks or {})
        unknown = sorted(set(hooks) - set(stages))
        if unknown:
            raise ValueError(f"unknown stage(s) {unknown} for a hook; expected some of {stages}")
        for stage, hook in hooks.items():
            if not callable(hook):
                raise ValueError(
                    f"the hook of stage {stage!r} is {hook!r:.80}; expected a callable"
                )
        if start is not None:
            if not isinstance(start, start_type):
                raise ValueError(
                    f"start must be a {start_type.__name__} of the same inputs, got {start!r:.80}"
                )
            if np.shape(start.som_winner) != (n,):
                raise ValueError(
                    f"start must be the batch-form pass of the same {n} input rows, got one "
                    f"of shape {np.shape(start.som_winner)}"
                )
        self.at, self.hooks = at, hooks

    def __call__(self, stage: str, value: np.ndarray) -> np.ndarray:
        """``value`` of ``stage`` after its perturbations (but the currents) and its hook."""
        value = self.at(stage, value)
        hook = self.hooks.get(stage)
        if hook is not None:
            replaced = hook(value)
            if replaced is not None:
                replaced = np.asarray(replaced)
                if replaced.shape != np.shape(value):
                    raise ValueError(
                        f"the hook of stage {stage!r} returned shape {replaced.shape}; expected "
                        f"{np.shape(value)}"
                    )
                value = replaced
        return value


# -- the stages updated from an earlier pass (``start``) -------------------------------------
def _changes(
    new: np.ndarray, old: np.ndarray, cols: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray] | None:
    """The rows (bool) where ``new`` differs from ``old``, and the columns it differs in;
    only ``cols`` are compared when given (the only columns that can differ)."""
    if new is old:
        return None
    if cols is None:
        cols = np.arange(np.shape(new)[1])
        diff = np.asarray(new) != np.asarray(old)
    else:
        diff = np.asarray(new)[:, cols] != np.asarray(old)[:, cols]
    rows = diff.any(axis=1)
    if not rows.any():
        return None
    return rows, cols[diff.any(axis=0)]


def _touched(run: _Run, site: str) -> np.ndarray | None:
    """The units of ``site`` this pass can change (None: any, since a hook may)."""
    if site in run.hooks:
        return None
    units = run.at.units(site)
    return np.zeros(0, dtype=np.int64) if units is None else units


def _distances_from(
    net: MirrorNetwork,
    start_d: np.ndarray,
    start_r: np.ndarray,
    r: np.ndarray,
    touched: np.ndarray | None,
) -> np.ndarray:
    """The SOM distances of the HM activation ``r``, from ``start``'s of ``start_r``.

    Rows where ``r`` changed: ``|w_k - x'|^2 = |w_k - x|^2 + sum_j (x'_j^2 - x_j^2) - 2 (x'_j -
    x_j) w_kj`` over the changed units ``j`` (float64; a row changed in one unit is exact and
    computed alone, whatever the batch). ``touched``: the units of ``r`` that can differ from
    ``start_r`` (None: any).
    """
    change = _changes(r, start_r, touched)
    if change is None:
        return start_d
    rows, cols = change
    som, hidden = net.som, net.layout.hidden
    every = bool(rows.all())
    take = (slice(None), cols) if every else np.ix_(rows, cols)
    new = np.asarray(r[take], dtype=np.float64)
    old = np.asarray(start_r[take], dtype=np.float64)
    sq = np.array(start_d if every else start_d[rows], dtype=np.float64)
    sq *= sq
    sq += (new * new - old * old).sum(axis=1)[:, None]
    new -= old
    new *= 2.0
    sq -= new @ np.asarray(som.W[:, hidden.start + cols], dtype=np.float64).T
    np.maximum(sq, 0.0, out=sq)
    np.sqrt(sq, out=sq)
    if every:
        return sq.astype(start_d.dtype)
    d = np.array(start_d, copy=True)
    d[rows] = sq
    return d


def _winners_from(start_w: np.ndarray, start_d: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The SOM winners of the distances ``d``: searched only where they changed."""
    change = _changes(d, start_d)
    if change is None:
        return np.asarray(start_w)
    rows, _ = change
    winner = np.array(start_w, copy=True)
    winner[rows] = np.argmin(d[rows], axis=1)
    return winner


def _weights_from(
    net: MirrorNetwork, start_w: np.ndarray, start_value: np.ndarray, winner: np.ndarray, part
) -> np.ndarray:
    """The winners' weights on ``part`` of the SOM input, read again where the winner changed."""
    moved = np.asarray(winner) != np.asarray(start_w)
    if not moved.any():
        return np.asarray(start_value)
    value = np.array(start_value, copy=True)
    value[moved] = net.som.W[winner[moved], part]
    return value


def _reconstruction_from(
    net: MirrorNetwork,
    start: Performance,
    r2: np.ndarray,
    winner: np.ndarray,
    plain: bool,
    touched: np.ndarray | None,
) -> np.ndarray:
    """``W_td r2`` from ``start``'s: computed again where the winner changed (when ``plain``,
    ``r2`` is the winner's HM weights: read from every SOM unit's reconstruction), updated by
    the changed units' columns of ``W_td`` where only a few units of ``r2`` changed (float64).
    ``touched``: the units of ``r2`` a perturbation can change where the winner did not."""
    hm = net.hm
    again = np.asarray(winner) != np.asarray(start.som_winner)
    change = _changes(r2, start.hm_r2, touched)
    if change is None and not again.any():
        return np.asarray(start.reconstruction)
    recon = np.array(start.reconstruction, copy=True)
    if again.any():
        if plain:  # every SOM unit's reconstruction, one product of one shape: row by row
            recon[again] = hm.reconstruct(net.som.W[:, net.layout.hidden])[winner[again]]
        else:
            recon[again] = hm.reconstruct(r2[again])
    if change is None:
        return recon
    rows, cols = change
    rows &= ~again
    if rows.any():
        at = np.ix_(rows, cols)
        delta = np.asarray(r2[at], np.float64) - np.asarray(start.hm_r2[at], np.float64)
        W = np.asarray(hm.W_td[:, cols], dtype=np.float64)
        recon[rows] = np.asarray(recon[rows], dtype=np.float64) + delta @ W.T
    return recon


def hm_response(
    net: MirrorNetwork,
    at: PerturbationSet,
    site: str,
    z: np.ndarray | None,
    r: np.ndarray | None = None,
    start_r: np.ndarray | None = None,
) -> np.ndarray:
    """The HM activation at ``site`` with its injected currents, before the other modes.

    From the input ``z`` (``r = f(W_bu z + current)``), or, for the step-2 activation ``r``
    that has no explicit net input, ``f(f^-1(r) + current)`` on the driven units
    (:mod:`mirror_analysis.model.perturb`). Without a current this is the unperturbed pass.
    ``start_r``: the activation from ``z`` in an earlier pass of the same inputs; the driven
    units' net input is then read back from it, ``f^-1(start_r)``, unit by unit (so each row
    is computed alone, whatever the batch).
    """
    hm = net.hm
    injected = at.current(site)
    if injected is None:
        if r is not None:
            return r
        return hm.infer(z) if start_r is None else start_r
    cols, current, driven = injected
    if r is None and start_r is None:
        u = hm.net_input(z)
        r = hm.transfer(u)
        u = u[:, cols]
    else:
        r = np.array(start_r if r is None else r, dtype=hm.dtype, copy=True)
        u = hm.inverse_transfer(r[:, cols])
    new = hm.transfer(u + current.astype(u.dtype))
    r[:, cols] = new if driven is None else np.where(driven, new, r[:, cols])
    return r


def recognise(
    net: MirrorNetwork,
    vision: np.ndarray,
    motor: np.ndarray | str,
    *,
    perturbations: Iterable[Perturbation] = (),
    hooks: Mapping[str, Hook] | None = None,
    start: Recognition | None = None,
) -> Recognition:
    """The recognition pass; see :meth:`~mirror_analysis.model.network.MirrorNetwork.recognise`."""
    check_fitted(net)
    lay, som = net.layout, net.som
    v, single = as_batch(vision, "vision", lay.n_vision)
    n = len(v)
    m = motor_rows(motor, n, net.config.codes)
    at = net.perturbations(perturbations, n)
    run = _Run(RECOGNITION_STAGES, at, hooks, start, Recognition, n)
    z = np.concatenate([v, m], axis=1)

    def som_input(r: np.ndarray) -> np.ndarray:
        return np.concatenate([np.zeros((len(r), lay.n_language), dtype=r.dtype), r], axis=1)

    if start is None:
        r = run("HM.r", hm_response(net, at, "HM.r", z))
        dist = run("SOM.distance", som.distances(som_input(r)))
        winner = run("SOM.winner", np.argmin(dist, axis=1))
        language = run("language.top_down", som.W[winner, lay.language])
    else:
        r = run("HM.r", hm_response(net, at, "HM.r", z, start_r=start.hm_r))
        dist = run(
            "SOM.distance",
            _distances_from(
                net,
                start.som_distance,
                start.hm_r,
                r,
                _touched(run, "HM.r"),
            ),
        )
        winner = run("SOM.winner", _winners_from(start.som_winner, start.som_distance, dist))
        language = run(
            "language.top_down",
            _weights_from(net, start.som_winner, start.language, winner, lay.language),
        )
    wd = word_distances(language, net.config.codes)
    word = np.asarray(WORDS, dtype=object)[np.argmin(wd, axis=1)]
    return _finish(
        Recognition,
        single,
        hm_r=r,
        som_distance=dist,
        som_winner=winner,
        language=language,
        word_distance=wd,
        word=word,
    )


def perform(
    net: MirrorNetwork,
    vision: np.ndarray,
    word: str | list[str] | np.ndarray,
    *,
    perturbations: Iterable[Perturbation] = (),
    hooks: Mapping[str, Hook] | None = None,
    start: Performance | None = None,
) -> Performance:
    """The performance pass; see :meth:`~mirror_analysis.model.network.MirrorNetwork.perform`."""
    check_fitted(net)
    lay, som = net.layout, net.som
    v, single = as_batch(vision, "vision", lay.n_vision)
    n = len(v)
    lang = language_rows(word, n, net.config.codes)
    at = net.perturbations(perturbations, n)
    run = _Run(PERFORMANCE_STAGES, at, hooks, start, Performance, n)
    z1 = np.concatenate([v, np.zeros((n, lay.n_motor))], axis=1)

    def som_input(r1: np.ndarray) -> np.ndarray:
        return np.concatenate([lang.astype(r1.dtype), r1], axis=1)

    if start is None:
        r1 = run("HM.r1", hm_response(net, at, "HM.r1", z1))
        dist = run("SOM.distance", som.distances(som_input(r1)))
        winner = run("SOM.winner", np.argmin(dist, axis=1))
        r2 = run("HM.r2", hm_response(net, at, "HM.r2", None, som.W[winner, lay.hidden]))
        recon = net.hm.reconstruct(r2)
    else:
        r1 = run("HM.r1", hm_response(net, at, "HM.r1", z1, start_r=start.hm_r1))
        dist = run(
            "SOM.distance",
            _distances_from(
                net,
                start.som_distance,
                start.hm_r1,
                r1,
                _touched(run, "HM.r1"),
            ),
        )
        winner = run("SOM.winner", _winners_from(start.som_winner, start.som_distance, dist))
        r2 = _weights_from(net, start.som_winner, start.hm_r2, winner, lay.hidden)
        r2 = run("HM.r2", hm_response(net, at, "HM.r2", None, r2))
        touched = _touched(run, "HM.r2")
        plain = touched is not None and not touched.size
        recon = _reconstruction_from(net, start, r2, winner, plain, touched)
    motor = run("motor.output", recon[:, lay.motor])
    action = np.asarray(ACTIONS, dtype=object)[np.argmax(motor, axis=1)]
    return _finish(
        Performance,
        single,
        hm_r1=r1,
        som_distance=dist,
        som_winner=winner,
        hm_r2=r2,
        reconstruction=recon,
        motor=motor,
        action=action,
    )
