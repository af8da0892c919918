"""``mirror-analysis cache``: info, prune and clear on a cache of real and fake entries."""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import mirror_analysis
from analyses import cache as cache_cmd
from analyses.common import RESULTS_SCHEMA, check_cache, code_schemas
from analyses.entries import Entry, cached_frame
from mirror_analysis import cli
from sim_bullet._cache import write_entry

DAY = 24 * 3600


def _toy_result() -> pd.DataFrame:
    return pd.DataFrame({"step": [0, 1, 2], "value": [0.5, 1.5, 2.5]})


def _result_entry(root: Path, name: str, schema: int = RESULTS_SCHEMA) -> Entry:
    return Entry.make(root / "results", "result", name, ".parquet", schemas={"results": schema})


def _npz(values: np.ndarray):
    def write(path: Path) -> None:
        with open(path, "wb") as fh:
            np.savez(fh, a=values)

    return write


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _aged(path: Path, seconds: float) -> Path:
    t = time.time() - seconds
    os.utime(path, (t, t))
    return path


def _record(root: Path) -> pd.DataFrame:
    """600 steps of demonstrations (the kinematic twin; a docking learner trained briefly:
    the real one takes minutes on a loaded machine, and only the cache matters here)."""
    from sim_bullet import DockingConfig, TeacherConfig, record_demonstrations

    teacher = TeacherConfig(docking=DockingConfig(n_steps=100_000))
    return record_demonstrations(
        600, seed=1, backend="twin", cache_dir=root, progress=False, teacher_config=teacher
    )


