"""Perturbations: clamp, silence, scale and add at every site, without touching the weights."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import tiny_network_config, toy_pair

from mirror_analysis import ACTIONS, MirrorNetwork
from mirror_analysis.model.encoding import encode_motor, encode_vision
from mirror_analysis.model.perturb import SITES, Perturbation, lesion


@pytest.fixture(scope="module")
def trained():
    train, test = toy_pair(11, 80)
    net = MirrorNetwork(tiny_network_config()).fit(train, progress=False)
    vision = encode_vision(*(test[c].to_numpy() for c in ("vision_x", "vision_y", "vision_phi")))
    return net, vision, encode_motor(list(test["action"])), list(test["behaviour"])


def test_no_perturbation_is_the_plain_pass_and_weights_never_change(trained):
    net, vision, motor, words = trained
    before = [w.copy() for w in (net.hm.W_bu, net.hm.W_td, net.som.W)]
    plain = net.perform(vision, words)
    pert = net.perform(
        vision,
        words,
        perturbations=[Perturbation(s, [0, 1], "scale", 3.0) for s in ("HM.r1", "HM.r2")],
    )
    net.recognise(vision, motor, perturbations=lesion(np.arange(20)))
    for w, b in zip((net.hm.W_bu, net.hm.W_td, net.som.W), before, strict=True):
        np.testing.assert_array_equal(w, b)
    assert not np.allclose(pert.hm_r2, plain.hm_r2)
    np.testing.assert_array_equal(net.perform(vision, words).motor, plain.motor)


def test_units_without_a_path_to_the_motor_rows_change_no_motor_output(trained):
    net, vision, _, words = trained
    W = net.hm.W_td[net.layout.motor]  # (4, n_hidden): each motor unit's field
    # hand-made network: cut the top-down motor weights of half the HM units
    cut = np.arange(0, net.layout.n_hidden, 2)
    W_saved = net.hm.W_td.copy()
    try:
        net.hm.W_td[net.layout.motor, cut[:, None]] = 0.0
        plain = net.perform(vision, words)
        stim = net.perform(vision, words, perturbations=[Perturbation("HM.r2", cut, "add", 5.0)])
        np.testing.assert_allclose(stim.motor, plain.motor, atol=1e-6)
        assert list(stim.action) == list(plain.action)
        # the most 'left'-selective unit of the 'left' motor field drives the 'left' unit
        left = ACTIONS.index("left")
        margin = W[left] - np.delete(W, left, axis=0).max(axis=0)
        field = int(np.argmax(np.where(np.isin(np.arange(W.shape[1]), cut), -np.inf, margin)))
        stim = net.perform(
            vision, words, perturbations=[Perturbation("HM.r2", [field], "add", 50.0)]
        )
        assert np.all(stim.motor[:, left] > plain.motor[:, left])
        assert set(stim.action) == {"left"}
    finally:
        net.hm.W_td[...] = W_saved


def test_ablation_of_everything_gives_a_constant_answer_at_chance(trained):
    net, vision, motor, words = trained
    dead = np.arange(net.layout.n_hidden)
    rec = net.recognise(vision, motor, perturbations=lesion(dead))
    assert np.all(rec.hm_r == 0) and len(set(rec.som_winner)) == 1
    accuracy = np.mean(rec.word == np.asarray(words))
    base_rate = np.mean(np.asarray(words) == rec.word[0])
    assert accuracy == pytest.approx(base_rate)
    perf = net.perform(vision, words, perturbations=lesion(dead))
    np.testing.assert_array_equal(perf.motor, 0.0)


def test_som_sites_force_or_forbid_a_winner(trained):
    net, vision, _, words = trained
    plain = net.perform(vision, words)
    forced = net.perform(
        vision, words, perturbations=[Perturbation("SOM.distance", [7], "clamp", -np.inf)]
    )
    assert set(forced.som_winner) == {7}
    np.testing.assert_allclose(
        forced.hm_r2, np.broadcast_to(net.som.W[7, net.layout.hidden], forced.hm_r2.shape)
    )
    used = np.unique(plain.som_winner)
    banned = net.perform(
        vision, words, perturbations=[Perturbation("SOM.distance", used, "silence")]
    )
    assert not np.isin(banned.som_winner, used).any()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"site": "V1.spikes", "units": [0]}, r"unknown perturbation site 'V1\.spikes'"),
        ({"site": "HM.r", "units": [0], "mode": "zap"}, r"unknown perturbation mode 'zap'"),
        ({"site": "HM.r", "units": []}, r"names no units"),
        ({"site": "HM.r", "units": [-1]}, r"unit index -1 is negative"),
        ({"site": "HM.r", "units": [0.5]}, r"integer indices"),
        ({"site": "HM.r", "units": [0], "value": float("nan")}, r"finite number.*nan"),
        ({"site": "HM.r2", "units": [0], "value": float("inf")}, r"finite number.*inf"),
    ],
)
def test_bad_perturbations_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Perturbation(**kwargs)


def test_units_out_of_range_and_foreign_objects_are_refused(trained):
    net, vision, motor, words = trained
    with pytest.raises(ValueError, match=r"unit index 144 is out of range for HM\.r.*144 units"):
        net.recognise(vision, motor, perturbations=[Perturbation("HM.r", [144])])
    with pytest.raises(ValueError, match=r"unit index 4 is out of range for motor\.output"):
        net.perform(vision, words, perturbations=[Perturbation("motor.output", [4])])
    with pytest.raises(ValueError, match="must be Perturbation objects"):
        net.perform(vision, words, perturbations=["HM.r1"])
    with pytest.raises(ValueError, match="unknown area 'F7'"):
        lesion([0], area="F7")
    assert "HM.r" in SITES and "motor.output" in SITES


def test_perturbed_model_answers_like_the_network_with_its_perturbations(trained):
    from mirror_analysis.model.perturb import Perturbed

    net, vision, motor, words = trained
    pert = lesion(np.arange(0, 144, 3))
    model = Perturbed(net, pert)
    np.testing.assert_array_equal(
        model.perform(vision, words).motor, net.perform(vision, words, perturbations=pert).motor
    )
    np.testing.assert_array_equal(
        model.recognise(vision, motor).word, net.recognise(vision, motor, perturbations=pert).word
    )
    assert model.config is net.config
    with pytest.raises(ValueError, match="out of range"):
        Perturbed(net, [Perturbation("HM.r", [10_000])])


# -- current before the transfer function, per-unit values --------------------------------------
def _f(x):
    return 1.0 / (1.0 + 64.0 * np.exp(-2.0 * np.asarray(x, dtype=np.float64)))


def test_current_is_injected_into_the_net_input_before_f(trained):
    net, vision, motor, words = trained
    units = np.array([3, 40, 77])
    z = np.concatenate([vision, motor], axis=1).astype(np.float64)
    rec = net.recognise(vision, motor, perturbations=[Perturbation("HM.r", units, "current", 2.5)])
    want = _f(z @ net.hm.W_bu.T.astype(np.float64) + 2.5)[:, units]
    np.testing.assert_allclose(rec.hm_r[:, units], want, rtol=1e-5, atol=1e-7)
    assert np.all(rec.hm_r <= 1.0)
    # two currents into the same units add, like two electrodes
    two = [Perturbation("HM.r1", units, "current", v) for v in (1.0, 1.5)]
    one = [Perturbation("HM.r1", units, "current", 2.5)]
    np.testing.assert_array_equal(
        net.perform(vision, words, perturbations=two).hm_r1,
        net.perform(vision, words, perturbations=one).hm_r1,
    )
    # a clamp acts on the output, after the current, and overrides it
    both = [
        Perturbation("HM.r1", units, "current", 3.0),
        Perturbation("HM.r1", units, "clamp", 0.2),
    ]
    r1 = net.perform(vision, words, perturbations=both).hm_r1
    np.testing.assert_allclose(r1[:, units], 0.2, rtol=1e-6)
    # at step 2 the drive is f(f^-1(the winner's HM weights) + current)
    perf = net.perform(vision, words, perturbations=[Perturbation("HM.r2", units, "current", 1.0)])
    w = net.som.W[perf.som_winner][:, net.layout.hidden.start + units].astype(np.float64)
    want = _f(np.log(64.0 * w / (1.0 - w)) / 2.0 + 1.0)
    np.testing.assert_allclose(perf.hm_r2[:, units], want, rtol=1e-4)
    # a current of 0 leaves step 1 exactly as it was
    plain = net.perform(vision, words)
    zero = net.perform(vision, words, perturbations=[Perturbation("HM.r1", units, "current", 0.0)])
    np.testing.assert_array_equal(zero.hm_r1, plain.hm_r1)


def test_inverse_transfer_undoes_f_inside_its_range(trained):
    net, *_ = trained
    x = np.linspace(-3.0, 5.0, 41)
    np.testing.assert_allclose(net.hm.inverse_transfer(net.hm.transfer(x)), x, atol=2e-3)
    assert net.hm.inverse_transfer(np.array([1 / 65]))[0] == pytest.approx(0.0, abs=1e-5)
    ends = net.hm.inverse_transfer(np.array([0.0, 1.0]))  # clipped into f's open range
    np.testing.assert_allclose(ends, np.log([64e-6, 64e6]) / 2.0, rtol=1e-5)


def test_per_unit_values_follow_their_units(trained):
    net, vision, _, words = trained
    p = Perturbation("HM.r2", [9, 2, 5], "clamp", [0.9, 0.2, 0.5])
    np.testing.assert_array_equal(p.units, [2, 5, 9])
    np.testing.assert_array_equal(p.value, [0.2, 0.5, 0.9])
    perf = net.perform(vision, words, perturbations=[p])
    np.testing.assert_allclose(
        perf.hm_r2[:, [2, 5, 9]], np.broadcast_to([0.2, 0.5, 0.9], (len(vision), 3)), rtol=1e-6
    )
    assert "values 0.2 .. 0.9" in repr(p)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"site": "SOM.distance", "mode": "current"}, r"before a transfer function.*SOM\.distance"),
        ({"site": "motor.output", "mode": "current"}, r"before a transfer function"),
        ({"site": "HM.r", "value": [1.0, 2.0]}, r"one per unit \(3\), got shape \(2,\)"),
        ({"site": "HM.r", "value": [[1.0, 2.0, 3.0]]}, r"one per unit"),
        ({"site": "HM.r", "value": [1.0, np.nan, 2.0]}, r"finite number.*nan"),
        ({"site": "HM.r", "value": "high"}, r"a number or one number per unit"),
    ],
)
def test_bad_currents_and_per_unit_values_are_refused(kwargs, message):
    args = {"units": [0, 1, 2], "mode": "clamp", **kwargs}
    with pytest.raises(ValueError, match=message):
        Perturbation(**args)
    with pytest.raises(ValueError, match="distinct units"):
        Perturbation("HM.r", [1, 1, 2], "clamp", [0.1, 0.2, 0.3])
