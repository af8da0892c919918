"""The command line and the package boundaries."""

from __future__ import annotations

import subprocess
import sys

import pytest

from mirror_analysis import MirrorNetwork, cli


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mirror_analysis", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_version_and_usage():
    out = run("--version")
    assert out.returncode == 0 and out.stdout.startswith("mirror-analysis 0.")
    assert cli.main([]) == 2
    assert cli.main(["--help"]) == 0


def test_unknown_command_and_preset_are_refused(capsys):
    assert cli.main(["fly"]) == 2
    assert "unknown command 'fly'" in capsys.readouterr().err
    out = run("train", "--preset", "fastest", "--quiet")
    assert out.returncode != 0 and "unknown preset 'fastest'" in out.stderr


def test_train_toy_writes_a_loadable_model_and_says_it_is_no_demonstration(tmp_path):
    model = tmp_path / "model.npz"
    out = run("train", "--preset", "quick", "--toy", "--quiet", "--out", str(model))
    assert out.returncode == 0, out.stderr
    assert "recognition_accuracy" in out.stdout and "performance_accuracy" in out.stdout
    first = out.stdout.splitlines()[0]
    assert first.startswith("trained on the toy stream: 20000 random toy states")
    assert "not demonstrations" in first
    net = MirrorNetwork.load(model)
    assert net.is_fitted_ and net.hm.n_samples_seen_ == 40_000


