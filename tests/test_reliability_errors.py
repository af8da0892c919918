"""Hostile input: one-line refusals before any work, NotFittedError, model-file metadata.

Each refusal of the command line is checked in-process through ``mirror_analysis.cli.main``:
exit status 2, one line on standard error naming the value, and no work done (training and
recording are replaced by functions that fail the test).
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from conftest import tiny_network_config

import mirror_analysis
import sim_bullet
from mirror_analysis import MirrorNetwork, NotFittedError
from mirror_analysis.cli import main
from mirror_analysis.model.encoding import encode_vision
from mirror_analysis.model.modelfile import ModelFileError, read_model_file, write_model_file
from mirror_analysis.model.perturb import Perturbed
from mirror_analysis.reproduction.onestep import OneStepHM, OneStepSOM
from mirror_analysis.synthetic import toy_demonstrations


@pytest.fixture(autouse=True)
def _keep_sigterm() -> Iterator[None]:
    """``cli.main`` installs a SIGTERM handler; give the test process its own back."""
    handler = signal.getsignal(signal.SIGTERM)
    yield
    signal.signal(signal.SIGTERM, handler)


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Training and recording fail the test: a refusal must come before them."""

    def forbidden(*args: object, **kwargs: object) -> None:
        pytest.fail("work started before the arguments were checked")

    import analyses.train

    monkeypatch.setattr(analyses.train, "run", forbidden)
    monkeypatch.setattr(MirrorNetwork, "fit", forbidden)
    monkeypatch.setattr(MirrorNetwork, "fit_hm", forbidden)  # the reproduction's first stage
    monkeypatch.setattr(sim_bullet, "record_demonstrations", forbidden)


def refused(capsys: pytest.CaptureFixture[str], argv: list[str], *names: str) -> str:
    """Run the command; assert exit status 2 and one stderr line naming ``names``."""
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err and "\n" not in err, captured.err
    assert "Traceback" not in err and captured.out == ""
    for name in names:
        assert name in err, err
    return err


# -- 1. train --data ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def table_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("tables") / "good.parquet"
    toy_demonstrations(60, np.random.default_rng(0)).to_parquet(path)
    return path


def _missing(good: Path, path: Path) -> None:
    pass


def _truncated(good: Path, path: Path) -> None:
    data = good.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _random_bytes(good: Path, path: Path) -> None:
    path.write_bytes(np.random.default_rng(1).bytes(4000))


def _without_action(good: Path, path: Path) -> None:
    import pandas as pd

    pd.read_parquet(good).drop(columns="action").to_parquet(path)


def _nan_in_vision_y(good: Path, path: Path) -> None:
    import pandas as pd

    table = pd.read_parquet(good)
    table.loc[3, "vision_y"] = np.nan
    table.to_parquet(path)


@pytest.mark.parametrize(
    ("make", "expected"),
    [
        (_missing, "does not exist"),
        (_truncated, "cannot be read as Parquet"),
        (_random_bytes, "cannot be read as Parquet"),
        (_without_action, "lacks columns ['action']"),
        (_nan_in_vision_y, "'vision_y' contains a non-finite value (nan at index (3,))"),
    ],
)
def test_train_refuses_bad_data_in_one_line_before_training(
    make, expected, table_file, tmp_path, capsys, no_work
):
    path = tmp_path / "demos.parquet"
    make(table_file, path)
    model = tmp_path / "model.npz"
    refused(capsys, ["train", "--data", str(path), "--out", str(model)], str(path), expected)
    assert not model.exists()


# -- 2. --out of train and demonstrate ---------------------------------------------------
def _writes_ignore_permissions(folder: Path) -> bool:
    """Whether a folder without write permission is written anyway (root)."""
    probe = folder / "probe"
    try:
        probe.write_bytes(b"")
    except OSError:
        return False
    probe.unlink()
    return True


def _refuse_writes(*args: object, **kwargs: object) -> None:
    raise PermissionError(13, "Permission denied")


