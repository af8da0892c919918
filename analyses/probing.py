"""What every probing experiment shares: its configuration, trials, recordings and unit classes.

The probing experiments (``analyses/probe_*.py``) study the trained networks of the
reproduction like recorded cortices: each seed is a subject, each episode of its held-out
demonstrations (a behaviour run from a random start in the arena) a trial. Their settings
live in :class:`ProbeConfig` (presets of the same names as the reproduction's), their
results in the same cache, keyed by the reproduction *and* the probing configuration.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis.model.encoding import WORDS
from mirror_analysis.probing.probes import CONDITIONS, Recording, record

from .entries import Entry, cached_frame, cached_frames
from .subjects import Subject


@dataclass(frozen=True)
class ProbeConfig:
    """Settings of the probing experiments.

    Parameters
    ----------
    episodes_per_behaviour
        Trials per behaviour: the first episodes of each behaviour in the held-out stream.
    alpha
        False-discovery rate of the per-unit tests (Benjamini-Hochberg).
    min_effect
        Smallest median change from baseline (activation units) counted as modulation.
    n_shuffles
        Label shuffles for chance levels (congruence counts).
    n_permutations
        Permutations of the population analyses' nulls.
    n_bootstrap
        Bootstrap resamples of the error tables.
    doses
        Stimulation strengths (added activation) of the dose-response curves.
    lesion_fractions
        Fractions of HM units ablated along the lesion curves.
    lesion_repeats
        Random orders per fraction of the random-ablation curve.
    closed_loop_episodes
        Closed-loop episodes per behaviour and condition in the arena.
    """

    episodes_per_behaviour: int = 20
    alpha: float = 0.05
    min_effect: float = 0.05
    n_shuffles: int = 1000
    n_permutations: int = 1000
    n_bootstrap: int = 2000
    doses: tuple[float, ...] = (0.0, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)
    lesion_fractions: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    lesion_repeats: int = 5
    closed_loop_episodes: int = 10

    def __post_init__(self) -> None:
        for name in (
            "episodes_per_behaviour",
            "n_shuffles",
            "n_permutations",
            "n_bootstrap",
            "lesion_repeats",
            "closed_loop_episodes",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not 0.0 < self.alpha < 1.0:
            raise ValueError(f"alpha must lie in (0, 1), got {self.alpha!r}")
        if not (np.isfinite(self.min_effect) and self.min_effect >= 0):
            raise ValueError(f"min_effect must be a finite number >= 0, got {self.min_effect!r}")
        doses = np.asarray(self.doses, dtype=float)
        if doses.size < 3 or not np.all(np.isfinite(doses)) or np.any(np.diff(doses) <= 0):
            raise ValueError(f"doses must be >= 3 increasing finite numbers, got {self.doses!r}")
        fr = np.asarray(self.lesion_fractions, dtype=float)
        if fr.size < 2 or np.any((fr < 0) | (fr > 1)) or np.any(np.diff(fr) <= 0):
            raise ValueError(
                f"lesion_fractions must be increasing fractions in [0, 1], got "
                f"{self.lesion_fractions!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


PROBE_PRESETS: dict[str, ProbeConfig] = {
    "paper": ProbeConfig(),
    "quick": ProbeConfig(
        episodes_per_behaviour=6,
        n_shuffles=200,
        n_permutations=200,
        n_bootstrap=500,
        lesion_repeats=2,
        closed_loop_episodes=3,
    ),
}


def probe_config(subject: Subject) -> ProbeConfig:
    """The probing settings of the subject's reproduction preset."""
    return PROBE_PRESETS[subject.config.preset]


def result_entry(subject: Subject, name: str) -> Entry:
    """Cache entry of one probing result of one subject: keyed as a reproduction result,
    plus the probing configuration and the probing schema."""
    return subject.result_entry(
        name, schemas=("results", "probing"), settings=probe_config(subject).to_dict()
    )


