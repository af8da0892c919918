"""Cache entries: a data file and its sidecar, used only if they check out, else computed.

An :class:`Entry` is where one artefact lives and its key, the hash of everything it is
computed from (:func:`key_of`); :func:`cached_frame` and :func:`cached_frames` read or
compute and store result tables, :func:`load_cached_model` and :func:`cached_model` the
trained models. A damaged or foreign entry is a warning and is computed again, never used.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

import mirror_analysis
from sim_bullet._cache import CacheEntryError, read_entry, sidecar_path, write_entry

log = logging.getLogger("mirror_analysis.reproduce")


def key_of(*parts: Any) -> str:
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


@dataclass(frozen=True)
class Entry:
    """One cache entry: where it lives, its key, and what its sidecar records.

    ``record`` names everything the entry was computed from: the code schemas, the package
    version and the content keys of its inputs; the key is the hash of all of it.
    """

    path: Path
    key: str
    record: dict[str, Any]

    @classmethod
    def make(cls, folder: Path, kind: str, name: str, suffix: str, **what: Any) -> Entry:
        record = {
            "kind": kind,
            "name": name,
            "package_version": mirror_analysis.__version__,
            **what,
        }
        record = json.loads(json.dumps(record, sort_keys=True, default=str))  # as stored
        key = key_of(record)
        return cls(folder / f"{name}-{key}{suffix}", key, {**record, "key": key})


def cached_frame(entry: Entry, compute: Callable[[], pd.DataFrame]) -> pd.DataFrame:
    """A cached table whose sidecar, checksum and columns check out, or compute and store it.

    A damaged or foreign entry is reported (a warning) and recomputed, never used.
    """
    if entry.path.exists() or sidecar_path(entry.path).exists():
        try:
            record = read_entry(entry.path, entry.key, entry.record)
            frame = pd.read_parquet(entry.path)
            if list(frame.columns) != record.get("columns") or len(frame) != record.get("rows"):
                raise CacheEntryError(
                    f"{entry.path.name} has columns {list(frame.columns)} and {len(frame)} rows,"
                    f" its sidecar {record.get('columns')} and {record.get('rows')}"
                )
            return frame
        except Exception as exc:
            log.warning("cached result %s is unusable (%s); recomputing it", entry.path, exc)
    frame = compute()
    record = {**entry.record, "columns": [str(c) for c in frame.columns], "rows": len(frame)}
    write_entry(entry.path, lambda p: frame.to_parquet(p, index=False), record)
    return frame


def cached_frames(
    entries: dict[str, Entry], compute: Callable[[], dict[str, pd.DataFrame]]
) -> dict[str, pd.DataFrame]:
    """Tables computed together by ``compute()`` (keyed like ``entries``), cached one by one.

    ``compute`` runs at most once, and only if some table is not in the cache yet.
    """
    memo: dict[str, pd.DataFrame] = {}

    def part(key: str) -> pd.DataFrame:
        if not memo:
            memo.update(compute())
        return memo[key]

    return {key: cached_frame(entry, lambda k=key: part(k)) for key, entry in entries.items()}


def load_cached_model(
    entry: Entry, cls: Any, *, config_hash: str, seed: int
) -> tuple[Any, str] | None:
    """The cached model of ``entry`` if it checks out, else None (and nothing is trained).

    The entry's sidecar and checksum must match; the model must load, be fitted, and carry the
    configuration hash and seed asked for. Anything else (an untrained network, another
    seed's model, a malformed file) is a warning, and None. Returns the model and its content
    key (the SHA-256 of its file).
    """
    if not (entry.path.exists() or sidecar_path(entry.path).exists()):
        return None
    try:
        record = read_entry(entry.path, entry.key, entry.record)
        model = cls.load(entry.path)
        problems = [
            f"{what} {found!r}, expected {want!r}"
            for what, found, want in (
                ("config hash", model.config.hash(), config_hash),
                ("seed", model.config.seed, seed),
                ("fitted", model.is_fitted_, True),
            )
            if found != want
        ]
        if problems:
            raise CacheEntryError("; ".join(problems))
        return model, record["sha256"]
    except Exception as exc:  # any failure to validate: retrain, never use
        log.warning("cached model %s is unusable (%s); retraining it", entry.path, exc)
        return None


def cached_model(
    entry: Entry, cls: Any, build: Callable[[], Any], *, config_hash: str, seed: int
) -> tuple[Any, str]:
    """A cached model checked against what it must be (:func:`load_cached_model`), or a
    newly built, trained and saved one. Returns the model and its content key."""
    found = load_cached_model(entry, cls, config_hash=config_hash, seed=seed)
    if found is not None:
        return found
    model = build()
    digest = write_entry(entry.path, model.save, entry.record)
    return model, digest
