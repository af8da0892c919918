"""Fault cases of the cache and the report folder: nothing stale, damaged or foreign is used.

Every test here would fail on a cache that keyed results by the configuration only (not by
the content of the models and demonstrations they came from), kept no checksum of result and
model files, did not check cached models, or let a report be written over any folder.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_reproduce_config

import sim_bullet.demonstrations as demonstrations
from analyses import cli_checks, common, pipeline, table1
from analyses.common import ReproduceConfig
from analyses.entries import Entry, cached_frame, cached_model
from analyses.subjects import Subject
from mirror_analysis import MirrorNetwork, NetworkConfig
from mirror_analysis.model.modelfile import write_model_file
from sim_bullet._cache import read_entry, sidecar_path, write_entry

REPO = Path(__file__).resolve().parents[1]


def tiny_config() -> ReproduceConfig:
    """The tests' tiny reproduction, with fewer steps (each test records and trains anew)."""
    return dataclasses.replace(
        tiny_reproduce_config(), demo_steps=1500, test_steps=400, table1_steps=20
    )


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory: pytest.TempPathFactory, _isolated_cache: Path) -> Path:
    """A cache holding the docking learner, one subject's demonstrations, hierarchy and
    Table 1 (copied by each test; the docking learner comes from the session's cache, so it
    trains at most once per test session)."""
    from sim_bullet import load_or_train_docking

    load_or_train_docking(cache_dir=_isolated_cache)
    root = common.check_cache(tmp_path_factory.mktemp("warm") / "cache")
    shutil.copytree(_isolated_cache / "docking", root / "docking")
    table1.per_seed(Subject(tiny_config(), 0, root))
    return root


@pytest.fixture
def cache(warm_cache: Path, tmp_path: Path) -> Path:
    common.teacher_for.cache_clear()
    copy = tmp_path / "cache"
    shutil.copytree(warm_cache, copy)
    yield copy
    common.teacher_for.cache_clear()


def contents(cache: Path, folder: str) -> dict[str, str]:
    """Data file name -> SHA-256 of every entry in one folder of the cache."""
    return {
        p.name: read_entry(p, p.stem.rsplit("-", 1)[1])["sha256"]
        for p in sorted((cache / folder).glob("*"))
        if p.suffix != ".json"
    }


def run_table1(cache: Path) -> dict[str, pd.DataFrame]:
    return table1.per_seed(Subject(tiny_config(), 0, cache))


# -- 1. a change anywhere upstream recomputes everything downstream, and nothing else -----
def test_a_second_run_recomputes_nothing(cache):
    before = {p: p.stat().st_mtime_ns for p in cache.rglob("*") if p.is_file()}
    run_table1(cache)
    assert {p: p.stat().st_mtime_ns for p in cache.rglob("*") if p.is_file()} == before


def test_a_results_schema_bump_recomputes_results_only(cache, monkeypatch):
    models, results = contents(cache, "models"), contents(cache, "results")
    monkeypatch.setattr(common, "RESULTS_SCHEMA", common.RESULTS_SCHEMA + 1)
    run_table1(cache)
    assert contents(cache, "models") == models
    assert set(contents(cache, "results")) > set(results)  # new entries beside the old


def test_a_changed_model_recomputes_its_results(cache, monkeypatch):
    models, results = contents(cache, "models"), contents(cache, "results")
    fit_som = MirrorNetwork.fit_som  # the hierarchy's last stage

    def changed_fit(self, *args, **kwargs):  # new arithmetic: other weights
        fit_som(self, *args, **kwargs)
        self.som.W[...] = np.roll(self.som.W, 1, axis=1)
        return self

    monkeypatch.setattr(MirrorNetwork, "fit_som", changed_fit)
    monkeypatch.setattr(common, "MODELS_SCHEMA", common.MODELS_SCHEMA + 1)
    run_table1(cache)
    (new_model,) = set(contents(cache, "models")) - set(models)
    new_results = set(contents(cache, "results")) - set(results)
    assert {n.split("-")[0] for n in new_results} == {"table1"}  # table1 and its states
    for name in new_results:  # computed from the new model, not served from the old
        record = json.loads((cache / "results" / name).with_suffix(".json").read_text())
        assert record["inputs"]["hierarchy"] == contents(cache, "models")[new_model]


