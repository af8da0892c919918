"""``mirror-analysis cache``: inspect, prune or clear the cache folder.

The cache (``--cache-dir``, default ``$MIRROR_ANALYSIS_CACHE`` or ``~/.cache/mirror-analysis``)
holds ``manifest.json`` and four folders of entries (``demonstrations/``, ``docking/``,
``models/``, ``results/``), each entry a data file plus a JSON sidecar (same stem, ``.json``)
recording its ``kind``, ``key``, ``sha256``, code ``schemas`` and package version. Atomic
writes leave ``.<name>.<pid>.<random>.tmp`` files behind when their process is killed. What the
folder holds is read by :func:`analyses.cache_scan.scan`.

* ``info``: size and number of entries by kind and by schema (current or stale), the
  orphaned temporary files and the entries without a valid sidecar.
* ``prune``: removes stale entries (another package version, other code schemas, or no
  schemas at all: the old layout), data files without a sidecar, sidecars without a data
  file, invalid sidecars and orphaned temporary files; ``--dry-run`` only lists them.
* ``clear``: empties the cache (asks first unless ``--yes``).

Only files of the cache's own layout are ever removed, and only in a folder that is a
mirror-analysis cache (our manifest, or nothing but cache files): a mistaken ``--cache-dir``
(e.g. the home folder) is refused with exit status 2.

A temporary file is an orphan when its writer's pid is not running *on this machine*, or
when it is older than 24 h; prune a cache shared by several machines (a Dask cluster on a
network file system) only while no job writes to it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from analyses.cli_checks import CACHE_DEFAULT, CommandParser, folder_argument, usage_error
from mirror_analysis._cache_home import COMPILED_FOLDER

if TYPE_CHECKING:
    import pandas as pd

# The cache's layout (analyses.cache_scan, analyses.common, which import pandas and the
# model) and sim_bullet (the physics engine) are imported when an action runs, not for the
# parser: ``--help`` answers at once.

PROG = "mirror-analysis cache"


class NotACacheError(ValueError):
    """A folder that is not a mirror-analysis cache (nothing in it is ever removed)."""


# ------------------------------------------------------------------------------ the folder
def manifest_status(cache_dir: str | os.PathLike[str] | None = None) -> str:
    """``current`` (our manifest, this layout), ``other-layout`` (ours, another layout
    schema), ``foreign`` (a manifest.json that is not ours) or ``missing``."""
    from analyses.cache_scan import MANIFEST
    from analyses.common import CACHE_FORMAT, CACHE_SCHEMA
    from sim_bullet._cache import resolve_cache_dir

    manifest = resolve_cache_dir(cache_dir) / MANIFEST
    if not manifest.exists():
        return "missing"
    try:
        found = json.loads(manifest.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return "foreign"
    if not isinstance(found, dict) or found.get("format") != CACHE_FORMAT:
        return "foreign"
    return "current" if found.get("schema") == CACHE_SCHEMA else "other-layout"


def check_cache_folder(
    cache_dir: str | os.PathLike[str] | None, frame: pd.DataFrame | None = None
) -> Path:
    """The cache folder, if it is one: our manifest, or nothing but cache files in it.

    Raises
    ------
    NotACacheError
        A file, a folder with a foreign manifest, or a folder holding other files and no
        manifest (e.g. the home folder).
    """
    from analyses.cache_scan import MANIFEST, scan
    from analyses.common import CACHE_FORMAT
    from sim_bullet._cache import resolve_cache_dir

    root = resolve_cache_dir(cache_dir)
    if root.exists() and not root.is_dir():
        raise NotACacheError(f"--cache-dir {root} is a file, not a mirror-analysis cache folder")
    if not root.exists():
        return root
    status = manifest_status(root)
    if status == "foreign":
        raise NotACacheError(
            f"{root} is not a mirror-analysis cache: its {MANIFEST} is not a {CACHE_FORMAT} "
            "manifest; nothing removed"
        )
    if status == "missing":
        frame = scan(root) if frame is None else frame
        other = frame[frame["status"] == "other"]
        if len(other):
            raise NotACacheError(
                f"{root} is not a mirror-analysis cache: no {MANIFEST} and {len(other)} "
                f"item(s) of another kind (e.g. {other['path'].iloc[0]}); nothing removed"
            )
    return root


def _remove(root: Path, frame: pd.DataFrame, *, dry_run: bool) -> pd.DataFrame:
    """Remove the files of every row of ``frame``; returns the rows with ``removed``."""
    out = frame.copy()
    removed, errors = [], []
    for files in out["files"]:
        error = ""
        if not dry_run:
            for rel in files:
                try:
                    (root / rel).unlink(missing_ok=True)
                except OSError as exc:
                    error = f"{rel}: {exc.strerror or exc}"
        removed.append(not dry_run and not error)
        errors.append(error)
    out["removed"] = removed
    out["error"] = errors
    return out


def prune(
    cache_dir: str | os.PathLike[str] | None = None,
    *,
    dry_run: bool = False,
    now: float | None = None,
) -> pd.DataFrame:
    """Remove (or, ``dry_run``, list) the stale entries, the data files without a sidecar,
    the sidecars without a data file, the invalid sidecars' entries and the orphaned
    temporary files; returns their rows (see :func:`scan`) with ``removed`` and ``error``.

    Raises
    ------
    NotACacheError
        ``cache_dir`` is not a mirror-analysis cache (see :func:`check_cache_folder`).
    """
    from analyses.cache_scan import scan

    frame = scan(cache_dir, now=now)
    root = check_cache_folder(cache_dir, frame)
    chosen = frame[frame["prune"]].reset_index(drop=True)
    return _remove(root, chosen, dry_run=dry_run)


def clear(
    cache_dir: str | os.PathLike[str] | None = None, *, now: float | None = None
) -> pd.DataFrame:
    """Remove every file of the cache (entries, temporary files of dead writers, the
    manifest); files that are not the cache's, and the temporary files of writes still in
    progress, are kept. Returns the rows removed (see :func:`scan`).

    Raises
    ------
    NotACacheError
        ``cache_dir`` is not a mirror-analysis cache (see :func:`check_cache_folder`).
    """
    from analyses.cache_scan import FOLDERS, scan

    frame = scan(cache_dir, now=now)
    root = check_cache_folder(cache_dir, frame)
    # the manifest last: an interrupted clear leaves a folder still known as a cache
    chosen = frame[~frame["status"].isin(("other", "in-progress"))]
    chosen = chosen.sort_values("kind", key=lambda k: k == "manifest", kind="stable")
    out = _remove(root, chosen.reset_index(drop=True), dry_run=False)
    compiled = root / COMPILED_FOLDER
    inner = [p for p in sorted(compiled.rglob("*"), reverse=True) if p.is_dir()]  # deepest first
    for folder in [*inner, compiled, *(root / f for f in FOLDERS)]:
        try:
            folder.rmdir()  # only if empty
        except OSError:
            pass
    return out


def info(
    cache_dir: str | os.PathLike[str] | None = None, *, now: float | None = None
) -> dict[str, Any]:
    """What the cache holds.

    Returns
    -------
    dict
        ``cache_dir``, ``manifest`` (see :func:`manifest_status`), ``bytes`` (all of it),
        ``by_kind`` (entries and bytes by kind and status), ``by_schema`` (by kind, recorded
        schemas and version, and status), ``problems`` (the rows that are not current
        entries: stale, without a valid sidecar, temporary, other) and ``items`` (every row
        of :func:`scan`).
    """
    import pandas as pd

    from analyses.cache_scan import FOLDERS, scan
    from sim_bullet._cache import resolve_cache_dir

    root = resolve_cache_dir(cache_dir)
    frame = scan(root, now=now)
    entries = frame[
        frame["kind"].isin(FOLDERS.values()) & frame["status"].isin(("current", "stale"))
    ]

    def grouped(keys: list[str], rows: pd.DataFrame) -> pd.DataFrame:
        if rows.empty:
            return pd.DataFrame(columns=[*keys, "entries", "bytes"])
        return (
            rows.groupby(keys, sort=True)
            .agg(entries=("path", "size"), bytes=("bytes", "sum"))
            .reset_index()
        )

    by_kind = grouped(["kind", "status"], frame[frame["kind"] != "manifest"])
    entries = entries.assign(schemas=entries["schemas"].replace("", "(none)"))
    by_schema = grouped(["kind", "schemas", "version", "status"], entries)
    problems = frame[~frame["status"].isin(("current", "manifest"))].reset_index(drop=True)
    return {
        "cache_dir": str(root),
        "exists": root.is_dir(),
        "manifest": manifest_status(root),
        "bytes": int(frame["bytes"].sum()) if len(frame) else 0,
        "prunable_bytes": int(frame.loc[frame["prune"], "bytes"].sum()) if len(frame) else 0,
        "by_kind": by_kind,
        "by_schema": by_schema,
        "problems": problems,
        "items": frame,
    }


# ------------------------------------------------------------------------------ printing
def human_bytes(n: int | float) -> str:
    """``1234567`` -> ``'1.2 MB'``."""
    n = float(n)
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if abs(n) < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"  # pragma: no cover


def _table(frame: pd.DataFrame, columns: list[str]) -> str:
    if frame.empty:
        return "  (none)"
    shown = frame[columns].copy()
    if "bytes" in shown:
        shown["bytes"] = shown["bytes"].map(human_bytes)
    return shown.to_string(index=False)


def _jsonable(value: Any) -> Any:
    import pandas as pd

    if isinstance(value, pd.DataFrame):
        return json.loads(value.to_json(orient="records"))
    return value


def _print_info(report: dict[str, Any]) -> None:
    print(f"cache {report['cache_dir']} (manifest: {report['manifest']})")
    if not report["exists"]:
        print("  (no such folder)")
        return
    total, prunable = human_bytes(report["bytes"]), human_bytes(report["prunable_bytes"])
    print(f"total {total}, of which prune would free {prunable}")
    print("\nby kind:")
    print(_table(report["by_kind"], ["kind", "status", "entries", "bytes"]))
    print("\nentries by schema:")
    print(_table(report["by_schema"], ["kind", "schemas", "version", "status", "entries", "bytes"]))
    problems = report["problems"]
    other = problems["status"] == "other"
    print("\nnot current (stale, without a valid sidecar, temporary):")
    print(_table(problems[~other], ["path", "status", "reason", "bytes"]))
    if other.any():
        names = ", ".join(problems.loc[other, "path"].head(5))
        print(f"\n{int(other.sum())} item(s) not of the cache layout, never removed: {names}")
        if report["manifest"] == "missing":
            print("(no manifest: this folder is not a mirror-analysis cache)")


def _print_removed(out: pd.DataFrame, *, dry_run: bool = False) -> None:
    verb = "would remove" if dry_run else "removed"
    for row in out.itertuples():
        why = f"{row.status}: {row.reason}" if row.reason else row.status
        failed = f"  FAILED: {row.error}" if row.error else ""
        print(f"{verb} {row.path} ({why}, {human_bytes(row.bytes)}){failed}")
    done = out if dry_run else out[out["removed"]]
    size = human_bytes(int(done["bytes"].sum()) if len(done) else 0)
    print(f"{verb} {len(done)} item(s): {size} {'would be ' if dry_run else ''}freed")


# ------------------------------------------------------------------------------ command
def build_parser() -> argparse.ArgumentParser:
    ap = CommandParser(
        prog=PROG,
        description="Inspect, prune or clear the cache folder of demonstrations, trained "
        "models and results ('mirror-analysis cache <action> --help' for each action).",
    )
    sub = ap.add_subparsers(dest="action", required=True, metavar="{info,prune,clear}")
    common = CommandParser(add_help=False)
    common.add_argument(
        "--cache-dir",
        type=folder_argument("--cache-dir"),
        metavar="DIR",
        help=f"cache folder (default: {CACHE_DEFAULT})",
    )
    actions = {
        "info": "size and entries by kind and schema, stale entries and orphaned files",
        "prune": "remove stale entries and orphaned files; keep the current entries",
        "clear": "remove every file of the cache (asks first); other files are kept",
    }
    parsers = {
        name: sub.add_parser(
            name, parents=[common], help=text, description=text[0].upper() + text[1:] + "."
        )
        for name, text in actions.items()
    }
    parsers["info"].add_argument("--json", action="store_true", help="print the report as JSON")
    parsers["prune"].add_argument(
        "--dry-run", action="store_true", help="list what would be removed, remove nothing"
    )
    parsers["clear"].add_argument(
        "--yes", action="store_true", help="do not ask for confirmation (needed without a terminal)"
    )
    return ap


def _confirm(root: Path, frame: pd.DataFrame) -> bool:
    size = human_bytes(frame["bytes"].sum() if len(frame) else 0)
    answer = input(f"remove {len(frame)} item(s) ({size}) from {root}? [y/N] ")
    return answer.strip().lower() in ("y", "yes")


def main(argv: list[str] | None = None) -> int:
    """Run ``info``, ``prune`` or ``clear``; exit status 2 (one line) for a refused folder,
    1 if a file could not be removed."""
    args = build_parser().parse_args(argv)
    from analyses.cache_scan import scan
    from sim_bullet._cache import resolve_cache_dir

    root = resolve_cache_dir(args.cache_dir)
    try:
        if args.action == "info":
            report = info(root)
            if args.json:
                print(json.dumps({k: _jsonable(v) for k, v in report.items()}, indent=1))
            else:
                _print_info(report)
            return 0
        if args.action == "prune":
            out = prune(root, dry_run=args.dry_run)
            _print_removed(out, dry_run=args.dry_run)
            return 1 if (out["error"] != "").any() else 0
        # clear
        frame = scan(root)
        check_cache_folder(root, frame)
        if not root.exists():
            print(f"no cache at {root}: nothing to clear")
            return 0
        removable = frame[~frame["status"].isin(("other", "in-progress"))]
        if removable.empty:
            print(f"the cache at {root} is empty: nothing to clear")
            return 0
        if not args.yes:
            if not sys.stdin.isatty():
                return usage_error(PROG, "clear needs --yes when standard input is not a terminal")
            if not _confirm(root, removable):
                print("nothing removed")
                return 0
        out = clear(root)
        _print_removed(out)
        kept = scan(root)
        if len(kept):
            print(f"kept {len(kept)} item(s): {', '.join(kept['path'].head(5))}")
        return 1 if (out["error"] != "").any() else 0
    except NotACacheError as exc:
        return usage_error(PROG, exc)


if __name__ == "__main__":
    raise SystemExit(main())
