"""Cache helpers: default directory, configuration hashing and atomic writes."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

CACHE_ENV = "MIRROR_ANALYSIS_CACHE"
#: Bumped whenever the demonstration table or the docking model changes meaning.
SCHEMA_VERSION = 1


def package_version() -> str:
    """Installed version of the project (``0+unknown`` when not installed)."""
    try:
        return metadata.version("mirror-analysis")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "0+unknown"


def default_cache_dir() -> Path:
    """``$MIRROR_ANALYSIS_CACHE`` if set, else ``~/.cache/mirror-analysis``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env).expanduser() if env else Path("~/.cache/mirror-analysis").expanduser()


def resolve_cache_dir(cache_dir: str | os.PathLike[str] | None) -> Path:
    """``cache_dir`` as a path, or the default when None."""
    return default_cache_dir() if cache_dir is None else Path(cache_dir).expanduser()


def config_hash(config: dict[str, Any]) -> str:
    """Stable SHA-256 (first 16 hex digits) of a JSON-serialisable configuration."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp)`` on a temporary file in ``path``'s directory, then ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        write(tmp_path)
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_json_atomic(path: Path, obj: dict[str, Any]) -> None:
    """Write ``obj`` as JSON atomically."""
    atomic_write(path, lambda p: p.write_text(json.dumps(obj, indent=1, sort_keys=True)))
