"""The one definition of the passes: named stages, hooks at each, and a pass from an earlier one."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import tiny_network_config, toy_pair

from mirror_analysis import ACTIONS, MirrorNetwork
from mirror_analysis.model.encoding import encode_motor, encode_vision
from mirror_analysis.model.passes import PERFORMANCE_STAGES, RECOGNITION_STAGES
from mirror_analysis.model.perturb import Perturbation, lesion

PERFORMANCE_FIELDS = ("hm_r1", "som_distance", "som_winner", "hm_r2", "motor")
RECOGNITION_FIELDS = ("hm_r", "som_distance", "som_winner", "language")


@pytest.fixture(scope="module")
def trained():
    train, test = toy_pair(11, 150)
    net = MirrorNetwork(tiny_network_config()).fit(train, progress=False)
    vision = encode_vision(*(test[c].to_numpy() for c in ("vision_x", "vision_y", "vision_phi")))
    return net, vision, list(test["behaviour"]), list(test["action"])


def _assert_same(a, b) -> None:
    for name in a.__dataclass_fields__:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert x.dtype == y.dtype and np.array_equal(x, y), name


def test_hooks_see_every_stage_as_the_result_holds_it(trained):
    net, vision, words, actions = trained
    seen = {}
    hooks = {s: (lambda v, s=s: seen.__setitem__(s, np.array(v))) for s in PERFORMANCE_STAGES}
    out = net.perform(vision, words, hooks=hooks)
    _assert_same(out, net.perform(vision, words))  # observing changes nothing
    for stage, field in zip(PERFORMANCE_STAGES, PERFORMANCE_FIELDS, strict=True):
        np.testing.assert_array_equal(seen[stage], getattr(out, field))
    seen.clear()
    hooks = {s: (lambda v, s=s: seen.__setitem__(s, np.array(v))) for s in RECOGNITION_STAGES}
    rec = net.recognise(vision, actions, hooks=hooks)
    for stage, field in zip(RECOGNITION_STAGES, RECOGNITION_FIELDS, strict=True):
        np.testing.assert_array_equal(seen[stage], getattr(rec, field))


def test_a_hook_replaces_a_stage_and_the_later_stages_follow(trained):
    net, vision, words, _ = trained
    forced = np.full(len(vision), 3)
    out = net.perform(vision, words, hooks={"SOM.winner": lambda w: forced})
    np.testing.assert_array_equal(out.som_winner, forced)
    np.testing.assert_array_equal(
        out.hm_r2, np.broadcast_to(net.som.W[3, net.layout.hidden], out.hm_r2.shape)
    )
    motor = net.hm.reconstruct(net.som.W[3, net.layout.hidden])[net.layout.motor]
    assert set(out.action) == {ACTIONS[int(np.argmax(motor))]}
    # a hook after a perturbation sees the perturbed value
    seen = []
    net.perform(vision, words, perturbations=lesion([0, 1]), hooks={"HM.r1": seen.append})
    assert np.all(seen[0][:, :2] == 0)


def test_bad_hooks_are_refused(trained):
    net, vision, words, _ = trained
    with pytest.raises(ValueError, match="unknown stage"):
        net.perform(vision, words, hooks={"HM.r": lambda v: None})  # a recognition stage
    with pytest.raises(ValueError, match="callable"):
        net.perform(vision, words, hooks={"HM.r1": 3})
    with pytest.raises(ValueError, match="returned shape"):
        net.perform(vision, words, hooks={"motor.output": lambda v: v[:, :2]})


PERTURBATIONS = {
    "current at step 1": [Perturbation("HM.r1", np.arange(0, 40, 3), "current", 1.5)],
    "current at step 2": [Perturbation("HM.r2", np.arange(5, 30), "current", 2.0)],
    "tonic current": [
        Perturbation("HM.r1", np.arange(10, 20), "current", 3.0),
        Perturbation("HM.r2", np.arange(10, 20), "current", 3.0),
    ],
    "SOM excitation": [Perturbation("SOM.distance", [2, 9], "add", -0.3)],
    "lesion": lesion(np.arange(0, 144, 4)),
    "clamp and motor": [
        Perturbation("HM.r1", [4, 8], "clamp", np.array([0.9, 0.1])),
        Perturbation("motor.output", [1], "add", 0.2),
    ],
}


@pytest.mark.parametrize("name", sorted(PERTURBATIONS))
def test_a_pass_from_the_unperturbed_one_is_the_full_pass(trained, name):
    """``start=``: the same winners and actions as the full pass, its activations within float
    rounding, and every row the perturbation leaves unchanged bit for bit ``start``'s."""
    net, vision, words, _ = trained
    base = net.perform(vision, words)
    pert = PERTURBATIONS[name]
    full = net.perform(vision, words, perturbations=pert)
    fast = net.perform(vision, words, perturbations=pert, start=base)
    np.testing.assert_array_equal(fast.som_winner, full.som_winner)
    assert list(fast.action) == list(full.action)
    for field in ("hm_r1", "som_distance", "hm_r2", "reconstruction", "motor"):
        np.testing.assert_allclose(getattr(fast, field), getattr(full, field), rtol=1e-5, atol=1e-5)
    same = (fast.som_winner == base.som_winner) & np.all(fast.hm_r2 == base.hm_r2, axis=1)
    np.testing.assert_array_equal(fast.reconstruction[same], base.reconstruction[same])


