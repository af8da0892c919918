"""What the cache folder holds: every item's kind and status, read from names and sidecars.

:func:`scan` lists every item of the folder, one row each (an entry is its data file and its
JSON sidecar): current or stale entries (another package version or other code schemas, see
:func:`analyses.common.code_schemas`), data files without a sidecar, sidecars without a data
file, invalid sidecars, the temporary files of atomic writes (:func:`parse_temporary`;
orphans when their writer is gone) and the items that are not the cache's. Nothing is read
beyond the sidecars and nothing is changed; ``mirror-analysis cache`` (:mod:`analyses.cache`)
reports and removes what it lists.
"""

from __future__ import annotations

import json
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

import mirror_analysis
from analyses.common import code_schemas
from mirror_analysis._cache_home import COMPILED_FOLDER
from sim_bullet._cache import package_version, resolve_cache_dir

#: The entry folders and the kind of entry each holds.
FOLDERS: dict[str, str] = {
    "demonstrations": "demonstrations",
    "docking": "docking",
    "models": "model",
    "results": "result",
}
MANIFEST = "manifest.json"
#: A temporary file older than this is an orphan whatever its writer's pid.
ORPHAN_AGE_S = 24 * 3600.0
#: A data file without a sidecar younger than this may be an entry being written (its
#: sidecar follows the data): kept, not pruned.
IN_PROGRESS_GRACE_S = 600.0
#: ``<name>-<hex key>.<parquet|npz|json>``: an entry's data file or sidecar.
_ENTRY_RE = re.compile(
    r"^(?P<name>[A-Za-z0-9_-]+)-(?P<key>[0-9a-f]{8,64})\.(?P<ext>parquet|npz|json)$"
)
#: check_cache's write probe (left behind if its process was killed between two calls).
_PROBE_RE = re.compile(r"^\.write-test-(?P<pid>\d+)$")
#: What ``prune`` removes, by status.
PRUNED = ("stale", "no-sidecar", "no-data", "invalid-sidecar", "orphan")
_NOT_OURS = "not part of the cache layout: never removed"
COLUMNS = ["path", "kind", "status", "reason", "schemas", "version", "files", "bytes", "prune"]