@pytest.mark.parametrize("command", ["train", "demonstrate"])
@pytest.mark.parametrize("case", ["empty", "directory", "below a file", "read-only folder"])
def test_unwritable_out_is_refused_before_any_work(
    command, case, tmp_path, capsys, monkeypatch, no_work
):
    if case == "empty":
        out, expected = "", "--out is empty; expected a file path"
    elif case == "directory":
        out, expected = str(tmp_path), "is a directory; expected a file path"
    elif case == "below a file":
        (tmp_path / "file").write_text("")
        out, expected = str(tmp_path / "file" / "sub" / "out.bin"), "is a file"
    else:
        folder = tmp_path / "ro"
        folder.mkdir()
        folder.chmod(0o555)
        if _writes_ignore_permissions(folder):  # root: the probe meets what others would
            import analyses.cli_checks

            monkeypatch.setattr(analyses.cli_checks.tempfile, "mkstemp", _refuse_writes)
        out, expected = str(folder / "out.bin"), "(Permission denied); expected a writable"
    try:
        refused(capsys, [command, "--out", out, "--quiet"], "--out", out, expected)
    finally:
        if case == "read-only folder":
            (tmp_path / "ro").chmod(0o755)
    left = sorted(p.name for p in tmp_path.rglob("*"))
    assert left in ([], ["file"], ["ro"])  # nothing written


def test_a_missing_out_folder_is_fine_and_nothing_is_left_behind(tmp_path):
    from analyses.cli_checks import check_output_file

    out = tmp_path / "new" / "deeper" / "model.npz"
    assert check_output_file(str(out), "--out") == out
    assert list(tmp_path.iterdir()) == []  # no folder created, no probe left


# -- 3. Arena.top_down_image -------------------------------------------------------------
@pytest.fixture(scope="module")
def arena() -> Iterator[sim_bullet.Arena]:
    with sim_bullet.Arena() as a:
        yield a


@pytest.mark.parametrize(
    ("width", "height", "named"),
    [
        (0, None, "width=0"),
        (-5, None, "width=-5"),
        (10**9, None, "width=1000000000"),
        (2.5, None, "width=2.5"),
        (True, None, "width=True"),
        (4096, None, "height=5006"),  # from the arena's aspect ratio
        (16, 0, "height=0"),
        (16, 4097, "height=4097"),
    ],
)
def test_top_down_image_refuses_sizes_outside_1_to_4096(arena, width, height, named):
    with pytest.raises(
        ValueError, match=rf"{re.escape(named)}.*expected an integer in 1 \.\. 4096"
    ):
        arena.top_down_image(width, height)


def test_top_down_image_accepts_the_bounds(arena):
    assert arena.top_down_image(1).shape == (1, 1, 3)
    assert arena.top_down_image(np.int64(4), 2).shape == (2, 4, 3)


# -- 4. non-finite states ----------------------------------------------------------------
@pytest.mark.parametrize("position", [0, 1, 2])
def test_encode_vision_names_the_non_finite_argument(position):
    state = [5.0, 0.0, 0.0]
    state[position] = math.nan
    with pytest.raises(ValueError) as info:
        encode_vision(*state)
    message = str(info.value)
    assert message.startswith(f"{('x', 'y', 'phi')[position]} contains a non-finite value")
    assert "matching shapes" not in message


@pytest.mark.parametrize("model_class", [MirrorNetwork, OneStepSOM, OneStepHM])
def test_act_names_the_non_finite_state(model_class):
    model = model_class(tiny_network_config())
    model.is_fitted_ = True  # random initial weights: only the state check is under test
    with pytest.raises(ValueError, match=r"^y contains a non-finite value \(inf\)"):
        model.act(5.0, math.inf, 0.0, "go")


def test_the_teacher_refuses_a_nan_state():
    teacher = sim_bullet.Teacher(sim_bullet.TeacherConfig(pick_controller="scripted"))
    with pytest.raises(ValueError, match="phi=nan is not finite"):
        teacher.action((5.0, 0.0, math.nan), "go")


