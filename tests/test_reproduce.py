"""The reproduction pipeline: end to end, caching, resume, engines, bad input."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pandas as pd
import pytest
from conftest import tiny_reproduce_config

from analyses import common, pipeline, table1
from analyses.common import CacheVersionError, ReproduceConfig, reproduce_config
from analyses.engines import run_seeds
from analyses.subjects import STAGE_TITLES
from mirror_analysis.probing.probes import CONDITIONS
from mirror_analysis.probing.units.classes import CLASSES


def tiny_config(seeds: int = 1) -> ReproduceConfig:
    return tiny_reproduce_config(seeds)


ENGINE_EXPERIMENTS = ("training", "recognition", "table1")


def run_job(
    config: ReproduceConfig,
    cache: Path,
    seeds,
    names=ENGINE_EXPERIMENTS,
    seed_workers: int = 1,
    **engine,
) -> list[dict]:
    import functools

    job = functools.partial(
        pipeline.seed_job,
        config=config,
        cache_dir=common.check_cache(cache),
        names=tuple(names),
        workers=seed_workers,
        progress=False,
    )
    return run_seeds(job, list(seeds), **engine)


def assert_same(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert set(ra) == set(rb)
        for key in ra:
            if key != "timings":
                pd.testing.assert_frame_equal(ra[key], rb[key], check_exact=True)


def test_quick_preset_end_to_end_writes_the_whole_report(tmp_path, _isolated_cache):
    out = tmp_path / "report"
    summary = pipeline.run(
        reproduce_config("quick"),
        out=out,
        with_probing=True,
        cache_dir=_isolated_cache,  # shared with the README command's test
        progress=False,
    )
    check_report(out, summary)
    index = (out / "README.md").read_text()
    for name in (*pipeline.PROBING, pipeline.CLAIMS):
        section = (out / f"{name}.md").read_text()
        assert section.splitlines()[0] in index, name
        assert "![" in section or name == pipeline.CLAIMS, f"{name} has no figure"
    claims = pd.read_csv(out / "tables" / "claims.csv")
    checks = pd.read_csv(out / "tables" / "claims_consistency_check.csv")
    analogies = pd.read_csv(out / "tables" / "claims_analogy.csv")
    assert len(claims) == 15 and len(checks) == 5 and len(analogies) == 4
    # one seed cannot reach the first Holm step of any family: every row says so
    assert set(claims["result"]) == {"needs >= 9 seeds"}
    assert set(checks["result"]) == set(analogies["result"]) == {"needs >= 7 seeds"}
    text = (out / "claims.md").read_text()
    assert "none of the paper's 15 claims can be tested" in text
    assert "testable claims of the paper hold" not in text
    # one seed: each row says which way its estimate points and what its test needs ...
    assert set(claims["direction"]) <= {"with the claim", "against the claim"}
    assert set(claims["seeds_needed"]) == {9} and set(checks["seeds_needed"]) == {7}
    # ... and shows no p-value or empty interval (the CSV keeps every column)
    shown = next(line for line in text.splitlines() if line.startswith("| claim |"))
    for hidden in ("p_value", "p_holm", "ci_low", "ci_high"):
        assert hidden not in shown, hidden
    assert "direction" in shown and "seeds_needed" in shown
    defined = claims["p_value"].notna()
    assert defined.sum() >= 10 and claims.loc[defined, "p_value"].between(0, 1).all()
    assert claims["p_holm"].isna().all()  # untestable rows are not in a Holm family
    assert claims.loc[claims["n"] == 1, "ci_low"].isna().all()  # no interval from one seed
    assert len(summary["results"]["claims"]) == len(claims) + len(checks) + len(analogies)
    assert summary["probing"]["episodes_per_behaviour"] == 6  # the quick probing preset


def test_export_command_writes_one_nwb_file_per_seed(tmp_path, _isolated_cache, capsys):
    """``mirror-analysis export`` on the quick preset's cache (filled by the test above)."""
    from analyses.export import file_name
    from mirror_analysis.cli import main
    from mirror_analysis.probing.formats.nwb_read import read_units
    from mirror_analysis.probing.probes import read_nwb

    folder = tmp_path / "nwb"
    argv = [
        "export",
        "--nwb",
        str(folder),
        "--preset",
        "quick",
        "--cache-dir",
        str(_isolated_cache),
    ]
    assert main([*argv, "--quiet"]) == 0
    path = folder / file_name(0, "quick")
    blocks = read_nwb(path)
    assert blocks[0].conditions == list(CONDITIONS) and blocks[0].seed == 0
    assert [len(b.perturbations) for b in blocks[1:]] == [3, 3][: len(blocks) - 1]
    assert set(read_units(path)["cls"]) <= set(CLASSES)
    before = path.stat().st_mtime_ns
    capsys.readouterr()
    assert main([*argv, "--quiet"]) == 2  # refused before any work, file untouched
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists; pass --overwrite to replace it" in err
    assert path.stat().st_mtime_ns == before
    assert main([*argv, "--quiet", "--overwrite"]) == 0


