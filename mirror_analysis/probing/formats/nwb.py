"""Recordings as NWB 2 files: the recorded cortex in the format the field's tools open.

One file holds one subject (seed): one or more recordings (*blocks*: the intact network,
then e.g. a stimulated and a lesioned one) laid end to end on one clock, each condition's
trial rows in turn, one control step of the arena (``step_seconds``) per row; each sample
sits at the middle of its step, each trial row spans its step ``[start, stop)``.

================================  ===============================================================
where                             what
================================  ===============================================================
``processing/misc``               one ``TimeSeries`` per probe (``HM_r``, ``HM_r1``, ``HM_r2``,
                                  ``SOM_distance``, ``SOM_winner``, ``motor_output``,
                                  ``language_top_down``, ``input_*``): F5 = HM area, F6 = SOM
                                  area; tables ``HM_units`` / ``SOM_units`` (sheet row/col, and
                                  for HM the class and motor-field membership when given)
``processing/behavior``           ``Position/position`` (x, y; arena units, ``conversion`` to
                                  metres) and ``CompassDirection/heading`` (phi, radians)
``trials``                        one row per presented step: block, perturbation, condition,
                                  episode, step, behaviour, instruction, teacher and produced
                                  action, the robot's state
``epochs``                        one row per episode of each condition and block (tags:
                                  condition, behaviour, perturbation)
``intervals/perturbations``       one row per perturbation of each perturbed block: its interval,
                                  site, mode, units and values
``units`` (optional)              a seeded Poisson spike readout of the HM rates (the model has
                                  rates, not spikes: :func:`poisson_spikes`)
``notes``                         JSON: the model's configuration, seed, step duration and what
                                  :func:`~mirror_analysis.probing.probes.read_nwb` needs to give
                                  the recordings back exactly
================================  ===============================================================

Needs the ``[nwb]`` extra (pynwb); :func:`mirror_analysis.probing.formats.export.require` names it
when it
is missing. Files are written atomically; :mod:`mirror_analysis.probing.formats.nwb_read` reads
them back.
The names and descriptions in the file are in
:mod:`mirror_analysis.probing.formats.nwb_descriptions`.
"""

from __future__ import annotations

import hashlib
import json
import os
import uuid
import warnings
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from mirror_analysis.model.modelfile import atomic_write_path
from mirror_analysis.probing.conditions import INSTRUCTED_CONDITIONS, RECOGNITION_CONDITIONS
from mirror_analysis.probing.formats.export import (
    check_recording,
    check_target,
    check_units,
    missing_attributes,
    package_version,
    recording_metadata,
    require,
)
from mirror_analysis.probing.formats.nwb_descriptions import (
    AREAS,
    NOTES_FORMAT,
    SIGNALS,
    describe_column,
    series_name,
)

if TYPE_CHECKING:  # pragma: no cover
    from mirror_analysis.probing.probes import Recording

#: One control step of the arena: ``ArenaConfig.substeps * time_step`` = 8 x 0.02 s.
STEP_SECONDS = 0.16
#: Spike rate (Hz) of an HM unit at activation 1 in the optional Poisson readout.
MAX_RATE_HZ = 100.0
#: Spike times of the readout lie on this grid (s): the ``resolution`` of the Units table.
SPIKE_RESOLUTION = 0.001
#: Arena units to metres (1 unit ~ 3 cm: docs/authors_simulator.md, docs/arena.md).
METRES_PER_UNIT = 0.03
#: NCBI taxonomy "synthetic construct": the subject is a simulated network, not an animal.
SPECIES = "http://purl.obolibrary.org/obo/NCBITaxon_32630"


def _label(recording: Recording) -> str:
    if not recording.perturbations:
        return "none"
    return "; ".join(repr(p) for p in recording.perturbations)


