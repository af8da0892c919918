"""The claims protocol: claims declared before computing, one test over seeds, Holm-corrected.

A :class:`Claim` states one sentence of the paper (or a consistency check, or an analogy to
primate cortex), the per-seed quantity that tests it, and its test. A registry (a sequence
of claims, declared in code before anything is computed) is evaluated on a long-form table
of per-seed values (:data:`VALUE_COLUMNS`) by :func:`evaluate`:

- every claim is tested the same way, over seeds as subjects: an exact sign-flip
  (paired randomisation) test of the per-seed values against the claim's ``null_value``
  (:func:`sign_flip_test`); a "no effect" claim is an equivalence test, two one-sided
  sign-flip tests against ``-margin`` and ``+margin`` (TOST, :func:`equivalence_test`);
- the p-values of each kind (claims, consistency checks, analogies) form one family and are
  Holm-corrected (:func:`holm`); a row passes when its adjusted p-value is below ``alpha``;
- a family whose first Holm step cannot be reached with the seeds at hand (``2^-n >=
  alpha / m``) says so: its rows read ``needs >= N seeds``, neither pass nor fail;
- the headline is the effect: the mean over seeds with a 95 % interval, bounded (logit
  scale) for quantities that live in a bounded range (rates, fractions), Student-t
  otherwise (:func:`interval`).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from mirror_analysis._validation import check_choice, check_rng, check_table
from mirror_analysis.stats.summary import _values

#: What a row of the registry is (docs/probes.md, the claims protocol).
KINDS = ("claim", "consistency check", "analogy")
#: The two tests of the protocol.
TESTS = ("sign-flip", "equivalence")
#: The long-form table of per-seed values a registry is evaluated on.
VALUE_COLUMNS = ("claim", "seed", "value")
#: The columns of an evaluated registry.
CLAIM_COLUMNS = (
    "claim",
    "kind",
    "sentence",
    "quantity",
    "test",
    "n",
    "estimate",
    "ci_low",
    "ci_high",
    "effect_measure",
    "direction",
    "seeds_needed",
    "p_value",
    "p_holm",
    "result",
)
#: Whether an estimate points the way its claim predicts (the ``direction`` column).
DIRECTIONS = ("with the claim", "against the claim", "undefined")
#: Largest number of seeds whose sign patterns are enumerated; above it, Monte Carlo.
EXACT_MAX_SEEDS = 16
#: Random sign patterns of the Monte Carlo sign-flip test.
MONTE_CARLO_DRAWS = 100_000


@dataclass(frozen=True)
class Claim:
    """One row of a claims registry, declared before anything is computed.

    Parameters
    ----------
    key
        Short identifier; the ``claim`` column of the per-seed values.
    sentence
        The paper's words (with its section), or the statement checked.
    quantity
        The per-seed value, in words, oriented so that the claim predicts a value above
        ``null_value`` (``test='sign-flip'``) or within ``margin`` of it (equivalence).
    kind
        ``'claim'`` (the paper says it of its model), ``'consistency check'`` (follows from
        the architecture) or ``'analogy'`` (the paper's sentence is about primate cortex).
    effect_measure
        What the estimate is (e.g. ``'action-change rate'``).
    test
        ``'sign-flip'`` (one-sided, mean > ``null_value``) or ``'equivalence'`` (TOST:
        ``|mean - null_value| < margin``).
    margin
        Equivalence margin (required for, and only for, ``'equivalence'``).
    null_value
        The value under the null hypothesis of the sign-flip test, the centre of the
        equivalence interval.
    bounds
        The range the quantity lives in, e.g. ``(0, 1)`` for a rate: its interval is then
        computed on the logit scale and stays inside; ``None`` for an unbounded quantity.
    why
        For a consistency check or an analogy: why it is one.
    """

    key: str
    sentence: str
    quantity: str
    kind: str
    effect_measure: str
    test: str = "sign-flip"
    margin: float | None = None
    null_value: float = 0.0
    bounds: tuple[float, float] | None = None
    why: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.key, str) or not self.key:
            raise ValueError(f"a claim's key must be a non-empty string, got {self.key!r}")
        check_choice(self.kind, "claim kind", KINDS)
        check_choice(self.test, "claim test", TESTS)
        if self.test == "equivalence":
            if self.margin is None or not (np.isfinite(self.margin) and self.margin > 0):
                raise ValueError(
                    f"claim {self.key!r}: an equivalence test needs a margin > 0, got "
                    f"{self.margin!r}"
                )
        elif self.margin is not None:
            raise ValueError(f"claim {self.key!r}: a margin belongs to equivalence tests only")
        if not np.isfinite(self.null_value):
            raise ValueError(f"claim {self.key!r}: null_value must be finite")
        if self.bounds is not None:
            lo, hi = self.bounds
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ValueError(
                    f"claim {self.key!r}: bounds must be (low, high), got {self.bounds}"
                )
        if self.kind != "claim" and not self.why:
            raise ValueError(f"claim {self.key!r}: a {self.kind} must say why it is one")

    def direction(self, estimate: float) -> str:
        """Whether ``estimate`` points the way the claim predicts: above ``null_value``
        (sign-flip) or within ``margin`` of it (equivalence); one of :data:`DIRECTIONS`.

        Says nothing of significance: with one seed it is the only reading there is.
        """
        if not np.isfinite(estimate):
            return DIRECTIONS[2]
        if self.test == "equivalence":
            inside = abs(estimate - self.null_value) < self.margin
            return DIRECTIONS[0] if inside else DIRECTIONS[1]
        if estimate == self.null_value:
            return DIRECTIONS[2]
        return DIRECTIONS[0] if estimate > self.null_value else DIRECTIONS[1]

    def describe_test(self) -> str:
        """The test in words, as the claims table prints it."""
        if self.test == "equivalence":
            return (
                f"equivalence (TOST, two one-sided exact sign-flip tests over seeds): "
                f"|mean - {self.null_value:g}| < {self.margin:g}"
            )
        return f"one-sided exact sign-flip test over seeds: mean > {self.null_value:g}"


def check_registry(registry: Iterable[Claim]) -> tuple[Claim, ...]:
    """The registry as a tuple, with unique keys."""
    claims = tuple(registry)
    bad = [c for c in claims if not isinstance(c, Claim)]
    if bad:
        raise ValueError(f"a registry holds Claim objects, got {type(bad[0])!r}")
    keys = [c.key for c in claims]
    dupes = sorted({k for k in keys if keys.count(k) > 1})
    if dupes:
        raise ValueError(f"the registry declares these claim keys twice: {dupes}")
    return claims


# -- tests ----------------------------------------------------------------------------------------
def sign_flip_test(
    values: Sequence[float] | np.ndarray,
    alternative: str = "greater",
    *,
    rng: np.random.Generator | None = None,
) -> float:
    """p-value of the sign-flip (paired randomisation) test that the mean of ``values`` is 0.

    Under the null hypothesis each value is as likely positive as negative; ``p`` is the
    share of sign patterns whose mean is at least as extreme as the observed one
    (``alternative`` ``'greater'``, ``'less'`` or ``'two-sided'``), the observed pattern
    included. Exact (all ``2^n`` patterns) up to :data:`EXACT_MAX_SEEDS` values, so valid
    when every seed gives the same value, with floor ``2^-n``; above it ``p = (1 + k) / (1 +
    B)`` over ``B`` = :data:`MONTE_CARLO_DRAWS` random patterns drawn from ``rng``. Values
    that are all 0 give ``p = 1`` (the one convention for zero spread at the null).
    """
    check_choice(alternative, "alternative", ("greater", "less", "two-sided"))
    x = _values(values)
    n = x.size
    if n <= EXACT_MAX_SEEDS:
        signs = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
    else:
        if rng is None:
            raise ValueError(
                f"a sign-flip test over {n} > {EXACT_MAX_SEEDS} values draws random sign "
                "patterns: pass rng (a numpy.random.Generator)"
            )
        signs = check_rng(rng).choice((1.0, -1.0), size=(MONTE_CARLO_DRAWS, n))
    means = signs @ x / n
    mean = float(x.mean())
    tol = 1e-12 * max(1.0, float(np.abs(x).max()))
    if alternative == "greater":
        hits = means >= mean - tol
    elif alternative == "less":
        hits = means <= mean + tol
    else:
        hits = np.abs(means) >= abs(mean) - tol
    if n <= EXACT_MAX_SEEDS:
        return float(np.mean(hits))
    return float((1 + hits.sum()) / (1 + MONTE_CARLO_DRAWS))


def equivalence_test(
    values: Sequence[float] | np.ndarray,
    margin: float,
    centre: float = 0.0,
    *,
    rng: np.random.Generator | None = None,
) -> float:
    """TOST p-value that ``|mean(values) - centre| < margin``, with sign-flip tests.

    The larger p of the two one-sided tests: mean > ``centre - margin`` and mean <
    ``centre + margin`` (Schuirmann 1987); equivalence is shown when it is below alpha.
    """
    if not (np.isfinite(margin) and margin > 0):
        raise ValueError(f"margin must be a finite number > 0, got {margin!r}")
    x = _values(values) - float(centre)
    lower = sign_flip_test(x + margin, "greater", rng=rng)
    upper = sign_flip_test(x - margin, "less", rng=rng)
    return max(lower, upper)


def holm(p_values: Sequence[float] | np.ndarray) -> np.ndarray:
    """Holm step-down adjusted p-values of one family (NaN entries stay NaN, are not counted).

    ``p_(k) * (m - k + 1)``, made monotone and capped at 1 (Holm 1979); a test is rejected
    at family-wise level ``alpha`` when its adjusted p-value is below ``alpha``.
    """
    p = np.asarray(p_values, dtype=np.float64)
    out = np.full(p.shape, np.nan)
    ok = np.isfinite(p)
    if np.any((p[ok] < 0) | (p[ok] > 1)):
        raise ValueError("p_values must lie in [0, 1]")
    m = int(ok.sum())
    if m == 0:
        return out
    idx = np.flatnonzero(ok)
    order = idx[np.argsort(p[idx], kind="stable")]
    adjusted = np.maximum.accumulate(p[order] * (m - np.arange(m)))
    out[order] = np.minimum(adjusted, 1.0)
    return out


def seeds_needed(alpha: float, family_size: int = 1) -> int:
    """The fewest seeds with which an exact sign-flip test can pass the first Holm step of
    a family of ``family_size`` tests: the smallest ``n`` with ``2^-n < alpha /
    family_size`` (5 seeds for one test at 0.05, 9 for a family of 15)."""
    m = int(family_size)
    if not (0 < alpha < 1) or m < 1:
        raise ValueError(
            f"seeds_needed(alpha={alpha!r}, family_size={family_size!r}); expected alpha in "
            "(0, 1) and family_size >= 1"
        )
    n = 1
    while 0.5**n >= alpha / m:
        n += 1
    return n


# -- intervals -----------------------------------------------------------------------------------
def interval(
    values: Sequence[float] | np.ndarray,
    bounds: tuple[float, float] | None = None,
    confidence: float = 0.95,
) -> tuple[float, float, float]:
    """Mean over seeds and its interval: Student-t, or on the logit scale within ``bounds``.

    With ``bounds = (lo, hi)`` the mean is rescaled to ``m`` in (0, 1) and the interval is
    ``expit(logit(m) -+ t * se / (m (1 - m)))`` (the delta method), mapped back: it never
    leaves the range. A mean on a bound has the degenerate interval at that bound when the
    seeds agree. One value: NaN bounds.
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    x = _values(values)
    mean = float(x.mean())
    if x.size < 2:
        return mean, float("nan"), float("nan")
    t = float(stats.t.ppf(0.5 + confidence / 2, x.size - 1))
    se = float(x.std(ddof=1) / np.sqrt(x.size))
    if bounds is None:
        return mean, mean - t * se, mean + t * se
    lo, hi = (float(b) for b in bounds)
    if np.any((x < lo) | (x > hi)):
        raise ValueError(f"values outside their declared range [{lo:g}, {hi:g}]")
    width = hi - lo
    m, s = (mean - lo) / width, se / width
    if m <= 0 or m >= 1:
        edge = lo if m <= 0 else hi
        return mean, edge if s == 0 else lo, edge if s == 0 else hi
    z = np.log(m / (1 - m))
    half = t * s / (m * (1 - m))
    low, high = (lo + width / (1 + np.exp(-(z + d))) for d in (-half, half))
    return mean, float(low), float(high)


def format_interval(
    values: Sequence[float] | np.ndarray | pd.Series,
    bounds: tuple[float, float] | None = None,
    fmt: str = ".2f",
    empty: str = "undefined",
) -> str:
    """``'mean [low, high]'`` of :func:`interval` over the finite values (NaN seeds left
    out); only the mean with one value, ``empty`` with none."""
    x = np.asarray(values, dtype=np.float64).ravel()
    x = x[np.isfinite(x)]
    if x.size == 0:
        return empty
    return format_estimate(*interval(x, bounds), fmt=fmt)


def format_estimate(mean: float, low: float, high: float, fmt: str = ".2f") -> str:
    """``'mean [low, high]'``, or only the mean when the interval is undefined (one seed)."""
    if not (np.isfinite(low) and np.isfinite(high)):
        return f"{mean:{fmt}}"
    return f"{mean:{fmt}} [{low:{fmt}}, {high:{fmt}}]"


# -- evaluation ----------------------------------------------------------------------------------
def check_values(values: pd.DataFrame, registry: Sequence[Claim]) -> pd.DataFrame:
    """The per-seed values, checked against the registry: known keys, one value per seed."""
    table = check_table(values, VALUE_COLUMNS, "claim values")
    keys = {c.key for c in registry}
    unknown = sorted(set(table["claim"].astype(str)) - keys)
    if unknown:
        raise ValueError(f"values for claims not in the registry: {unknown}")
    dupes = table.duplicated(["claim", "seed"])
    if dupes.any():
        first = table[dupes].iloc[0]
        raise ValueError(f"claim {first['claim']!r} has two values for seed {first['seed']}")
    return table


def evaluate(
    registry: Sequence[Claim],
    values: pd.DataFrame,
    *,
    alpha: float = 0.05,
    rng: np.random.Generator | None = None,
) -> pd.DataFrame:
    """Test every claim of ``registry`` on its per-seed ``values``; one row per claim.

    Parameters
    ----------
    registry
        The claims, in the order of the table.
    values
        Long-form :data:`VALUE_COLUMNS`; NaN values (a seed where the quantity is
        undefined) are dropped; a claim without any value has ``n = 0``.
    alpha
        Family-wise level of each kind's Holm family.
    rng
        For Monte Carlo sign-flip tests (more than :data:`EXACT_MAX_SEEDS` seeds).

    Returns
    -------
    pandas.DataFrame
        :data:`CLAIM_COLUMNS`. ``direction`` says whether the estimate points with or
        against the claim (:meth:`Claim.direction`); ``seeds_needed`` is the fewest seeds
        with which the row's family can pass its first Holm step (:func:`seeds_needed`);
        ``result`` is ``'pass'`` (Holm-adjusted p < alpha), ``'fail'``, or ``'needs >= N
        seeds'`` when there are fewer.
    """
    claims = check_registry(registry)
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha!r}")
    table = check_values(values, claims)
    rows = []
    for claim in claims:
        x = table.loc[table["claim"] == claim.key, "value"].to_numpy(np.float64)
        x = x[np.isfinite(x)]
        if x.size == 0:
            estimate = low = high = p = float("nan")
        else:
            estimate, low, high = interval(x, claim.bounds)
            if claim.test == "equivalence":
                p = equivalence_test(x, claim.margin, claim.null_value, rng=rng)
            else:
                p = sign_flip_test(x - claim.null_value, "greater", rng=rng)
        rows.append(
            {
                "claim": claim.key,
                "kind": claim.kind,
                "sentence": claim.sentence,
                "quantity": claim.quantity,
                "test": claim.describe_test(),
                "n": int(x.size),
                "estimate": estimate,
                "ci_low": low,
                "ci_high": high,
                "effect_measure": claim.effect_measure,
                "direction": claim.direction(estimate),
                "seeds_needed": 0,
                "p_value": p,
            }
        )
    out = pd.DataFrame(rows, columns=[c for c in CLAIM_COLUMNS if c not in ("p_holm", "result")])
    out["p_holm"] = np.nan
    out["result"] = ""
    for kind in KINDS:
        family = (out["kind"] == kind).to_numpy()
        if not family.any():
            continue
        need = seeds_needed(alpha, int(family.sum()))
        out.loc[family, "seeds_needed"] = need
        testable = family & (out["n"].to_numpy() >= need)
        out.loc[testable, "p_holm"] = holm(out.loc[testable, "p_value"].to_numpy())
        passed = testable & (out["p_holm"].to_numpy() < alpha)
        out.loc[family, "result"] = f"needs >= {need} seeds"
        out.loc[testable, "result"] = "fail"
        out.loc[passed, "result"] = "pass"
    return out[list(CLAIM_COLUMNS)]


