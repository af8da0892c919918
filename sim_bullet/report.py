"""Figures for docs/arena.md: docking success and demonstration statistics.

``python -m sim_bullet.report [--docking-starts 200] [--steps 50000] [--seed 1]`` prints
markdown tables: the docking learner's training time, and its success, steps to dock and
action mix (the share of forward / right / left / backward over all the steps of its
episodes) from the authors' docking starts in the PyBullet arena and the twin, beside the
learner with the authors' numbers (``DockingConfig.authors()``) and the scripted
alternative; then, for both continuity modes, the mean length of each behaviour and the
action frequencies per behaviour. ``--no-demonstrations`` skips the demonstrations; ``--ablation``
adds the learner's ablation table (each departure from the authors' numbers reverted alone,
and other training seeds; twin).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import pandas as pd

from .demonstrations import record_demonstrations
from .docking import ScriptedDocking, train_docking
from .docking_evaluation import evaluate_docking, evaluate_twin
from .docking_task import DockingConfig

#: Column order of the action mix in the docking table.
MIX_ORDER: tuple[str, ...] = ("forward", "right", "left", "backward")


def _trained(cfg: DockingConfig) -> tuple[object, str]:
    t0, c0 = time.perf_counter(), time.process_time()
    policy = train_docking(cfg)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return policy, (
        f"{wall:.1f} s wall clock, {cpu:.1f} s CPU ({cfg.n_updates} x {cfg.batch} = "
        f"{cfg.n_steps} steps on the kinematic twin, {policy.info['train_episodes']} episodes, "
        f"{policy.info['train_rewards']} rewards)"
    )


def docking_table(n: int, seed: int) -> str:
    """Markdown table of docking from the authors' starts: success, steps and action mix."""
    policy, how = _trained(DockingConfig())
    authors, how_authors = _trained(DockingConfig.authors())
    lines = [
        f"Actor-critic (default) trained in {how}.",
        f"Actor-critic with the authors' numbers trained in {how_authors}.",
        "",
        "| controller | arena | starts | docked | lost from view | timeout | steps to dock "
        "| forward | right | left | backward |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    controllers = (
        ("actor-critic (default)", policy),
        ("actor-critic, authors' numbers", authors),
        ("scripted", ScriptedDocking()),
    )
    for name, ctrl in controllers:
        for backend in ("bullet", "twin"):
            r = evaluate_docking(ctrl, n, seed, backend=backend)
            mix = " | ".join(f"{100 * r['action_mix'][a]:.1f} %" for a in MIX_ORDER)
            lines.append(
                f"| {name} | {backend} | {n} | {100 * r['success_rate']:.1f} % | "
                f"{100 * r['lost_rate']:.1f} % | {100 * r['timeout_rate']:.1f} % | "
                f"{r['mean_steps']:.1f} ± {r['std_steps']:.1f} | {mix} |"
            )
    return "\n".join(lines)


def ablation_table(n: int = 1000, seed: int = 1) -> str:
    """Markdown table: twin docking of the default learner, of each departure from the
    authors' numbers reverted alone, of the authors' numbers, and of other training seeds."""
    d = DockingConfig()
    a = DockingConfig.authors()
    rows = [
        ("default", d),
        ("one-hot view code (the tabular reading)", replace(d, view_code=a.view_code)),
        (f"gamma {a.gamma} (the authors')", replace(d, gamma=a.gamma)),
        (
            f"no eligibility traces, lambda {a.trace_decay} (the authors')",
            replace(d, trace_decay=0.0),
        ),
        (f"critic_init {a.critic_init} (zero weights, the authors')", replace(d, critic_init=0.0)),
        ("the authors' numbers (all four)", a),
    ]
    rows += [(f"default, seed {k}", replace(d, seed=k)) for k in (1, 2, 3)]
    lines = [
        f"Twin, {n} docking starts (seed {seed}), greedy policy, 200-step timeout.",
        "",
        "| learner | docked | lost from view | timeout | steps to dock | training CPU |",
        "|---|---|---|---|---|---|",
    ]
    for name, cfg in rows:
        policy, _ = _trained(cfg)
        r = evaluate_twin(policy, n, seed)
        lines.append(
            f"| {name} | {100 * r['success_rate']:.1f} % | {100 * r['lost_rate']:.1f} % | "
            f"{100 * r['timeout_rate']:.1f} % | {r['mean_steps']:.1f} | "
            f"{policy.info['train_cpu_seconds']:.1f} s |"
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
    ap.add_argument(
        "--no-demonstrations", action="store_true", help="skip the demonstration tables"
    )
    ap.add_argument(
        "--ablation",
        action="store_true",
        help="also print the docking learner's ablation table (twin; about 3 minutes)",
    )
    args = ap.parse_args(argv)
    print("## Docking\n")
    print(docking_table(args.docking_starts, args.seed))
    if args.ablation:
        print("\n## Docking learner: ablation\n")
        print(ablation_table())
    if args.no_demonstrations:
        return 0
    for mode in ("jump", "continue"):
        print(f"\n## Demonstrations ({mode})\n")
        print(demonstration_tables(args.steps, args.seed, mode))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
