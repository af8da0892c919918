"""Recordings in the field's formats: Parquet, xarray, NWB (read back exactly), pynapple."""

from __future__ import annotations

import json
import warnings

import h5py
import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, toy_pair

from mirror_analysis import MirrorNetwork
from mirror_analysis.model.perturb import Perturbation, Perturbed, lesion
from mirror_analysis.probing.formats.export import MissingExtraError, RecordingFileError, require
from mirror_analysis.probing.formats.nwb import SPIKE_RESOLUTION, poisson_spikes, write_nwb
from mirror_analysis.probing.formats.nwb_read import read_units
from mirror_analysis.probing.probes import CONDITIONS, Recording, read_nwb, record
from mirror_analysis.probing.units.classes import classify_units
from mirror_analysis.probing.units.motor_fields import motor_receptive_fields
from mirror_analysis.probing.views.tuning import tuning_curves

STEP = 0.16


@pytest.fixture(scope="module")
def session():
    """A tiny trained network, its recording in every condition, a stimulated block (one
    value per unit) and a lesioned block, and its unit classes."""
    train, test = toy_pair(5, 500)
    net = MirrorNetwork(tiny_network_config()).fit(train, progress=False)
    intact = record(net, test, CONDITIONS, seed=4)
    current = [Perturbation("HM.r1", [3, 1, 2], "current", np.array([0.5, 1.0, 2.0]))]
    stimulated = record(Perturbed(net, current), test, ["observation", "execution"], seed=4)
    lesioned = record(Perturbed(net, lesion([4, 5])), test, ["execution"], seed=4)
    classes = classify_units(intact, motor_rf=motor_receptive_fields(net))
    return net, [intact, stimulated, lesioned], classes


def assert_same(a: Recording, b: Recording) -> None:
    assert b.seed == a.seed
    assert list(b.arrays) == list(a.arrays)
    for key, arr in a.arrays.items():
        assert b.arrays[key].dtype == np.float32
        np.testing.assert_array_equal(b.arrays[key], arr)
        assert not b.arrays[key].flags.writeable
    pd.testing.assert_frame_equal(b.trials, a.trials)
    assert b.shapes == a.shapes
    assert list(b.produced) == list(a.produced)
    for c, produced in a.produced.items():
        assert list(b.produced[c]) == list(produced)
    assert len(b.perturbations) == len(a.perturbations)
    for p, q in zip(a.perturbations, b.perturbations, strict=True):
        assert (q.site, q.mode) == (p.site, p.mode)
        np.testing.assert_array_equal(q.units, p.units)
        np.testing.assert_array_equal(q.value, p.value)


def write(tmp_path, blocks, classes, **kw):
    units = classes[classes["definition"] == "field"]
    return write_nwb(blocks, tmp_path / "rec.nwb", units=units, step_seconds=STEP, **kw)


def test_record_keeps_the_perturbations_of_a_perturbed_network(session):
    _, (intact, stimulated, lesioned), _ = session
    assert intact.perturbations == ()
    assert [p.site for p in lesioned.perturbations] == ["HM.r", "HM.r1", "HM.r2"]
    np.testing.assert_array_equal(stimulated.perturbations[0].units, [1, 2, 3])
    np.testing.assert_array_equal(stimulated.perturbations[0].value, [1.0, 2.0, 0.5])
    assert stimulated.conditions == ["observation", "execution"]


def test_parquet_round_trip_is_exact(session, tmp_path):
    for i, rec in enumerate(session[1]):
        path = tmp_path / f"rec{i}.parquet"
        rec.to_parquet(path)
        assert_same(rec, Recording.from_parquet(path))
    # the file stays a plain long-form table for pandas
    back = pd.read_parquet(tmp_path / "rec0.parquet")
    assert set(back["condition"]) == set(CONDITIONS)
    assert back.loc[back["condition"] == "observation", "instruction"].isna().all()


def test_nwb_round_trip_is_exact_for_every_block(session, tmp_path):
    _, blocks, classes = session
    path = write(tmp_path, blocks, classes, spikes=np.random.default_rng(0))
    back = read_nwb(path)
    assert len(back) == 3
    for a, b in zip(blocks, back, strict=True):
        assert_same(a, b)
    assert_same(blocks[2], Recording.from_nwb(path, block=2))
    with pytest.raises(ValueError, match="block 3 is not in"):
        Recording.from_nwb(path, block=3)
    units = read_units(path)
    field = classes[classes["definition"] == "field"].sort_values("unit")
    assert list(units["cls"]) == list(field["cls"].astype(str))
    assert list(units["rf_forward"]) == list(field["rf_forward"])


