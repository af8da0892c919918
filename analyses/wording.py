"""How the report's sentences say what their numbers are: one seed's, or a mean over seeds.

Seeds are subjects. With one seed a number is this network's, with no interval, and no
sentence may draw a conclusion about the model from it; with several, a number is a mean
over seeds with its 95 % interval, and a comparison is a difference only when its interval
excludes 0. The numbers themselves are formatted by
:func:`mirror_analysis.stats.claims.format_estimate` and ``format_interval``.
"""

from __future__ import annotations

import math

#: Said once per section (or paragraph) where one seed's numbers meet a comparison.
ONE_SEED = "one seed cannot tell whether this holds over seeds"


def caveat(n: int) -> str:
    """:data:`ONE_SEED` as a sentence with one seed, nothing with several."""
    return f"{ONE_SEED[0].upper()}{ONE_SEED[1:]}." if n < 2 else ""


def counted(k: int, noun: str) -> str:
    """``'1 step'``, ``'3 steps'``: a count with its noun in the right number."""
    return f"{k} {noun}" if k == 1 else f"{k} {noun}s"


def seeds(n: int) -> str:
    """``'1 seed'``, ``'3 seeds'``."""
    return counted(n, "seed")


def of_seeds(k: int, n: int) -> str:
    """``'3 of 10 seeds'``; ``'this seed'`` or ``'no seed'`` when there is one."""
    if n == 1:
        return "this seed" if k else "no seed"
    return f"{k} of {seeds(n)}"


def over_seeds(n: int, interval: str = "95 % interval") -> str:
    """What a paragraph's numbers are, for a parenthesis: ``'one seed, no interval'`` or
    ``'mean over 3 seeds [95 % interval]'`` (``interval`` names the bracket)."""
    if n < 2:
        return "one seed, no interval"
    return f"mean over {seeds(n)} [{interval}]"


def means(n: int, what: str = "means over seeds") -> str:
    """``what`` (e.g. ``'means over seeds'``) with several seeds, ``'this seed's values'``
    with one: what a table's numbers are."""
    return what if n > 1 else "this seed's values"


def direction(low: float, high: float) -> int:
    """+1 when an interval of a difference lies above 0, -1 below, 0 when it holds 0 or is
    undefined (one seed)."""
    if not (math.isfinite(low) and math.isfinite(high)):
        return 0
    return 1 if low > 0 else -1 if high < 0 else 0


def compared(n: int, mean: float, low: float, high: float, more: str, less: str) -> str:
    """How far the seeds carry a difference (``mean``, ``low``, ``high``: a per-seed
    difference over seeds): ``'in this seed <more or less>'`` with one seed (by the sign of
    ``mean``; none at 0), ``more`` or ``less`` when the interval lies above or below 0, else
    that the seeds do not resolve a difference."""
    if n < 2:
        return (
            "in this seed no difference"
            if mean == 0
            else f"in this seed {more if mean > 0 else less}"
        )
    sign = direction(low, high)
    if sign == 0:
        return f"{seeds(n)} do not resolve a difference"
    return more if sign > 0 else less