def _files(root: Path) -> dict[str, int]:
    return {str(p.relative_to(root)): p.stat().st_size for p in root.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def real_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cache with real current entries: demonstrations, the docking learner, a result
    table and a model file (built once; each test works on a copy)."""
    root = check_cache(tmp_path_factory.mktemp("cache") / "c")
    df = _record(root)
    assert len(df) == 600
    cached_frame(_result_entry(root, "toy"), _toy_result)
    current = code_schemas()
    model = Entry.make(
        root / "models",
        "model",
        "hierarchy",
        ".npz",
        schemas={k: current[k] for k in ("models", "model_file")},
    )
    write_entry(model.path, _npz(np.arange(4.0)), model.record)
    return root


@pytest.fixture
def cache(real_cache: Path, tmp_path: Path) -> dict[str, Path]:
    """A copy of the real cache plus stale entries, orphans and a live temporary file."""
    root = tmp_path / "cache"
    shutil.copytree(real_cache, root)  # copy2: modification times kept
    out: dict[str, Path] = {"root": root}
    # stale: a result of an older results schema, one of another package version
    old = _result_entry(root, "toy-old", RESULTS_SCHEMA - 1)
    cached_frame(old, _toy_result)
    out["stale_schema"] = old.path
    other = _result_entry(root, "toy-version")
    record = {**other.record, "package_version": "0.0.0"}
    write_entry(other.path, lambda p: _toy_result().to_parquet(p), record)
    out["stale_version"] = other.path
    # the old layout: a docking sidecar with no 'schemas'
    legacy = root / "docking" / "docking-0123456789abcdef.npz"
    write_entry(
        legacy,
        _npz(np.zeros(3)),
        {"kind": "docking", "key": "0123456789abcdef", "schema_version": 1, "version": "0.1.0"},
    )
    out["legacy"] = legacy
    # a data file without a sidecar (an old run's), a sidecar without data, a broken sidecar
    lone = root / "models" / "hierarchy-00000000000000000000.npz"
    _npz(np.ones(2))(lone)
    out["no_sidecar"] = _aged(lone, 3600)
    orphan_side = root / "results" / "gone-11111111111111111111.json"
    orphan_side.write_text(json.dumps({"kind": "result", "key": "11111111111111111111"}))
    out["no_data"] = orphan_side
    broken = root / "results" / "broken-22222222222222222222.parquet"
    _toy_result().to_parquet(broken)
    broken.with_suffix(".json").write_text("{not json")
    out["invalid"] = broken
    # temporary files: a dead writer's, a day-old one of a live pid, a live write
    dead = root / "results" / f".toy-abc.parquet.{_dead_pid()}.k3j4h5g6.tmp"
    dead.write_bytes(b"partial")
    out["tmp_dead"] = dead
    old_tmp = root / "models" / f".hierarchy-abc.npz.{os.getpid()}.q1w2e3r4.tmp"
    old_tmp.write_bytes(b"x" * 10)
    out["tmp_old"] = _aged(old_tmp, DAY + 60)
    live = root / "models" / f".hierarchy-def.npz.{os.getpid()}.zx8c7v6b.tmp"
    live.write_bytes(b"being written")
    out["tmp_live"] = live
    # something of the user's in the cache folder: never touched
    notes = root / "notes.txt"
    notes.write_text("mine")
    out["notes"] = notes
    return out


def _count(by_kind: pd.DataFrame, kind: str, status: str) -> int:
    rows = by_kind[(by_kind["kind"] == kind) & (by_kind["status"] == status)]
    return int(rows["entries"].sum())


def test_temporary_names_carry_the_writer_pid():
    from analyses import cache_scan as cache_cmd

    assert cache_cmd.parse_temporary(".demos-ab.parquet.123.k3j4h5g6.tmp") == (
        "demos-ab.parquet",
        123,
    )
    assert cache_cmd.parse_temporary(".demos-ab.parquet.k3j4h5g6.tmp") == ("demos-ab.parquet", None)
    assert cache_cmd.parse_temporary(".demos-ab.parquet.12345678.tmp") == (
        "demos-ab.parquet",
        None,
    )
    assert cache_cmd.parse_temporary(".write-test-42") == (".write-test", 42)
    assert cache_cmd.parse_temporary("demos-ab.parquet") is None
    assert cache_cmd._pid_alive(os.getpid()) and not cache_cmd._pid_alive(_dead_pid())
    assert not cache_cmd._pid_alive(0)  # never signal a process group


def test_info_counts_entries_by_kind_and_schema(cache, capsys):
    report = cache_cmd.info(cache["root"])
    assert report["manifest"] == "current"
    by_kind = report["by_kind"]
    assert _count(by_kind, "demonstrations", "current") == 1
    assert _count(by_kind, "docking", "current") == 1
    assert _count(by_kind, "docking", "stale") == 1  # the old layout
    assert _count(by_kind, "result", "current") == 1
    assert _count(by_kind, "result", "stale") == 2
    assert _count(by_kind, "model", "current") == 1
    by_schema = report["by_schema"]
    old = by_schema[by_schema["schemas"] == f"results={RESULTS_SCHEMA - 1}"]
    assert old[["kind", "status", "entries"]].values.tolist() == [["result", "stale", 1]]
    problems = report["problems"].set_index("path")
    rel = {k: str(p.relative_to(cache["root"])) for k, p in cache.items() if k != "root"}
    assert problems.loc[rel["no_sidecar"], "status"] == "no-sidecar"
    assert problems.loc[rel["no_data"], "status"] == "no-data"
    assert problems.loc[rel["invalid"], "status"] == "invalid-sidecar"
    assert problems.loc[rel["tmp_dead"], "status"] == "orphan"
    assert problems.loc[rel["tmp_old"], "status"] == "orphan"
    assert problems.loc[rel["tmp_live"], "status"] == "in-progress"
    assert problems.loc[rel["notes"], "status"] == "other"
    assert "package version 0.0.0" in problems.loc[rel["stale_version"], "reason"]
    assert "results" in problems.loc[rel["stale_schema"], "reason"]
    assert report["bytes"] == sum(_files(cache["root"]).values())

    assert cache_cmd.main(["info", "--cache-dir", str(cache["root"])]) == 0
    text = capsys.readouterr().out
    assert "demonstrations" in text and "orphan" in text and "notes.txt" in text
    assert cache_cmd.main(["info", "--cache-dir", str(cache["root"]), "--json"]) == 0
    parsed = json.loads(capsys.readouterr().out)
    assert parsed["manifest"] == "current" and len(parsed["items"]) == len(report["items"])


def test_dry_run_removes_nothing(cache, capsys):
    before = _files(cache["root"])
    listed = cache_cmd.prune(cache["root"], dry_run=True)
    assert not listed["removed"].any() and len(listed) == 8
    assert cache_cmd.main(["prune", "--cache-dir", str(cache["root"]), "--dry-run"]) == 0
    assert "would remove 8 item(s)" in capsys.readouterr().out
    assert _files(cache["root"]) == before


def test_prune_removes_stale_entries_and_orphans_only(cache, capsys, monkeypatch):
    root = cache["root"]
    before = _files(root)
    assert cli.main(["cache", "prune", "--cache-dir", str(root)]) == 0
    out = capsys.readouterr().out
    for key in ("stale_schema", "stale_version", "legacy", "no_sidecar", "invalid"):
        assert not cache[key].exists() and not cache[key].with_suffix(".json").exists(), key
    for key in ("no_data", "tmp_dead", "tmp_old"):
        assert not cache[key].exists(), key
    assert cache["tmp_live"].exists() and cache["notes"].exists()
    assert (root / "manifest.json").exists()
    after = _files(root)
    freed = sum(size for name, size in before.items() if name not in after)
    assert f"removed 8 item(s): {cache_cmd.human_bytes(freed)} freed" in out
    report = cache_cmd.info(root)
    assert set(report["problems"]["status"]) == {"in-progress", "other"}

    # the current entries are still served from the cache: nothing is recomputed
    import sim_bullet.demonstrations as demonstrations
    import sim_bullet.docking as docking

    def recompute(*args, **kwargs):
        raise AssertionError("recomputed a cached entry")

    monkeypatch.setattr(demonstrations, "generate", recompute)
    monkeypatch.setattr(docking, "train_docking", recompute)
    df = _record(root)
    assert len(df) == 600 and "sha256" in df.attrs
    frame = cached_frame(_result_entry(root, "toy"), recompute)
    pd.testing.assert_frame_equal(frame, _toy_result())
    assert _files(root) == after  # and nothing was rewritten either


def test_clear_refuses_a_folder_that_is_not_a_cache(tmp_path, capsys, monkeypatch):
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("years of work")
    (home / "results").mkdir()
    (home / "results" / "table-0123456789abcdef.parquet").write_bytes(b"mine too")
    before = _files(home)
    for action in (["clear", "--yes"], ["prune"]):
        assert cache_cmd.main([*action, "--cache-dir", str(home)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "not a mirror-analysis cache" in err
    assert _files(home) == before
    (home / "manifest.json").write_text(json.dumps({"format": "something-else"}))
    assert cache_cmd.main(["clear", "--yes", "--cache-dir", str(home)]) == 2
    assert "not a mirror-analysis cache" in capsys.readouterr().err
    assert (home / "thesis.tex").exists()


def test_clear_asks_first_and_refuses_without_a_terminal(cache, capsys, monkeypatch):
    before = _files(cache["root"])
    monkeypatch.setattr(sys, "stdin", io.StringIO("y\n"))  # not a TTY
    assert cache_cmd.main(["clear", "--cache-dir", str(cache["root"])]) == 2
    assert "--yes" in capsys.readouterr().err
    assert _files(cache["root"]) == before

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(sys, "stdin", Terminal("n\n"))
    assert cache_cmd.main(["clear", "--cache-dir", str(cache["root"])]) == 0
    assert "nothing removed" in capsys.readouterr().out
    assert _files(cache["root"]) == before


def test_clear_empties_a_cache(cache, capsys):
    root = cache["root"]
    cache["notes"].unlink()
    assert cache_cmd.main(["clear", "--yes", "--cache-dir", str(root)]) == 0
    out = capsys.readouterr().out
    assert "kept 1 item(s)" in out  # the write in progress
    assert [str(p.relative_to(root)) for p in root.rglob("*")] == [
        "models",
        f"models/{cache['tmp_live'].name}",
    ]
    cache["tmp_live"].unlink()
    (root / "models").rmdir()
    # a cache without a manifest but nothing else in it (e.g. created by sim_bullet alone)
    write_entry(
        root / "docking" / "docking-0123456789abcdef.npz",
        _npz(np.zeros(1)),
        {
            "kind": "docking",
            "key": "0123456789abcdef",
            "version": mirror_analysis.__version__,
        },
    )
    assert cache_cmd.main(["clear", "--yes", "--cache-dir", str(root)]) == 0
    assert list(root.iterdir()) == []


def test_compiled_loops_are_listed_kept_by_prune_and_removed_by_clear(tmp_path, capsys):
    """The cache folder's ``numba/`` (the compiled training loops) is the cache's own."""
    from mirror_analysis._cache_home import COMPILED_FOLDER

    root = check_cache(tmp_path / "cache")
    compiled = root / COMPILED_FOLDER / "model_0123"
    compiled.mkdir(parents=True)
    for name in ("kernels._hm_kernel-90.py311.nbi", "kernels._hm_kernel-90.py311.1.nbc"):
        (compiled / name).write_bytes(b"x" * 10)
    report = cache_cmd.info(root)
    rows = pd.DataFrame(report["items"]).set_index("path")
    assert rows.loc[COMPILED_FOLDER, ["kind", "status"]].tolist() == ["compiled", "current"]
    assert rows.loc[COMPILED_FOLDER, "bytes"] == 20 and not rows.loc[COMPILED_FOLDER, "prune"]
    assert cache_cmd.prune(root).empty and len(list(compiled.iterdir())) == 2
    assert cache_cmd.main(["clear", "--yes", "--cache-dir", str(root)]) == 0
    assert list(root.iterdir()) == []
