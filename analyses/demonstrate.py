"""``mirror-analysis demonstrate``: record the teacher's demonstrations to a Parquet file.

Examples
--------
    mirror-analysis demonstrate --steps 500000 --seed 1 --workers 2 --out demos.parquet
    python -m analyses.demonstrate --steps 20000 --mode continue --out demos.parquet
"""

from __future__ import annotations

import argparse
import json
import logging
import time

from .cli_checks import (
    CommandParser,
    add_cache_dir,
    add_seed,
    add_workers,
    check_output_file,
    int_argument,
    run_interruptible,
    usage_error,
)

PROG = "mirror-analysis demonstrate"


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of the subcommand (built without importing the arena)."""
    ap = CommandParser(
        prog=PROG,
        description="Record the teacher robot looping go -> pick -> lift in the PyBullet arena "
        "and write the demonstrations (one row per control step) to a Parquet file.",
    )
    ap.add_argument(
        "--steps", type=int_argument(1), default=500_000, metavar="N", help="control steps (rows)"
    )
    add_seed(
        ap, "the recording (its root seed: the same seed gives the same table, whatever --workers)"
    )
    add_workers(
        ap, "worker processes recording segments side by side; the table is the same for any number"
    )
    ap.add_argument(
        "--mode",
        choices=("jump", "continue"),
        default="jump",
        help="at a change of behaviour: 'jump' re-places the robot at a random start state of "
        "the next behaviour (as the authors did), 'continue' goes on from where it is",
    )
    ap.add_argument(
        "--backend",
        choices=("bullet", "twin"),
        default="bullet",
        help="the body: 'bullet' is the PyBullet arena (physics), 'twin' its kinematic twin "
        "(same geometry, step sizes and collisions, exact kinematics, no physics engine)",
    )
    ap.add_argument(
        "--out", default="demonstrations.parquet", metavar="FILE", help="output Parquet file"
    )
    add_cache_dir(ap)
    ap.add_argument("--no-cache", action="store_true", help="neither read nor write the cache")
    ap.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the subcommand; returns the exit code (2, with one line, for a refused argument).

    ``--out`` is checked (:func:`~analyses.cli_checks.check_output_file`) before recording.
    """
    args = build_parser().parse_args(argv)
    try:
        out = check_output_file(args.out, "--out")
    except ValueError as exc:
        return usage_error(PROG, exc)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO)
    from sim_bullet import record_demonstrations
    from sim_bullet.demonstrations import write_demonstrations

    t0 = time.perf_counter()
    try:
        df = record_demonstrations(
            args.steps,
            seed=args.seed,
            mode=args.mode,
            workers=args.workers,
            cache_dir=args.cache_dir,
            cache=not args.no_cache,
            progress=not args.quiet,
            backend=args.backend,
        )
    except ValueError as exc:
        return usage_error(PROG, exc)
    write_demonstrations(df, out)
    if not args.quiet:
        dt = time.perf_counter() - t0
        lengths = df.groupby("episode").agg(b=("behaviour", "first"), n=("step", "size"))
        summary = {
            "rows": len(df),
            "seconds": round(dt, 2),
            "mean_episode_length": lengths.groupby("b")["n"].mean().round(2).to_dict(),
            "attrs": df.attrs,
        }
        print(f"wrote {out}")
        print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(run_interruptible("python -m analyses.demonstrate", main))
