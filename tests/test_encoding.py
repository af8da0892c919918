"""Input codes of paper section 2.4 and their decoders."""

from __future__ import annotations

import numpy as np
import pytest

from mirror_analysis.model import encoding as enc
from mirror_analysis.model.config import CodeConfig
from mirror_analysis.model.layout import InputLayout


def test_population_code_is_a_gaussian_hill_at_the_value():
    code = enc.population_code(10.0, 11, 0.0, 10.0, sigma=2.0, peak=2.0)
    centres = np.linspace(0, 10, 11)
    expected = 2.0 * np.exp(-((centres - 10.0) ** 2) / (2 * 2.0**2))
    np.testing.assert_allclose(code, expected)
    assert code.argmax() == 10 and code.max() == pytest.approx(2.0)


def test_circular_code_wraps_around_the_period():
    n = 24
    near_pi = enc.population_code(np.pi - 1e-9, n, -np.pi, np.pi, sigma=2.0, circular=True)
    near_minus_pi = enc.population_code(-np.pi + 1e-9, n, -np.pi, np.pi, sigma=2.0, circular=True)
    np.testing.assert_allclose(near_pi, near_minus_pi, atol=1e-6)
    # unit 0 sits at -pi == +pi: both codes peak there and the neighbours are symmetric
    assert near_pi.argmax() == 0
    assert near_pi[1] == pytest.approx(near_pi[-1], rel=1e-6)


def test_vision_code_sizes_peaks_and_round_trip():
    code = enc.encode_vision(12.5, -7.0, 2.0)
    assert code.shape == (96,)
    lay = InputLayout()
    for part in (lay.x, lay.y, lay.phi):
        assert code[part].max() <= 2.0 + 1e-12
    x, y, phi = enc.decode_vision(code)
    assert x == pytest.approx(12.5, abs=0.05)
    assert y == pytest.approx(-7.0, abs=0.05)
    assert phi == pytest.approx(2.0, abs=1e-6)


def test_vision_code_vectorises_over_rows(rng):
    x = rng.uniform(0, 33, 50)
    y = rng.uniform(-30, 30, 50)
    phi = rng.uniform(-np.pi, np.pi, 50)
    batch = enc.encode_vision(x, y, phi)
    assert batch.shape == (50, 96)
    np.testing.assert_allclose(batch[7], enc.encode_vision(x[7], y[7], phi[7]))
    dx, dy, dphi = enc.decode_vision(batch)
    np.testing.assert_allclose(dx, x, atol=1e-6)
    np.testing.assert_allclose(dy, y, atol=1e-6)
    np.testing.assert_allclose(np.angle(np.exp(1j * (dphi - phi))), 0, atol=1e-6)


def test_motor_code_one_unit_at_four():
    code = enc.encode_motor("right")
    np.testing.assert_array_equal(code, [0, 0, 4, 0])
    assert enc.decode_motor(code) == "right"
    batch = enc.encode_motor(["left", "forward"])
    assert list(enc.decode_motor(batch)) == ["left", "forward"]


def test_word_codes_share_one_length_with_on_values_2_to_2_4():
    patterns = enc.word_patterns()
    assert patterns.shape == (3, 80)
    norms = np.linalg.norm(patterns, axis=1)
    np.testing.assert_allclose(norms, norms[0])
    on = patterns[patterns > 0]
    assert on.min() == pytest.approx(2.0)
    assert on.max() == pytest.approx(2.0 * np.sqrt(17 / 12))  # 'pick' has 12 ON features
    # rows are phonemes: 'go' = g @ U, the fourth row empty
    go = enc.encode_word("go").reshape(4, 20)
    table = enc.phoneme_table()
    np.testing.assert_array_equal(go[0] > 0, table["g"] > 0)
    np.testing.assert_array_equal(go[2] > 0, table["U"] > 0)
    assert not go[3].any()
    for word in enc.WORDS:
        assert enc.decode_word(enc.encode_word(word)) == word


def test_phoneme_table_is_the_shipped_46_by_20_table():
    table = enc.phoneme_table()
    assert len(table) == 46
    assert {"N,", "m,", "n,", "l,"} <= set(table)  # quoted symbols read correctly
    assert all(v.shape == (20,) for v in table.values())


def test_codes_follow_the_configuration():
    cfg = CodeConfig(n_x=20, motor_value=3.0)
    assert enc.encode_vision(1.0, 0.0, 0.0, cfg).shape == (20 + 36 + 24,)
    assert enc.encode_motor("left", cfg).max() == 3.0


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: enc.encode_word("jump"), "unknown word 'jump'"),
        (lambda: enc.encode_motor("fly"), "unknown action 'fly'"),
        (lambda: enc.encode_vision(np.nan, 0.0, 0.0), "non-finite"),
        (lambda: enc.encode_vision(50.0, 0.0, 0.0), "outside the coded range"),
        (lambda: enc.population_code(1.0, 10, 0, 5, sigma=0.0), "sigma must be"),
        (lambda: enc.population_code(1.0, 10, 0, 5, sigma=-1.0), "sigma must be"),
        (lambda: enc.population_code(1.0, 10, 5, 0, sigma=1.0), "low < high"),
        (lambda: enc.decode_motor(np.ones(5)), "4 units"),
        (lambda: enc.decode_word(np.ones(79)), "80 units"),
        (lambda: enc.encode_vision(np.ones(3), np.ones(2), np.ones(3)), "matching shapes"),
    ],
)
def test_bad_input_is_refused_with_a_clear_message(call, match):
    with pytest.raises(ValueError, match=match):
        call()