def is_testable(result: str) -> bool:
    """Whether a claims-table result is a test outcome ('pass' or 'fail'), not 'needs ...'."""
    return result in ("pass", "fail")


def headline(table: pd.DataFrame) -> str:
    """The claims table in one sentence: claims only (not checks or analogies) are counted.

    Without enough seeds to test the family, the sentence gives the directions of the
    estimates and the seeds the test needs, never a count of passes.
    """
    check_table(table, ["kind", "result", "direction", "seeds_needed"], "claims table")
    rows = table[table["kind"] == "claim"]
    testable = rows["result"].map(is_testable)
    with_claim = int((rows["direction"] == DIRECTIONS[0]).sum())
    against = int((rows["direction"] == DIRECTIONS[1]).sum())
    directions = f"their estimates point with the claim in {with_claim} and against it in {against}"
    if not testable.any():
        n = int(rows["n"].max()) if len(rows) else 0
        need = int(rows["seeds_needed"].max()) if len(rows) else 0
        return (
            f"With {n} seed{'' if n == 1 else 's'} none of the paper's {len(rows)} claims "
            "can be tested (the "
            f"family of claims needs >= {need} seeds); {directions}."
        )
    passed = int((rows["result"] == "pass").sum())
    text = f"{passed} of {int(testable.sum())} testable claims of the paper hold (Holm-corrected)."
    if (~testable).any():
        text += (
            f" {int((~testable).sum())} cannot be tested with these seeds: "
            f"{rows.loc[~testable, 'result'].iloc[0]}."
        )
    return text