# -- 5. python -m entries ----------------------------------------------------------------
#: Every ``python -m`` entry of README.md and docs/*.md, and the three subcommand modules.
ENTRIES = (
    "mirror_analysis",
    "analyses.reproduce",
    "analyses.probe",
    "analyses.train",
    "analyses.demonstrate",
    "analyses.training",
    "analyses.recognition",
    "analyses.table1",
    "analyses.closed_loop",
    "analyses.architectures",
    "analyses.figures",
    "analyses.probe_errors",
    "analyses.probe_lesions",
    "analyses.probe_population",
    "analyses.probe_selectivity",
    "analyses.probe_stimulation",
    "analyses.probe_switch",
    "analyses.probe_units",
    "analyses.probe_views",
    "analyses.export",
    "sim_bullet.report",
    "sim_bullet.calibration",
)

#: ``python -m <entry> --help`` for every entry in one interpreter (what ``-m`` does, via
#: runpy): the exit status and standard output of each, as the last line of JSON.
_SWEEP = """
import contextlib, io, json, runpy, sys, warnings
warnings.simplefilter("ignore")
results = {}
for name in sys.argv[1:]:
    buffer = io.StringIO()
    saved, sys.argv = sys.argv, [name, "--help"]
    try:
        with contextlib.redirect_stdout(buffer):
            runpy.run_module(name, run_name="__main__", alter_sys=True)
        code = "returned without exiting (no __main__ guard)"
    except SystemExit as exc:
        code = exc.code
    except Exception as exc:
        code = repr(exc)
    finally:
        sys.argv = saved
    results[name] = [code, buffer.getvalue()]
print(json.dumps(results))
"""


def _python(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, timeout=300, env=env
    )


@pytest.fixture(scope="module")
def help_of_every_entry() -> dict[str, list]:
    done = _python("-c", _SWEEP, *ENTRIES)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("module", ENTRIES)
def test_every_documented_python_m_entry_prints_its_usage(help_of_every_entry, module):
    code, out = help_of_every_entry[module]
    assert code == 0 and "usage:" in out, (code, out[:300])


def test_python_m_runs_a_subcommand_module():
    # one real ``python -m`` besides the runpy sweep (each interpreter costs seconds)
    done = _python("-m", "analyses.train", "--help")
    assert done.returncode == 0, done.stderr[-500:]
    assert done.stdout.startswith("usage: python -m analyses.train")


# -- 6. NotFittedError and malformed model metadata -------------------------------------
CALLS = {
    "perform": lambda m: m.perform(np.zeros(96), "go"),
    "recognise": lambda m: m.recognise(np.zeros(96), "forward"),
    "act": lambda m: m.act(5.0, 0.0, 0.0, "go"),
}


@pytest.mark.parametrize("call", CALLS)
@pytest.mark.parametrize("model_class", [MirrorNetwork, OneStepSOM, OneStepHM])
def test_an_unfitted_network_raises_not_fitted_error(model_class, call):
    model = model_class(tiny_network_config())
    message = f"This {model_class.__name__} is not fitted yet; call fit() or load a trained"
    with pytest.raises(NotFittedError, match=re.escape(message)) as info:
        CALLS[call](model)
    assert isinstance(info.value, ValueError) and isinstance(info.value, AttributeError)


def test_a_perturbed_unfitted_network_raises_not_fitted_error():
    with pytest.raises(NotFittedError):
        Perturbed(MirrorNetwork(tiny_network_config()), []).perform(np.zeros(96), "go")


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> dict[type, Path]:
    """A "fitted" model file of each class (hand-marked: loading is under test)."""
    folder = tmp_path_factory.mktemp("models")
    out = {}
    for model_class in (MirrorNetwork, OneStepSOM, OneStepHM):
        model = model_class(tiny_network_config())
        model.is_fitted_ = True  # its initial weights stand in for trained ones
        out[model_class] = model.save(folder / f"{model_class.__name__}.npz")
    return out


def test_a_loaded_fitted_model_performs(saved):
    for model_class, path in saved.items():
        assert model_class.load(path).perform(np.zeros(96), "go").action in (
            "forward",
            "backward",
            "right",
            "left",
        )


def _rewrite(path: Path, target: Path, model_class: type, **changes: object) -> Path:
    fmt = {MirrorNetwork: "mirror-analysis/MirrorNetwork"}.get(
        model_class, f"mirror-analysis/{model_class.__name__}"
    )
    arrays, meta = read_model_file(path, fmt)
    meta.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        del meta[key]
    return write_model_file(target, arrays, meta)


