"""The HM area: each equation of paper section 2.2 on one sample, and training."""

from __future__ import annotations

import numpy as np
import pytest

from mirror_analysis.model.config import HMConfig
from mirror_analysis.model.hm import (
    SLEEP_DRAW_P,
    HMArea,
    sleep_blob_points,
    sleep_code_indices,
    sleep_draw_counts,
)


def small_hm(seed: int = 3, **changes) -> HMArea:
    cfg = HMConfig(n_rows=6, n_cols=5, **changes)
    return HMArea(7, cfg, seed=seed, dtype="float64")


def test_transfer_is_exp_beta_x_over_exp_beta_x_plus_n():
    hm = HMArea(4, HMConfig(n_rows=2, n_cols=2), dtype="float64")
    x = np.array([-3.0, 0.0, np.log(64) / 2, 4.0])
    expected = np.exp(2 * x) / (np.exp(2 * x) + 64)
    np.testing.assert_allclose(hm.transfer(x), expected, rtol=1e-12)
    assert hm.transfer(np.array([np.log(64) / 2]))[0] == pytest.approx(0.5)
    assert np.all(np.isfinite(hm.transfer(np.array([-1e4, 1e4]))))


def test_initial_weights_uniform_then_rectified():
    hm = HMArea(100, HMConfig(), seed=0, dtype="float64")
    assert hm.W_bu.shape == (1024, 100) and hm.W_td.shape == (100, 1024)
    for w in (hm.W_bu, hm.W_td):
        assert w.min() == 0.0 and w.max() <= 0.01
        assert 0.45 < np.mean(w == 0) < 0.55  # half of U(-0.01, 0.01) rectified away


def test_infer_and_reconstruct_match_the_formulas(rng):
    hm = small_hm()
    hm.W_bu[...] = rng.uniform(0, 0.5, hm.W_bu.shape)
    hm.W_td[...] = rng.uniform(0, 0.5, hm.W_td.shape)
    z = rng.uniform(0, 2, 7)
    r = hm.infer(z)
    a = np.array([sum(hm.W_bu[j, i] * z[i] for i in range(7)) for j in range(30)])
    np.testing.assert_allclose(r, np.exp(2 * a) / (np.exp(2 * a) + 64), rtol=1e-12)
    z_tilde = hm.reconstruct(r)
    expected = np.array([sum(hm.W_td[i, j] * r[j] for j in range(30)) for i in range(7)])
    np.testing.assert_allclose(z_tilde, expected, rtol=1e-12)
    assert hm.infer(np.stack([z, z])).shape == (2, 30)


def test_wake_step_is_equation_1_with_decay_times_rate_then_rectification(rng):
    hm = small_hm()
    hm.W_bu[...] = rng.uniform(0, 0.5, hm.W_bu.shape)
    hm.W_td[...] = rng.uniform(0, 0.2, hm.W_td.shape)
    hm.W_td[0, :5] = 1e-7  # some weights the update drives negative
    z = rng.uniform(0, 2, 7)
    before = hm.W_td.copy()
    eta = 0.3
    a = hm.W_bu @ z
    r = 1.0 / (1.0 + 64.0 * np.exp(-2.0 * a))
    z_tilde = before @ r
    expected = np.empty_like(before)
    for i in range(7):
        for j in range(30):
            w = before[i, j] + eta * (r[j] * (z[i] - z_tilde[i]) - 0.015 * before[i, j])
            expected[i, j] = max(w, 0.0)
    r_out, zt_out = hm.wake_step(z, eta=eta)
    np.testing.assert_allclose(r_out, r, rtol=1e-12)
    np.testing.assert_allclose(zt_out, z_tilde, rtol=1e-12)
    np.testing.assert_allclose(hm.W_td, expected, rtol=1e-12, atol=1e-15)
    assert hm.W_td.min() >= 0.0
    assert np.any(expected == 0) and np.any(before != expected)


def test_sleep_step_is_equation_2_with_decay_then_rectification(rng):
    hm = small_hm()
    hm.W_bu[...] = rng.uniform(0, 0.5, hm.W_bu.shape)
    hm.W_td[...] = rng.uniform(0, 0.5, hm.W_td.shape)
    r_s = np.zeros(30)
    r_s[[3, 4, 8]] = 0.75
    before = hm.W_bu.copy()
    z_s = hm.W_td @ r_s
    r_tilde = 1.0 / (1.0 + 64.0 * np.exp(-2.0 * (before @ z_s)))
    expected = np.empty_like(before)
    for j in range(30):
        for i in range(7):
            w = before[j, i] + 0.01 * ((r_s[j] - r_tilde[j]) * z_s[i] - 0.015 * before[j, i])
            expected[j, i] = max(w, 0.0)
    out = hm.sleep_step(r_s)
    np.testing.assert_allclose(out, r_tilde, rtol=1e-12)
    np.testing.assert_allclose(hm.W_bu, expected, rtol=1e-12, atol=1e-15)
    untouched = hm.W_td.copy()
    hm.sleep_step(r_s)
    np.testing.assert_array_equal(hm.W_td, untouched)  # sleep trains only W_bu