def check_report(out: Path, summary: dict) -> None:
    for name in ("README.md", "summary.json", *(f"{s}.md" for s in pipeline.DEFAULT_SECTIONS)):
        assert (out / name).stat().st_size > 0, name
    for fig in (
        "fig1_go_trajectories",
        "fig3_input_codes",
        "fig4a_motor_fields",
        "fig4b_som_fields",
        "fig5_recognition_sequence",
        "fig6_performance_sequence",
        "table1",
        "recognition_confusion",
    ):
        assert (out / "figures" / f"{fig}.png").stat().st_size > 1000, fig
    t1 = pd.read_csv(out / "tables" / "table1_errors.csv")
    assert list(t1.columns) == ["behaviour", "mean", "ci_low", "ci_high", "sd", "n"]
    assert set(t1["behaviour"]) == {"go", "pick", "lift"}
    assert t1["mean"].between(0, 1000).all()  # errors per 1000 steps, the paper's unit
    acc = pd.read_csv(out / "tables" / "recognition_accuracy.csv")
    assert acc["mean"].between(0, 1).all() and acc["mean"].notna().all()
    loop = pd.read_csv(out / "tables" / "closed_loop_success.csv")
    assert loop["mean_success"].between(0, 1).all()
    meta = json.loads((out / "summary.json").read_text())
    run_ = meta["runs"][-1]
    assert meta["config_hash"] == summary["config_hash"] and "pybullet" in run_["versions"]
    assert all(math.isfinite(v) for v in run_["stage_seconds_summed_over_seeds"].values())
    index = (out / "README.md").read_text()
    assert "Table 1" in index
    # the report opens with what the run found, and ends with how it was made
    assert index.splitlines()[2] == "## What this run found"
    assert index.rstrip().splitlines()[-1].startswith("Package versions of the last run")


def test_tiny_run_end_to_end_then_from_cache(tmp_path):
    cache, out = tmp_path / "cache", tmp_path / "report"
    cfg = tiny_config()
    first = pipeline.run(cfg, out=out, cache_dir=cache, progress=False)
    check_report(out, first)
    files = {p: p.stat().st_mtime_ns for p in cache.rglob("*") if p.is_file()}
    second = pipeline.run(cfg, out=out, cache_dir=cache, progress=False)
    assert {p: p.stat().st_mtime_ns for p in cache.rglob("*") if p.is_file()} == files
    same = json.dumps(second["results"], sort_keys=True, default=str)
    assert same == json.dumps(first["results"], sort_keys=True, default=str)
    stages = second["runs"][-1]["stage_seconds_summed_over_seeds"]
    assert len(second["runs"]) == 2  # the first run's provenance is kept beside the second's
    trained = (f"train {STAGE_TITLES[k]}" for k in ("hierarchy-hm", "hierarchy"))
    assert sum(stages[name] for name in trained) < 2.0
    # one experiment alone, through its script's run(); the earlier sections stay indexed
    alone = table1.run(cfg, out=out, cache_dir=cache, progress=False)
    errors = [json.dumps(r["results"]["table1_errors"], default=str) for r in (alone, first)]
    assert errors[0] == errors[1]
    assert alone["experiments"] == list(pipeline.DEFAULT_SECTIONS)
    assert "## Recognition" in (out / "README.md").read_text()