def test_nwb_file_layout_and_metadata(session, tmp_path):
    pynwb = require("pynwb")
    _, blocks, classes = session
    config = {"network": {"seed": 4, "hm": {"n_rows": 12}}}
    path = write(tmp_path, blocks, classes, config=config)
    n = len(blocks[0].trials)
    with pynwb.NWBHDF5IO(str(path), "r") as io:
        nwb = io.read()
        notes = json.loads(nwb.notes)
        assert notes["config"] == config and notes["seed"] == 4
        assert nwb.subject.subject_id == "seed4"
        trials = nwb.trials.to_dataframe()
        assert len(trials) == n * (6 + 2 + 1)
        assert list(trials["block"].unique()) == [0, 1, 2]
        np.testing.assert_allclose(np.diff(trials["start_time"]), STEP)
        assert (trials["stop_time"].to_numpy()[:-1] == trials["start_time"].to_numpy()[1:]).all()
        obs = trials[(trials["block"] == 0) & (trials["condition"] == "observation")]
        assert (obs["instruction"] == "").all() and (obs["produced_action"] == "").all()
        exe = trials[(trials["block"] == 0) & (trials["condition"] == "execution")]
        assert list(exe["instruction"]) == list(blocks[0].trials["behaviour"])
        assert list(exe["produced_action"]) == list(blocks[0].produced["execution"])
        assert set(trials.loc[trials["block"] == 2, "perturbation"]) == {
            "; ".join(repr(p) for p in blocks[2].perturbations)
        }
        misc = nwb.processing["misc"]
        assert "F5" in misc["HM_r"].description and "F6" in misc["SOM_distance"].description
        # HM.r is recorded in the recognition conditions of block 0 and observation of block 1
        assert misc["HM_r"].data.shape == (4 * n, 144)
        np.testing.assert_array_equal(
            misc["HM_r"].data[:n], blocks[0].arrays[("observation", "HM.r")]
        )
        assert misc["HM_r"].data.compression == "gzip"
        # the SOM distances cover every step: a regular series
        assert misc["SOM_distance"].rate == pytest.approx(1 / STEP)
        pos = nwb.processing["behavior"]["Position"]["position"]
        np.testing.assert_array_equal(pos.data[:n], blocks[0].trials[["x", "y"]].to_numpy())
        assert pos.conversion == pytest.approx(0.03) and pos.unit == "meters"
        heading = nwb.processing["behavior"]["CompassDirection"]["heading"]
        assert heading.unit == "radians"
        epochs = nwb.epochs.to_dataframe()
        assert len(epochs) == blocks[0].trials["episode"].nunique() * 9
        pert = nwb.intervals["perturbations"].to_dataframe()
        assert list(pert["site"]) == ["HM.r1", "HM.r", "HM.r1", "HM.r2"]
        assert list(pert.iloc[0]["units"]) == [1, 2, 3]
        assert list(pert.iloc[0]["value"]) == [1.0, 2.0, 0.5]
        b2 = trials[trials["block"] == 2]
        assert pert.iloc[1]["start_time"] == b2["start_time"].min()
        assert pert.iloc[1]["stop_time"] == b2["stop_time"].max()


def test_nwbinspector_finds_no_critical_or_best_practice_violation(session, tmp_path):
    from nwbinspector import Importance, inspect_nwbfile

    _, blocks, classes = session
    path = write(tmp_path, blocks, classes, spikes=np.random.default_rng(1))
    messages = list(inspect_nwbfile(nwbfile_path=str(path)))
    bad = [
        m
        for m in messages
        if m.importance in (Importance.CRITICAL, Importance.BEST_PRACTICE_VIOLATION)
        or m.importance.name == "ERROR"
    ]
    assert not bad, [(m.check_function_name, m.message) for m in bad]


