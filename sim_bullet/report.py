"""Figures for docs/arena.md: docking success and demonstration statistics.

``python -m sim_bullet.report [--docking-starts 200] [--steps 50000] [--seed 1]`` prints
markdown tables: the docking learner's training time and its success in the PyBullet arena
and the twin (and the scripted alternative's), then, for both continuity modes, the mean
length of each behaviour and the action frequencies per behaviour.
"""

from __future__ import annotations

import argparse
import time

import pandas as pd

from .demonstrations import record_demonstrations
from .docking import DockingConfig, ScriptedDocking, evaluate_docking, train_docking


def docking_table(n: int, seed: int) -> str:
    """Markdown table of docking success (learner and scripted, bullet and twin)."""
    t0 = time.perf_counter()
    policy = train_docking(DockingConfig())
    train_s = time.perf_counter() - t0
    lines = [
        f"Actor-critic trained in {train_s:.1f} s ({policy.info['train_episodes']} episodes, "
        f"{DockingConfig().n_updates} x {DockingConfig().batch} steps on the kinematic twin).",
        "",
        "| controller | arena | starts | docked | lost from view | timeout | steps to dock |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, ctrl in (("actor-critic (default)", policy), ("scripted", ScriptedDocking())):
        for backend in ("bullet", "twin"):
            r = evaluate_docking(ctrl, n, seed, backend=backend)
            lines.append(
                f"| {name} | {backend} | {n} | {100 * r['success_rate']:.1f} % | "
                f"{100 * r['lost_rate']:.1f} % | {100 * r['timeout_rate']:.1f} % | "
                f"{r['mean_steps']:.1f} ± {r['std_steps']:.1f} |"
            )
    return "\n".join(lines)


def demonstration_tables(steps: int, seed: int, mode: str) -> str:
    """Markdown tables of behaviour lengths and action frequencies for one mode."""
    t0 = time.perf_counter()
    df = record_demonstrations(steps, seed=seed, mode=mode, cache=False, progress=False)
    dt = time.perf_counter() - t0
    ep = df.groupby("episode").agg(b=("behaviour", "first"), n=("step", "size")).iloc[:-1]
    lengths = ep.groupby("b")["n"].agg(["count", "mean", "std", "min", "max"])
    lengths = lengths.reindex(["go", "pick", "lift"])
    freq = pd.crosstab(df["behaviour"], df["action"], normalize="index")
    freq = freq.reindex(
        index=["go", "pick", "lift"], columns=["forward", "backward", "right", "left"]
    )
    freq = freq.fillna(0.0)
    out = [
        f"Mode '{mode}', {steps} steps, seed {seed} ({dt:.1f} s, one process); "
        f"all behaviours: mean {ep['n'].mean():.1f} steps per episode; "
        f"direction changes on {100 * df['direction_change'].mean():.1f} % of steps.",
        "",
        "| behaviour | episodes | mean length | std | min | max |",
        "|---|---|---|---|---|---|",
    ]
    for b, r in lengths.iterrows():
        out.append(
            f"| {b} | {int(r['count'])} | {r['mean']:.1f} | {r['std']:.1f} | "
            f"{int(r['min'])} | {int(r['max'])} |"
        )
    out += ["", "| behaviour | forward | backward | right | left |", "|---|---|---|---|---|"]
    for b, r in freq.iterrows():
        out.append(f"| {b} | " + " | ".join(f"{100 * v:.1f} %" for v in r.to_numpy()) + " |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """Print all tables."""
    ap = argparse.ArgumentParser(prog="python -m sim_bullet.report", description=__doc__)
    ap.add_argument("--docking-starts", type=int, default=200)
    ap.add_argument("--steps", type=int, default=50_000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    print("## Docking\n")
    print(docking_table(args.docking_starts, args.seed))
    for mode in ("jump", "continue"):
        print(f"\n## Demonstrations ({mode})\n")
        print(demonstration_tables(args.steps, args.seed, mode))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
