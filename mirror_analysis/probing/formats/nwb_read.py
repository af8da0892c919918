"""Reading back the NWB files of :mod:`~mirror_analysis.probing.formats.nwb`: blocks, units.

:func:`read_nwb_parts` gives each recording (block) of a file as its
:class:`~mirror_analysis.probing.formats.export.RecordingParts`, from the ``notes`` and the trials
table and time series the writer laid out; :func:`mirror_analysis.probing.probes.read_nwb`
builds the recordings from them. :func:`read_units` gives the ``HM_units`` table. Needs the
``[nwb]`` extra (pynwb).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from mirror_analysis.probing.formats.export import (
    RecordingFileError,
    RecordingParts,
    check_metadata,
    require,
)
from mirror_analysis.probing.formats.nwb_descriptions import NOTES_FORMAT, series_name


def read_nwb_parts(path: str | os.PathLike[str]) -> list[RecordingParts]:
    """The parts of every recording (block) of an NWB file written by
    :func:`~mirror_analysis.probing.formats.nwb.write_nwb`, exactly (in block order;
    :func:`mirror_analysis.probing.probes.read_nwb` builds the recordings).

    Raises
    ------
    RecordingFileError
        The file is not HDF5/NWB, or was not written by
        :func:`~mirror_analysis.probing.formats.nwb.write_nwb`.
    """
    pynwb = require("pynwb")
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no NWB file at {p}")
    try:
        io = pynwb.NWBHDF5IO(str(p), "r")
        nwb = io.read()
    except Exception as exc:  # h5py / hdmf raise many kinds for a foreign file
        raise RecordingFileError(f"{p} cannot be read as an NWB file: {exc}") from exc
    with io:
        try:
            notes = json.loads(nwb.notes or "")
        except (TypeError, json.JSONDecodeError):
            notes = None
        if not isinstance(notes, dict) or notes.get("format") != NOTES_FORMAT:
            raise RecordingFileError(f"{p} is an NWB file but not one mirror-analysis wrote")
        step = float(notes["step_seconds"])
        trials = nwb.trials.to_dataframe()
        misc = nwb.processing["misc"]
        series = {}
        for name, ts in misc.data_interfaces.items():
            if not isinstance(ts, pynwb.TimeSeries):
                continue
            if ts.timestamps is not None:
                index = np.floor(np.asarray(ts.timestamps[:]) / step).astype(np.int64)
            else:
                k0 = math.floor(ts.starting_time / step)
                index = np.arange(k0, k0 + ts.data.shape[0])
            series[name] = (index, np.asarray(ts.data[:]))
        blocks = []
        block_col = trials["block"].to_numpy()
        cond_col = trials["condition"].to_numpy()
        for b, meta in enumerate(notes["blocks"]):
            meta = check_metadata(meta, p)
            rows_b = block_col == b
            conditions = list(dict.fromkeys(k[0] for k in meta["keys"]))
            first = np.flatnonzero(rows_b & (cond_col == conditions[0]))
            part = trials.iloc[first]
            values = {}
            for col in meta["trials"]["columns"]:
                source = part["teacher_action" if col == "action" else col].to_numpy()
                values[col] = source.tolist()
            meta = {**meta, "trials": {**meta["trials"], "values": values}}
            arrays = []
            for condition, probe in meta["keys"]:
                rows = np.flatnonzero(rows_b & (cond_col == condition))
                index, data = series[series_name(probe)]
                pos = np.searchsorted(index, rows)
                if pos.max(initial=-1) >= len(index) or not np.array_equal(index[pos], rows):
                    raise RecordingFileError(f"{p}: {probe} lacks steps of block {b} {condition}")
                arrays.append(data[pos].reshape(len(rows), -1))
            produced = {
                c: trials["produced_action"].to_numpy()[rows_b & (cond_col == c)]
                for c in meta["produced"]
            }
            blocks.append(RecordingParts(meta, arrays, produced))
    return blocks


def read_units(path: str | os.PathLike[str]) -> pd.DataFrame:
    """The ``HM_units`` table of an NWB file written by
    :func:`~mirror_analysis.probing.formats.nwb.write_nwb`."""
    pynwb = require("pynwb")
    with pynwb.NWBHDF5IO(str(path), "r") as io:
        nwb = io.read()
        return nwb.processing["misc"]["HM_units"].to_dataframe().reset_index(drop=True)