def test_pynapple_opens_the_file_and_its_tuning_curve_is_the_toolkits(session, tmp_path):
    nap = pytest.importorskip("pynapple")  # an extra of the tests: installed, never skipped
    _, blocks, classes = session
    path = write(tmp_path, blocks, classes, spikes=np.random.default_rng(2))
    with warnings.catch_warnings():  # touching NWB intervals are shortened by 1 us in pynapple
        warnings.simplefilter("ignore", UserWarning)
        data = nap.load_file(str(path))
        trials = data["trials"]
        assert isinstance(data["HM_r"], nap.TsdFrame)
        assert isinstance(trials, nap.IntervalSet) and len(trials) == len(blocks[0].trials) * 9
        assert isinstance(data["units"], nap.TsGroup) and len(data["units"]) == 144
        epochs = trials[(trials["condition"] == "vision_only") & (trials["block"] == 0)]
        x = data["position"]["x"]
        own = tuning_curves(blocks[0], "x", "vision_only", "HM.r", bins=6)
        edges = np.r_[own.loc[own["unit"] == 0, "left"].to_numpy(), own["right"].max()]
        theirs = nap.compute_tuning_curves(data["HM_r"], x, bins=edges, epochs=epochs)
    mine = own.pivot(index="unit", columns="bin", values="value").to_numpy()
    assert np.isfinite(mine).sum() > 100
    np.testing.assert_allclose(np.asarray(theirs), mine, rtol=1e-6, equal_nan=True)


def test_poisson_readout_is_seeded_and_follows_the_rates():
    rates = np.array([[0.0, 50.0], [200.0, 50.0]] * 500)
    start = np.arange(len(rates)) * STEP
    a = poisson_spikes(rates, start, STEP, np.random.default_rng(5))
    b = poisson_spikes(rates, start, STEP, np.random.default_rng(5))
    for s, t in zip(a, b, strict=True):
        np.testing.assert_array_equal(s, t)
    # unit 0 fires only in the odd steps, at about 200 Hz there (merged grid bins aside)
    step_of = np.floor(a[0] / STEP + 1e-9).astype(int)
    assert (step_of % 2 == 1).all()
    assert 0.9 * 200 * STEP * 500 < len(a[0]) <= 1.02 * 200 * STEP * 500
    assert abs(len(a[1]) - 50 * STEP * 1000) < 5 * np.sqrt(50 * STEP * 1000)
    ticks = a[1] / SPIKE_RESOLUTION
    np.testing.assert_allclose(ticks, np.rint(ticks), atol=1e-6)
    assert (np.diff(a[1]) > 0).all()


def test_xarray_dataset_is_labelled(session):
    pytest.importorskip("xarray")
    _, (intact, stimulated, _), classes = session
    field = classes[classes["definition"] == "field"]
    ds = intact.to_xarray(units=field)
    assert ds["HM_r"].dims == ("condition", "sample", "HM_unit")
    assert list(ds["condition"].values) == list(CONDITIONS)
    np.testing.assert_array_equal(
        ds["HM_r2"].sel(condition="execution").values, intact.arrays[("execution", "HM.r2")]
    )
    assert np.isnan(ds["HM_r"].sel(condition="execution").values).all()
    assert list(ds["HM_unit_class"].values) == list(field.sort_values("unit")["cls"].astype(str))
    assert int(ds["HM_unit_row"].values[13]) == 1 and int(ds["HM_unit_col"].values[13]) == 1
    assert int(ds["seed"]) == 4
    assert list(ds["teacher_action"].values) == list(intact.trials["action"])
    produced = ds["produced_action"].sel(condition="execution").values
    assert list(produced) == list(intact.produced["execution"])
    assert (ds["instruction"].sel(condition="observation").values == "").all()
    # per episode and step
    by_episode = ds["HM_r"].sel(condition="observation").unstack("sample")
    first = intact.trials["episode"].iloc[0]
    n_first = (intact.trials["episode"] == first).sum()
    np.testing.assert_array_equal(
        by_episode.sel(episode=first).transpose("step", "HM_unit").values[:n_first],
        intact.arrays[("observation", "HM.r")][:n_first],
    )
    assert json.loads(stimulated.to_xarray().attrs["perturbations"])[0]["site"] == "HM.r1"