def test_train_without_data_is_the_reproductions_network_on_arena_demonstrations(
    tmp_path, monkeypatch, capsys
):
    """``train`` without ``--data`` trains (or reads) the very cache entry of the
    reproduction's hierarchy for the preset and seed, and tests it on the subject's held-out
    demonstrations."""
    import json

    import numpy as np
    from conftest import tiny_reproduce_config

    import analyses.common
    from analyses.subjects import Subject

    config = tiny_reproduce_config()  # the preset 'quick', scaled down for the test
    monkeypatch.setattr(analyses.common, "reproduce_config", lambda name, **kw: config)
    cache, model = tmp_path / "cache", tmp_path / "model.npz"
    argv = ["train", "--preset", "quick", "--seed", "1", "--workers", "1", "--quiet"]
    argv += ["--cache-dir", str(cache)]
    assert cli.main([*argv, "--json", "--out", str(model)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["source"] == "arena demonstrations" and summary["trained_now"]
    assert summary["data"] == "arena demonstrations: 2500 steps, seed 1, preset quick"
    assert summary["train_rows"] == 2500 and summary["test_rows"] == 500
    assert sum(row["steps"] for row in summary["evaluation"]) == 500
    subject = Subject(config, 1, cache)  # as the reproduction's seed job would see it
    assert subject.input_key("hierarchy") == summary["model_sha256"]  # read, not retrained
    assert np.array_equal(subject.network.som.W, MirrorNetwork.load(model).som.W)
    assert cli.main(argv) == 0  # a second time: read from the cache, and said so
    text = capsys.readouterr().out
    assert text.startswith("trained on arena demonstrations: 2500 steps, seed 1, preset quick")
    assert "'mirror-analysis reproduce --preset quick' trains for seed 1" in text
    assert "read from the cache in" in text


def test_no_mirror_analysis_module_imports_pybullet():
    code = (
        "import importlib, pkgutil, sys, mirror_analysis\n"
        "for m in pkgutil.walk_packages(mirror_analysis.__path__, 'mirror_analysis.'):\n"
        "    if m.name != 'mirror_analysis.__main__':\n"
        "        importlib.import_module(m.name)\n"
        "print('mirror_analysis.cli' in sys.modules,"
        " 'mirror_analysis.probing.stimulation' in sys.modules, 'pybullet' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "True", "False"]  # every module, no pybullet


def test_export_without_the_nwb_extra_says_which_extra_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pynwb", None)  # as if the [nwb] extra were not installed
    assert cli.main(["export", "--nwb", str(tmp_path / "nwb"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'mirror-analysis[nwb]'" in err
    assert not (tmp_path / "nwb").exists()  # refused before any work


def test_export_to_an_unwritable_folder_is_refused_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert cli.main(["export", "--nwb", str(blocker / "nwb"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write the NWB files to" in err


# -- help that helps ------------------------------------------------------------------------
COMMAND_LINES = [
    ["reproduce"],
    ["probe"],
    ["train"],
    ["demonstrate"],
    ["export"],
    ["cache"],
    ["cache", "info"],
    ["cache", "prune"],
    ["cache", "clear"],
]


def _help(argv: list[str], capsys) -> str:
    assert cli.main([*argv, "--help"]) == 0
    return capsys.readouterr().out


def test_every_command_describes_itself_and_shows_its_defaults(capsys):
    helps = {" ".join(argv): _help(argv, capsys) for argv in COMMAND_LINES}
    descriptions = {}
    for name, text in helps.items():
        assert text.startswith(f"usage: mirror-analysis {name} "), text[:80]
        assert "One implementation behind" not in text
        assert "(default: None)" not in text and "(default: False)" not in text
        assert "env/home" not in text
        descriptions[name] = text.split("\n\n")[1]
    assert len(set(descriptions.values())) == len(descriptions)  # each its own sentence
    helps = {name: " ".join(text.split()) for name, text in helps.items()}  # unwrapped
    reproduce, probe, train = helps["reproduce"], helps["probe"], helps["train"]
    assert "number of subjects: seeds 0 .. N-1" in reproduce and "(default: 1)" in reproduce
    assert "number of subjects: seeds 0 .. N-1" in probe and "--seeds N" in helps["export"]
    assert "the one seed of the network" in train and "--seeds" not in train
    assert "the one seed of the recording" in helps["demonstrate"]
    assert "(default: paper)" in reproduce and "(default: ./mirror-analysis-report)" in reproduce
    assert reproduce.count("probe_views") == 1  # --only's names are listed once
    assert "--only NAME [NAME ...]" in reproduce
    for text in (reproduce, probe, train, helps["demonstrate"], helps["cache info"]):
        assert "--cache-dir DIR" in text and "$MIRROR_ANALYSIS_CACHE or" in text
    assert "(default: every usable CPU" in reproduce and "(default: every usable CPU" in train
    demonstrate = helps["demonstrate"]
    assert "'bullet' is the PyBullet arena" in demonstrate and "kinematic twin" in demonstrate
    assert "(default: bullet)" in demonstrate and "(default: 500000)" in demonstrate
    assert "random toy states" in train and "not demonstrations" in train


def test_each_experiment_script_says_which_experiment_it_runs(capsys):
    import analyses.table1

    with pytest.raises(SystemExit) as exc:
        analyses.table1.main(["--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert text.startswith("usage: python -m analyses.table1")
    assert "Run the experiment 'table1' (Performance: Table 1) alone, for seeds 0 .. N-1" in text


def test_the_parsers_constants_are_the_configurations():
    from analyses import cli_checks, common
    from mirror_analysis.model.config import PRESETS

    assert cli_checks.PRESETS == tuple(common.REPRODUCE_PRESETS) == tuple(PRESETS)
    quick = common.reproduce_config("quick")
    assert f"{quick.demo_steps:,} demonstration steps" in cli_checks.PRESET_HELP
    assert f"{quick.network.training.hm_samples:,} examples" in cli_checks.PRESET_HELP


#: Every command's ``--help`` in one fresh interpreter: its wall time and the heavy modules
#: it imported.
_HELP_SWEEP = """
import contextlib, io, json, sys, time
from mirror_analysis.cli import main
HEAVY = ("pybullet", "numba", "pandas", "numpy", "sim_bullet.arena", "mirror_analysis.model",
         "analyses.pipeline", "analyses.table1", "matplotlib")
out = {}
for argv in json.loads(sys.argv[1]):
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        code = main([*argv, "--help"])
    out[" ".join(argv)] = [code, time.perf_counter() - t0, [m for m in HEAVY if m in sys.modules]]
print(json.dumps(out))
"""


def test_help_imports_nothing_heavy_and_answers_at_once():
    import json

    code = "import sys, time; t0 = time.perf_counter(); import mirror_analysis.cli; "
    code += "print(time.perf_counter() - t0, 'pandas' in sys.modules, 'numba' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    seconds, pandas, numba = done.stdout.split()
    assert (pandas, numba) == ("False", "False") and float(seconds) < 1.0
    done = subprocess.run(
        [sys.executable, "-c", _HELP_SWEEP, json.dumps(COMMAND_LINES)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    for name, (status, seconds, heavy) in json.loads(done.stdout).items():
        assert status == 0 and heavy == [], (name, heavy)
        assert seconds < 1.0, (name, seconds)


def test_the_package_is_lazy_and_every_public_name_still_imports():
    code = (
        "import sys, mirror_analysis as m\n"
        "heavy = ('pandas', 'numba', 'mirror_analysis.model')\n"
        "print(sorted(k for k in heavy if k in sys.modules))\n"
        "from mirror_analysis import (MirrorNetwork, HMArea, SOMArea, NetworkConfig, HMConfig,\n"
        "    SOMConfig, TrainingConfig, CodeConfig, InputLayout, SigmaSchedule, preset, ACTIONS,\n"
        "    WORDS, NotFittedError, __version__)\n"
        "from mirror_analysis.model import MirrorNetwork as M\n"
        "print(MirrorNetwork is M, set(m.__all__) <= set(dir(m)), m.model.__name__)\n"
        "print(all(getattr(m, n) is not None for n in m.__all__))\n"
        "try:\n    m.no_such_name\nexcept AttributeError as e:\n    print('AttributeError')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[:4] == [
        "[]",
        "True True mirror_analysis.model",
        "True",
        "AttributeError",
    ]


# -- usage errors in one line -------------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (
            ["reproduce", "--seeds", "two"],
            "mirror-analysis reproduce: error: argument --seeds: invalid int value: 'two' "
            "(see 'mirror-analysis reproduce --help')",
        ),
        (["probe", "--seeds", "0"], "argument --seeds: 0; expected an integer in 1 .. 1000"),
        (["reproduce", "--only", "tables"], "argument --only: invalid choice: 'tables'"),
        (["reproduce", "--preset", "fast"], "argument --preset: unknown preset 'fast'"),
        (["train", "--seed", "-1"], "argument --seed: -1; expected an integer >= 0"),
        (["train", "--data", "d.parquet", "--toy"], "argument --toy: not allowed with"),
        (["train", "--workers", "0"], "argument --workers: 0; expected an integer >= 1"),
        (["demonstrate", "--steps", "0"], "argument --steps: 0; expected an integer >= 1"),
        (["demonstrate", "--bogus"], "unrecognized arguments: --bogus"),
        (["export"], "the following arguments are required: --nwb"),
        (["cache"], "mirror-analysis cache: error: the following arguments are required"),
        (["cache", "info", "--cache-dir", ""], "mirror-analysis cache info: error: argument"),
        (["fly"], "mirror-analysis: error: unknown command 'fly'"),
    ],
)
def test_usage_errors_are_one_line_naming_the_flag(argv, expected, capsys):
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err
    assert err.count("\n") == 1 and captured.out == "", err
    assert expected in err and "usage:" not in err
    assert err.rstrip().endswith("--help')"), err
