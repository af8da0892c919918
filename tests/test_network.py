"""The hierarchy: training, recognition, performance and model files."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mirror_analysis import MirrorNetwork, NetworkConfig, TrainingConfig, preset
from mirror_analysis.model.config import HMConfig, SOMConfig
from mirror_analysis.model.demonstrations import TrainingCodes
from mirror_analysis.model.encoding import encode_vision, encode_word
from mirror_analysis.model.modelfile import (
    SCHEMA_VERSION,
    ModelFileError,
    read_model_file,
    write_model_file,
)
from mirror_analysis.synthetic import toy_demonstrations


def small_config(seed: int = 0, samples: int = 30_000) -> NetworkConfig:
    return NetworkConfig(
        hm=HMConfig(n_rows=16, n_cols=16),
        som=SOMConfig(n_rows=12, n_cols=12),
        training=TrainingConfig(hm_samples=samples, som_samples=samples),
        seed=seed,
    )


@pytest.fixture(scope="module")
def toy():
    rng = np.random.default_rng(11)
    return toy_demonstrations(12_000, rng), toy_demonstrations(1_500, rng)


@pytest.fixture(scope="module")
def trained(toy):
    return MirrorNetwork(small_config()).fit(toy[0], progress=False)


def test_paper_configuration_has_the_paper_sizes():
    net = MirrorNetwork(preset("paper"))
    assert net.hm.W_bu.shape == (1024, 100) and net.hm.W_td.shape == (100, 1024)
    assert net.som.W.shape == (576, 1104)
    assert net.config.training.hm_samples == net.config.training.som_samples == 500_000


def test_the_hierarchy_recognises_and_performs_a_word_dependent_mapping(trained, toy):
    _, test = toy
    codes = trained.encode_demonstrations(test)
    perf = trained.perform(codes.vision, list(test["behaviour"]))
    performed = np.mean(perf.action == test["action"].to_numpy())
    assert performed > 0.85
    rec = trained.recognise(codes.vision, codes.motor)
    recognised = np.mean(rec.word == test["behaviour"].to_numpy())
    assert recognised > 0.6  # chance is 1/3; many toy states are ambiguous by design


def test_the_word_alone_switches_the_action_in_one_visual_state(trained):
    # x = 5 (close to the wall), y = 20: 'go' turns left, 'pick' turns left (y > 0),
    # 'lift' backs off: the same vision, three instructions
    vision = encode_vision(5.0, 20.0, 0.3)
    actions = {w: trained.perform(vision, w).action for w in ("go", "lift")}
    assert actions == {"go": "left", "lift": "backward"}


def test_recognition_and_performance_return_every_intermediate(trained, toy):
    codes = trained.encode_demonstrations(toy[1].iloc[:5])
    rec = trained.recognise(codes.vision, codes.motor)
    assert rec.hm_r.shape == (5, 256) and rec.som_distance.shape == (5, 144)
    assert rec.language.shape == (5, 80) and rec.word_distance.shape == (5, 3)
    np.testing.assert_array_equal(rec.som_winner, rec.som_distance.argmin(axis=1))
    np.testing.assert_array_equal(rec.language, trained.som.W[rec.som_winner, :80])
    perf = trained.perform(codes.vision, "go")
    assert perf.hm_r1.shape == perf.hm_r2.shape == (5, 256)
    np.testing.assert_array_equal(perf.hm_r2, trained.som.W[perf.som_winner, 80:])
    np.testing.assert_allclose(perf.motor, perf.reconstruction[:, 96:], rtol=0)
    np.testing.assert_allclose(perf.reconstruction, perf.hm_r2 @ trained.hm.W_td.T, rtol=1e-6)
    single = trained.perform(codes.vision[0], "go")
    assert single.hm_r1.shape == (256,) and single.action == perf.action[0]
    with pytest.raises(ValueError, match="read-only"):
        rec.hm_r[0, 0] = 1.0


def test_performance_step_1_sees_no_motor_input(trained, toy):
    codes = trained.encode_demonstrations(toy[1].iloc[:3])
    perf = trained.perform(codes.vision, "pick")
    z = np.concatenate([codes.vision, np.zeros((3, 4))], axis=1)
    np.testing.assert_allclose(perf.hm_r1, trained.hm.infer(z))


def test_fit_from_arrays_equals_fit_from_the_table(toy):
    data = toy[0].iloc[:2000]
    cfg = small_config(samples=3000)
    a = MirrorNetwork(cfg).fit(data, progress=False)
    codes = a.encode_demonstrations(data)
    b = MirrorNetwork(cfg).fit(
        TrainingCodes(codes.vision, codes.motor, codes.language, codes.lr_scale), progress=False
    )
    np.testing.assert_array_equal(a.som.W, b.som.W)
    c = MirrorNetwork(cfg.replace(seed=1)).fit(data, progress=False)
    assert not np.array_equal(a.hm.W_bu, c.hm.W_bu)


def test_fit_is_fit_hm_then_fit_som(toy):
    data = toy[0].iloc[:2000]
    cfg = small_config(samples=3000)
    whole = MirrorNetwork(cfg).fit(data, progress=False)
    staged = MirrorNetwork(cfg).fit_hm(data, progress=False)
    assert not staged.is_fitted_ and staged.hm.n_samples_seen_ == 3000
    staged.fit_som(data, progress=False)
    for a, b in ((whole.hm.W_bu, staged.hm.W_bu), (whole.som.W, staged.som.W)):
        np.testing.assert_array_equal(a, b)
    assert staged.is_fitted_


def test_the_code_stream_encodes_any_steps_as_the_whole_table_does(toy):
    data = toy[0].iloc[:3000]
    net = MirrorNetwork(small_config())
    whole = net.encode_demonstrations(data)
    stream = net.code_stream(data)
    steps = np.arange(2500, 3600)  # runs past the end: the rows cycle
    chunk = stream(steps)
    for name in ("vision", "motor", "language", "lr_scale"):
        np.testing.assert_array_equal(getattr(chunk, name), getattr(whole, name)[steps % 3000])


def test_a_bad_row_is_refused_before_any_training(toy):
    data = toy[0].iloc[:3000].copy()
    data.loc[data.index[2999], "vision_x"] = 500.0  # the last row: reached only late
    net = MirrorNetwork(small_config())
    with pytest.raises(ValueError, match=r"'vision_x' holds 500.0 \(row 2999\); expected"):
        net.fit(data, progress=False)
    assert net.hm.n_samples_seen_ == 0
    data = toy[0].iloc[:3000].copy()
    data.loc[data.index[5], "action"] = "jump"
    with pytest.raises(ValueError, match="'action' holds 'jump' \\(row 5\\)"):
        net.fit(data, progress=False)


def test_direction_changes_boost_the_wake_rate(toy):
    data = toy[0].iloc[:500]
    net = MirrorNetwork(small_config())
    codes = net.encode_demonstrations(data)
    np.testing.assert_array_equal(codes.lr_scale, np.where(data["direction_change"], 5.0, 1.0))
    np.testing.assert_array_equal(codes.language[0], encode_word(data["behaviour"].iloc[0]))


def test_save_load_round_trip_is_bit_identical(trained, toy, tmp_path):
    path = trained.save(tmp_path / "net.npz")
    loaded = MirrorNetwork.load(path)
    for a, b in (
        (trained.hm.W_bu, loaded.hm.W_bu),
        (trained.hm.W_td, loaded.hm.W_td),
        (trained.som.W, loaded.som.W),
    ):
        np.testing.assert_array_equal(a, b)
        assert a.dtype == b.dtype
    assert loaded.config == trained.config and loaded.is_fitted_
    codes = trained.encode_demonstrations(toy[1].iloc[:50])
    np.testing.assert_array_equal(
        trained.perform(codes.vision, "lift").motor, loaded.perform(codes.vision, "lift").motor
    )
    _, meta = read_model_file(path, "mirror-analysis/MirrorNetwork")
    assert meta["schema_version"] == SCHEMA_VERSION and meta["seed"] == 0
    assert meta["config_hash"] == trained.config.hash() and "package_version" in meta
    assert not list(tmp_path.glob("*.tmp"))  # atomic write leaves no temporary file


def test_foreign_truncated_and_newer_files_are_refused(trained, tmp_path):
    good = trained.save(tmp_path / "net.npz")
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(ModelFileError, match="truncated, corrupted"):
        MirrorNetwork.load(truncated)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, weights=np.zeros(3))
    with pytest.raises(ModelFileError, match="no 'metadata' member"):
        MirrorNetwork.load(foreign)
    other = tmp_path / "other.npz"
    write_model_file(other, {"x": np.zeros(2)}, {"format": "someone-else"})
    with pytest.raises(ModelFileError, match="format 'someone-else'"):
        MirrorNetwork.load(other)
    newer = tmp_path / "newer.npz"
    write_model_file(
        newer,
        {"hm_W_bu": trained.hm.W_bu},
        {"format": "mirror-analysis/MirrorNetwork", "schema_version": SCHEMA_VERSION + 1},
    )
    with pytest.raises(ModelFileError, match="upgrade mirror-analysis"):
        MirrorNetwork.load(newer)
    text = tmp_path / "text.npz"
    text.write_text("not a zip")
    with pytest.raises(ModelFileError):
        MirrorNetwork.load(text)
    with pytest.raises(FileNotFoundError):
        MirrorNetwork.load(tmp_path / "missing.npz")


def test_weights_that_do_not_match_the_configuration_are_refused(trained, tmp_path):
    meta = {"format": "mirror-analysis/MirrorNetwork", "config": trained.config.to_dict()}
    path = tmp_path / "bad.npz"
    arrays = {"hm_W_bu": trained.hm.W_bu, "hm_W_td": trained.hm.W_td, "som_W": trained.som.W[:10]}
    write_model_file(path, arrays, meta)
    with pytest.raises(ModelFileError, match="som_W"):
        MirrorNetwork.load(path)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda n: n.perform(np.ones(95), "go"), r"vision must have shape \(96,\)"),
        (lambda n: n.perform(np.ones(96), "jump"), "unknown word 'jump'"),
        (lambda n: n.recognise(np.ones(96), "fly"), "unknown action 'fly'"),
        (lambda n: n.recognise(np.full(96, np.nan), "left"), "non-finite"),
        (lambda n: n.fit(pd.DataFrame({"x": [1.0]}), progress=False), "lacks columns"),
        (lambda n: n.fit("data.csv", progress=False), "pandas DataFrame"),
        (lambda n: n.perform(np.ones((3, 96)), np.ones((2, 80))), "language must have shape"),
    ],
)
def test_bad_input_is_refused(trained, call, match):
    # a trained network: an untrained one refuses perform/recognise before the input check
    # (NotFittedError); the fit calls fail in the table check, before any weight changes
    with pytest.raises(ValueError, match=match):
        call(trained)


def test_configuration_round_trips_and_refuses_unknown_keys():
    cfg = small_config(seed=4)
    assert NetworkConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.hash() == NetworkConfig.from_dict(cfg.to_dict()).hash() != small_config().hash()
    with pytest.raises(ValueError, match="unknown hm configuration keys"):
        NetworkConfig.from_dict({"hm": {"size": 3}})
    with pytest.raises(ValueError, match="unknown preset"):
        preset("fast")
    with pytest.raises(ValueError, match="seed"):
        NetworkConfig(seed=-1)
    with pytest.raises(ValueError, match="hm_samples"):
        TrainingConfig(hm_samples=0)


@pytest.mark.slow
def test_paper_scale_training_learns_the_toy_mapping():
    rng = np.random.default_rng(5)
    train, test = toy_demonstrations(100_000, rng), toy_demonstrations(3_000, rng)
    net = MirrorNetwork(preset("paper")).fit(train, progress=False)
    assert net.hm.n_samples_seen_ == net.som.n_samples_seen_ == 500_000
    codes = net.encode_demonstrations(test)
    performed = net.perform(codes.vision, list(test["behaviour"])).action
    assert np.mean(performed == test["action"].to_numpy()) > 0.9
    z = np.concatenate([codes.vision, codes.motor], axis=1)

    def held_out_error(hm) -> float:
        return float(np.mean(np.sum((z - hm.reconstruct(hm.infer(z))) ** 2, axis=1)))

    untrained = MirrorNetwork(preset("paper")).hm
    assert held_out_error(net.hm) < 0.1 * held_out_error(untrained)