def test_a_models_schema_bump_with_identical_weights_reuses_the_results(cache, monkeypatch):
    # content keys: the retrained model has the same bytes, so its results stay valid
    results = contents(cache, "results")
    monkeypatch.setattr(common, "MODELS_SCHEMA", common.MODELS_SCHEMA + 1)
    run_table1(cache)
    models = contents(cache, "models")
    assert len(models) == 2 and len(set(models.values())) == 1
    assert contents(cache, "results") == results


@pytest.mark.parametrize("schema", ["SCHEMA_VERSION", "TEACHER_SCHEMA", "DOCKING_SCHEMA"])
def test_a_sim_bullet_teacher_or_docking_schema_bump_recomputes_everything_downstream(
    cache, monkeypatch, schema
):
    demos, models = contents(cache, "demonstrations"), contents(cache, "models")
    results = contents(cache, "results")
    monkeypatch.setattr(demonstrations, schema, getattr(demonstrations, schema) + 1)
    run_table1(cache)
    assert set(contents(cache, "demonstrations")) > set(demos)
    assert set(contents(cache, "models")) > set(models)
    assert set(contents(cache, "results")) > set(results)


def test_a_changed_docking_policy_records_the_demonstrations_again(cache):
    demos, results = contents(cache, "demonstrations"), contents(cache, "results")
    (npz,) = (cache / "docking").glob("*.npz")
    record = json.loads(sidecar_path(npz).read_text())
    with np.load(npz) as z:
        actor, critic = z["actor"], z["critic"]

    def write(path: Path) -> None:  # another learner, validly stored at the same key
        with open(path, "wb") as fh:
            np.savez(fh, actor=actor[::-1].copy(), critic=critic)

    write_entry(npz, write, {k: v for k, v in record.items() if k != "sha256"})
    run_table1(cache)
    assert set(contents(cache, "demonstrations")) > set(demos)
    assert set(contents(cache, "results")) > set(results)


def test_a_teacher_configuration_change_is_keyed(tmp_path):
    from sim_bullet import DemonstrationConfig, TeacherConfig

    base = DemonstrationConfig(n_steps=10, seed=0, backend="twin")
    other = dataclasses.replace(base, teacher=TeacherConfig(lift_steps=41))
    assert other.key() != base.key()
    assert demonstrations.demonstrations_key(base, None) != demonstrations.demonstrations_key(
        other, None
    )


# -- 2. byte flips in every cached kind are never silently used ------------------------------
def flips(path: Path, n: int, seed: int) -> list[tuple[int, int]]:
    rng = np.random.default_rng(seed)
    size = path.stat().st_size
    return [
        (int(o), int(m))
        for o, m in zip(rng.integers(0, size, n), rng.integers(1, 256, n), strict=True)
    ]


