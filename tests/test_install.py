"""What a newcomer does with README's two commands: nothing either leaves behind breaks the other.

The compiled training loops are cached in the cache folder (``numba/``), never in the
installed package: a cache written into ``site-packages/mirror_analysis/`` outlives
``pip uninstall`` and the folder it leaves then shadows an editable install of the package.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from mirror_analysis._cache_home import COMPILED_FOLDER

REPO = Path(__file__).resolve().parents[1]


def _tracked_copy(dest: Path) -> Path:
    """The repository's tracked files (as a fresh clone has them), copied to ``dest``."""
    files = subprocess.run(
        ["git", "ls-files", "-z"], cwd=REPO, check=True, capture_output=True
    ).stdout.split(b"\0")
    for name in filter(None, files):
        src, out = REPO / os.fsdecode(name), dest / os.fsdecode(name)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(src.read_bytes())
    return dest


def _site_packages(venv: Path) -> Path:
    code = "import sysconfig; print(sysconfig.get_path('purelib'))"
    out = subprocess.run(
        [str(venv / "bin" / "python"), "-c", code], check=True, capture_output=True, text=True
    )
    return Path(out.stdout.strip())


@pytest.mark.slow
@pytest.mark.skipif(not (REPO / ".git").exists(), reason="needs the git checkout")
def test_install_compile_then_editable_install_leaves_a_working_command(tmp_path):
    src, venv, cache, elsewhere = (tmp_path / n for n in ("src", "venv", "cache", "elsewhere"))
    _tracked_copy(src)
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")} | {
        "MIRROR_ANALYSIS_CACHE": str(cache),
        "PIP_DISABLE_PIP_VERSION_CHECK": "1",
    }
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"

    def run(*args: str, cwd: Path = elsewhere) -> subprocess.CompletedProcess[str]:
        done = subprocess.run(list(args), cwd=cwd, env=env, capture_output=True, text=True)
        assert done.returncode == 0, f"{' '.join(args)}:\n{done.stdout}\n{done.stderr}"
        return done

    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    run("pip", "install", "-q", ".", cwd=src)  # README's first command, its install
    installed = _site_packages(venv) / "mirror_analysis"
    assert (installed / "__init__.py").exists()
    # a command that compiles the training loops, from outside the repository
    run("mirror-analysis", "train", "--toy", "--preset", "quick", "--quiet", "--out", "m.npz")
    compiled = list((cache / COMPILED_FOLDER).rglob("*.nbi"))
    assert compiled, "the compiled loops were not cached in the cache folder"
    left = [p for p in installed.rglob("*") if p.suffix in (".nbi", ".nbc")]
    assert left == [], f"compiled code written into the installed package: {left[:3]}"

    run("pip", "install", "-q", "-e", ".[test]", cwd=src)  # README's second command, its install
    assert not installed.exists(), f"the uninstall left {sorted(installed.rglob('*'))[:5]}"
    assert run("mirror-analysis", "--help").stdout.startswith("usage: mirror-analysis")
    where = run("python", "-c", "import mirror_analysis; print(mirror_analysis.__file__)")
    assert Path(where.stdout.strip()) == src / "mirror_analysis" / "__init__.py"
    run("mirror-analysis", "train", "--toy", "--preset", "quick", "--quiet", "--out", "m2.npz")
    assert (elsewhere / "m2.npz").exists()


def test_ci_runs_readmes_test_command_in_a_fresh_virtual_environment():
    commands = (REPO / "README.md").read_text().split("```bash\n", 1)[1].splitlines()
    ci = (REPO / ".ci" / "run").read_text().splitlines()
    assert commands[1] in ci, "CI must run README's test command as it is"
    assert any("-m venv" in line for line in ci), "CI must install into a new environment"


_FIT = (
    "import numpy as np; from mirror_analysis import MirrorNetwork, preset; "
    "from mirror_analysis.synthetic import toy_demonstrations; "
    "c = preset('quick').replace(training=preset('quick').training.__class__("
    "hm_samples=300, som_samples=300)); "
    "MirrorNetwork(c).fit(toy_demonstrations(400, np.random.default_rng(0)), progress=False)"
)


def _compiled_files(folder: Path, since: float) -> list[Path]:
    return [
        p for p in folder.rglob("*") if p.suffix in (".nbi", ".nbc") and p.stat().st_mtime >= since
    ]


@pytest.mark.parametrize("where", ["cache", "numba_cache_dir", "unwritable"])
def test_compiled_loops_are_cached_outside_the_package(tmp_path, where):
    """The compiled loops go to ``<cache>/numba`` (or ``$NUMBA_CACHE_DIR``); when neither
    can be written they are compiled in memory, and never written beside the package."""
    import time

    import mirror_analysis

    package = Path(mirror_analysis.__file__).parent
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    env["MIRROR_ANALYSIS_CACHE"] = str(blocker / "cache" if where == "unwritable" else tmp_path)
    if where == "numba_cache_dir":
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "theirs")
    since = time.time() - 1
    subprocess.run([sys.executable, "-c", _FIT], check=True, env=env, capture_output=True)
    assert _compiled_files(package, since) == []
    ours = _compiled_files(tmp_path / COMPILED_FOLDER, since)
    theirs = _compiled_files(tmp_path / "theirs", since)
    assert (bool(ours), bool(theirs)) == {
        "cache": (True, False),
        "numba_cache_dir": (False, True),
        "unwritable": (False, False),
    }[where]
