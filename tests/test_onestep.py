"""The one-step architecture of Fig. 2a and the two failure modes of paper section 2.1."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, toy_pair

from mirror_analysis import MirrorNetwork, NetworkConfig
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_motor, encode_vision, encode_word
from mirror_analysis.model.modelfile import ModelFileError
from mirror_analysis.reproduction.language_bias import (
    language_bias,
    language_bias_summary,
    word_motor_effect,
)
from mirror_analysis.reproduction.onestep import OneStepHM, OneStepSOM
from mirror_analysis.reproduction.recognition import recognition_steps
from mirror_analysis.reproduction.separate_units import (
    situation_labels,
    training_winners,
    units_per_word_situation,
)
from mirror_analysis.reproduction.table1 import (
    states_from_demonstrations,
    table1_counts,
    table1_protocol,
)

TINY = tiny_network_config()


@pytest.fixture(scope="module")
def toy():
    return toy_pair(3, 300)


@pytest.fixture(scope="module")
def som(toy):
    return OneStepSOM(TINY).fit(toy[0], progress=False)


@pytest.fixture(scope="module")
def hm(toy):
    return OneStepHM(TINY).fit(toy[0], progress=False)


@pytest.fixture(scope="module")
def vision(toy):
    t = toy[1]
    return encode_vision(t["vision_x"].to_numpy(), t["vision_y"].to_numpy(), t["vision_phi"])


def test_one_step_models_have_one_area_over_all_three_modalities(som, hm):
    assert som.som.W.shape == (100, 180) and hm.hm.W_bu.shape == (144, 180)
    lay = som.layout
    assert (lay.language, lay.vision, lay.motor) == (slice(0, 80), slice(80, 176), slice(176, 180))
    i, single = som.recognition_input(np.ones(96), "left")
    assert single and i.shape == (1, 180)
    np.testing.assert_array_equal(i[0, :80], 0.0)
    np.testing.assert_array_equal(i[0, 176:], encode_motor("left"))
    z, _ = hm.performance_input(np.ones((2, 96)), ["go", "lift"])
    np.testing.assert_array_equal(z[:, 176:], 0.0)
    np.testing.assert_array_equal(z[1, :80], encode_word("lift"))
    assert OneStepSOM(NetworkConfig()).som.grid_shape == (24, 24)  # the paper's grid


def test_one_step_som_reads_the_winners_weights(som, vision):
    rec = som.recognise(vision[:20], encode_motor(["forward"] * 20))
    np.testing.assert_array_equal(rec.language, som.som.W[rec.som_winner, :80])
    assert rec.hm_r is None and rec.word_distance.shape == (20, 3)
    perf = som.perform(vision[:20], "pick")
    np.testing.assert_array_equal(perf.motor, som.som.W[perf.som_winner, 176:])
    np.testing.assert_array_equal(perf.action, np.asarray(ACTIONS)[perf.motor.argmax(1)])
    single = som.perform(vision[0], "pick")
    assert single.action == perf.action[0] and single.motor.shape == (4,)
    with pytest.raises(ValueError, match="read-only"):
        perf.motor[0, 0] = 1.0


def test_one_step_hm_reads_the_reconstruction(hm, vision):
    perf = hm.perform(vision[:10], "go")
    z = np.concatenate([np.tile(encode_word("go"), (10, 1)), vision[:10], np.zeros((10, 4))], 1)
    r = hm.hm.infer(z)
    np.testing.assert_allclose(perf.hm_r, r)
    np.testing.assert_allclose(perf.motor, hm.hm.reconstruct(r)[:, 176:], rtol=1e-6)
    rec = hm.recognise(vision[:10], "backward")
    assert rec.som_winner is None and rec.language.shape == (10, 80)
    assert set(rec.word) <= set(WORDS)


def test_the_one_step_som_performs_the_toy_teacher(som, toy, rng):
    out = table1_protocol(som, states_from_demonstrations(toy[1], 100, rng))
    assert table1_counts(out)["error_rate"].mean() < 0.2
    steps = recognition_steps(som, toy[1])
    assert (steps["som_winner"] >= 0).all() and steps["correct"].mean() > 0.4


def test_situation_labels_bin_vision_and_action():
    data = pd.DataFrame(
        {
            "vision_x": [0.0, 33.0, 16.6],
            "vision_y": [-33.0, 33.0, 0.1],
            "vision_phi": [-np.pi + 1e-9, np.pi, 0.1],
            "action": ["left", "forward", "right"],
        }
    )
    labels = situation_labels(data, bins=(2, 2, 2)).tolist()
    assert labels == ["x0-y0-p0:left", "x1-y1-p1:forward", "x1-y1-p1:right"]
    with pytest.raises(ValueError, match="bins"):
        situation_labels(data, bins=(2, 0, 2))
    with pytest.raises(ValueError, match="lacks columns"):
        situation_labels(data.drop(columns="action"))


def test_the_one_step_som_represents_each_word_on_its_own_units(som, toy):
    out = units_per_word_situation(som, toy[0], hierarchy=MirrorNetwork(TINY))
    assert out["model"].tolist() == ["one-step SOM", "hierarchy SOM"]
    one = out.iloc[0]
    assert one["shared_fraction"] < 0.1  # (nearly) every unit serves one word only
    assert one["multiword_situations"] > 0 and one["separate_fraction"] > 0.9
    assert 1 <= one["units_used"] <= one["n_units"] == 100
    assert one["units_per_pair"] >= 1.0
    winners = training_winners(som, toy[0])
    assert len(np.unique(winners)) == one["units_used"]
    # chunk by chunk as at once (the chunks bound the memory, not the result)
    np.testing.assert_array_equal(winners, training_winners(som, toy[0], chunk_size=333))
    np.testing.assert_array_equal(winners, training_winners(som, toy[0], chunk_size=10**9))
    with pytest.raises(ValueError, match="OneStepSOM or a MirrorNetwork"):
        training_winners(object(), toy[0])


def test_language_bias_of_a_hand_made_hm():
    model = OneStepHM(TINY)
    model.hm.W_bu[:] = 0.0
    model.hm.W_bu[:, 80:176] = 0.01
    model.hm.W_td[:] = 0.0
    model.hm.W_td[176, :] = 1.0  # 'forward' reads every hidden unit
    model.is_fitted_ = True  # hand-built weights stand in for training
    v = encode_vision(np.array([5.0, 20.0]), np.array([0.0, 10.0]), np.array([0.0, 1.0]))
    silent = language_bias(model, v)
    assert (silent["word_drive"] == 0).all() and (silent["motor_change"] == 0).all()
    model.hm.W_bu[:, :80] = 1.0  # every hidden unit gets sum(word) from the word
    out = language_bias(model, v)
    go = out[out["word"] == "go"]
    expected = np.sqrt(144) * encode_word("go").sum()
    np.testing.assert_allclose(go["word_drive"], expected, rtol=1e-5)
    assert go["word_drive"].nunique() == 1  # the same drive in every state
    vd = np.linalg.norm(v @ model.hm.W_bu[:, 80:176].T.astype(float), axis=1)
    np.testing.assert_allclose(go["drive_ratio"], expected / vd, rtol=1e-5)
    assert (go["r_change"] > 0).all() and (go["motor_change_forward"] > 0).all()
    np.testing.assert_array_equal(go["motor_change_left"], 0.0)
    summary = language_bias_summary(out)
    assert summary["direction_consistency"].tolist() == pytest.approx([1.0, 1.0, 1.0])


def test_the_trained_one_step_hm_biases_the_motor_output_the_same_way_everywhere(hm, vision):
    summary = language_bias_summary(language_bias(hm, vision[:100]))
    assert list(summary["word"]) == list(WORDS)
    assert (summary["direction_consistency"] > 0.9).all()
    assert (summary["drive_ratio_mean"] > 0).all()
    # How often that one bias flips the winning action depends on the motor margins of this
    # 300-step network, which the paper says nothing about; the claim is the direction above.


def test_word_motor_effect_distinguishes_situation_dependent_biases():
    class Model:
        def perform(self, vision, words):
            n = len(vision)
            motor = np.zeros((n, 4))
            if not isinstance(words[0], str):
                return SimpleNamespace(motor=motor)
            # the word pushes a different motor unit in each state (situation-dependent)
            motor[np.arange(n), np.arange(n) % 4] = 1.0
            return SimpleNamespace(motor=motor)

    eff = word_motor_effect(Model(), np.zeros((4, 96)), ("go",))
    np.testing.assert_allclose(eff["motor_change"], 1.0)
    summary = language_bias_summary(eff)
    assert summary["direction_consistency"].item() == pytest.approx(0.5)  # cos = 0.25 / (1 x 0.5)
    with pytest.raises(ValueError, match="unknown word"):
        word_motor_effect(Model(), np.zeros((4, 96)), ("jump",))


def test_bad_input_is_refused(som, hm):
    with pytest.raises(ValueError, match=r"vision must have shape \(96,\)"):
        som.perform(np.ones(95), "go")
    with pytest.raises(ValueError, match="unknown word 'jump'"):
        hm.perform(np.ones(96), "jump")
    with pytest.raises(ValueError, match="unknown action 'fly'"):
        som.recognise(np.ones(96), "fly")
    with pytest.raises(ValueError, match="non-finite"):
        hm.recognise(np.full(96, np.nan), "left")
    with pytest.raises(ValueError, match="OneStepHM"):
        language_bias(som, np.ones((2, 96)))
    with pytest.raises(ValueError, match="config must be a NetworkConfig"):
        OneStepSOM("paper")
    with pytest.raises(ValueError, match="lacks columns"):
        OneStepHM(TINY).fit(pd.DataFrame({"x": [1.0]}), progress=False)


def test_one_step_models_round_trip_through_model_files(som, hm, vision, tmp_path):
    for model, cls in ((som, OneStepSOM), (hm, OneStepHM)):
        path = model.save(tmp_path / f"{cls.__name__}.npz")
        loaded = cls.load(path)
        assert loaded.config == model.config and loaded.is_fitted_
        np.testing.assert_array_equal(
            loaded.perform(vision[:20], "lift").motor, model.perform(vision[:20], "lift").motor
        )
    with pytest.raises(ModelFileError, match="format 'mirror-analysis/OneStepSOM'"):
        OneStepHM.load(tmp_path / "OneStepSOM.npz")
