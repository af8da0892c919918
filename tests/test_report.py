"""The report a reader sees: what the run found first, its provenance last, honest with one seed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_reproduce_config

from analyses import pipeline, recognition
from analyses.report import Report, markdown_table
from mirror_analysis.progress import labelled, progress_bar


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory: pytest.TempPathFactory, _isolated_cache: Path):
    """A tiny reproduction, then one more experiment into the same folder (as ``probe``
    adds its sections to a report)."""
    out = tmp_path_factory.mktemp("report")
    config = tiny_reproduce_config()
    first = pipeline.run(
        config,
        out=out,
        only=["training", "recognition", "table1"],
        cache_dir=_isolated_cache,
        progress=False,
        command="first command",
    )
    second = pipeline.run(
        config, out=out, only=["closed_loop"], cache_dir=_isolated_cache, progress=False
    )
    return out, first, second


def test_a_later_run_records_its_own_provenance_beside_the_earlier_one(two_runs):
    out, first, _ = two_runs
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"][0] == first["runs"][0]  # nothing earlier is overwritten
    assert [r["command"] for r in summary["runs"]] == [
        "first command",
        "analyses.pipeline.run (Python)",
    ]
    assert [r["experiments"] for r in summary["runs"]] == [
        ["training", "recognition", "table1"],
        ["closed_loop"],
    ]
    index = (out / "README.md").read_text()
    made = index.split("## How this report was made", 1)[1]
    assert "| 1 | `first command` |" in made and "| 2 | `analyses.pipeline.run (Python)` |" in made


def test_the_report_opens_with_what_the_run_found(two_runs):
    out, _, _ = two_runs
    index = (out / "README.md").read_text()
    lines = index.splitlines()
    assert lines[0] == "# Reproduction report" and lines[2] == "## What this run found"
    found = lines[4]
    sentences = [s for s in found.split(". ") if s]
    assert 5 <= len(sentences) <= 8, found
    assert "(paper 242)" in found and "(paper 538)" in found and "(paper 62)" in found
    assert "one seed" in found.lower()  # what this number of seeds cannot show
    assert "interval" not in found.split("This is one seed")[0]  # no interval from one seed
    # the sections of both runs are in the index, in the report's order
    assert index.index("## Training") < index.index("## Recognition")
    assert index.index("## Recognition") < index.index("## Performance in closed loop")


def test_tables_leave_out_empty_columns_and_keep_them_in_the_csv(tmp_path):
    report = Report(tmp_path)
    frame = pd.DataFrame({"a": [1.0, 2.0], "ci_low": [np.nan, np.nan], "b": ["x|y", "z"]})
    text = report.table("t", frame)
    assert text.splitlines()[0] == "| a | b |"
    assert "x\\|y" in text  # a bar inside a cell is escaped, not a new column
    assert list(pd.read_csv(tmp_path / "tables" / "t.csv").columns) == ["a", "ci_low", "b"]
    assert markdown_table(frame).splitlines()[0] == "| a | ci_low | b |"


def test_early_and_later_recognition_count_every_step_once():
    rng = np.random.default_rng(3)
    rows = []
    for seed in (0, 1):
        for episode in range(6):  # the same episode numbers in both seeds
            n = int(rng.integers(3, 40))
            correct = rng.random(n) < (0.6 if seed == 0 else 0.9)
            rows += [
                {"seed": seed, "episode": episode, "step": k, "behaviour": "go", "correct": c}
                for k, c in enumerate(correct)
            ]
    steps = pd.DataFrame(rows)
    parts = recognition.early_and_late(steps).set_index(["seed", "part"])["accuracy"]
    for seed, group in steps.groupby("seed"):
        early = group["step"] < recognition.EARLY_STEPS  # one behaviour per episode here
        assert parts[(seed, "early")] == group.loc[early, "correct"].mean()
        assert parts[(seed, "later")] == group.loc[~early, "correct"].mean()
        overall = group["correct"].mean()
        low, high = sorted((parts[(seed, "early")], parts[(seed, "later")]))
        assert low <= overall <= high
    one = recognition.early_sentence(recognition.early_and_late(steps[steps["seed"] == 0]))
    assert "one seed" in one and "harder ones" not in one and "unlike" not in one


def test_progress_bars_name_the_network_and_stage(capsys):
    with labelled("seed 3, one-step SOM network"):
        with progress_bar(10, "SOM area (Kohonen)") as bar:
            bar.update(10)
    with progress_bar(10, "SOM area (Kohonen)") as bar:  # the label ended with its block
        bar.update(10)
    err = capsys.readouterr().err
    assert "seed 3, one-step SOM network: SOM area (Kohonen)" in err
    assert err.count("seed 3") >= 1 and "network: SOM area (Kohonen)" in err


def test_training_stages_show_which_network_they_train(tmp_path, capfd):
    from analyses.subjects import Subject

    subject = Subject(tiny_reproduce_config(), 0, tmp_path / "cache", progress=True)
    subject.model("onestep-som")
    err = capfd.readouterr().err
    assert "seed 0, training: demonstrations (jump)" in err
    assert "seed 0, one-step SOM network: SOM area (Kohonen)" in err
