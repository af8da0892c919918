"""A synthetic demonstration stream for tests and physics-free demos.

The same table schema as ``sim_bullet``'s demonstrations (docs/arena.md section 8), produced by
a toy teacher whose motor command depends on the word in the same visual state: so a
network can only perform it by letting the language input select the action.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mirror_analysis.model.encoding import WORDS


def toy_action(behaviour: str, x: float, y: float, phi: float) -> str:
    """The toy teacher: 'go' forward far from the wall, else left; 'pick' turns toward
    y = 0 then goes forward; 'lift' backs off while close, then turns right."""
    if behaviour == "go":
        return "forward" if x > 10.0 else "left"
    if behaviour == "pick":
        if abs(y) < 8.0:
            return "forward"
        return "left" if y > 0 else "right"
    if behaviour == "lift":
        return "backward" if x < 16.0 else "right"
    raise ValueError(f"unknown behaviour {behaviour!r}; expected one of {WORDS}")


def toy_demonstrations(
    n_steps: int, rng: np.random.Generator, *, episode_length: int = 25
) -> pd.DataFrame:
    """``n_steps`` rows of the toy teacher, behaviours looping go -> pick -> lift.

    States are drawn uniformly in the vision frame (x in [0, 33], y in [-30, 30], any phi).
    """
    if n_steps < 1 or episode_length < 1:
        raise ValueError(
            f"need n_steps >= 1 and episode_length >= 1, got {n_steps}, {episode_length}"
        )
    step = np.arange(n_steps)
    episode = step // episode_length
    behaviour = np.asarray(WORDS, dtype=object)[episode % len(WORDS)]
    x = rng.uniform(0.0, 33.0, n_steps)
    y = rng.uniform(-30.0, 30.0, n_steps)
    phi = rng.uniform(-np.pi, np.pi, n_steps)
    action = np.array([toy_action(b, *s) for b, *s in zip(behaviour, x, y, phi, strict=True)])
    change = np.r_[False, action[1:] != action[:-1]]
    return pd.DataFrame(
        {
            "episode": episode.astype(np.int64),
            "step": (step % episode_length).astype(np.int64),
            "behaviour": behaviour.astype(str),
            "x": x,
            "y": y,
            "phi": phi,
            "vision_x": x,
            "vision_y": y,
            "vision_phi": phi,
            "action": action,
            "direction_change": change,
        }
    )
