"""The command line and the package boundaries."""

from __future__ import annotations

import subprocess
import sys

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


def test_train_quick_preset_writes_a_loadable_model(tmp_path):
    model = tmp_path / "model.npz"
    out = run("train", "--preset", "quick", "--quiet", "--out", str(model))
    assert out.returncode == 0, out.stderr
    assert "recognition_accuracy" in out.stdout and "performance_accuracy" in out.stdout
    net = MirrorNetwork.load(model)
    assert net.is_fitted_ and net.hm.n_samples_seen_ == 40_000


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