@pytest.mark.parametrize(
    ("model_class", "key", "value", "expected"),
    [
        (MirrorNetwork, "hm_samples_seen", "abc", "'hm_samples_seen' is 'abc'"),
        (MirrorNetwork, "som_samples_seen", -3, "'som_samples_seen' is -3"),
        (MirrorNetwork, "hm_samples_seen", True, "'hm_samples_seen' is True"),
        (MirrorNetwork, "is_fitted", "yes", "'is_fitted' is 'yes'; expected true or false"),
        (MirrorNetwork, "config", [1, 2], "'config' is [1, 2]; expected a JSON object"),
        (MirrorNetwork, "config", None, "lacks the metadata 'config'"),
        (MirrorNetwork, "config", {"codes": 5}, "invalid configuration"),
        (OneStepSOM, "is_fitted", 1, "'is_fitted' is 1"),
        (OneStepHM, "config", "paper", "'config' is 'paper'"),
    ],
)
def test_malformed_metadata_is_a_model_file_error(
    saved, tmp_path, model_class, key, value, expected
):
    path = _rewrite(saved[model_class], tmp_path / "bad.npz", model_class, **{key: value})
    with pytest.raises(ModelFileError, match=f"^{re.escape(str(path))}.*{re.escape(expected)}"):
        model_class.load(path)


# -- 7. messages a person can act on: the folder, the earlier report, the NWB file --------
@pytest.mark.parametrize(
    ("argv", "flag"),
    [(["reproduce", "--preset", "quick", "--out"], "--out"), (["export", "--nwb"], "--nwb")],
)
def test_an_output_folder_that_is_a_file_is_named_so(argv, flag, tmp_path, capsys, no_work):
    path = tmp_path / "notadir.txt"
    path.write_text("a file")
    err = refused(capsys, [*argv, str(path), "--quiet"], f"{flag} {path}")
    assert err.endswith("that path is a file; expected a folder"), err
    assert "File exists" not in err and path.read_text() == "a file"


def test_a_report_of_another_preset_names_both_presets(tmp_path, capsys, no_work):
    out = tmp_path / "report"
    out.mkdir()
    earlier = {
        "config": {"preset": "paper", "seeds": 10},
        "config_hash": "0123456789abcdef",
        "seeds": list(range(10)),
        "package_version": "0.0.1",
        "experiments": ["table1"],
    }
    (out / "summary.json").write_text(json.dumps(earlier))
    err = refused(capsys, ["reproduce", "--preset", "quick", "--out", str(out), "--quiet"])
    version = mirror_analysis.__version__
    assert err.endswith(
        f"--out {out} holds the report of another run: preset 'paper' (now 'quick'), "
        f"seeds 0 .. 9 (now seed 0), package version 0.0.1 (now {version}); pass --overwrite "
        "to replace it, or choose another --out"
    ), err
    assert "0123456789abcdef" not in err  # the presets say it; no hashes to compare by eye


def test_an_existing_nwb_file_names_the_argument_in_the_api_and_the_flag_on_the_command_line(
    tmp_path, capsys, no_work
):
    from analyses.export import file_name
    from mirror_analysis.probing.formats.export import check_target

    folder = tmp_path / "nwb"
    folder.mkdir()
    target = folder / file_name(0, "quick")
    target.write_bytes(b"an earlier export")
    with pytest.raises(FileExistsError) as info:
        check_target(target, overwrite=False)
    assert str(info.value) == f"{target} exists; pass overwrite=True to replace it"
    err = refused(capsys, ["export", "--nwb", str(folder), "--preset", "quick", "--quiet"])
    assert err.endswith(f"{target} exists; pass --overwrite to replace it"), err
    assert "overwrite=True" not in err and target.read_bytes() == b"an earlier export"


def test_a_usage_error_is_one_line_without_the_usage_dump(capsys):
    err = refused(capsys, ["reproduce", "--seeds", "two"])
    assert err == (
        "mirror-analysis reproduce: error: argument --seeds: invalid int value: 'two' "
        "(see 'mirror-analysis reproduce --help')"
    )