def test_an_interrupted_run_resumes_from_the_finished_stages(tmp_path, monkeypatch):
    cache, out = tmp_path / "cache", tmp_path / "report"
    cfg = tiny_config()

    def boom(subject):
        raise KeyboardInterrupt("interrupted during Table 1")

    monkeypatch.setattr(table1, "per_seed", boom)
    with pytest.raises(KeyboardInterrupt):
        pipeline.run(cfg, out=out, cache_dir=cache, progress=False)
    assert not (out / "README.md").exists()  # nothing half-written
    done = {p: p.stat().st_mtime_ns for p in cache.rglob("*.npz")}
    assert any("hierarchy" in p.name for p in done)
    monkeypatch.undo()
    pipeline.run(cfg, out=out, cache_dir=cache, progress=False)
    assert {p: p.stat().st_mtime_ns for p in done} == done  # models were not retrained
    assert (out / "table1.md").exists()


def test_seeds_give_identical_results_with_1_and_2_workers_and_on_dask(tmp_path):
    from distributed import Client, LocalCluster

    cfg = tiny_config(seeds=2)
    serial = run_job(cfg, tmp_path / "a", [0, 1], workers=1)
    joblib = run_job(cfg, tmp_path / "b", [0, 1], workers=2)
    assert_same(serial, joblib)
    assert not serial[0]["table1_steps"].equals(serial[1]["table1_steps"])  # seeds differ
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        dask = run_job(cfg, tmp_path / "c", [0, 1], scheduler=client)
    assert_same(serial, dask)


def test_one_seed_on_two_cores_is_bit_identical_to_the_serial_run(tmp_path):
    # two processes record the demonstrations, two threads train the four networks
    names = ("training", "table1", "table1_readings", "architectures")
    serial = run_job(tiny_config(), tmp_path / "a", [0], names, seed_workers=1)
    both = run_job(tiny_config(), tmp_path / "b", [0], names, seed_workers=2)
    assert_same(serial, both)
    sha = {
        folder: {
            p.name: json.loads(p.read_text())["sha256"]
            for p in (tmp_path / folder / "models").glob("*.json")
        }
        for folder in ("a", "b")
    }
    assert len(sha["a"]) == 4 and sha["a"] == sha["b"]  # every model file, byte for byte
    stages = set(both[0]["timings"]["stage"])
    assert {f"train {t}" for t in STAGE_TITLES.values()} <= stages


def test_reproduce_on_a_dask_scheduler_address_gives_the_bits_of_joblib(tmp_path):
    from distributed import LocalCluster

    cfg = tiny_config(seeds=2)
    joblib = pipeline.run(
        cfg, out=tmp_path / "joblib", cache_dir=tmp_path / "c1", workers=2, progress=False
    )
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        dask = pipeline.run(
            cfg,
            out=tmp_path / "dask",
            cache_dir=tmp_path / "c2",
            scheduler=cluster.scheduler_address,  # the --scheduler path: an address
            progress=False,
        )
    assert (joblib["runs"][-1]["engine"], dask["runs"][-1]["engine"]) == ("joblib", "dask")
    tables = {
        name: sorted((tmp_path / name / "tables").glob("*.csv")) for name in ("joblib", "dask")
    }
    assert [p.name for p in tables["joblib"]] == [p.name for p in tables["dask"]]
    assert len(tables["joblib"]) > 10
    for a, b in zip(tables["joblib"], tables["dask"], strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_probing_results_are_identical_with_1_and_2_workers(tmp_path):
    from conftest import tiny_network_config

    # every analysis needs some structure: (behaviour, action) cells in every condition
    cfg = dataclasses.replace(
        tiny_config(seeds=2), demo_steps=4000, test_steps=1500, network=tiny_network_config()
    )
    serial = run_job(cfg, tmp_path / "a", [0, 1], pipeline.PROBING, workers=1)
    joblib = run_job(cfg, tmp_path / "b", [0, 1], pipeline.PROBING, workers=2)
    assert_same(serial, joblib)
    assert not serial[0]["probe_classes"].equals(serial[1]["probe_classes"])  # seeds differ


def test_bad_input_is_refused_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="unknown preset 'fast'"):
        reproduce_config("fast")
    with pytest.raises(ValueError, match="seeds must be an integer >= 1"):
        reproduce_config("quick", seeds=0)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(PermissionError, match="cannot write the report"):
        pipeline.run(tiny_config(), out=blocker / "report", cache_dir=tmp_path / "cache")
    old = tmp_path / "old-cache"
    old.mkdir()
    (old / "manifest.json").write_text(
        json.dumps({"format": common.CACHE_FORMAT, "schema": common.CACHE_SCHEMA + 1})
    )
    out = tmp_path / "never"
    with pytest.raises(CacheVersionError, match=r"written by mirror-analysis-cache with layout"):
        pipeline.run(tiny_config(), out=out, cache_dir=old)
    assert not (out / "README.md").exists()
    with pytest.raises(ValueError, match="unknown experiment"):
        pipeline.run(tiny_config(), out=out, only=["tables"], cache_dir=tmp_path / "c2")