def _check_recordings(recordings: Recording | Sequence[Recording]) -> list[Recording]:
    """The blocks: one recording (any object with the attributes the formats read) or several
    of one seed, each with arrays and without the reserved trial columns."""
    expected = "one Recording or a non-empty sequence of Recordings"
    blocks = [recordings] if not missing_attributes(recordings) else list(recordings)
    if not blocks:
        raise ValueError(f"expected {expected}")
    for r in blocks:
        check_recording(r, expected)
    seeds = {int(r.seed) for r in blocks}
    if len(seeds) > 1:
        raise ValueError(f"one NWB file holds one subject: got seeds {sorted(seeds)}")
    for r in blocks:
        if not r.arrays:
            raise ValueError("a recording without arrays cannot be exported")
        clash = {"block", "perturbation", "condition", "instruction", "produced_action"}
        if clash & set(r.trials.columns):
            raise ValueError(f"trial columns {sorted(clash & set(r.trials.columns))} are reserved")
    return blocks


def _layout(blocks: list[Recording]) -> pd.DataFrame:
    """The trials table: one row per (block, condition, trial row), in clock order."""
    parts = []
    for b, rec in enumerate(blocks):
        t = rec.trials
        n = len(t)
        for c in rec.conditions:
            produced = rec.produced.get(c)
            part = {
                "block": np.full(n, b, dtype=np.int64),
                "perturbation": np.full(n, _label(rec), dtype=object),
                "condition": np.full(n, c, dtype=object),
                "instruction": (
                    t["behaviour"].to_numpy(str).astype(object)
                    if c in INSTRUCTED_CONDITIONS
                    else np.full(n, "", dtype=object)
                ),
                "produced_action": (
                    np.asarray(produced, dtype=str).astype(object)
                    if produced is not None
                    else np.full(n, "", dtype=object)
                ),
            }
            for col in t.columns:
                name = "teacher_action" if col == "action" else col
                values = t[col].to_numpy()
                part[name] = (
                    values if values.dtype.kind in "biuf" else values.astype(str).astype(object)
                )
            parts.append(pd.DataFrame(part))
    return pd.concat(parts, ignore_index=True)


def poisson_spikes(
    rates: np.ndarray, start: np.ndarray, step_seconds: float, rng: np.random.Generator
) -> list[np.ndarray]:
    """Poisson spike times per unit from piecewise-constant rates.

    ``rates`` ``(n_steps, n_units)`` in Hz, constant over each step ``[start, start +
    step_seconds)``. Counts are Poisson; spike times lie on the :data:`SPIKE_RESOLUTION` grid
    (spikes falling into the same grid bin are merged). A readout for spike-train tools: the
    model itself has rates, not spikes.
    """
    if rates.shape[0] != start.shape[0]:
        raise ValueError(f"rates has {rates.shape[0]} steps, start {start.shape[0]}")
    counts = rng.poisson(np.clip(rates, 0.0, None) * step_seconds)
    bins = max(1, round(step_seconds / SPIKE_RESOLUTION))
    out = []
    for u in range(rates.shape[1]):
        n = counts[:, u]
        steps = np.repeat(np.arange(len(n)), n)
        ticks = np.rint(start[steps] / SPIKE_RESOLUTION).astype(np.int64) + rng.integers(
            0, bins, size=steps.size
        )
        out.append(np.unique(ticks) * SPIKE_RESOLUTION)
    return out


