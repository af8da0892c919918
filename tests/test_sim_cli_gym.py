"""The `demonstrate` subcommand and the Gymnasium environment."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analyses.demonstrate import main
from sim_bullet import COLUMNS, State


def test_demonstrate_writes_parquet(tmp_path: Path, _isolated_cache: Path) -> None:
    out = tmp_path / "d.parquet"
    rc = main(
        [
            "--steps",
            "300",
            "--seed",
            "1",
            "--workers",
            "1",
            "--out",
            str(out),
            "--quiet",
            "--mode",
            "continue",
            "--cache-dir",
            str(_isolated_cache),
        ]
    )
    assert rc == 0
    df = pd.read_parquet(out)
    assert tuple(df.columns) == COLUMNS and len(df) == 300
    assert set(df.behaviour) <= {"go", "pick", "lift"}


def test_demonstrate_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x.parquet"
    for argv, named in (
        (["--steps", "0"], "argument --steps: 0; expected an integer >= 1"),
        (["--seed", "-2"], "argument --seed: -2; expected an integer >= 0"),
        (["--workers", "two"], "argument --workers: invalid int value: 'two'"),
        (["--mode", "teleport"], "argument --mode: invalid choice: 'teleport'"),
    ):
        with pytest.raises(SystemExit) as exc:
            main([*argv, "--out", str(out), "--quiet", "--no-cache"])
        err = capsys.readouterr().err
        assert exc.value.code == 2 and err.count("\n") == 1, err
        assert named in err and "n_steps" not in err  # the flag, not the Python argument
    assert not out.exists()


#: Import sim_bullet, connect two arenas and record a few steps in a fresh interpreter; with
#: ``sys.stdout`` replaced by a StringIO as a notebook kernel does (no file descriptor),
#: when ``as_kernel``.
_QUIET = """
import io, sys
if sys.argv[1] == "kernel":
    sys.stdout = io.StringIO()
import sim_bullet
sim_bullet.Arena().close()
with sim_bullet.Arena() as arena:
    arena.reset(sim_bullet.State(20.0, 0.0, 0.0))
    arena.apply("forward")
sys.__stdout__.write("done\\n")
"""


@pytest.mark.parametrize("mode", ["pipe", "kernel"])
def test_pybullet_prints_no_banner(mode: str) -> None:
    """Neither "pybullet build time: ..." (fd 2, at import) nor "argv[0]=" (fd 1, at each
    connection) reaches the output, whatever ``sys.stdout`` is."""
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-c", _QUIET, mode], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == "done\n" and done.stderr == ""


def test_progress_bars_are_text_bars_in_a_notebook_too() -> None:
    """``tqdm.auto`` in a Jupyter kernel without ipywidgets warns (TqdmWarning: IProgress not
    found); the bars are plain tqdm on standard error."""
    import tqdm.std

    from mirror_analysis import progress

    assert progress.tqdm is tqdm.std.tqdm


def test_gym_env_passes_check_env() -> None:
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from sim_bullet.gym_env import ArenaEnv

    env = ArenaEnv("pick")
    try:
        check_env(env, skip_render_check=True)
        assert isinstance(env.action_space, gym.spaces.Discrete) and env.action_space.n == 4
        o1, _ = env.reset(seed=3)
        o2, _ = env.reset(seed=3)
        np.testing.assert_array_equal(o1, o2)
        assert env.observation_space.contains(o1)
    finally:
        env.close()


def test_gym_env_reward_and_termination() -> None:
    from sim_bullet.gym_env import ArenaEnv

    env = ArenaEnv("pick")
    try:
        _, info = env.reset(seed=0, options={"state": State(4.0, 0.0, 0.0)})
        assert info["teacher_action"] in ("forward", "backward", "right", "left")
        total, terminated, truncated, n = 0.0, False, False, 0
        while not (terminated or truncated):
            _, r, terminated, truncated, _ = env.step(0)  # forward to the table
            total += r
            n += 1
        assert terminated and total == 1.0 and n <= 3
        env.reset(seed=0, options={"state": State(10.0, 0.0, 1.5)})
        _, r, terminated, _, _ = env.step(2)  # turn right: the target leaves the view
        assert terminated and r == -0.3
        with pytest.raises(ValueError, match="action"):
            env.step(7)
    finally:
        env.close()


def test_gym_env_render_and_truncation() -> None:
    from sim_bullet.gym_env import ArenaEnv

    env = ArenaEnv("go", max_episode_steps=3, render_mode="rgb_array")
    try:
        env.reset(seed=1, options={"state": State(40.0, 0.0, 3.0)})
        truncated = False
        for _ in range(3):
            _, _, terminated, truncated, _ = env.step(0)
        assert truncated and not terminated
        img = env.render()
        assert img is not None and img.ndim == 3
    finally:
        env.close()