def test_cli_reports_errors_cleanly(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        pipeline.cli_main(["--preset", "nope", "--out", str(tmp_path)], prog="reproduce")
    assert exc.value.code == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err


def test_claims_table_tests_the_registry_of_the_sections_that_ran(tmp_path):
    import numpy as np

    from analyses.registry import section_keys
    from analyses.report import Report

    report = Report(tmp_path / "r")
    keys = section_keys("probe_units")
    strong = {"most_mirror": 0.9, "rf_localisation": 2.0, "rf_canonical": 3.0}
    rows = [{"claim": k, "seed": s, "value": strong[k] + 0.01 * s} for k in keys for s in range(10)]
    out = pipeline.claims_section(
        report, {"claim_values_probe_units": rows, "other": [1]}, np.random.default_rng(0)
    )
    table = {row["claim"]: row for row in out["claims"]}
    assert set(table) == set(keys)  # only the sections that ran
    assert table["most_mirror"]["result"] == "pass" and table["most_mirror"]["p_value"] == 2**-10
    assert table["rf_canonical"]["kind"] == "claim"
    text = (tmp_path / "r" / "claims.md").read_text()
    assert "3 of 3 testable claims of the paper hold" in text
    few = [r for r in rows if r["seed"] < 2]
    pipeline.claims_section(report, {"claim_values_probe_units": few}, np.random.default_rng(0))
    text = (tmp_path / "r" / "claims.md").read_text()
    assert "With 2 seeds none of the paper's 3 claims can be tested" in text
    assert "needs >= 6 seeds" in text and "p_value" not in text
    with pytest.raises(ValueError, match="no probing section reported claim values"):
        pipeline.claims_section(report, {"other": 1}, np.random.default_rng(0))


def test_a_later_run_keeps_the_sections_of_an_earlier_one_of_the_same_configuration(tmp_path):
    same = {"config_hash": "h", "seeds": [0], "package_version": "1"}
    earlier = {
        **same,
        "experiments": ["table1"],
        "results": {"a": 1},
        "inputs": {"0": {"hierarchy": "k1"}},
        "files": {"table1": ["tables/t.csv", "table1.md"]},
    }
    now = {
        **same,
        "experiments": ["probe_units"],
        "results": {"b": 2},
        "inputs": {"0": {"hierarchy": "k1", "teacher": "t"}},
        "files": {"probe_units": ["probe_units.md"]},
        "runs": [{"command": "mirror-analysis probe"}],
    }
    merged, stale = pipeline.merge_earlier(earlier, now, tmp_path)
    assert merged["experiments"] == ["table1", "probe_units"] and stale == []
    assert merged["results"] == {"a": 1, "b": 2}
    # an earlier report without runs of its own gives one run whose command is not known
    assert [r["command"] for r in merged["runs"]] == ["not recorded", "mirror-analysis probe"]
    assert set(merged["files"]) == {"table1", "probe_units"}
    for change in ({"config_hash": "other"}, {"package_version": "2"}, {"seeds": [0, 1]}):
        other, stale = pipeline.merge_earlier(earlier, {**now, **change}, tmp_path)
        assert other["experiments"] == ["probe_units"]
        assert stale == ["tables/t.csv", "table1.md"]
    retrained = {**now, "inputs": {"0": {"hierarchy": "k2"}}}
    other, stale = pipeline.merge_earlier(earlier, retrained, tmp_path)
    assert other["experiments"] == ["probe_units"] and "table1.md" in stale


def test_the_command_uses_every_usable_cpu_by_default():
    from sim_bullet.workers import usable_cpus

    args = pipeline.build_parser("mirror-analysis reproduce", with_only=True).parse_args([])
    assert args.workers == usable_cpus()
    serial = pipeline.build_parser("x", with_only=True).parse_args(["--workers", "1"])
    assert serial.workers == 1
