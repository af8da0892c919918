"""Recordings: probe targets, conditions, arrays and the long-form table."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, toy_pair

from mirror_analysis import MirrorNetwork
from mirror_analysis.model.encoding import encode_motor, encode_vision
from mirror_analysis.probing.probes import CONDITIONS, FRAME_COLUMNS, Probe, record


@pytest.fixture(scope="module")
def trained():
    train, test = toy_pair(5, 60)
    return MirrorNetwork(tiny_network_config()).fit(train, progress=False), test


def test_probe_targets_are_checked_against_each_condition():
    Probe("HM", "r2").check("execution")
    with pytest.raises(ValueError, match=r"HM\.r2 cannot record in condition 'observation'"):
        Probe("HM", "r2").check("observation")
    with pytest.raises(ValueError, match=r"valid targets: HM\.r, SOM\.distance"):
        Probe("V1", "spikes").check("observation")
    with pytest.raises(ValueError, match="unknown condition 'sleep'"):
        Probe("HM", "r").check("sleep")


def test_recording_matches_the_network_and_is_read_only(trained):
    net, trials = trained
    rec = record(net, trials, seed=3)
    assert {c for c, _ in rec.arrays} == set(CONDITIONS)
    r = rec.arrays[("observation", "HM.r")]
    assert r.shape == (60, 144) and not r.flags.writeable
    vision = encode_vision(*(trials[c].to_numpy() for c in ("vision_x", "vision_y", "vision_phi")))
    expected = net.recognise(vision, encode_motor(list(trials["action"])))
    np.testing.assert_allclose(r, expected.hm_r, rtol=1e-6)
    winners = rec.arrays[("observation", "SOM.winner")][:, 0].astype(int)
    np.testing.assert_array_equal(winners, expected.som_winner)
    # the null condition is the explicit baseline: f(0) = 1 / (1 + 64) on every HM unit
    np.testing.assert_allclose(rec.arrays[("null", "HM.r1")], 1 / 65, rtol=1e-6)
    # the inputs are recorded as the condition gave them (silenced ones are zeros)
    np.testing.assert_array_equal(
        rec.arrays[("observation", "input.motor")], encode_motor(list(trials["action"]))
    )
    np.testing.assert_array_equal(rec.arrays[("vision_only", "input.motor")], 0.0)
    np.testing.assert_array_equal(rec.arrays[("null", "input.vision")], 0.0)
    assert rec.arrays[("execution", "input.language")].any()
    # vision only differs from observation exactly by the silenced motor input
    assert not np.allclose(rec.arrays[("vision_only", "HM.r")], r)
    # the observed action without the scene: the teacher's command alone
    only = net.recognise(np.zeros_like(vision), encode_motor(list(trials["action"])))
    np.testing.assert_allclose(rec.arrays[("motor_only", "HM.r")], only.hm_r, rtol=1e-6)
    np.testing.assert_array_equal(rec.arrays[("motor_only", "input.vision")], 0.0)
    np.testing.assert_array_equal(rec.arrays[("motor_only", "input.language")], 0.0)
    assert rec.arrays[("motor_only", "input.motor")].any()
    # the produced actions are the performance passes' own, none in a recognition pass
    perf = net.perform(vision, list(trials["behaviour"]))
    np.testing.assert_array_equal(rec.produced["execution"], perf.action)
    assert set(rec.produced) == {"execution", "language_only", "null"}


def test_long_form_table_and_parquet_stream(trained, tmp_path):
    net, trials = trained
    rec = record(net, trials, conditions=["execution"], probes=[Probe("HM", "r1")], seed=2)
    frame = rec.to_frame()
    assert list(frame.columns) == list(FRAME_COLUMNS)
    assert len(frame) == 60 * 144
    # per step: the instruction given, the teacher's and the network's own action, the pose
    first = frame[frame["unit"] == 0].reset_index(drop=True)
    assert list(first["instruction"]) == list(trials["behaviour"])
    assert list(first["teacher_action"]) == list(trials["action"])
    vision = encode_vision(*(trials[c].to_numpy() for c in ("vision_x", "vision_y", "vision_phi")))
    produced = net.perform(vision, list(trials["behaviour"])).action
    assert list(first["produced_action"]) == list(produced)
    assert (first["produced_action"] != first["teacher_action"]).any()  # not the teacher's
    np.testing.assert_array_equal(first[["x", "y", "phi"]], trials[["x", "y", "phi"]])
    k = 7 * 12 + 5  # row-major on the 12 x 12 sheet
    row = frame[(frame["unit"] == k)].iloc[0]
    assert (row["row"], row["col"]) == (7, 5)
    np.testing.assert_allclose(
        frame["value"].to_numpy().reshape(60, 144), rec.arrays[("execution", "HM.r1")]
    )
    path = tmp_path / "rec.parquet"
    rec.to_parquet(str(path))
    back = pd.read_parquet(path)
    np.testing.assert_array_equal(back["value"].to_numpy(), frame["value"].to_numpy())
    assert set(back["condition"]) == {"execution"} and (back["seed"] == 2).all()


def test_recognition_rows_have_no_instruction_and_no_produced_action(trained):
    net, trials = trained
    rec = record(net, trials.drop(columns=["x", "y", "phi"]), conditions=["observation"])
    frame = rec.to_frame([("observation", "HM.r")])
    assert frame["instruction"].isna().all() and frame["produced_action"].isna().all()
    assert frame[["x", "y", "phi"]].isna().all().all()  # trials without a pose
    assert list(frame.loc[frame["unit"] == 0, "teacher_action"]) == list(trials["action"])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"conditions": ["dreaming"]}, "unknown condition 'dreaming'"),
        ({"conditions": []}, "no condition"),
        ({"probes": [Probe("motor", "output")], "conditions": ["observation"]}, "cannot record"),
    ],
)
def test_bad_recordings_are_refused(trained, kwargs, match):
    net, trials = trained
    with pytest.raises(ValueError, match=match):
        record(net, trials, **kwargs)


def test_bad_trials_are_refused(trained):
    net, trials = trained
    with pytest.raises(ValueError, match="trials has no rows"):
        record(net, trials.iloc[:0])
    with pytest.raises(ValueError, match="lacks columns"):
        record(net, trials.drop(columns="action"))
    with pytest.raises(ValueError, match="unknown behaviour"):
        record(net, trials.assign(behaviour="jump"))
