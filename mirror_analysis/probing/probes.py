"""Recordings of the trained hierarchy, like electrode recordings of a cortex.

A :class:`Probe` names an area and a signal (Nengo style: probe targets are checked
against what each area can record). :func:`record` drives the network through trials
(episodes of demonstration steps) in any of the paper's conditions and the controls it
lacks (:mod:`mirror_analysis.probing.conditions`), and returns a :class:`Recording`:
read-only arrays for speed and a long-form pandas DataFrame (:data:`FRAME_COLUMNS`: ``seed,
area, signal, unit, row, col, condition, behaviour, instruction, teacher_action,
produced_action, x, y, phi, episode, step, value``) for analysis. A recording is written to
the field's formats and read back from them (:func:`read_nwb`) through the format modules
below this one (:mod:`mirror_analysis.probing.formats.export`,
:mod:`mirror_analysis.probing.formats.nwb`,
:mod:`mirror_analysis.probing.formats.nwb_read`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_table
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_motor, encode_vision, encode_word
from mirror_analysis.model.layout import N_PHONEME_FEATURES, N_PHONEME_ROWS
from mirror_analysis.model.network import MirrorNetwork
from mirror_analysis.model.perturb import Perturbation, Perturbed
from mirror_analysis.probing.conditions import (
    CONDITIONS,
    INSTRUCTED_CONDITIONS,
    PROBEABLE,
    RECOGNITION_CONDITIONS,
)
from mirror_analysis.probing.formats.export import (
    PARQUET_KEY,
    perturbation_from_json,
    read_parquet_parts,
    recording_metadata,
    to_xarray,
    trials_from_json,
)
from mirror_analysis.probing.formats.nwb import write_nwb
from mirror_analysis.probing.formats.nwb_read import read_nwb_parts

TRIAL_COLUMNS = ("episode", "step", "behaviour", "vision_x", "vision_y", "vision_phi", "action")
#: The columns of the long-form table (:meth:`Recording.to_frame`).
FRAME_COLUMNS = (
    "seed",
    "area",
    "signal",
    "unit",
    "row",
    "col",
    "condition",
    "behaviour",
    "instruction",
    "teacher_action",
    "produced_action",
    "x",
    "y",
    "phi",
    "episode",
    "step",
    "value",
)

_CATEGORICAL = (
    "area",
    "signal",
    "condition",
    "behaviour",
    "instruction",
    "teacher_action",
    "produced_action",
)


@dataclass(frozen=True)
class Probe:
    """One recording target: ``area`` ('HM', 'SOM', 'language', 'motor') and ``signal``."""

    area: str
    signal: str

    def check(self, condition: str) -> None:
        """Refuse a target the condition cannot record, listing the valid ones."""
        if condition not in PROBEABLE:
            raise ValueError(f"unknown condition {condition!r}; expected one of {CONDITIONS}")
        valid = PROBEABLE[condition]
        if (self.area, self.signal) not in valid:
            names = ", ".join(f"{a}.{s}" for a, s in valid)
            raise ValueError(
                f"probe {self.area}.{self.signal} cannot record in condition {condition!r}; "
                f"valid targets: {names}"
            )

    @property
    def name(self) -> str:
        return f"{self.area}.{self.signal}"


def condition_inputs(
    net: MirrorNetwork, trials: pd.DataFrame, condition: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The vision, motor and language codes of ``trials`` in ``condition`` (silenced inputs
    are zeros)."""
    n = len(trials)
    lay, codes = net.layout, net.config.codes
    vision = encode_vision(
        trials["vision_x"].to_numpy(float),
        trials["vision_y"].to_numpy(float),
        trials["vision_phi"].to_numpy(float),
        codes,
    )
    if condition in ("motor_only", "language_only", "null"):
        vision = np.zeros((n, lay.n_vision))
    motor = encode_motor(list(trials["action"]), codes)
    if condition not in ("observation", "motor_only"):
        motor = np.zeros((n, lay.n_motor))
    language = encode_word(list(trials["behaviour"]), codes)
    if condition not in INSTRUCTED_CONDITIONS:
        language = np.zeros((n, lay.n_language))
    return vision, motor, language