def flip(path: Path, offset: int, mask: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= mask
    path.write_bytes(bytes(data))


def same_json(a: bytes, b: bytes) -> bool:
    try:
        return json.loads(a) == json.loads(b)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return False


def fuzz(path: Path, n: int, seed: int, load, caplog) -> int:
    """Flip one byte at ``n`` seeded offsets of ``path`` (and at a quarter as many of its
    sidecar's). ``load()`` returns whether it recomputed the entry; it must have, with a
    warning, unless the flip left the sidecar's meaning unchanged (a JSON whitespace byte),
    and what it returns must equal the truth (``load`` asserts that). Returns the number of
    recomputations."""
    recomputed = 0
    for target, count in ((path, n), (sidecar_path(path), max(3, n // 4))):
        pristine = {p: p.read_bytes() for p in (path, sidecar_path(path))}
        for k, (offset, mask) in enumerate(flips(target, count, seed)):
            flip(target, offset, mask)
            harmless = target.suffix == ".json" and same_json(target.read_bytes(), pristine[target])
            caplog.clear()
            with caplog.at_level(logging.WARNING):
                again = load()
            warned = any(r.levelno >= logging.WARNING for r in caplog.records)
            where = f"flip {k} at byte {offset} of {target.name}"
            assert again or harmless, f"{where} was used"
            assert warned == again, f"{where}: recomputed without a warning, or the reverse"
            recomputed += again
            for p, data in pristine.items():
                p.write_bytes(data)
    return recomputed


def test_byte_flips_in_result_files_are_recomputed_never_used(cache, caplog):
    subject = Subject(tiny_config(), 0, cache)
    entry = subject.result_entry("table1", settings={"placement": table1.PRIMARY})
    truth = cached_frame(entry, lambda: pytest.fail("the entry should be cached"))

    def load() -> bool:
        calls = []
        frame = cached_frame(entry, lambda: calls.append(1) or truth)
        pd.testing.assert_frame_equal(frame, truth, check_exact=True)
        return bool(calls)

    assert fuzz(entry.path, 60, 1, load, caplog) >= 60


def test_byte_flips_in_model_files_are_retrained_never_used(cache, caplog):
    truth = Subject(tiny_config(), 0, cache).network
    path = next((cache / "models").glob("hierarchy-*.npz"))
    record = json.loads(sidecar_path(path).read_text())
    record.pop("sha256")
    entry = Entry(path, record["key"], record)
    net_config = tiny_config().for_seed(0)

    def load() -> bool:
        built = []
        model, _ = cached_model(
            entry,
            MirrorNetwork,
            lambda: built.append(1) or truth,
            config_hash=net_config.hash(),
            seed=0,
        )
        for name in ("W_bu", "W_td"):
            assert np.array_equal(getattr(model.hm, name), getattr(truth.hm, name))
        assert np.array_equal(model.som.W, truth.som.W)
        return bool(built)

    assert fuzz(path, 40, 2, load, caplog) >= 40


def test_byte_flips_in_demonstrations_and_the_docking_learner_are_rebuilt(
    cache, caplog, monkeypatch
):
    import sim_bullet.docking as docking

    cfg = tiny_config()
    kw = {"seed": common.derived_seed(0, "test"), "cache_dir": cache, "progress": False}
    truth = demonstrations.record_demonstrations(cfg.test_steps, **kw)
    (path,) = (
        p
        for p in (cache / "demonstrations").glob("*.parquet")
        if str(p).find(".tmp") < 0
        if pd.read_parquet(p).shape[0] == cfg.test_steps
    )

    def load_demos() -> bool:
        again = []
        real = demonstrations.generate
        with monkeypatch.context() as m:
            m.setattr(demonstrations, "generate", lambda *a, **k: again.append(1) or real(*a, **k))
            got = demonstrations.record_demonstrations(cfg.test_steps, **kw)
        pd.testing.assert_frame_equal(got, truth, check_exact=True)
        return bool(again)

    assert fuzz(path, 16, 3, load_demos, caplog) >= 16
    (npz,) = (cache / "docking").glob("*.npz")
    policy = docking.load_or_train_docking(cache_dir=cache)

    def load_docking() -> bool:
        trained = []
        with monkeypatch.context() as m:  # retraining takes a minute: count it instead
            m.setattr(docking, "train_docking", lambda *a, **k: trained.append(1) or policy)
            again = docking.load_or_train_docking(cache_dir=cache)
        assert again.content_key() == policy.content_key()
        return bool(trained)

    assert fuzz(npz, 16, 4, load_docking, caplog) >= 16


# -- 3./4. untrained, foreign and malformed models at a key are retrained ---------------------
def bad_models(tmp_path: Path, cfg: NetworkConfig):
    def unfitted(path):
        MirrorNetwork(cfg).save(path)

    def other_seed(path):
        MirrorNetwork(cfg.replace(seed=1)).fit(demos(), progress=False).save(path)

    def other_config(path):
        changed = cfg.replace(training=dataclasses.replace(cfg.training, hm_samples=1000))
        MirrorNetwork(changed).fit(demos(), progress=False).save(path)

    def malformed(path):
        net = MirrorNetwork(cfg)
        meta = {
            "format": "mirror-analysis/MirrorNetwork",
            "config": cfg.to_dict(),
            "config_hash": cfg.hash(),
            "seed": cfg.seed,
            "is_fitted": True,
            "hm_samples_seen": "abc",
            "som_samples_seen": 0,
        }
        arrays = {"hm_W_bu": net.hm.W_bu, "hm_W_td": net.hm.W_td, "som_W": net.som.W}
        write_model_file(path, arrays, meta)

    def npy_renamed(path):
        with open(path, "wb") as fh:
            np.save(fh, np.zeros(3))

    def demos():
        from mirror_analysis.synthetic import toy_demonstrations

        return toy_demonstrations(1000, np.random.default_rng(0))

    return {
        "unfitted": unfitted,
        "other seed": other_seed,
        "other config": other_config,
        "malformed metadata": malformed,
        ".npy renamed .npz": npy_renamed,
    }


@pytest.mark.parametrize(
    "case", ["unfitted", "other seed", "other config", "malformed metadata", ".npy renamed .npz"]
)
def test_an_untrained_foreign_or_malformed_model_at_a_key_is_retrained(tmp_path, caplog, case):
    cfg = tiny_config().for_seed(0)
    entry = Entry.make(tmp_path / "models", "model", "hierarchy", ".npz", config=cfg.to_dict())
    write_entry(entry.path, bad_models(tmp_path, cfg)[case], entry.record)  # a valid sidecar
    built = []

    def build():
        built.append(1)
        from mirror_analysis.synthetic import toy_demonstrations

        return MirrorNetwork(cfg).fit(
            toy_demonstrations(1000, np.random.default_rng(0)), progress=False
        )

    with caplog.at_level(logging.WARNING):
        model, _ = cached_model(entry, MirrorNetwork, build, config_hash=cfg.hash(), seed=cfg.seed)
    assert built == [1], case
    assert any("retraining" in r.getMessage() for r in caplog.records), case
    assert model.is_fitted_ and model.config.seed == 0
    again, _ = cached_model(entry, MirrorNetwork, build, config_hash=cfg.hash(), seed=0)
    assert built == [1]  # the retrained model is now the entry
    assert np.array_equal(again.som.W, model.som.W)


# -- 5./6. output that cannot clobber ------------------------------------------------------
@pytest.mark.parametrize("flag", ["--out", "--cache-dir"])
def test_an_empty_folder_argument_is_refused(tmp_path, capsys, monkeypatch, flag):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "README.md").write_text("a repository's readme")
    with pytest.raises(SystemExit) as exc:
        pipeline.cli_main([flag, ""], prog="mirror-analysis reproduce")
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"{flag} is empty" in err
    assert (tmp_path / "README.md").read_text() == "a repository's readme"


def test_a_folder_with_foreign_report_files_is_refused_before_any_work(tmp_path, monkeypatch):
    (tmp_path / "README.md").write_text("a repository's readme")
    monkeypatch.setattr(pipeline, "run_seeds", lambda *a, **k: pytest.fail("work started"))
    for overwrite in (False, True):
        with pytest.raises(ValueError, match=r"README\.md, which no mirror-analysis report"):
            pipeline.run(tiny_config(), out=tmp_path, cache_dir=tmp_path / "c", overwrite=overwrite)
    assert (tmp_path / "README.md").read_text() == "a repository's readme"


def test_a_report_of_another_configuration_is_refused_or_replaced_cleanly(warm_cache, tmp_path):
    out, cfg = tmp_path / "report", tiny_config()
    pipeline.run(cfg, out=out, only=["training", "table1"], cache_dir=warm_cache, progress=False)
    assert (out / "table1.md").exists() and (out / "tables" / "table1_errors.csv").exists()
    other = dataclasses.replace(cfg, table1_steps=21)
    with pytest.raises(ValueError, match="holds the report of another run"):
        pipeline.run(other, out=out, only=["training"], cache_dir=warm_cache, progress=False)
    summary = pipeline.run(
        other, out=out, only=["training"], cache_dir=warm_cache, progress=False, overwrite=True
    )
    assert summary["experiments"] == ["training"]
    assert not (out / "table1.md").exists()  # nothing of the earlier report is left
    assert not (out / "tables" / "table1_errors.csv").exists()
    assert "Table 1" not in (out / "README.md").read_text()
    written = {f for fs in summary["files"].values() for f in fs}
    on_disk = {
        str(p.relative_to(out)) for p in out.rglob("*") if p.is_file() and p.parent != out
    } | {p.name for p in out.glob("*.md") if p.name != "README.md"}
    assert on_disk == written


def test_summary_of_another_package_version_is_not_merged(warm_cache, tmp_path, monkeypatch):
    out, cfg = tmp_path / "report", tiny_config()
    pipeline.run(cfg, out=out, only=["training"], cache_dir=warm_cache, progress=False)
    summary = json.loads((out / "summary.json").read_text())
    summary["package_version"] = "0.0.1"
    (out / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(ValueError, match=r"package version 0\.0\.1 \(now "):
        pipeline.run(cfg, out=out, only=["table1"], cache_dir=warm_cache, progress=False)


@pytest.mark.skipif(not (REPO / ".git").exists(), reason="needs the git checkout")
def test_readme_first_command_leaves_a_clone_clean(tmp_path, _isolated_cache):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "--quiet", str(REPO), str(clone)], check=True)
    commands = (REPO / "README.md").read_text().split("```bash\n", 1)[1].splitlines()[0]
    assert commands == "pip install . && mirror-analysis reproduce", commands
    # the session's cache: the quick preset's networks are shared with the end-to-end test
    env = {**os.environ, "MIRROR_ANALYSIS_CACHE": str(_isolated_cache)}
    # what `pip install .` leaves in the tree (an in-tree build), without installing it
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
         "-w", str(tmp_path / "wheel"), "."],
        cwd=clone, check=True, env=env,
    )  # fmt: skip
    # `mirror-analysis reproduce` with its default output folder, at quick scale
    subprocess.run(
        [sys.executable, "-m", "mirror_analysis", "reproduce", "--preset", "quick", "--quiet"],
        cwd=clone, check=True, env=env, stdout=subprocess.PIPE,
    )  # fmt: skip
    status = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=all"],
        cwd=clone, check=True, capture_output=True, text=True,
    )  # fmt: skip
    assert status.stdout == ""
    assert (clone / cli_checks.DEFAULT_OUT / "README.md").exists()


