"""The HM area: each equation of paper section 2.2 on one sample, and training."""

from __future__ import annotations

import numpy as np
import pytest

from mirror_analysis.config import HMConfig
from mirror_analysis.hm import HMArea, sleep_code_indices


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


def test_sleep_code_is_binary_topographic_and_about_16_units(rng):
    hm = HMArea(100, HMConfig(), dtype="float64")
    codes = [hm.sleep_code(rng) for _ in range(300)]
    counts = []
    for code in codes:
        on = np.flatnonzero(code)
        assert set(np.unique(code)) <= {0.0, 0.75}
        rows, cols = on // 32, on % 32
        assert rows.max() - rows.min() <= 10 and cols.max() - cols.min() <= 10  # one blob
        counts.append(len(on))
    assert 16 < np.mean(counts) < 24  # measured 20.2 over 100,000 codes (docs/paper_to_code.md)
    idx = sleep_code_indices(rng, 500, 32, 32, 93, 1.0)
    centres = np.array([np.mean(np.divmod(r[r >= 0], 32), axis=1) for r in idx])
    # blob centres cover the whole sheet (uniform)
    assert centres.min() < 3 and centres.max() > 28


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