def test_existing_files_are_refused_without_overwrite(session, tmp_path):
    _, blocks, classes = session
    path = write(tmp_path, blocks[:1], classes)
    before = path.stat().st_mtime_ns
    with pytest.raises(FileExistsError, match="exists; pass overwrite=True"):
        write(tmp_path, blocks[:1], classes)
    assert path.stat().st_mtime_ns == before
    write(tmp_path, blocks[:1], classes, overwrite=True)


def test_a_failed_write_leaves_nothing_behind(session, tmp_path, monkeypatch):
    pynwb = require("pynwb")
    _, blocks, classes = session

    def broken(self, *args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(pynwb.NWBHDF5IO, "write", broken)
    with pytest.raises(OSError, match="disk full"):
        write(tmp_path, blocks[:1], classes)
    assert list(tmp_path.iterdir()) == []


def test_foreign_and_corrupted_files_are_refused(session, tmp_path):
    pynwb = require("pynwb")
    junk = tmp_path / "junk.nwb"
    junk.write_bytes(b"not hdf5 at all")
    with pytest.raises(RecordingFileError, match="cannot be read as an NWB file"):
        read_nwb(junk)
    plain = tmp_path / "plain.nwb"
    with h5py.File(plain, "w") as fh:
        fh["x"] = np.zeros(3)
    with pytest.raises(RecordingFileError, match="cannot be read as an NWB file"):
        read_nwb(plain)
    other = tmp_path / "other.nwb"
    from datetime import UTC, datetime

    f = pynwb.NWBFile("other lab", "id-1", datetime(2024, 1, 1, tzinfo=UTC))
    with pynwb.NWBHDF5IO(str(other), "w") as io:
        io.write(f)
    with pytest.raises(RecordingFileError, match="not one mirror-analysis wrote"):
        read_nwb(other)
    with pytest.raises(FileNotFoundError, match="no NWB file"):
        read_nwb(tmp_path / "missing.nwb")
    parquet = tmp_path / "plain.parquet"
    pd.DataFrame({"a": [1, 2]}).to_parquet(parquet)
    with pytest.raises(RecordingFileError, match=r"no 'mirror_analysis\.recording' metadata"):
        Recording.from_parquet(parquet)
    with pytest.raises(RecordingFileError, match="cannot be read as Parquet"):
        Recording.from_parquet(junk)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"step_seconds": 0.0}, "step_seconds must be a positive number"),
        ({"step_seconds": float("nan")}, "step_seconds must be a positive number"),
        ({"max_rate_hz": -1.0}, "max_rate_hz must be a positive number"),
        ({"compression": 12}, "compression must be a gzip level"),
    ],
)
def test_bad_export_arguments_are_refused(session, tmp_path, kwargs, match):
    _, blocks, _ = session
    with pytest.raises(ValueError, match=match):
        write_nwb(blocks[:1], tmp_path / "x.nwb", **kwargs)


def test_bad_blocks_and_units_are_refused(session, tmp_path):
    _, blocks, classes = session
    other = Recording(seed=9, trials=blocks[0].trials, arrays=dict(blocks[0].arrays))
    with pytest.raises(ValueError, match=r"one subject: got seeds \[4, 9\]"):
        write_nwb([blocks[0], other], tmp_path / "x.nwb")
    with pytest.raises(ValueError, match="non-empty sequence of Recordings"):
        write_nwb([], tmp_path / "x.nwb")
    both = pd.concat([classes, classes.assign(definition="previous")], ignore_index=True)
    with pytest.raises(ValueError, match="several classifications"):
        write_nwb(blocks[:1], tmp_path / "x.nwb", units=both)
    field = classes[classes["definition"] == "field"]
    with pytest.raises(ValueError, match=r"every HM unit 0 \.\. 143 once"):
        write_nwb(blocks[:1], tmp_path / "x.nwb", units=field.iloc[:10])
    with pytest.raises(ValueError, match="is a folder"):
        write_nwb(blocks[:1], tmp_path)


def test_a_missing_extra_names_the_extra(monkeypatch, session, tmp_path):
    import sys

    monkeypatch.setitem(sys.modules, "pynwb", None)  # import pynwb now raises ImportError
    with pytest.raises(MissingExtraError) as info:
        session[1][0].to_nwb(tmp_path / "x.nwb")
    message = str(info.value)
    assert "\n" not in message
    assert "pynwb is not installed" in message and "pip install 'mirror-analysis[nwb]'" in message