def on_set_shape(idx: np.ndarray, n_cols: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per padded code: distinct ON count, anisotropy (l1 - l2) / (l1 + l2) of the ON units'
    (row, col) covariance, and the angle (degrees, in [0, 180)) of its principal axis."""
    on = idx >= 0
    count = on.sum(axis=1)
    rows, cols = np.divmod(np.where(on, idx, 0), n_cols)
    mean_r = (rows * on).sum(axis=1) / count
    mean_c = (cols * on).sum(axis=1) / count
    dr, dc = (rows - mean_r[:, None]) * on, (cols - mean_c[:, None]) * on
    a, b, d = (dr * dr).sum(axis=1), (dr * dc).sum(axis=1), (dc * dc).sum(axis=1)
    anisotropy = np.sqrt((a - d) ** 2 + 4 * b**2) / np.maximum(a + d, 1e-300)
    angle = np.degrees(0.5 * np.arctan2(2 * b, a - d)) % 180
    return count, anisotropy, angle


def degrees_from_a_diagonal(angle: np.ndarray) -> np.ndarray:
    return np.minimum(np.abs(angle - 45), np.abs(angle - 135))


def test_sleep_code_is_binary_topographic_with_the_authors_unit_count_and_shape(rng):
    hm = HMArea(100, HMConfig(), dtype="float64")
    for _ in range(300):
        code = hm.sleep_code(rng)
        on = np.flatnonzero(code)
        assert set(np.unique(code)) <= {0.0, 0.75}
        rows, cols = on // 32, on % 32
        assert rows.max() - rows.min() <= 10 and cols.max() - cols.min() <= 10  # one blob
    n = 20_000
    idx = sleep_code_indices(rng, n, 32, 32, HMConfig().sleep_draws, 1.0)
    count, anisotropy, angle = on_set_shape(idx, 32)
    # the authors' statistic: 15.9 distinct ON units (an independent reimplementation,
    # quoted to 0.1). Tolerance: a 99.9 % interval of the mean of n codes (z = 3.29, per-code
    # sd about 4.6, so 0.107) plus 0.05 for the quoted figure's rounding. The round blob of
    # the previous version gave 20.2.
    tol = 3.29 * count.std(ddof=1) / np.sqrt(n) + 0.05
    assert abs(count.mean() - 15.9) < tol, (count.mean(), tol)
    # elongated along a diagonal, as the frame [[cos a, sin a], [sin a, cos a]] implies
    # (covariance [[1, sin 2a], [sin 2a, 1]]: eigenvectors on the diagonals, anisotropy
    # |sin 2a|, mean 2/pi = 0.64 before truncation). Measured on the ON sets (>= 3 units):
    # mean anisotropy 0.61 and 80 % of principal axes within 15 degrees of a diagonal;
    # round blobs give 0.22 and 27 % (a uniformly oriented axis: 33 %).
    shaped = count >= 3
    assert anisotropy[shaped].mean() > 0.5
    assert np.mean(degrees_from_a_diagonal(angle[shaped]) < 15) > 0.7


def test_the_number_of_draws_of_each_sleep_code_is_binomial_n_one_eleventh(rng):
    """The authors draw each code's number of points from Binomial(N, 1/11) (mean 93.1 for
    N = 1024), not a fixed 93; a fixed count stays an option (``HMConfig.sleep_draws``)."""
    assert HMConfig().sleep_draws is None and SLEEP_DRAW_P == 1 / 11
    n = 200_000
    counts = sleep_draw_counts(rng, n, 1024)
    mean, var = 1024 / 11, 1024 * (1 / 11) * (10 / 11)
    # 99.9 % intervals (z = 3.29) of the mean and of the variance of n binomial draws
    assert abs(counts.mean() - mean) < 3.29 * np.sqrt(var / n)
    assert abs(counts.var(ddof=1) - var) < 3.29 * var * np.sqrt(2 / n)
    assert len(np.unique(counts)) > 30  # it varies from code to code
    assert np.all(sleep_draw_counts(rng, 5, 1024, 93) == 93)
    # the codes follow the counts: a code's ON units are at most its draws, and the points
    # beyond a blob's count are unused
    seed = int(rng.integers(2**32))
    _, _, points = sleep_blob_points(np.random.default_rng(seed), 500, 32, 32, None, 1.0)
    drawn = sleep_draw_counts(np.random.default_rng(seed), 500, 1024)
    assert np.array_equal(np.isfinite(points[..., 0]).sum(1), drawn)
    idx = sleep_code_indices(np.random.default_rng(seed), 500, 32, 32, None, 1.0)
    assert np.all((idx >= 0).sum(1) <= drawn) and idx.shape[1] == drawn.max()
    # a code of no draws is empty (possible on a small sheet)
    tiny = sleep_code_indices(np.random.default_rng(0), 2000, 2, 2, None, 1.0)
    assert (tiny == -1).all(axis=1).any() and (tiny[:, 0] >= 0).any()


def test_sleep_blob_points_are_the_authors_frame_then_truncated(rng):
    n, n_draws = 4000, 93
    seed = int(rng.integers(2**32))
    centres, angles, points = sleep_blob_points(
        np.random.default_rng(seed), n, 32, 32, n_draws, 1.0
    )
    assert centres.shape == (n, 2) and angles.shape == (n,) and points.shape == (n, n_draws, 2)
    # on the sheet (off-sheet draws redrawn), centres uniform over it
    assert np.all((points >= 0) & (points < 32))
    assert centres.min() < 0.1 and centres.max() > 31.9
    # the codes are these points cast to int (the floor, as positions are >= 0), deduplicated
    idx = sleep_code_indices(np.random.default_rng(seed), n, 32, 32, n_draws, 1.0)
    cells = np.floor(points).astype(int)
    for k in range(0, n, 97):
        want = np.unique(cells[k, :, 0] * 32 + cells[k, :, 1])
        np.testing.assert_array_equal(idx[k, : len(want)], want)
        assert np.all(idx[k, len(want) :] == -1)
    # offsets sigma * M g, M = [[cos a, sin a], [sin a, cos a]]: along the diagonals
    # (d0 + d1) / sqrt 2 = (cos a + sin a)(g0 + g1) / sqrt 2 has variance 1 + sin 2a, and
    # (d0 - d1) / sqrt 2 variance 1 - sin 2a, independent. Blobs >= 6 sigma from every edge
    # are never redrawn (p < 1e-8), so there the standardised u, v are iid N(0, 1).
    inner = np.all((centres >= 6) & (centres <= 26), axis=1)
    d = points[inner] - centres[inner, None, :]
    s = np.sin(2 * angles[inner])[:, None]
    u = (d[..., 0] + d[..., 1]) / np.sqrt(2 * (1 + s))
    v = (d[..., 0] - d[..., 1]) / np.sqrt(2 * (1 - s))
    m = u.size  # about 140,000 points; 99.9 % intervals (z = 3.29) of the moments
    assert abs(np.mean(u**2) - 1) < 3.29 * np.sqrt(2 / m)
    assert abs(np.mean(v**2) - 1) < 3.29 * np.sqrt(2 / m)
    assert abs(np.mean(u * v)) < 3.29 / np.sqrt(m)
    assert abs(np.mean(u)) < 3.29 / np.sqrt(m) and abs(np.mean(v)) < 3.29 / np.sqrt(m)
    # hence per blob: covariance eigenvalues 1 +- |sin 2a| (median ratio
    # (1 + sin 45)/(1 - sin 45) = 5.8; a round blob of 93 points gives about 1.4) and the
    # principal axis on a diagonal
    cov = np.einsum("kpi,kpj->kij", d, d) / n_draws
    eig, vec = np.linalg.eigh(cov)
    assert np.median(eig[:, 1] / eig[:, 0]) > 4
    axis = np.degrees(np.arctan2(vec[:, 1, 1], vec[:, 0, 1])) % 180
    clear = np.abs(s[:, 0]) > 0.5
    assert np.mean(degrees_from_a_diagonal(axis[clear]) < 10) > 0.95


def test_fit_learns_a_structured_stream_and_is_deterministic(rng):
    # a low-dimensional stream: 3 prototypes plus noise, on 10 inputs
    protos = rng.uniform(0, 2, (3, 10))
    Z = protos[rng.integers(0, 3, 3000)] + rng.normal(0, 0.05, (3000, 10)).clip(-0.05, 0.05)
    cfg = HMConfig(n_rows=8, n_cols=8, eta=0.01)
    a = HMArea(10, cfg, seed=5).fit(Z, chunk_size=500, progress=False)
    err = a.reconstruction_error_
    assert err[-1] < 0.2 * err[0]
    b = HMArea(10, cfg, seed=5).fit(Z, chunk_size=500, progress=False)
    np.testing.assert_array_equal(a.W_bu, b.W_bu)
    np.testing.assert_array_equal(a.W_td, b.W_td)
    c = HMArea(10, cfg, seed=6).fit(Z, chunk_size=500, progress=False)
    assert not np.array_equal(a.W_td, c.W_td)


def test_fit_stream_trains_exactly_as_fit_on_the_whole_array(rng):
    Z = rng.uniform(0, 2, (700, 7))
    scale = np.where(rng.random(700) < 0.2, 5.0, 1.0)
    whole = small_hm(seed=3).fit(Z, scale, n_samples=1500, chunk_size=256, progress=False)
    asked: list[int] = []

    def inputs(steps):
        asked.append(len(steps))
        return Z[steps % 700], scale[steps % 700]

    streamed = small_hm(seed=3).fit_stream(inputs, n_samples=1500, chunk_size=256, progress=False)
    assert asked == [256] * 5 + [220]  # a chunk at a time, never the whole stream
    np.testing.assert_array_equal(whole.W_bu, streamed.W_bu)
    np.testing.assert_array_equal(whole.W_td, streamed.W_td)
    np.testing.assert_array_equal(whole.reconstruction_error_, streamed.reconstruction_error_)


@pytest.mark.parametrize(
    ("inputs", "match"),
    [
        (lambda s: (np.ones((len(s), 6)), np.ones(len(s))), r"steps 0\.\.4 must have shape"),
        (lambda s: (np.full((len(s), 7), np.nan), np.ones(len(s))), "non-finite"),
        (lambda s: (np.ones((len(s), 7)), -np.ones(len(s))), ">= 0"),
    ],
)
def test_a_stream_of_bad_inputs_is_refused_naming_the_steps(inputs, match):
    with pytest.raises(ValueError, match=match):
        small_hm().fit_stream(inputs, n_samples=4, progress=False)


def test_lr_scale_multiplies_the_wake_rate(rng):
    Z = rng.uniform(0, 2, (1, 7))
    a, b = small_hm(seed=1), small_hm(seed=1)
    a.fit(Z, lr_scale=[5.0], engine="numpy", progress=False)
    ref = small_hm(seed=1)
    ref.wake_step(Z[0], eta=5 * 0.001)
    np.testing.assert_allclose(a.W_td, ref.W_td, rtol=1e-12)
    b.fit(Z, engine="numpy", progress=False)
    assert not np.allclose(a.W_td, b.W_td)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda hm: hm.wake_step(np.ones(6)), r"z must have shape \(7,\)"),
        (lambda hm: hm.wake_step(np.full(7, np.nan)), "non-finite"),
        (lambda hm: hm.wake_step(np.ones(7), eta=-1.0), "eta must be"),
        (lambda hm: hm.sleep_step(np.ones(29)), r"r_s must have shape \(30,\)"),
        (lambda hm: hm.fit(np.ones((5, 8)), progress=False), r"Z must have shape"),
        (lambda hm: hm.fit(np.full((5, 7), np.inf), progress=False), "non-finite"),
        (lambda hm: hm.fit(np.ones((5, 7)), lr_scale=-np.ones(5), progress=False), ">= 0"),
        (lambda hm: hm.fit(np.ones((5, 7)), lr_scale=np.ones(4), progress=False), "lr_scale"),
        (lambda hm: hm.fit(np.ones((5, 7)), engine="cuda", progress=False), "unknown engine"),
        (lambda hm: hm.infer(np.ones((2, 3, 7))), "z must have shape"),
    ],
)
def test_bad_input_is_refused(call, match):
    with pytest.raises(ValueError, match=match):
        call(small_hm())


@pytest.mark.parametrize(
    "changes", [{"eta": -0.1}, {"beta": 0.0}, {"n_rows": 0}, {"decay": np.nan}]
)
def test_impossible_configurations_are_refused(changes):
    with pytest.raises(ValueError, match=next(iter(changes))):
        HMConfig(**changes)


def test_weights_that_do_not_match_the_sheet_are_refused():
    hm = small_hm()
    hm.W_bu = np.zeros((31, 7))
    with pytest.raises(ValueError, match=r"6 x 5 sheet over 7 inputs needs \(30, 7\)"):
        hm.infer(np.ones(7))
