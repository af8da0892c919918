"""The report: Markdown sections with PNG figures and CSV tables, every file written atomically."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis.model.modelfile import atomic_write_bytes
from mirror_analysis.plots import save_figure


def check_writable(out: Path, what: str = "the report", flag: str | None = None) -> Path:
    """Refuse a folder that cannot be created or written, before any work starts (by a real
    write: as root, permission bits refuse nothing, and read-only disks are only seen so).

    Raises
    ------
    PermissionError
        ``out`` cannot be created or written, or it (or a parent of it) is a file; the
        message names ``flag`` (the option that named the folder), if given.
    """
    out = Path(out)
    named = f"{flag} {out}" if flag else str(out)
    try:
        blocker = next((p for p in (out, *out.parents) if p.exists()), None)
    except OSError:  # a parent that cannot be searched: the write below says why
        blocker = None
    if blocker is not None and not blocker.is_dir():
        where = "that path" if blocker == out else str(blocker)
        raise PermissionError(
            f"cannot write {what} to {named}: {where} is a file; expected a folder"
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise PermissionError(f"cannot write {what} to {named}: {exc.strerror or exc}") from exc
    return out


def markdown_table(frame: pd.DataFrame, digits: int = 3) -> str:
    """A GitHub-flavoured Markdown table of ``frame`` (no index)."""

    def cell(v: Any) -> str:
        if isinstance(v, (float, np.floating)):
            if np.isnan(v):
                return ""
            if v != 0 and abs(v) < 0.5 * 10.0**-digits:  # e.g. p-values: 3e-05, not 0.000
                return f"{v:.2g}"
            return f"{v:.{digits}f}"
        return str(v).replace("|", "\\|")  # a bar inside a cell would end it

    head = "| " + " | ".join(map(str, frame.columns)) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    rows = ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([head, rule, *rows])


#: The files of the report itself (beside the sections' own ``<name>.md``).
INDEX_FILES = ("README.md", "summary.json")


def figure_and_table_files(out: Path) -> list[str]:
    """The files in ``out``'s ``figures/`` and ``tables/`` folders, relative to ``out``."""
    out = Path(out)
    return [
        f"{folder}/{p.name}"
        for folder in ("figures", "tables")
        if (out / folder).is_dir()
        for p in sorted((out / folder).iterdir())
    ]


def report_files(out: Path) -> list[Path]:
    """The paths a report owns in ``out`` besides its sections: the index, the summary and
    the figure and table folders' files."""
    out = Path(out)
    return [out / name for name in (*INDEX_FILES, *figure_and_table_files(out))]


def read_report_summary(out: Path) -> dict[str, Any] | None:
    """The ``summary.json`` of a report in ``out``, or None if there is none (or it is not
    a mirror-analysis report's summary)."""
    try:
        found = json.loads((Path(out) / "summary.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(found, dict) or not {"config_hash", "experiments"} <= set(found):
        return None
    return found


class Report:
    """Collects sections; figures go to ``figures/``, tables to ``tables/``.

    ``files`` lists, per section, the files (relative to the folder) it wrote, so that a
    later run can replace a report without leaving any of its files behind.
    """

    def __init__(self, out: Path) -> None:
        self.out = check_writable(Path(out))
        (self.out / "figures").mkdir(exist_ok=True)
        (self.out / "tables").mkdir(exist_ok=True)
        self.sections: list[tuple[str, str, str]] = []
        self.files: dict[str, list[str]] = {}
        self._pending: list[str] = []

    def figure(self, name: str, fig: Any, caption: str) -> str:
        save_figure(fig, self.out / "figures" / f"{name}.png")
        self._pending.append(f"figures/{name}.png")
        return f"![{caption}](figures/{name}.png)\n\n*{caption}*"

    def table(
        self,
        name: str,
        frame: pd.DataFrame,
        digits: int = 3,
        shown: pd.DataFrame | None = None,
    ) -> str:
        """Write ``frame`` as ``tables/<name>.csv``; return it (or ``shown``, a view of it
        for readers) as Markdown.

        The Markdown leaves out the columns without any value (with one seed: the
        intervals and the spread), which the CSV keeps, so the file's columns never depend
        on the number of seeds.
        """
        path = self.out / "tables" / f"{name}.csv"
        atomic_write_bytes(path, lambda fh: fh.write(frame.to_csv(index=False).encode()))
        self._pending.append(f"tables/{name}.csv")
        shown = frame if shown is None else shown
        shown = shown.loc[:, ~shown.isna().all()] if len(shown) else shown
        return markdown_table(shown, digits) + f"\n\n(`tables/{name}.csv`)"

    def section(self, name: str, title: str, body: str) -> None:
        text = f"## {title}\n\n{body.strip()}\n"
        atomic_write_bytes(self.out / f"{name}.md", lambda fh: fh.write(text.encode()))
        self.sections.append((name, title, text))
        self.files[name] = [*self._pending, f"{name}.md"]
        self._pending = []

    def remove(self, files: list[str]) -> None:
        """Delete files an earlier report wrote into this folder (paths relative to it)."""
        for rel in files:
            path = (self.out / rel).resolve()
            if self.out.resolve() not in path.parents:
                raise ValueError(f"refusing to remove {rel!r}: it lies outside {self.out}")
            path.unlink(missing_ok=True)

    def write_index(
        self,
        title: str,
        opening: str,
        summary: dict[str, Any],
        order: tuple[str, ...],
        closing: str = "",
    ) -> Path:
        """``README.md``: ``opening``, the sections in ``summary['experiments']`` (written now
        or by an earlier run into this folder) in ``order``, then ``closing``; and
        ``summary.json``."""
        texts = {name: text for name, _, text in self.sections}
        for name in summary.get("experiments", []):
            path = self.out / f"{name}.md"
            if name not in texts and path.exists():
                texts[name] = path.read_text()
        body = "\n".join(texts[name] for name in order if name in texts)
        parts = [f"# {title}", opening.strip(), body.strip(), closing.strip()]
        text = "\n\n".join(p for p in parts if p) + "\n"
        atomic_write_bytes(self.out / "README.md", lambda fh: fh.write(text.encode()))
        blob = json.dumps(summary, indent=2, sort_keys=True, default=str).encode()
        return atomic_write_bytes(self.out / "summary.json", lambda fh: fh.write(blob))
