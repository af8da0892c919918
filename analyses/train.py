"""Train one hierarchy and measure it: ``mirror-analysis train``.

``run`` trains on a demonstration table (a Parquet file written by ``mirror-analysis
demonstrate``) or, without one, on the toy stream of :mod:`mirror_analysis.synthetic`, then
measures recognition and performance on held-out rows of the same kind.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow

from mirror_analysis import MirrorNetwork, NetworkConfig, preset
from mirror_analysis._validation import check_table
from mirror_analysis.model.config import PRESETS, CodeConfig
from mirror_analysis.model.demonstrations import DEMONSTRATION_COLUMNS
from mirror_analysis.model.demonstrations import (
    check_demonstrations as check_network_demonstrations,
)
from mirror_analysis.synthetic import toy_demonstrations

from .cli_checks import check_output_file, run_interruptible, usage_error

#: What ``--data`` must be, for the messages.
_DATA_EXPECTED = (
    "expected a demonstration table (.parquet) written by 'mirror-analysis demonstrate'"
)
#: What reading an unreadable Parquet file can raise (pyarrow and pandas).
_READ_ERRORS = (pyarrow.ArrowException, OSError, ValueError, TypeError, KeyError, IndexError)


def evaluate(net: MirrorNetwork, data: pd.DataFrame) -> pd.DataFrame:
    """Recognition (word reported) and performance (action produced) accuracy per behaviour.

    Performance is scored against the teacher's action in the same state, as in Table 1.
    """
    codes = net.encode_demonstrations(data)
    rec = net.recognise(codes.vision, codes.motor)
    perf = net.perform(codes.vision, list(data["behaviour"]))
    scored = pd.DataFrame(
        {
            "behaviour": data["behaviour"].to_numpy(),
            "recognised": rec.word == data["behaviour"].to_numpy(),
            "performed": perf.action == data["action"].to_numpy(),
        }
    )
    table = scored.groupby("behaviour", sort=False).agg(
        steps=("recognised", "size"),
        recognition_accuracy=("recognised", "mean"),
        performance_errors=("performed", lambda s: int((~s).sum())),
        performance_accuracy=("performed", "mean"),
    )
    return table.reset_index()


def run(
    config: NetworkConfig,
    data: pd.DataFrame | None = None,
    test_data: pd.DataFrame | None = None,
    *,
    out: Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Train ``MirrorNetwork(config)`` and return a summary (and save the model to ``out``)."""
    rng = np.random.default_rng(np.random.SeedSequence(config.seed).spawn(3)[2])
    if data is None:
        data = toy_demonstrations(20_000, rng)
        test_data = toy_demonstrations(3_000, rng) if test_data is None else test_data
        source = "toy stream (mirror_analysis.synthetic)"
    else:
        source = "demonstration table"
    if test_data is None:
        cut = int(0.8 * len(data))
        data, test_data = data.iloc[:cut], data.iloc[cut:]
    net = MirrorNetwork(config)
    t0 = time.perf_counter()
    net.fit(data, progress=progress)
    fit_seconds = time.perf_counter() - t0
    table = evaluate(net, test_data)
    summary = {
        "source": source,
        "config_hash": config.hash(),
        "seed": config.seed,
        "train_rows": len(data),
        "test_rows": len(test_data),
        "hm_samples": config.training.hm_samples,
        "som_samples": config.training.som_samples,
        "fit_seconds": round(fit_seconds, 2),
        "hm_reconstruction_error_first_last": [
            float(net.hm.reconstruction_error_[0]),
            float(net.hm.reconstruction_error_[-1]),
        ],
        "evaluation": table.to_dict(orient="records"),
    }
    if out is not None:
        summary["model"] = str(net.save(out))
    return summary


def format_summary(summary: dict[str, Any]) -> str:
    """A short human-readable report of :func:`run`'s summary."""
    table = pd.DataFrame(summary["evaluation"])
    err0, err1 = summary["hm_reconstruction_error_first_last"]
    lines = [
        f"trained on {summary['train_rows']} rows of the {summary['source']}",
        f"  {summary['hm_samples']} HM and {summary['som_samples']} SOM examples in "
        f"{summary['fit_seconds']} s (config {summary['config_hash']}, seed {summary['seed']})",
        f"  HM reconstruction error (first chunk -> last chunk): {err0:.3f} -> {err1:.3f}",
        f"held-out test on {summary['test_rows']} rows:",
        table.to_string(index=False, float_format=lambda v: f"{v:.3f}"),
    ]
    if "model" in summary:
        lines.append(f"model written to {summary['model']}")
    return "\n".join(lines)


def check_demonstrations(
    data: object, codes: CodeConfig | None = None, what: str = "demonstration table"
) -> pd.DataFrame:
    """Refuse a demonstration table that training would fail on, naming what is wrong.

    The checks of :func:`mirror_analysis.model.demonstrations.check_demonstrations` (columns, finite
    vision columns inside the coded ranges, known actions and words, boolean direction
    changes), and at least 2 rows (80 % train, 20 % held out).

    Raises
    ------
    ValueError
        Naming ``what``, the column, the first bad value and what was expected.
    """
    table = check_table(data, DEMONSTRATION_COLUMNS, what)
    if len(table) < 2:
        raise ValueError(f"{what} has {len(table)} row; expected at least 2 (train and test)")
    return check_network_demonstrations(table, codes, what)


def read_demonstrations(
    path: str | Path, codes: CodeConfig | None = None, flag: str = "--data"
) -> pd.DataFrame:
    """Read a demonstration table from Parquet and check it (:func:`check_demonstrations`).

    The file may be untrusted: whatever pyarrow or pandas raise on a truncated, corrupted
    or foreign file becomes a ``ValueError`` naming ``flag`` and the path.

    Raises
    ------
    ValueError
        If the file is missing or unreadable, or its table is refused.
    """
    what = f"{flag} {path}"
    if not Path(path).exists():
        raise ValueError(f"{what} does not exist; {_DATA_EXPECTED}")
    try:
        data = pd.read_parquet(path)
    except _READ_ERRORS as exc:
        raise ValueError(
            f"{what} cannot be read as Parquet (truncated or corrupted?): "
            f"{type(exc).__name__}: {str(exc).strip()}; {_DATA_EXPECTED}"
        ) from exc
    return check_demonstrations(data, codes, what)


def build_parser(prog: str = "mirror-analysis train") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="paper", help=f"configuration preset {tuple(PRESETS)}")
    parser.add_argument("--seed", type=int, default=0, help="the one seed of the network")
    parser.add_argument("--data", type=Path, help="demonstration table (.parquet)")
    parser.add_argument("--out", help="write the trained model here (.npz)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    return parser


def main(argv: list[str] | None = None, prog: str = "mirror-analysis train") -> int:
    """Run the subcommand; returns the exit code (2, with one line, for a refused argument).

    Every argument is checked before training: the preset and seed, ``--out`` (writable,
    :func:`~analyses.cli_checks.check_output_file`) and ``--data``
    (:func:`read_demonstrations`).
    """
    args = build_parser(prog).parse_args(argv)
    try:
        config = preset(args.preset).replace(seed=args.seed)
        out = check_output_file(args.out, "--out") if args.out is not None else None
        data = read_demonstrations(args.data, config.codes) if args.data is not None else None
    except ValueError as exc:
        return usage_error(prog, exc)
    summary = run(config, data, out=out, progress=not args.quiet)
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0


if __name__ == "__main__":
    prog = "python -m analyses.train"
    raise SystemExit(run_interruptible(prog, lambda: main(prog=prog)))
