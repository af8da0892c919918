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
    assert (
        main(["--steps", "0", "--out", str(tmp_path / "x.parquet"), "--quiet", "--no-cache"]) == 2
    )
    assert "n_steps" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--mode", "teleport"])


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
