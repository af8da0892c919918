"""Tables for docs/arena.md: the docking learner measured, and the behaviours' lengths.

``python -m sim_bullet.report [--seeds 2004 1 2 3] [--starts 1000] [--steps 100000]`` prints
Markdown tables:

* the authors' docking learner, one per learner seed, trained with the authors' numbers,
  docking from the authors' starts in four worlds: their point robot without collisions
  (none rejected), the same with the drift of their teacher's world, the kinematic twin's
  robot (a 1.5-unit circle that stops at contact, from the starts where it can stand) and the
  PyBullet arena (the same starts): docked, lost from view, timed out, steps to dock and the
  action mix, beside the authors' figures;
* its learning curve: the docking rate of the point robot after 10k, 30k, 100k, 300k and 1M
  training steps, and the training cost;
* for both continuity modes, the mean length of each behaviour and the action frequencies
  per behaviour of the demonstrations, beside the authors' lengths.

``--no-demonstrations`` skips the last part.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence

import pandas as pd

from .demonstrations import record_demonstrations
from .docking import training_stages
from .docking_evaluation import AUTHORS_DRIFT, evaluate_docking, evaluate_twin
from .docking_task import DockingConfig

#: Column order of the action mix.
MIX_ORDER: tuple[str, ...] = ("forward", "backward", "right", "left")
#: The training steps of the learning curve.
CURVE_STEPS: tuple[int, ...] = (10_000, 30_000, 100_000, 300_000, 1_000_000)
#: The authors' figures (their simulator, run headless: docs/authors_simulator.md).
AUTHORS_DOCKING = "80-94 % of 1,000 starts dock, in 19-22 steps (4 learner seeds)"
AUTHORS_LENGTHS = {"go": "14-18", "pick": "22-24", "lift": "40", "all": "25-26"}


def markdown(frame: pd.DataFrame) -> str:
    """A Markdown table of ``frame`` (no index)."""
    head = "| " + " | ".join(map(str, frame.columns)) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    body = ["| " + " | ".join(map(str, row)) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([head, rule, *body])


def _row(seed: int, world: str, r: dict) -> dict[str, object]:
    return {
        "learner seed": seed,
        "world": world,
        "starts": r["n"],
        "docked": f"{100 * r['success_rate']:.1f} %",
        "lost from view": f"{100 * r['lost_rate']:.1f} %",
        "timeout": f"{100 * r['timeout_rate']:.1f} %",
        "steps to dock": f"{r['mean_steps']:.1f} ± {r['std_steps']:.1f}",
        **{a: f"{100 * r['action_mix'][a]:.0f} %" for a in MIX_ORDER},
    }


def docking_tables(seeds: Sequence[int], n: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The docking table (one row per learner seed and world) and the learning curve."""
    rows, curve = [], []
    for seed in seeds:
        cfg = DockingConfig(seed=seed)
        for steps, policy in training_stages(cfg, stops=CURVE_STEPS):
            r = evaluate_twin(policy, n, seed=0)
            curve.append(
                {
                    "learner seed": seed,
                    "training steps": steps,
                    "docked": round(100 * r["success_rate"], 1),
                    "training CPU (s)": round(policy.info["train_cpu_seconds"], 1),
                }
            )
        worlds = (
            ("point robot (the authors' world)", r),
            ("point robot with the drift", evaluate_twin(policy, n, 0, drift=AUTHORS_DRIFT)),
            ("twin: footprint and collisions", evaluate_twin(policy, n, 0, footprint=True)),
            ("PyBullet", evaluate_docking(policy, n, 0, backend="bullet")),
        )
        rows += [_row(seed, world, res) for world, res in worlds]
    return pd.DataFrame(rows), pd.DataFrame(curve)


def demonstration_tables(steps: int, seed: int, mode: str) -> tuple[str, pd.DataFrame]:
    """A sentence and the table of behaviour lengths and action frequencies for one mode."""
    t0 = time.perf_counter()
    df = record_demonstrations(steps, seed=seed, mode=mode, cache=False, progress=False)
    dt = time.perf_counter() - t0
    ep = df.groupby("episode").agg(b=("behaviour", "first"), n=("step", "size")).iloc[:-1]
    lengths = ep.groupby("b")["n"].agg(["count", "mean", "std", "min", "max"])
    lengths = lengths.reindex(["go", "pick", "lift"])
    freq = pd.crosstab(df["behaviour"], df["action"], normalize="index")
    freq = freq.reindex(index=["go", "pick", "lift"], columns=list(MIX_ORDER)).fillna(0.0)
    table = pd.DataFrame(
        {
            "episodes": lengths["count"].astype(int),
            "mean length": lengths["mean"].round(1),
            "sd": lengths["std"].round(1),
            "min": lengths["min"].astype(int),
            "max": lengths["max"].astype(int),
            "the authors' code": [AUTHORS_LENGTHS[b] for b in lengths.index],
            **{a: (100 * freq[a]).round(1).astype(str) + " %" for a in MIX_ORDER},
        }
    )
    sentence = (
        f"Mode '{mode}', {steps} steps, seed {seed} ({dt:.0f} s): all behaviours "
        f"{ep['n'].mean():.1f} steps per episode on average (the authors' code: "
        f"{AUTHORS_LENGTHS['all']}; the paper: about 25); direction changes on "
        f"{100 * df['direction_change'].mean():.1f} % of steps."
    )
    return sentence, table.rename_axis("behaviour").reset_index()


def main(argv: list[str] | None = None) -> int:
    """Print all tables."""
    ap = argparse.ArgumentParser(prog="python -m sim_bullet.report", description=__doc__)
    ap.add_argument("--seeds", type=int, nargs="+", default=[2004, 1, 2, 3])
    ap.add_argument("--starts", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=1, help="seed of the demonstrations")
    ap.add_argument(
        "--no-demonstrations", action="store_true", help="skip the demonstration tables"
    )
    args = ap.parse_args(argv)
    table, curve = docking_tables(args.seeds, args.starts)
    print(f"## Docking (the authors: {AUTHORS_DOCKING})\n")
    print(markdown(table))
    print("\n## Learning curve (point robot, docked)\n")
    print(markdown(curve))
    if args.no_demonstrations:
        return 0
    for mode in ("jump", "continue"):
        sentence, lengths = demonstration_tables(args.steps, args.seed, mode)
        print(f"\n## Demonstrations ({mode})\n\n{sentence}\n")
        print(markdown(lengths))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
