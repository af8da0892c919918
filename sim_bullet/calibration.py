"""Measure what one control step does in the PyBullet arena.

``python -m sim_bullet.calibration [--steps N] [--seed S]`` applies a random action sequence
(uniform over ACTIONS) from random states away from the walls and reports, per action, the mean
and standard deviation of the displacement along the heading, the lateral drift, and the turn
angle. The figures go into docs/arena.md; the tests check the calibration within the measured
tolerance.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .arena import Arena, ArenaConfig
from .vocabulary import ACTIONS, State, wrap_angle


@dataclass(frozen=True)
class StepMeasure:
    """One measured control step."""

    action: str
    along: float  # displacement along the initial heading (+ = forward), units
    lateral: float  # displacement perpendicular to it (+ = to the robot's right), units
    turn: float  # heading change (+ = right), rad


def measure_step(before: State, after: State, action: str) -> StepMeasure:
    """Decompose the change between two states into along / lateral / turn."""
    dx, dy = after.x - before.x, after.y - before.y
    c, s = math.cos(before.phi), math.sin(before.phi)
    along = -(dx * c + dy * s)  # forward direction is (-cos phi, -sin phi)
    # The robot's right-hand direction in (x, y) is (sin phi, -cos phi).
    lateral = dx * s - dy * c
    return StepMeasure(action, along, lateral, wrap_angle(after.phi - before.phi))


def measure(n_steps: int = 4000, seed: int = 0, config: ArenaConfig | None = None) -> pd.DataFrame:
    """Measure ``n_steps`` random control steps; one row per step."""
    rng = np.random.default_rng(seed)
    rows = []
    with Arena(config) as arena:
        g = arena.geometry
        state = arena.reset(State(g.depth / 2, 0.0, 0.0))
        for _ in range(n_steps):
            if not (12 < state.x < g.depth - 12 and abs(state.y) < g.half_width - 12):
                state = arena.reset(
                    State(
                        float(rng.uniform(20, g.depth - 20)),
                        float(rng.uniform(-10, 10)),
                        float(rng.uniform(-math.pi, math.pi)),
                    )
                )
            action = ACTIONS[int(rng.integers(len(ACTIONS)))]
            after = arena.apply(action)
            m = measure_step(state, after, action)
            rows.append((m.action, m.along, m.lateral, m.turn))
            state = after
    return pd.DataFrame(rows, columns=["action", "along", "lateral", "turn"])


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard deviation per action (translations in units, turns in rad)."""
    out = df.groupby("action")[["along", "lateral", "turn"]].agg(["mean", "std"])
    return out.reindex(list(ACTIONS))


def main(argv: list[str] | None = None) -> int:
    """Print the calibration table (markdown)."""
    ap = argparse.ArgumentParser(prog="python -m sim_bullet.calibration", description=__doc__)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    cfg = ArenaConfig()
    df = measure(args.steps, args.seed, cfg)
    s = summarise(df)
    print(
        f"# {args.steps} random steps, seed {args.seed}; ArenaConfig: time_step={cfg.time_step}, "
        f"substeps={cfg.substeps}, drive_substeps={cfg.drive_substeps}, "
        f"forward_gain={cfg.forward_gain}, turn_gain={cfg.turn_gain}"
    )
    print("| action | n | along (units) | lateral (units) | turn (rad) |")
    print("|---|---|---|---|---|")
    counts = df.groupby("action").size()
    for a in ACTIONS:
        r = s.loc[a]
        print(
            f"| {a} | {counts[a]} | {r[('along', 'mean')]:+.4f} ± {r[('along', 'std')]:.4f} "
            f"| {r[('lateral', 'mean')]:+.4f} ± {r[('lateral', 'std')]:.4f} "
            f"| {r[('turn', 'mean')]:+.4f} ± {r[('turn', 'std')]:.4f} |"
        )
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
