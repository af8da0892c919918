"""Recordings in the field's formats: xarray, Parquet read-back, and what the NWB files share.

A :class:`~mirror_analysis.probing.probes.Recording` leaves the toolkit as

- a long-form table (:meth:`~mirror_analysis.probing.probes.Recording.to_frame`, Parquet with
  :meth:`~mirror_analysis.probing.probes.Recording.to_parquet`, read back exactly by
  :meth:`~mirror_analysis.probing.probes.Recording.from_parquet` from the parts
  :func:`read_parquet_parts` reads);
- a labelled ``xarray.Dataset`` (:func:`to_xarray`);
- an NWB 2 file (:mod:`mirror_analysis.probing.formats.nwb`, read back by
  :mod:`mirror_analysis.probing.formats.nwb_read`), which pynapple, NWB Widgets and the DANDI
  tools open.

Formats beyond Parquet need the optional extra ``[nwb]`` (pynwb, pynapple, xarray): a
missing one raises :class:`MissingExtraError`, whose message is one line naming the extra.
Every format carries :func:`recording_metadata` (the trial table with its dtypes, the sheet
shapes, the perturbations), so reading a file back gives the recording bit for bit.

The formats are a layer below :mod:`mirror_analysis.probing.probes`: they take a recording by
duck typing (:func:`check_recording`) and their readers return a file's parts
(:class:`RecordingParts`), from which
:meth:`~mirror_analysis.probing.probes.Recording.from_metadata` builds the recording.
"""

from __future__ import annotations

import importlib
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pandas as pd

from mirror_analysis.model.encoding import ACTIONS
from mirror_analysis.model.perturb import Perturbation
from mirror_analysis.probing.conditions import INSTRUCTED_CONDITIONS

if TYPE_CHECKING:  # pragma: no cover
    from mirror_analysis.probing.probes import Recording

#: The format tag and schema version of :func:`recording_metadata`.
FORMAT = "mirror-analysis-recording"
SCHEMA_VERSION = 1
#: The optional extra that installs the field's formats.
EXTRA = "nwb"
#: The Parquet schema-metadata key of :meth:`~mirror_analysis.probing.probes.Recording.to_parquet`.
PARQUET_KEY = b"mirror_analysis.recording"
#: What the formats read of a recording: any object with these attributes is one.
RECORDING_ATTRIBUTES = (
    "seed",
    "trials",
    "arrays",
    "shapes",
    "produced",
    "perturbations",
    "conditions",
)


class MissingExtraError(ImportError):
    """An optional dependency of the field's formats is not installed."""


class RecordingFileError(ValueError):
    """A file that is not a readable recording of this package (foreign, corrupted, newer)."""


class RecordingParts(NamedTuple):
    """What a file gives back besides its checks: :func:`recording_metadata`, the arrays in the
    order of ``meta['keys']`` and the produced actions of each condition in ``meta['produced']``."""

    meta: dict[str, Any]
    arrays: list[np.ndarray]
    produced: dict[str, np.ndarray]


def missing_attributes(obj: object) -> list[str]:
    """The :data:`RECORDING_ATTRIBUTES` ``obj`` lacks (none: ``obj`` is a recording)."""
    return [name for name in RECORDING_ATTRIBUTES if not hasattr(obj, name)]


def check_recording(obj: object, expected: str = "a Recording") -> None:
    """Refuse ``obj`` with a ValueError naming what was ``expected`` and what ``obj`` lacks if
    it is not a recording."""
    missing = missing_attributes(obj)
    if missing:
        raise ValueError(
            f"expected {expected}; got {type(obj).__name__}, which lacks {', '.join(missing)}"
        )


