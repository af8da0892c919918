"""Model files: ``.npz`` arrays plus JSON metadata with a schema version; never pickles.

The metadata travels inside the archive as a UTF-8 JSON member (``metadata``), so a model is
one file that cannot lose its description. Files are written atomically (a temporary file in
the same folder, then a rename) and read with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

SCHEMA_VERSION = 1
_META_KEY = "metadata"


class ModelFileError(ValueError):
    """A file that is not a readable model of this package (foreign, corrupted, too new)."""


def atomic_write_path(path: str | os.PathLike[str], write: Any) -> Path:
    """Call ``write(temporary_path)`` on a path beside ``path``, then rename it into place.

    For writers that open the file themselves (HDF5, NWB); ``path`` is untouched until the
    writer has finished, and the temporary file is removed if it fails.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    # ``.<name>.<pid>.<random>.tmp``: the pid tells an orphan (dead writer) from a live write.
    fd, tmp = tempfile.mkstemp(
        dir=target.parent, prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp"
    )
    os.close(fd)
    try:
        write(Path(tmp))
        with open(tmp, "rb") as fh:  # on disk before the rename makes it the target
            os.fsync(fh.fileno())
        try:  # mkstemp makes 0600: give the mode the umask asks for (read it, Linux, or swap it)
            umask = int(Path("/proc/self/status").read_text().split("Umask:")[1].split()[0], 8)
        except (OSError, IndexError, ValueError):
            umask = os.umask(0o077)
            os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def atomic_write_bytes(path: str | os.PathLike[str], write: Any) -> Path:
    """Call ``write(fileobj)`` on a temporary file beside ``path``, then rename it into place."""

    def write_file(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            write(fh)

    return atomic_write_path(path, write_file)


def write_model_file(
    path: str | os.PathLike[str], arrays: dict[str, np.ndarray], metadata: dict[str, Any]
) -> Path:
    """Write ``arrays`` and ``metadata`` (plus format and schema version) atomically."""
    if _META_KEY in arrays:
        raise ValueError(f"array name {_META_KEY!r} is reserved for the metadata")
    meta = {"schema_version": SCHEMA_VERSION, **metadata}
    blob = np.frombuffer(json.dumps(meta, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    return atomic_write_bytes(path, lambda fh: _write_npz(fh, {_META_KEY: blob, **arrays}))


def _write_npz(fh: Any, arrays: dict[str, np.ndarray]) -> None:
    """``numpy.savez`` with fixed member timestamps, so the same model gives the same bytes
    (and the same SHA-256, the content key of everything computed from it)."""
    with zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            with zf.open(info, mode="w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)


def read_model_file(
    path: str | os.PathLike[str], expected_format: str
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a model file, refusing foreign, truncated, corrupted or newer-schema files.

    Returns
    -------
    (arrays, metadata)
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no model file at {p}")
    try:
        with np.load(p, allow_pickle=False) as data:
            if _META_KEY not in data.files:
                raise ModelFileError(
                    f"{p} is not a mirror-analysis model file: it has no {_META_KEY!r} member "
                    f"(members: {sorted(data.files)[:8]})"
                )
            meta = json.loads(data[_META_KEY].tobytes().decode("utf-8"))
            arrays = {k: data[k] for k in data.files if k != _META_KEY}
    except ModelFileError:
        raise
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, KeyError) as exc:
        raise ModelFileError(
            f"{p} cannot be read as a mirror-analysis model file (truncated, corrupted or "
            f"not an .npz archive): {exc}"
        ) from exc
    if not isinstance(meta, dict) or meta.get("format") != expected_format:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise ModelFileError(f"{p} holds format {found!r}, expected {expected_format!r}")
    version = meta.get("schema_version")
    if not isinstance(version, int) or version < 1:
        raise ModelFileError(f"{p} has an invalid schema version {version!r}")
    if version > SCHEMA_VERSION:
        raise ModelFileError(
            f"{p} was written with schema version {version} (package "
            f"{meta.get('package_version', '?')}); this version reads schema <= "
            f"{SCHEMA_VERSION}: upgrade mirror-analysis"
        )
    return arrays, meta


def check_model_metadata(
    meta: Mapping[str, Any], source: object, counters: Sequence[str] = ()
) -> tuple[dict[str, Any], bool, dict[str, int]]:
    """The configuration, fitted flag and sample counters of a model file's metadata.

    Parameters
    ----------
    meta
        The metadata of :func:`mirror_analysis.model.modelfile.read_model_file`.
    source
        The file, named in the error messages.
    counters
        Keys of sample counters (absent: 0).

    Returns
    -------
    (config, is_fitted, counts)
        ``config`` a dict, ``is_fitted`` a bool (absent: ``False``), ``counts`` the
        non-negative integer of each of ``counters``.

    Raises
    ------
    ModelFileError
        If a value has the wrong type, naming the key, the value and what was expected.
    """
    if "config" not in meta:
        raise ModelFileError(f"{source} lacks the metadata 'config'")
    config = meta["config"]
    if not isinstance(config, dict):
        raise ModelFileError(
            f"{source}: metadata 'config' is {config!r:.80}; expected a JSON object"
        )
    fitted = meta.get("is_fitted", False)
    if not isinstance(fitted, bool):
        raise ModelFileError(
            f"{source}: metadata 'is_fitted' is {fitted!r:.80}; expected true or false"
        )
    counts = {}
    for key in counters:
        value = meta.get(key, 0)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ModelFileError(
                f"{source}: metadata {key!r} is {value!r:.80}; expected a non-negative integer"
            )
        counts[key] = value
    return config, fitted, counts