# -- 9./10. bounded work and clear errors before any work --------------------------------------
def test_a_cache_dir_that_is_a_file_or_unwritable_is_refused_in_one_line(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setattr(pipeline, "run_seeds", lambda *a, **k: pytest.fail("work started"))
    blocker = tmp_path / "file"
    blocker.write_text("x")
    argv = ["--preset", "quick", "--out", str(tmp_path / "out")]
    with pytest.raises(SystemExit) as exc:
        pipeline.cli_main([*argv, "--cache-dir", str(blocker)], prog="reproduce")
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2 and len(err.splitlines()) == 1
    assert f"--cache-dir {blocker} is a file; expected a folder" in err

    real = Path.write_bytes

    def read_only(self, data):  # root ignores permission bits: refuse as a read-only disk would
        if self.name.startswith(".write-test-") and self.parent.name == "ro":
            raise PermissionError(13, "Permission denied")
        return real(self, data)

    monkeypatch.setattr(Path, "write_bytes", read_only)
    with pytest.raises(SystemExit) as exc:
        pipeline.cli_main([*argv, "--cache-dir", str(tmp_path / "ro")], prog="reproduce")
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2 and len(err.splitlines()) == 1
    assert "cannot be written (Permission denied); expected a writable folder" in err


def test_seeds_are_bounded():
    with pytest.raises(ValueError, match="seeds must be at most 1000, got 1000000000"):
        common.reproduce_config("quick", seeds=10**9)