def cached(subject: Subject, name: str, compute: Any) -> pd.DataFrame:
    """One probing result table of the subject, from the cache or computed and stored."""
    return cached_frame(result_entry(subject, name), compute)


def cached_together(
    subject: Subject,
    name: str,
    parts: Sequence[str],
    compute: Callable[[], dict[str, pd.DataFrame]],
) -> dict[str, pd.DataFrame]:
    """Tables ``name_<part>`` computed together by ``compute()`` (keyed by part), cached
    one by one (see :func:`analyses.entries.cached_frames`)."""
    entries = {p: result_entry(subject, f"{name}-{p}") for p in parts}
    frames = cached_frames(entries, compute)
    return {f"{name}_{p}": frame for p, frame in frames.items()}


def select_trials(demonstrations: pd.DataFrame, episodes_per_behaviour: int) -> pd.DataFrame:
    """The first ``episodes_per_behaviour`` episodes of each behaviour, every step of them."""
    first = demonstrations.groupby("episode", sort=True)["behaviour"].first()
    chosen = []
    for behaviour in WORDS:
        ids = first.index[first.to_numpy() == behaviour][:episodes_per_behaviour]
        if len(ids) < episodes_per_behaviour:
            raise ValueError(
                f"the held-out demonstrations hold {len(ids)} '{behaviour}' episodes, fewer "
                f"than the {episodes_per_behaviour} trials asked for"
            )
        chosen.extend(ids)
    rows = demonstrations[demonstrations["episode"].isin(chosen)]
    return rows.sort_values(["episode", "step"]).reset_index(drop=True)


def trials(subject: Subject) -> pd.DataFrame:
    """The subject's trials: held-out episodes from random starts (never trained on)."""
    n = probe_config(subject).episodes_per_behaviour
    return cached(subject, "probe-trials", lambda: select_trials(subject.test_demonstrations, n))


def recording(subject: Subject) -> Recording:
    """Every probe of the subject's hierarchy in every condition over its trials (memoised)."""
    if "recording" not in subject.memo:
        subject.memo["recording"] = record(
            subject.network, trials(subject), CONDITIONS, seed=subject.seed
        )
    return subject.memo["recording"]


def unit_cells(subject: Subject) -> pd.DataFrame:
    """Every HM unit tested in every behaviour x action cell of every condition."""
    from mirror_analysis.probing.units.modulation import cell_modulation

    return cached(subject, "probe-cells", lambda: cell_modulation(recording(subject)))


def unit_classes(subject: Subject) -> pd.DataFrame:
    """The HM units' classes under the field's definitions (``definition == 'field'``:
    mirror / canonical / purely_motor / visual / unmodulated) and, for comparison, under
    the previous pooled ones (``'previous'``), with the motor field columns."""
    from mirror_analysis.probing.units.classes import classify_pooled, classify_units
    from mirror_analysis.probing.units.motor_fields import motor_receptive_fields

    cfg = probe_config(subject)

    def compute() -> pd.DataFrame:
        rec = recording(subject)
        rf = motor_receptive_fields(subject.network)
        kw = {"alpha": cfg.alpha, "min_effect": cfg.min_effect, "motor_rf": rf}
        field = classify_units(rec, cells=unit_cells(subject), **kw)
        previous = classify_pooled(rec, **kw)
        return pd.concat([field, previous], ignore_index=True)

    return cached(subject, "probe-classes", compute)


def class_units(subject: Subject, cls: str) -> np.ndarray:
    """Flat indices of the subject's HM units of class ``cls`` (the field's definitions)."""
    from mirror_analysis.probing.units.classes import CLASSES

    if cls not in CLASSES:
        raise ValueError(f"unknown unit class {cls!r}; expected one of {CLASSES}")
    classes = unit_classes(subject)
    rows = classes[(classes["definition"] == "field") & (classes["cls"] == cls)]
    return np.sort(rows["unit"].to_numpy(np.int64))
