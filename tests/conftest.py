"""Shared fixtures: every random test draws from one seeded ``numpy.random.Generator``."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

TEST_SEED = 20050101


@pytest.fixture
def rng() -> np.random.Generator:
    """A freshly seeded generator, identical in every test that asks for it."""
    return np.random.default_rng(TEST_SEED)


@pytest.fixture(scope="session", autouse=True)
def _isolated_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Keep every cache (docking learner, demonstrations) out of the user's home."""
    root = tmp_path_factory.getbasetemp() / "cache"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MIRROR_ANALYSIS_CACHE", str(root))
        yield root


def tiny_network_config():
    """A 12 x 12 HM / 10 x 10 SOM hierarchy trained on 8,000 examples per layer."""
    from mirror_analysis import NetworkConfig, TrainingConfig
    from mirror_analysis.model.config import HMConfig, SOMConfig

    return NetworkConfig(
        hm=HMConfig(n_rows=12, n_cols=12),
        som=SOMConfig(n_rows=10, n_cols=10),
        training=TrainingConfig(hm_samples=8000, som_samples=8000),
    )


def tiny_reproduce_config(seeds: int = 1):
    """A reproduction small enough for a test: 10 x 10 HM, 8 x 8 SOM, 2,500 demonstration
    steps, 30 Table 1 steps per behaviour."""
    from analyses.common import ReproduceConfig
    from mirror_analysis import NetworkConfig, TrainingConfig
    from mirror_analysis.model.config import HMConfig, SOMConfig

    net = NetworkConfig(
        hm=HMConfig(n_rows=10, n_cols=10),
        som=SOMConfig(n_rows=8, n_cols=8),
        training=TrainingConfig(hm_samples=3000, som_samples=3000),
    )
    return ReproduceConfig(
        preset="quick",
        seeds=seeds,
        demo_steps=2500,
        test_steps=500,
        table1_steps=30,
        closed_loop_episodes=1,
        network=net,
    )


def toy_pair(seed: int, n_test: int):
    """4,000 training and ``n_test`` test rows of the toy stream, from one seed."""
    from mirror_analysis.synthetic import toy_demonstrations

    rng = np.random.default_rng(seed)
    return toy_demonstrations(4000, rng), toy_demonstrations(n_test, rng)


def table1_steps(rows):
    """Table 1 steps from ``(behaviour, teacher, student, repeat)``: one row per step."""
    import pandas as pd

    out = [(b, t, s) for b, t, s, k in rows for _ in range(k)]
    return pd.DataFrame(out, columns=["behaviour", "teacher_action", "student_action"])


def hand_table1_steps():
    """A hand-counted Table 1 protocol: 6 'go', 3 'pick' and 2 'lift' steps."""
    return table1_steps(
        [
            ("go", "forward", "forward", 3),
            ("go", "forward", "left", 2),
            ("go", "left", "forward", 1),
            ("pick", "right", "right", 1),
            ("pick", "right", "backward", 1),
            ("pick", "left", "backward", 1),
            ("lift", "backward", "backward", 2),
        ]
    )
