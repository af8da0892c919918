"""Shared fixtures: every random test draws from one seeded ``numpy.random.Generator``."""

from __future__ import annotations

import numpy as np
import pytest

TEST_SEED = 20050101


@pytest.fixture
def rng() -> np.random.Generator:
    """A freshly seeded generator, identical in every test that asks for it."""
    return np.random.default_rng(TEST_SEED)