def require(module: str) -> Any:
    """Import ``module`` of the ``[nwb]`` extra, or raise a one-line :class:`MissingExtraError`."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        top = module.split(".")[0]
        raise MissingExtraError(
            f"{top} is not installed; install the extra: pip install 'mirror-analysis[{EXTRA}]'"
        ) from exc


# -- what every format carries -----------------------------------------------------------------
def trials_to_json(trials: pd.DataFrame) -> dict[str, Any]:
    """The trial table as JSON-ready columns with their dtypes (floats keep every bit: JSON
    numbers are written with Python's shortest round-tripping repr)."""
    columns = {}
    for name in trials.columns:
        values = trials[name].to_numpy()
        if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
            raise ValueError(f"trial column {name!r} holds NaN or infinite values")
        columns[str(name)] = (
            values.tolist() if values.dtype.kind in "biuf" else list(map(str, values))
        )
    return {
        "columns": list(columns),
        "dtypes": [str(trials[c].dtype) for c in trials.columns],
        "values": columns,
    }


def trials_from_json(blob: dict[str, Any]) -> pd.DataFrame:
    """The trial table :func:`trials_to_json` gave, with its dtypes."""
    data = {
        c: pd.Series(blob["values"][c]).astype(d)
        for c, d in zip(blob["columns"], blob["dtypes"], strict=True)
    }
    return pd.DataFrame(data, columns=blob["columns"])


def perturbation_to_json(p: Perturbation) -> dict[str, Any]:
    value = p.value.tolist() if isinstance(p.value, np.ndarray) else float(p.value)
    blob = {"site": p.site, "mode": p.mode, "units": p.units.tolist(), "value": value}
    if p.rows is not None:  # a perturbation of some rows only
        blob["rows"] = p.rows.tolist()
    return blob


def perturbation_from_json(blob: dict[str, Any]) -> Perturbation:
    value = blob["value"]
    value = np.asarray(value, dtype=np.float64) if isinstance(value, list) else float(value)
    rows = blob.get("rows")
    return Perturbation(
        blob["site"],
        np.asarray(blob["units"], dtype=np.int64),
        blob["mode"],
        value,
        None if rows is None else np.asarray(rows, dtype=bool),
    )


def recording_metadata(recording: Recording) -> dict[str, Any]:
    """What a file needs besides the arrays to give ``recording`` back exactly."""
    return {
        "format": FORMAT,
        "schema_version": SCHEMA_VERSION,
        "package_version": package_version(),
        "seed": int(recording.seed),
        "keys": [list(k) for k in recording.arrays],
        "widths": [int(a.shape[1]) for a in recording.arrays.values()],
        "shapes": {k: list(v) for k, v in recording.shapes.items()},
        "produced": list(recording.produced),
        "perturbations": [perturbation_to_json(p) for p in recording.perturbations],
        "trials": trials_to_json(recording.trials),
    }


def check_metadata(meta: object, source: object) -> dict[str, Any]:
    """Refuse metadata of another format or of a newer schema, naming the file."""
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise RecordingFileError(
            f"{source} is not a mirror-analysis recording: format {found!r}, expected {FORMAT!r}"
        )
    version = meta.get("schema_version")
    if not isinstance(version, int) or not 1 <= version <= SCHEMA_VERSION:
        raise RecordingFileError(
            f"{source} has recording schema {version!r}; this version reads 1 .. "
            f"{SCHEMA_VERSION} (upgrade mirror-analysis for newer files)"
        )
    return meta


def check_target(path: str | os.PathLike[str], overwrite: bool) -> Path:
    """Refuse to replace an existing file unless ``overwrite``."""
    target = Path(path)
    if target.is_dir():
        raise ValueError(f"{target} is a folder; expected a file path")
    if target.exists() and not overwrite:
        raise FileExistsError(f"{target} exists; pass overwrite=True to replace it")
    return target


def package_version() -> str:
    """The version of mirror-analysis that writes a file."""
    from mirror_analysis._version import __version__

    return __version__


# -- Parquet -------------------------------------------------------------------------------------
def read_parquet_parts(path: str | os.PathLike[str]) -> RecordingParts:
    """The parts of the recording
    :meth:`~mirror_analysis.probing.probes.Recording.to_parquet` wrote, exactly.

    Raises
    ------
    RecordingFileError
        The file is not Parquet, or was not written by
        :meth:`~mirror_analysis.probing.probes.Recording.to_parquet`.
    """
    import pyarrow.parquet as pq

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no recording file at {p}")
    try:
        pf = pq.ParquetFile(p)
    except Exception as exc:  # pyarrow raises its own ArrowInvalid / OSError family
        raise RecordingFileError(f"{p} cannot be read as Parquet: {exc}") from exc
    raw = (pf.schema_arrow.metadata or {}).get(PARQUET_KEY)
    if raw is None:
        raise RecordingFileError(
            f"{p} is not a mirror-analysis recording: its Parquet schema has no "
            f"{PARQUET_KEY.decode()!r} metadata"
        )
    meta = check_metadata(json.loads(raw), p)
    n_steps = (
        len(meta["trials"]["values"][meta["trials"]["columns"][0]])
        if meta["trials"]["columns"]
        else 0
    )
    table = pf.read(columns=["value", "produced_action"])
    values = table.column("value").to_numpy()
    produced_col = table.column("produced_action")
    arrays, produced, start = [], {}, 0
    for (condition, _), width in zip(meta["keys"], meta["widths"], strict=True):
        stop = start + n_steps * width
        arrays.append(values[start:stop].reshape(n_steps, width))
        if condition in meta["produced"] and condition not in produced:
            first_unit = np.arange(start, stop, width)  # rows are step-major: unit 0 of each step
            produced[condition] = np.asarray(
                produced_col.take(first_unit).to_pylist(), dtype=object
            )
        start = stop
    if start != len(values):
        raise RecordingFileError(
            f"{p} holds {len(values)} values, expected {start} from its metadata"
        )
    return RecordingParts(meta, arrays, produced)


# -- xarray --------------------------------------------------------------------------------------
def check_units(units: pd.DataFrame | None, n_units: int) -> pd.DataFrame | None:
    """The per-unit metadata of the HM area: one row per unit ``0 .. n_units - 1``.

    ``units`` holds a ``unit`` column and any metadata columns (e.g. ``cls`` and the
    ``rf_<action>`` / ``in_motor_rf`` motor-field columns of
    :func:`mirror_analysis.probing.units.classes.classify_units`); columns ``seed``, ``definition``,
    ``row`` and ``col`` are dropped (the sheet position comes from the recording).
    """
    if units is None:
        return None
    if not isinstance(units, pd.DataFrame) or "unit" not in units:
        raise ValueError("units must be a DataFrame with a 'unit' column (one row per HM unit)")
    if "definition" in units and units["definition"].nunique() > 1:
        raise ValueError(
            f"units holds several classifications {sorted(units['definition'].unique())}; "
            "select one (e.g. definition == 'field')"
        )
    ids = units["unit"].to_numpy()
    if len(ids) != n_units or not np.array_equal(np.sort(ids), np.arange(n_units)):
        raise ValueError(
            f"units must list every HM unit 0 .. {n_units - 1} once, got {len(ids)} rows"
        )
    keep = [c for c in units.columns if c not in ("seed", "definition", "row", "col")]
    out = units[keep].sort_values("unit").reset_index(drop=True)
    for c in out.columns:
        if out[c].dtype == object or isinstance(out[c].dtype, pd.CategoricalDtype | pd.StringDtype):
            out[c] = out[c].astype(str)
    return out


#: The unit dimension of each probe: the HM probes share the HM sheet.
_UNIT_DIMS = {"HM.r": "HM_unit", "HM.r1": "HM_unit", "HM.r2": "HM_unit", "SOM.distance": "SOM_unit"}


def to_xarray(recording: Recording, units: pd.DataFrame | None = None) -> Any:
    """The recording as a labelled ``xarray.Dataset``.

    One variable per probe (``HM_r``, ``HM_r1``, ``HM_r2``, ``SOM_distance``, ...), dims
    ``(condition, sample, <area>_unit)``; NaN where the condition does not record that
    probe (``HM_r`` is recognition, ``HM_r1``/``HM_r2`` performance). ``sample`` is the
    trial row: a MultiIndex of ``episode`` (the trial) and ``step`` (within it), so
    ``ds.unstack('sample')`` gives ``(episode, step)`` arrays (NaN past an episode's end).
    Coordinates: ``seed``; per sample ``behaviour``, ``teacher_action``, ``x, y, phi`` (and
    the perceived ``vision_*``); per condition and sample ``instruction`` and
    ``produced_action`` (empty string where the condition has none); per unit its sheet
    ``row``/``col`` and, with ``units`` (see :func:`check_units`), e.g. its ``class`` and
    motor-field membership. Perturbations are in ``ds.attrs['perturbations']``.
    """
    xr = require("xarray")
    check_recording(recording)
    trials = recording.trials
    n = len(trials)
    conditions = recording.conditions
    probes = list(dict.fromkeys(p for _, p in recording.arrays))
    data_vars, coords = {}, {}
    for probe in probes:
        width = next(a.shape[1] for (c, q), a in recording.arrays.items() if q == probe)
        block = np.full((len(conditions), n, width), np.nan, dtype=np.float32)
        for i, c in enumerate(conditions):
            if (c, probe) in recording.arrays:
                block[i] = recording.arrays[(c, probe)]
        dim = _UNIT_DIMS.get(probe, f"{probe.replace('.', '_')}_unit")
        data_vars[probe.replace(".", "_")] = (("condition", "sample", dim), block)
        if dim in coords:
            continue
        cols = recording.shapes.get(probe, (1, width))[1]
        unit = np.arange(width)
        coords[dim] = unit
        coords[f"{dim}_row"] = (dim, unit // cols)
        coords[f"{dim}_col"] = (dim, unit % cols)
        if units is not None and probe.startswith("HM."):
            table = check_units(units, width)
            for col in table.columns:
                if col != "unit":
                    name = "class" if col == "cls" else col
                    coords[f"{dim}_{name}"] = (dim, table[col].to_numpy())
    sample = pd.MultiIndex.from_arrays(
        [trials["episode"].to_numpy(), trials["step"].to_numpy()], names=("episode", "step")
    )
    coords.update(xr.Coordinates.from_pandas_multiindex(sample, "sample"))
    coords["condition"] = conditions
    coords["seed"] = int(recording.seed)
    for col in trials.columns:
        if col in ("episode", "step"):
            continue
        name = "teacher_action" if col == "action" else col
        values = trials[col].to_numpy()
        coords[name] = ("sample", values.astype(str) if values.dtype.kind not in "biuf" else values)
    instruction = np.array(
        [
            trials["behaviour"].to_numpy(str) if c in INSTRUCTED_CONDITIONS else np.full(n, "")
            for c in conditions
        ]
    )
    produced = np.array(
        [
            np.asarray(recording.produced[c], dtype=str)
            if c in recording.produced
            else np.full(n, "")
            for c in conditions
        ]
    )
    coords["instruction"] = (("condition", "sample"), instruction)
    coords["produced_action"] = (("condition", "sample"), produced)
    attrs = {
        "description": "mirror-analysis recording of the HM (F5) and SOM (F6) areas",
        "perturbations": json.dumps([perturbation_to_json(p) for p in recording.perturbations]),
        "actions": list(ACTIONS),
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)