def _pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this machine (True when it cannot be told)."""
    if pid <= 0:  # never signal a process group
        return False
    if os.name == "nt":  # pragma: no cover - os.kill would terminate it; rely on the age
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (OverflowError, ValueError):
        return False
    except OSError:  # PermissionError: it exists, owned by another user
        return True
    return True


def parse_temporary(name: str) -> tuple[str, int | None] | None:
    """``(target, pid)`` of an atomic write's temporary file name, else None.

    ``.<target>.<pid>.<random>.tmp`` (pid None in the older ``.<target>.<random>.tmp``) and
    ``check_cache``'s ``.write-test-<pid>`` probe.
    """
    probe = _PROBE_RE.match(name)
    if probe:
        return ".write-test", int(probe["pid"])
    if not (name.startswith(".") and name.endswith(".tmp")):
        return None
    parts = name[1 : -len(".tmp")].rsplit(".", 2)
    if len(parts) == 3 and parts[1].isdigit():
        return parts[0], int(parts[1])
    if len(parts) >= 2 and parts[-1]:
        return ".".join(parts[:-1]), None
    return None


def _temporary_status(pid: int | None, age: float) -> tuple[str, str]:
    if age > ORPHAN_AGE_S:
        return "orphan", f"older than {ORPHAN_AGE_S / 3600:.0f} h"
    if pid is None:
        return "in-progress", "no writer pid recorded: kept until it is 24 h old"
    if _pid_alive(pid):
        return "in-progress", f"its writer (pid {pid}) is running"
    return "orphan", f"its writer (pid {pid}) is gone"


def _stale_reason(record: dict[str, Any]) -> str | None:
    """Why an entry (its sidecar record) is stale, or None when it is current."""
    # sim_bullet records ``version`` (the installed distribution's), the analyses
    # ``package_version`` (mirror_analysis.__version__): each is compared with its own.
    current_versions = {
        "version": package_version(),
        "package_version": mirror_analysis.__version__,
    }
    recorded = {k: record[k] for k in current_versions if k in record}
    if not recorded:
        return "no package version recorded"
    for field_name, value in recorded.items():
        if value != current_versions[field_name]:
            return f"package version {value} (current: {current_versions[field_name]})"
    schemas = record.get("schemas")
    if not isinstance(schemas, dict) or not schemas:
        return "no code schemas recorded (old layout)"
    current = code_schemas()
    changed = [
        f"{name} {value} (current: {current.get(name, 'none')})"
        for name, value in sorted(schemas.items())
        if current.get(name) != value
    ]
    return "schema " + ", ".join(changed) if changed else None


def _schemas_text(record: dict[str, Any] | None) -> str:
    schemas = record.get("schemas") if isinstance(record, dict) else None
    if not isinstance(schemas, dict):
        return ""
    return ",".join(f"{k}={v}" for k, v in sorted(schemas.items()))


def _version_text(record: dict[str, Any] | None) -> str:
    if not isinstance(record, dict):
        return ""
    return str(record.get("package_version", record.get("version", "")))


def _read_sidecar(side: Path, data: Path) -> tuple[dict[str, Any] | None, str | None]:
    """The sidecar's record, or None and why it is invalid."""
    try:
        record = json.loads(side.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, f"unreadable sidecar ({type(exc).__name__})"
    if not isinstance(record, dict):
        return None, "sidecar is not a JSON object"
    missing = [k for k in ("kind", "key", "sha256") if not record.get(k)]
    if missing:
        return None, f"sidecar lacks {', '.join(missing)}"
    if not data.stem.endswith(f"-{record['key']}"):
        return None, f"sidecar key {record['key']!r} does not match the file name"
    return record, None


@dataclass
class _Row:
    path: str
    kind: str
    status: str
    reason: str = ""
    schemas: str = ""
    version: str = ""
    files: tuple[str, ...] = ()
    bytes: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {**self.__dict__, "files": list(self.files), "prune": self.status in PRUNED}


def _size(path: Path) -> int:
    try:
        return path.lstat().st_size
    except OSError:
        return 0


def _age(path: Path, now: float) -> float:
    try:
        return now - path.lstat().st_mtime
    except OSError:
        return 0.0


def scan(
    cache_dir: str | os.PathLike[str] | None = None, *, now: float | None = None
) -> pd.DataFrame:
    """Every item of the cache folder, one row each (an entry is its data file and sidecar).

    Columns: ``path`` (relative to the cache), ``kind`` (demonstrations, docking, model,
    result, compiled, temporary, manifest or other), ``status`` (current, stale,
    no-sidecar, no-data, invalid-sidecar, orphan, in-progress, manifest or other),
    ``reason``, ``schemas`` and ``version`` (as recorded), ``files`` (relative paths),
    ``bytes`` and ``prune`` (whether :func:`prune` removes it). Nothing is read beyond
    the sidecars; nothing is changed.
    """
    root = resolve_cache_dir(cache_dir)
    now = time.time() if now is None else now
    rows: list[_Row] = []
    if not root.is_dir():
        return _frame(rows)
    for item in sorted(root.iterdir()):
        name = item.name
        if item.is_dir():
            if name in FOLDERS:
                rows.extend(_scan_folder(item, FOLDERS[name], now))
            elif name == COMPILED_FOLDER:
                rows.append(_compiled_row(item))
            else:
                rows.append(_Row(name, "other", "other", _NOT_OURS))
            continue
        if name == MANIFEST:
            rows.append(_Row(name, "manifest", "manifest", "", files=(name,), bytes=_size(item)))
            continue
        temp = parse_temporary(name)
        if temp is not None and (temp[0] in (MANIFEST, ".write-test")):
            status, reason = _temporary_status(temp[1], _age(item, now))
            rows.append(_Row(name, "temporary", status, reason, files=(name,), bytes=_size(item)))
            continue
        rows.append(_Row(name, "other", "other", _NOT_OURS, bytes=_size(item)))
    return _frame(rows)


def _compiled_row(folder: Path) -> _Row:
    """The compiled training loops (numba's cache, :mod:`mirror_analysis._cache_home`): one
    row for the folder, kept by ``prune`` (numba replaces what its source outdates) and
    removed by ``clear`` (the loops are compiled again when next needed)."""
    files = sorted(p for p in folder.rglob("*") if p.is_file() and not p.is_symlink())
    rel = tuple(str(p.relative_to(folder.parent)) for p in files)
    why = "compiled training loops (numba); compiled again when missing"
    return _Row(folder.name, "compiled", "current", why, files=rel, bytes=sum(map(_size, files)))


def _frame(rows: list[_Row]) -> pd.DataFrame:
    frame = pd.DataFrame([r.as_dict() for r in rows], columns=COLUMNS)
    return frame.astype({"bytes": "int64", "prune": "bool"})


def _scan_folder(folder: Path, kind: str, now: float) -> list[_Row]:
    rows: list[_Row] = []
    files = {p.name: p for p in folder.iterdir() if p.is_file()}
    others = sorted(p.name for p in folder.iterdir() if not p.is_file())
    claimed: set[str] = set()

    def rel(name: str) -> str:
        return f"{folder.name}/{name}"

    for name, path in sorted(files.items()):
        match = _ENTRY_RE.match(name)
        if match is None or match["ext"] == "json":
            continue
        side = path.with_suffix(".json")
        claimed.add(name)
        if side.name not in files:
            recent = _age(path, now) < IN_PROGRESS_GRACE_S
            rows.append(
                _Row(
                    rel(name),
                    kind,
                    "in-progress" if recent else "no-sidecar",
                    "no sidecar, written minutes ago: may be an entry being written"
                    if recent
                    else "data file without a sidecar (never used)",
                    files=(rel(name),),
                    bytes=_size(path),
                )
            )
            continue
        claimed.add(side.name)
        both = (rel(name), rel(side.name))
        size = _size(path) + _size(side)
        record, problem = _read_sidecar(side, path)
        if record is None:
            rows.append(_Row(rel(name), kind, "invalid-sidecar", problem or "", "", "", both, size))
            continue
        stale = _stale_reason(record)
        rows.append(
            _Row(
                rel(name),
                str(record.get("kind", kind)),
                "stale" if stale else "current",
                stale or "",
                _schemas_text(record),
                _version_text(record),
                both,
                size,
            )
        )
    for name, path in sorted(files.items()):
        if name in claimed:
            continue
        match = _ENTRY_RE.match(name)
        temp = parse_temporary(name)
        if match is not None and match["ext"] == "json":
            why = "sidecar without a data file"
            rows.append(
                _Row(rel(name), kind, "no-data", why, files=(rel(name),), bytes=_size(path))
            )
        elif temp is not None and temp[0] != ".write-test":
            status, reason = _temporary_status(temp[1], _age(path, now))
            one = (rel(name),)
            rows.append(_Row(rel(name), "temporary", status, reason, files=one, bytes=_size(path)))
        else:
            rows.append(_Row(rel(name), "other", "other", _NOT_OURS, bytes=_size(path)))
    rows.extend(_Row(rel(name), "other", "other", _NOT_OURS) for name in others)
    return rows