def _signals(
    net: MirrorNetwork | Perturbed, trials: pd.DataFrame, condition: str
) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    """The recordable signals of ``condition`` and the actions the network produced (None
    in a recognition pass, which produces none)."""
    base = net.net if isinstance(net, Perturbed) else net
    vision, motor, language = condition_inputs(base, trials, condition)
    produced = None
    if condition in RECOGNITION_CONDITIONS:
        rec = net.recognise(vision, motor)
        values = (rec.hm_r, rec.som_distance, rec.som_winner, rec.language)
    else:
        perf = net.perform(vision, language)
        values = (perf.hm_r1, perf.som_distance, perf.som_winner, perf.hm_r2, perf.motor)
        produced = np.asarray(perf.action, dtype=object).reshape(len(trials))
    values = (*values, vision, motor, language)
    out = {f"{a}.{s}": v for (a, s), v in zip(PROBEABLE[condition], values, strict=True)}
    arrays = {k: np.asarray(v, dtype=np.float32).reshape(len(trials), -1) for k, v in out.items()}
    return arrays, produced


@dataclass
class Recording:
    """What :func:`record` measured: arrays ``(condition, probe) -> (n_steps, n_units)``,
    per performance condition the action the network produced at each step (``produced``),
    and the perturbations the recorded network was under (empty for the intact network).

    The field's formats: :meth:`to_frame` (long-form pandas), :meth:`to_parquet` /
    :meth:`from_parquet`, :meth:`to_xarray`, :meth:`to_nwb` / :meth:`from_nwb` (the last
    two need the ``[nwb]`` extra; :mod:`mirror_analysis.probing.formats.export`,
    :mod:`mirror_analysis.probing.formats.nwb`, :mod:`mirror_analysis.probing.formats.nwb_read`).
    """

    seed: int
    trials: pd.DataFrame
    arrays: dict[tuple[str, str], np.ndarray] = field(default_factory=dict)
    shapes: dict[str, tuple[int, int]] = field(default_factory=dict)
    produced: dict[str, np.ndarray] = field(default_factory=dict)
    perturbations: tuple[Perturbation, ...] = ()

    @classmethod
    def from_metadata(
        cls, meta: dict[str, Any], arrays: list[np.ndarray], produced: dict[str, np.ndarray]
    ) -> Recording:
        """Assemble a read-only recording from a file's metadata
        (:func:`~mirror_analysis.probing.formats.export.recording_metadata`) and arrays (in the
        order
        of ``meta['keys']``): the :class:`~mirror_analysis.probing.formats.export.RecordingParts` a
        reader gives."""
        rec = cls(
            seed=int(meta["seed"]),
            trials=trials_from_json(meta["trials"]),
            shapes={k: (int(v[0]), int(v[1])) for k, v in meta["shapes"].items()},
            perturbations=tuple(perturbation_from_json(p) for p in meta["perturbations"]),
        )
        for key, arr in zip(meta["keys"], arrays, strict=True):
            arr = np.ascontiguousarray(arr, dtype=np.float32)
            arr.setflags(write=False)
            rec.arrays[(key[0], key[1])] = arr
        for condition in meta["produced"]:
            out = np.asarray(produced[condition], dtype=object)
            out.setflags(write=False)
            rec.produced[condition] = out
        return rec

    @property
    def conditions(self) -> list[str]:
        """The recorded conditions, in the order they were recorded."""
        return list(dict.fromkeys(c for c, _ in self.arrays))

    def to_frame(self, keys: Iterable[tuple[str, str]] | None = None) -> pd.DataFrame:
        """The long-form table of the chosen (condition, probe) arrays (default: all).

        Columns :data:`FRAME_COLUMNS`: ``behaviour`` is the behaviour the trial's step comes
        from; ``instruction`` the word given as input (missing where the condition gives
        none); ``teacher_action`` the teacher's action at that step (the observed motor
        command where the condition feeds it in); ``produced_action`` the network's action
        in that condition (missing in a recognition pass); ``x, y, phi`` the robot's state at
        the step (missing if the trials lack those columns).
        """
        parts = [self._long(c, p) for c, p in (keys or self.arrays)]
        return pd.concat(parts, ignore_index=True)

    def _long(self, condition: str, probe: str, categorical: bool = True) -> pd.DataFrame:
        data = self.arrays[(condition, probe)]
        n_steps, n_units = data.shape
        cols = self.shapes.get(probe, (1, n_units))[1]
        unit = np.tile(np.arange(n_units), n_steps)
        area, signal = probe.split(".")
        t = self.trials

        def per_step(values: np.ndarray) -> np.ndarray:
            return np.repeat(np.asarray(values), n_units)

        missing = np.full(n_steps, None, dtype=object)
        instruction = t["behaviour"].to_numpy() if condition in INSTRUCTED_CONDITIONS else missing
        produced = self.produced.get(condition, missing)
        pose = {
            c: t[c].to_numpy(np.float64) if c in t else np.full(n_steps, np.nan)
            for c in ("x", "y", "phi")
        }
        frame = pd.DataFrame(
            {
                "seed": np.int32(self.seed),
                "area": area,
                "signal": signal,
                "unit": unit.astype(np.int32),
                "row": (unit // cols).astype(np.int16),
                "col": (unit % cols).astype(np.int16),
                "condition": condition,
                "behaviour": per_step(t["behaviour"].to_numpy()),
                "instruction": per_step(instruction),
                "teacher_action": per_step(t["action"].to_numpy()),
                "produced_action": per_step(produced),
                **{c: per_step(v) for c, v in pose.items()},
                "episode": per_step(t["episode"].to_numpy()).astype(np.int32),
                "step": per_step(t["step"].to_numpy()).astype(np.int32),
                "value": data.ravel(),
            }
        )
        if categorical:
            for col in _CATEGORICAL:
                frame[col] = frame[col].astype("category")
        return frame

    def to_parquet(self, path: str | os.PathLike[str]) -> None:
        """Stream the long-form table to Parquet, one (condition, probe) block at a time.

        The file's schema metadata carries what the table cannot (the trial table, the sheet
        shapes, the perturbations), so :meth:`from_parquet` gives the recording back exactly.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        from mirror_analysis.model.modelfile import atomic_write_bytes

        meta = {PARQUET_KEY: json.dumps(recording_metadata(self)).encode()}

        def write(fh) -> None:
            writer, schema = None, None
            for key in self.arrays:
                block = self._long(*key, categorical=False)
                table = pa.Table.from_pandas(block, preserve_index=False)
                if schema is None:  # a column missing in the first block (None) is text
                    fields = [
                        pa.field(f.name, pa.large_string()) if pa.types.is_null(f.type) else f
                        for f in table.schema
                    ]
                    schema = pa.schema(fields, metadata={**table.schema.metadata, **meta})
                    writer = pq.ParquetWriter(fh, schema)
                writer.write_table(table.cast(schema))
            if writer is not None:
                writer.close()

        atomic_write_bytes(path, write)

    @classmethod
    def from_parquet(cls, path: str | os.PathLike[str]) -> Recording:
        """The recording :meth:`to_parquet` wrote, exactly (refuses other Parquet files with a
        :class:`~mirror_analysis.probing.formats.export.RecordingFileError`)."""
        return cls.from_metadata(*read_parquet_parts(path))

    def to_xarray(self, units: pd.DataFrame | None = None) -> Any:
        """A labelled ``xarray.Dataset``; see
        :func:`~mirror_analysis.probing.formats.export.to_xarray`."""
        return to_xarray(self, units=units)

    def to_nwb(self, path: str | os.PathLike[str], **options: Any) -> Path:
        """One NWB 2 file of this recording; see
        :func:`~mirror_analysis.probing.formats.nwb.write_nwb`."""
        return write_nwb([self], path, **options)

    @classmethod
    def from_nwb(cls, path: str | os.PathLike[str], block: int = 0) -> Recording:
        """Recording ``block`` of an NWB file written by :meth:`to_nwb` (or
        :func:`mirror_analysis.probing.formats.nwb.write_nwb`), exactly as it was written."""
        blocks = read_nwb(path)
        if not 0 <= block < len(blocks):
            raise ValueError(f"block {block!r} is not in {path}: it holds {len(blocks)} block(s)")
        return blocks[block]


def read_nwb(path: str | os.PathLike[str]) -> list[Recording]:
    """Every recording (block) of an NWB file written by
    :func:`~mirror_analysis.probing.formats.nwb.write_nwb`, exactly.

    Raises
    ------
    RecordingFileError
        The file is not HDF5/NWB, or was not written by
        :func:`~mirror_analysis.probing.formats.nwb.write_nwb`
        (:class:`~mirror_analysis.probing.formats.export.RecordingFileError`).
    """
    return [Recording.from_metadata(*parts) for parts in read_nwb_parts(path)]


def record(
    net: MirrorNetwork | Perturbed,
    trials: pd.DataFrame,
    conditions: Sequence[str] = CONDITIONS,
    probes: Sequence[Probe] | None = None,
    *,
    seed: int = 0,
) -> Recording:
    """Record ``probes`` (default: everything each condition offers) over ``trials``.

    ``trials`` has one row per step: ``episode, step, behaviour, vision_x, vision_y,
    vision_phi, action`` (the demonstration schema; its ``x, y, phi``, when present, enter
    the long-form table); ``seed`` labels the subject. A :class:`~mirror_analysis.model.perturb.
    Perturbed` network is recorded under its perturbations, which the recording keeps.
    """
    check_table(trials, TRIAL_COLUMNS, "trials")
    for col, choices in (("behaviour", WORDS), ("action", ACTIONS)):
        bad = set(trials[col].astype(str)) - set(choices)
        if bad:
            raise ValueError(f"unknown {col} {sorted(bad)}; expected one of {choices}")
    conditions = list(conditions)
    if not conditions:
        raise ValueError(f"no condition given; expected some of {CONDITIONS}")
    for c in conditions:
        if c not in CONDITIONS:
            raise ValueError(f"unknown condition {c!r}; expected one of {CONDITIONS}")
    perturbations = tuple(net.perturbations) if isinstance(net, Perturbed) else ()
    base = net.net if isinstance(net, Perturbed) else net
    hm, som = base.hm.grid_shape, base.som.grid_shape
    shapes = {
        "HM.r": hm,
        "HM.r1": hm,
        "HM.r2": hm,
        "SOM.distance": som,
        "SOM.winner": (1, 1),
        "language.top_down": (N_PHONEME_ROWS, N_PHONEME_FEATURES),
        "motor.output": (1, 4),
        "input.vision": (1, base.layout.n_vision),
        "input.motor": (1, base.layout.n_motor),
        "input.language": (N_PHONEME_ROWS, N_PHONEME_FEATURES),
    }
    out = Recording(
        seed=seed,
        trials=trials.reset_index(drop=True),
        shapes=shapes,
        perturbations=perturbations,
    )
    for condition in conditions:
        wanted = [Probe(a, s) for a, s in PROBEABLE[condition]] if probes is None else probes
        for p in wanted:
            p.check(condition)
        signals, produced = _signals(net, out.trials, condition)
        if produced is not None:
            produced.setflags(write=False)
            out.produced[condition] = produced
        for p in wanted:
            arr = signals[p.name]
            arr.setflags(write=False)
            out.arrays[(condition, p.name)] = arr
    return out
