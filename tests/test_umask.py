"""Atomic writes give their files the mode the umask asks for, and name their writer."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from mirror_analysis.model.modelfile import atomic_write_bytes
from sim_bullet._cache import atomic_write


def _write_both(folder: Path) -> tuple[Path, Path]:
    a, b = folder / "a.json", folder / "b.npz"
    atomic_write(a, lambda p: p.write_text("{}"))
    atomic_write_bytes(b, lambda fh: fh.write(b"bytes"))
    return a, b


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_written_files_follow_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        written = _write_both(tmp_path)
    finally:
        os.umask(old)
    for path in written:
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask, path.name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.npz"]  # no temporary


def test_umask_without_proc(tmp_path, monkeypatch):
    """Where /proc/self/status cannot be read, the umask is read by setting it back."""
    read_text = Path.read_text

    def no_proc(self, *args, **kwargs):
        if str(self) == "/proc/self/status":
            raise OSError("no /proc here")
        return read_text(self, *args, **kwargs)

    monkeypatch.setattr(Path, "read_text", no_proc)
    old = os.umask(0o027)
    try:
        written = _write_both(tmp_path)
        assert os.umask(0o027) == 0o027  # the umask is left as it was
    finally:
        os.umask(old)
    for path in written:
        assert stat.S_IMODE(path.stat().st_mode) == 0o640, path.name


def test_temporary_names_carry_the_pid(tmp_path):
    seen: list[str] = []
    atomic_write(tmp_path / "c.parquet", lambda p: seen.append(p.name) or p.write_text("x"))
    atomic_write_bytes(
        tmp_path / "d.npz", lambda fh: seen.extend(os.listdir(tmp_path)) or fh.write(b"x")
    )
    pid = os.getpid()
    assert seen[0].startswith(f".c.parquet.{pid}.") and seen[0].endswith(".tmp")
    assert any(n.startswith(f".d.npz.{pid}.") and n.endswith(".tmp") for n in seen[1:])