def test_a_pass_with_nothing_to_change_is_its_start(trained):
    net, vision, words, actions = trained
    base = net.perform(vision, words)
    _assert_same(net.perform(vision, words, start=base), base)
    # a zero current drives nothing: the sham is the unstimulated pass, bit for bit
    sham = [Perturbation(s, np.arange(12), "current", 0.0) for s in ("HM.r1", "HM.r2")]
    _assert_same(net.perform(vision, words, perturbations=sham, start=base), base)
    _assert_same(net.perform(vision, words, perturbations=sham), base)
    rec = net.recognise(vision, actions)
    _assert_same(net.recognise(vision, actions, start=rec), rec)
    pert = [Perturbation("HM.r", np.arange(0, 60, 2), "current", 2.0)]
    full = net.recognise(vision, actions, perturbations=pert)
    fast = net.recognise(vision, actions, perturbations=pert, start=rec)
    np.testing.assert_array_equal(fast.som_winner, full.som_winner)
    assert list(fast.word) == list(full.word)


def test_a_start_of_other_inputs_is_refused(trained):
    net, vision, words, actions = trained
    base = net.perform(vision, words)
    with pytest.raises(ValueError, match="same 5 input rows"):
        net.perform(vision[:5], words[:5], start=base)
    with pytest.raises(ValueError, match="Performance"):
        net.perform(vision, words, start=net.recognise(vision, encode_motor(actions)))


def test_a_row_mask_limits_a_perturbation_to_some_rows(trained):
    net, vision, words, _ = trained
    n = len(vision)
    some = np.zeros(n, dtype=bool)
    some[::3] = True
    base = net.perform(vision, words)
    for p in (
        Perturbation("HM.r1", np.arange(20), "current", 2.0, rows=some),
        Perturbation("HM.r2", np.arange(20), "clamp", 0.9, rows=some),
    ):
        masked = net.perform(vision, words, perturbations=[p])
        whole = net.perform(
            vision, words, perturbations=[Perturbation(p.site, p.units, p.mode, p.value)]
        )
        field = "hm_r1" if p.site == "HM.r1" else "hm_r2"
        np.testing.assert_array_equal(getattr(masked, field)[some], getattr(whole, field)[some])
        np.testing.assert_array_equal(getattr(masked, field)[~some], getattr(base, field)[~some])
    # one unit per row: row i clamps units[i] alone; every other value is the unperturbed one
    units = np.array([3, 50, 7])
    p = Perturbation("HM.r1", units, "clamp", 1.0, rows=np.eye(3, dtype=bool))
    three = net.perform(vision[:3], words[:3], perturbations=[p])
    plain = net.perform(vision[:3], words[:3]).hm_r1
    expected = np.array(plain, copy=True)
    expected[np.arange(3), units] = 1.0
    np.testing.assert_array_equal(three.hm_r1, expected)


def test_bad_row_masks_are_refused(trained):
    net, vision, words, _ = trained
    with pytest.raises(ValueError, match="rows must be a boolean array"):
        Perturbation("HM.r1", [1, 2], "clamp", 0.5, rows=np.ones((4, 3), dtype=bool))
    with pytest.raises(ValueError, match="rows must be a boolean array"):
        Perturbation("HM.r1", [1, 2], "clamp", 0.5, rows=np.ones(4))
    with pytest.raises(ValueError, match="distinct"):
        Perturbation("HM.r1", [1, 1], "clamp", 0.5, rows=np.ones((4, 2), dtype=bool))
    with pytest.raises(ValueError, match="row mask of 4 rows"):
        net.perform(
            vision, words, perturbations=[Perturbation("HM.r1", [1], rows=np.ones(4, bool))]
        )


def test_a_row_mask_travels_with_a_recording_file():
    from mirror_analysis.probing.formats.export import perturbation_from_json, perturbation_to_json

    rows = np.array([[True, False], [False, True], [True, True]])
    p = Perturbation("HM.r1", [5, 2], "clamp", np.array([0.1, 0.2]), rows=rows)
    q = perturbation_from_json(perturbation_to_json(p))
    for name in ("units", "value", "rows"):
        np.testing.assert_array_equal(getattr(q, name), getattr(p, name))
    assert "rows" not in perturbation_to_json(Perturbation("HM.r1", [5], "clamp", 0.1))