def write_nwb(
    recordings: Recording | Sequence[Recording],
    path: str | os.PathLike[str],
    *,
    units: pd.DataFrame | None = None,
    config: dict[str, Any] | None = None,
    step_seconds: float = STEP_SECONDS,
    spikes: np.random.Generator | None = None,
    max_rate_hz: float = MAX_RATE_HZ,
    session_start_time: datetime | None = None,
    description: str | None = None,
    compression: int = 4,
    overwrite: bool = False,
) -> Path:
    """Write one subject's recordings (blocks) to one NWB 2 file, atomically.

    Parameters
    ----------
    recordings
        One :class:`~mirror_analysis.probing.probes.Recording` or several of the same seed (e.g. the
        intact network, then stimulated and lesioned ones: their perturbations become
        ``intervals/perturbations``).
    path
        The ``.nwb`` file; an existing one is refused unless ``overwrite``.
    units
        Per-HM-unit metadata (:func:`mirror_analysis.probing.formats.export.check_units`), e.g. the
        ``definition == 'field'`` rows of
        :func:`mirror_analysis.probing.units.classes.classify_units`.
    config
        The model's configuration (JSON-ready), stored with the seed in ``notes``.
    step_seconds
        Duration of one step on the file's clock (default: the arena's control step).
    spikes
        A generator for the optional Poisson spike readout of the HM rates into ``units``
        (None: no spikes).
    max_rate_hz
        Spike rate at activation 1 in that readout.
    session_start_time
        The file's reference time (default: now, UTC).
    compression
        gzip level of the HDF5 datasets (0-9).
    """
    pynwb = require("pynwb")
    from hdmf.backends.hdf5 import H5DataIO
    from hdmf.common import DynamicTable
    from pynwb.behavior import CompassDirection, Position, SpatialSeries
    from pynwb.epoch import TimeIntervals

    blocks = _check_recordings(recordings)
    target = check_target(path, overwrite)
    if not (np.isfinite(step_seconds) and step_seconds > 0):
        raise ValueError(f"step_seconds must be a positive number, got {step_seconds!r}")
    if not (np.isfinite(max_rate_hz) and max_rate_hz > 0):
        raise ValueError(f"max_rate_hz must be a positive number, got {max_rate_hz!r}")
    if not (isinstance(compression, int) and 0 <= compression <= 9):
        raise ValueError(f"compression must be a gzip level 0 .. 9, got {compression!r}")
    seed = int(blocks[0].seed)
    start_time = session_start_time or datetime.now(UTC).replace(microsecond=0)
    trials = _layout(blocks)
    n_rows = len(trials)
    edges = np.arange(n_rows + 1, dtype=np.float64) * step_seconds  # step k: [edges[k], edges[k+1])
    times = edges[:-1]
    # samples sit at the middle of their step: robust to the rounding of ``rate`` timing
    centres = (np.arange(n_rows, dtype=np.float64) + 0.5) * step_seconds

    def packed(data: np.ndarray) -> Any:
        if compression == 0:
            return data
        return H5DataIO(data, compression="gzip", compression_opts=compression, shuffle=True)

    notes = {
        "format": NOTES_FORMAT,
        "seed": seed,
        "step_seconds": step_seconds,
        "config": config,
        "blocks": [_block_metadata(r) for r in blocks],
    }
    digest = hashlib.sha256(json.dumps(notes, sort_keys=True, default=str).encode()).hexdigest()
    nwb = pynwb.NWBFile(
        session_description=description
        or (
            f"Recording of a trained mirror-neuron HM/SOM hierarchy (seed {seed}) over "
            f"held-out arena demonstrations, {len(blocks)} block(s)"
        ),
        identifier=str(uuid.uuid5(uuid.NAMESPACE_URL, f"mirror-analysis/{digest}/{start_time}")),
        session_start_time=start_time,
        session_id=f"seed{seed}",
        experiment_description=(
            "In-silico replication of Elshaw, Weber, Zochios & Wermter, 'A mirror neuron "
            "inspired hierarchical network for action selection': a Helmholtz machine (HM "
            "area, F5 analogue) and a self-organising map (SOM area, F6 analogue) trained on "
            "teacher demonstrations in a PyBullet arena, recorded like electrodes in cortex."
        ),
        institution="mirror-analysis (simulation)",
        keywords=["mirror neurons", "F5", "F6", "Helmholtz machine", "self-organising map"],
        source_script=(
            f"mirror-analysis {package_version()} (mirror_analysis.probing.formats.nwb.write_nwb)"
        ),
        source_script_file_name="mirror_analysis/probing/formats/nwb.py",
        notes=json.dumps(notes),
        subject=pynwb.file.Subject(
            subject_id=f"seed{seed}",
            species=SPECIES,
            sex="O",
            age="P0D/",
            description=(
                f"A simulated network (NCBI 'synthetic construct'), initial weights and "
                f"demonstrations from seed {seed}; age and sex do not apply."
            ),
        ),
    )
    # trials: one presented step per row
    nwb.trials = _table(
        TimeIntervals,
        "trials",
        "one row per presented step (a trial row of one condition of one block)",
        pd.DataFrame({"start_time": times, "stop_time": edges[1:], **trials}),
    )
    # epochs: one per episode of each (block, condition)
    keys = trials[["block", "condition", "episode"]]
    change = np.r_[True, (keys.to_numpy()[1:] != keys.to_numpy()[:-1]).any(axis=1)]
    first = np.flatnonzero(change)
    last = np.r_[first[1:], n_rows]
    for i, j in zip(first, last, strict=True):
        row = trials.iloc[i]
        nwb.add_epoch(
            start_time=float(times[i]),
            stop_time=float(edges[j]),
            tags=[str(row["condition"]), str(row["behaviour"]), f"block{int(row['block'])}"],
        )
    # perturbations of each perturbed block
    perturbed = [(b, r) for b, r in enumerate(blocks) if r.perturbations]
    if perturbed:
        table = TimeIntervals(
            name="perturbations",
            description="stimulation and lesion epochs: what was done to which units",
        )
        for col, desc in (
            ("block", "recording block"),
            ("site", "site of the pass (mirror_analysis.model.perturb.SITES)"),
            ("mode", "clamp, silence, scale, add or current"),
            ("n_units", "number of perturbed units"),
        ):
            table.add_column(col, desc)
        table.add_column("units", "flat unit indices on the site's sheet", index=True)
        table.add_column("value", "value per unit (one entry: the same for all)", index=True)
        for b, rec in perturbed:
            rows = np.flatnonzero(trials["block"].to_numpy() == b)
            for p in rec.perturbations:
                value = np.atleast_1d(np.asarray(p.value, dtype=np.float64))
                table.add_row(
                    start_time=float(times[rows[0]]),
                    stop_time=float(edges[rows[-1] + 1]),
                    block=b,
                    site=p.site,
                    mode=p.mode,
                    n_units=len(p.units),
                    units=p.units.tolist(),
                    value=value.tolist(),
                )
        nwb.add_time_intervals(table)
    # activations of every area
    misc = nwb.create_processing_module(
        "misc", "activations of the network's areas: F5 = HM area, F6 = SOM area"
    )
    probes = list(dict.fromkeys(p for r in blocks for _, p in r.arrays))
    for probe in probes:
        rows, data = [], []
        for b, rec in enumerate(blocks):
            for c in rec.conditions:
                if (c, probe) in rec.arrays:
                    sel = (trials["block"].to_numpy() == b) & (trials["condition"].to_numpy() == c)
                    rows.append(np.flatnonzero(sel))
                    data.append(rec.arrays[(c, probe)])
        index = np.concatenate(rows)
        values = np.concatenate(data)
        area = probe.split(".")[0]
        unit, what = SIGNALS.get(probe, ("a.u.", probe))
        timing: dict[str, Any]
        if np.array_equal(index, np.arange(index[0], index[0] + len(index))):
            timing = {"starting_time": float(centres[index[0]]), "rate": 1.0 / step_seconds}
        else:
            timing = {"timestamps": packed(centres[index])}
        misc.add(
            pynwb.TimeSeries(
                name=series_name(probe),
                data=packed(values),
                unit=unit,
                description=f"{AREAS.get(area, area)}; {what}. Columns: units (flat sheet index).",
                comments=f"probe {probe}; recorded in conditions "
                + ", ".join(dict.fromkeys(trials["condition"].to_numpy()[index])),
                **timing,
            )
        )
    for area, sheet in (("HM", "HM.r"), ("SOM", "SOM.distance")):
        shape = blocks[0].shapes.get(sheet)
        if shape is None:
            continue
        n = int(shape[0] * shape[1])
        meta = pd.DataFrame(
            {"unit": np.arange(n), "row": np.arange(n) // shape[1], "col": np.arange(n) % shape[1]}
        )
        if area == "HM" and units is not None:
            meta = meta.merge(check_units(units, n), on="unit")
        misc.add(_table(DynamicTable, f"{area}_units", f"units of the {AREAS[area]}", meta))
    # the robot's state
    behavior = nwb.create_processing_module("behavior", "the robot's state in the arena")
    if {"x", "y", "phi"} <= set(trials.columns):
        xy = trials[["x", "y"]].to_numpy(np.float64)
        behavior.add(
            Position(
                spatial_series=SpatialSeries(
                    name="position",
                    data=packed(xy),
                    reference_frame="x: distance from the front wall (the table with the "
                    "target is at the origin); y: lateral offset, y < 0 toward the right wall",
                    unit="meters",
                    conversion=METRES_PER_UNIT,
                    description="robot position (x, y) in arena units; times conversion = metres",
                    starting_time=float(centres[0]),
                    rate=1.0 / step_seconds,
                ),
                name="Position",
            )
        )
        behavior.add(
            CompassDirection(
                spatial_series=SpatialSeries(
                    name="heading",
                    data=packed(trials["phi"].to_numpy(np.float64)),
                    reference_frame="0 = facing the front wall, positive = rotated right",
                    unit="radians",
                    description="robot heading phi",
                    starting_time=float(centres[0]),
                    rate=1.0 / step_seconds,
                ),
                name="CompassDirection",
            )
        )
    if spikes is not None:
        _add_spikes(nwb, blocks, trials, times, step_seconds, spikes, max_rate_hz, units, packed)

    def write(tmp: Path) -> None:
        with warnings.catch_warnings():  # the temporary name does not end in .nwb; the file will
            warnings.filterwarnings(
                "ignore", message="The file path provided", category=UserWarning
            )
            with pynwb.NWBHDF5IO(str(tmp), "w") as io:
                io.write(nwb)

    return atomic_write_path(target, write)


def _column(values: pd.Series) -> np.ndarray:
    arr = values.to_numpy()
    return arr if arr.dtype.kind in "biuf" else arr.astype(str).astype(object)


def _table(cls: Any, name: str, description: str, frame: pd.DataFrame) -> Any:
    """An hdmf table (``DynamicTable`` or ``TimeIntervals``) of ``frame``, built column-wise."""
    data = {c: _column(frame[c]) for c in frame.columns}
    return cls.from_dataframe(
        pd.DataFrame(data),
        name=name,
        table_description=description,
        columns=[{"name": c, "description": describe_column(c)} for c in frame.columns],
    )


def _add_spikes(nwb, blocks, trials, times, step_seconds, rng, max_rate_hz, units, packed) -> None:
    """The Poisson readout of each block's HM rates (recognition: HM.r, performance: HM.r2)."""
    rows_all, rates_all = [], []
    for b, rec in enumerate(blocks):
        for c in rec.conditions:
            # the HM signal the pass ends with: recognition r, performance step 2
            probe = "HM.r" if c in RECOGNITION_CONDITIONS else "HM.r2"
            if (c, probe) not in rec.arrays:
                continue
            sel = np.flatnonzero(
                (trials["block"].to_numpy() == b) & (trials["condition"].to_numpy() == c)
            )
            rows_all.append(sel)
            rates_all.append(rec.arrays[(c, probe)].astype(np.float64) * max_rate_hz)
    if not rows_all:
        raise ValueError("the spike readout needs HM.r or HM.r2 in the recordings")
    rows = np.concatenate(rows_all)
    order = np.argsort(rows, kind="stable")
    trains = poisson_spikes(np.concatenate(rates_all)[order], times[rows[order]], step_seconds, rng)
    from hdmf.common import VectorData, VectorIndex

    lengths = np.array([len(t) for t in trains], dtype=np.int64)
    times_col = VectorData(
        name="spike_times",
        description="spike times (s) of the readout",
        data=packed(np.concatenate(trains)),
    )
    columns = [
        times_col,
        VectorIndex(name="spike_times_index", data=np.cumsum(lengths), target=times_col),
    ]
    if units is not None:
        meta = check_units(units, len(trains))
        columns += [
            VectorData(name=c, description=describe_column(c), data=_column(meta[c]))
            for c in meta.columns
            if c != "unit"
        ]
    nwb.units = require("pynwb").misc.Units(
        name="units",
        description=(
            f"Poisson spike readout of the HM (F5) rates: rate = {max_rate_hz:g} Hz x activation "
            "(HM.r in recognition, HM.r2 in performance conditions). The model has rates, not "
            "spikes: these trains are for spike-train tools only."
        ),
        resolution=SPIKE_RESOLUTION,
        id=list(range(len(trains))),
        columns=columns,
    )


def _block_metadata(recording: Recording) -> dict[str, Any]:
    """A block's :func:`recording_metadata` without the trial values (in the trials table)."""
    meta = recording_metadata(recording)
    meta["trials"] = {k: v for k, v in meta["trials"].items() if k != "values"}
    return meta
