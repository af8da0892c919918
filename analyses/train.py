"""Train one hierarchy and measure it: ``mirror-analysis train``.

Three sources of training data, and the summary says which one was used:

* **arena demonstrations** (the default): the reproduction's subject of the preset and seed
  (:class:`analyses.subjects.Subject`), so the network is exactly the cache entry that
  ``mirror-analysis reproduce`` trains for that seed (trained once, then read from the
  cache), measured on that subject's held-out test demonstrations (:func:`run_subject`);
* a **demonstration table** (``--data``: a Parquet file written by ``mirror-analysis
  demonstrate``): a new network trained on its first 80 % of rows and measured on the rest
  (:func:`run`);
* the **toy stream** (``--toy``): random states labelled by the toy teacher of
  :mod:`mirror_analysis.synthetic`, not demonstrations (:func:`toy_data`, then :func:`run`).

The parser is built without importing the model or the arena (``--help`` answers at once).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .cli_checks import (
    CommandParser,
    add_cache_dir,
    add_preset,
    add_seed,
    add_workers,
    check_output_file,
    run_interruptible,
    usage_error,
)

if TYPE_CHECKING:
    import pandas as pd

    from mirror_analysis import MirrorNetwork, NetworkConfig
    from mirror_analysis.model.config import CodeConfig

    from .subjects import Subject

PROG = "mirror-analysis train"
#: The description of the command.
DESCRIPTION = (
    "Train one hierarchy and measure its recognition and performance on held-out data: by "
    "default on arena demonstrations (the network 'mirror-analysis reproduce' trains for "
    "the preset and seed, from the cache if it is there), or on a demonstration table "
    "(--data), or on random toy states (--toy)."
)
#: What ``--data`` must be, for the messages.
_DATA_EXPECTED = (
    "expected a demonstration table (.parquet) written by 'mirror-analysis demonstrate'"
)
#: Rows of the toy stream: training, then held out.
TOY_ROWS = (20_000, 3_000)


def _read_errors() -> tuple[type[BaseException], ...]:
    """What reading an unreadable Parquet file can raise (pyarrow and pandas)."""
    import pyarrow

    return (pyarrow.ArrowException, OSError, ValueError, TypeError, KeyError, IndexError)


def evaluate(net: MirrorNetwork, data: pd.DataFrame) -> pd.DataFrame:
    """Recognition (word reported) and performance (action produced) accuracy per behaviour.

    Performance is scored against the teacher's action in the same state, as in Table 1.
    """
    import pandas as pd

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


def toy_data(config: NetworkConfig) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The toy stream of the network's seed: :data:`TOY_ROWS` random states (uniform in the
    vision frame) labelled by the toy teacher of :mod:`mirror_analysis.synthetic`, for
    training and held out. Not demonstrations: no arena, no episodes of the real teacher."""
    import numpy as np

    from mirror_analysis.synthetic import toy_demonstrations

    rng = np.random.default_rng(np.random.SeedSequence(config.seed).spawn(3)[2])
    return toy_demonstrations(TOY_ROWS[0], rng), toy_demonstrations(TOY_ROWS[1], rng)


def _summary(
    net: MirrorNetwork,
    *,
    source: str,
    data: str,
    train_rows: int,
    test: pd.DataFrame,
    test_data: str,
    seconds: float,
) -> dict[str, Any]:
    """The summary every source shares (see :func:`run`)."""
    config = net.config
    errors = net.hm.reconstruction_error_  # empty for a network read from the cache
    return {
        "source": source,
        "data": data,
        "config_hash": config.hash(),
        "seed": config.seed,
        "train_rows": int(train_rows),
        "test_rows": len(test),
        "test_data": test_data,
        "hm_samples": config.training.hm_samples,
        "som_samples": config.training.som_samples,
        "fit_seconds": round(seconds, 2),
        "trained_now": bool(len(errors)),
        "hm_reconstruction_error_first_last": (
            [float(errors[0]), float(errors[-1])] if len(errors) else None
        ),
        "evaluation": evaluate(net, test).to_dict(orient="records"),
    }


def run(
    config: NetworkConfig,
    data: pd.DataFrame,
    test_data: pd.DataFrame | None = None,
    *,
    out: Path | None = None,
    progress: bool = True,
    source: str = "demonstration table",
    description: str | None = None,
    held_out: str | None = None,
) -> dict[str, Any]:
    """Train a new ``MirrorNetwork(config)`` on ``data`` and measure it on ``test_data``.

    Parameters
    ----------
    config
        The network's configuration (its seed included).
    data
        The training table (the demonstration schema); without ``test_data`` its first 80 %
        of rows train the network and the rest are held out.
    test_data
        The held-out table.
    out
        Save the trained model here (``.npz``).
    progress
        Progress bars on standard error.
    source, description, held_out
        What the data are (``'demonstration table'``, ``'toy stream'``), a sentence saying
        so (default: ``source`` and the row count) and what the test rows are, for the
        summary.

    Returns
    -------
    dict
        ``source``, ``data`` (what the network was trained on), the configuration hash and
        seed, ``train_rows``, ``test_rows``, ``test_data``, the examples per layer,
        ``fit_seconds``, the HM's reconstruction error of its first and last chunk,
        ``evaluation`` (per behaviour: recognition accuracy, performance errors and
        accuracy) and ``model`` (the file written, with ``out``).
    """
    from mirror_analysis import MirrorNetwork

    if test_data is None:
        cut = int(0.8 * len(data))
        data, test_data = data.iloc[:cut], data.iloc[cut:]
        held_out = held_out or "the last 20 % of the rows"
    net = MirrorNetwork(config)
    t0 = time.perf_counter()
    net.fit(data, progress=progress)
    summary = _summary(
        net,
        source=source,
        data=description or f"{source}: {len(data)} rows",
        train_rows=len(data),
        test=test_data,
        test_data=held_out or f"held-out rows of the {source}",
        seconds=time.perf_counter() - t0,
    )
    if out is not None:
        summary["model"] = str(net.save(out))
    return summary


def run_subject(subject: Subject, *, out: Path | None = None) -> dict[str, Any]:
    """The reproduction's hierarchy of ``subject``, trained on its arena demonstrations (or
    read from the cache: the same entry as ``mirror-analysis reproduce``) and measured on its
    held-out test demonstrations; the summary of :func:`run` (``fit_seconds``: training, or
    reading from the cache), with ``demonstration_seconds`` (recording them, or reading
    them from the cache), ``preset``, ``cache_dir`` and ``model_sha256`` (the content key of
    the cached model file)."""
    from mirror_analysis._threads import single_blas_thread

    from .common import teacher_for

    config = subject.config
    # the docking learner first (trained if the cache lacks it), once, as reproduce does
    teacher_for(config.mode, subject.cache_dir)
    t0 = time.perf_counter()
    train, test = subject.demonstrations, subject.test_demonstrations
    recorded = time.perf_counter()
    # as in the reproduction's seed job: BLAS on one thread, so the network is bit-identical
    net = single_blas_thread(lambda: subject.network)()
    seconds = time.perf_counter() - recorded
    summary = _summary(
        net,
        source="arena demonstrations",
        data=f"arena demonstrations: {len(train)} steps, seed {subject.seed}, "
        f"preset {config.preset}",
        train_rows=len(train),
        test=test,
        test_data="the subject's held-out test demonstrations",
        seconds=seconds,
    )
    summary["demonstration_seconds"] = round(recorded - t0, 2)
    summary["preset"] = config.preset
    summary["cache_dir"] = str(subject.cache_dir)
    summary["model_sha256"] = subject.input_key("hierarchy")
    if out is not None:
        summary["model"] = str(net.save(out))
    return summary


def format_summary(summary: dict[str, Any]) -> str:
    """A short human-readable report of :func:`run`'s (or :func:`run_subject`'s) summary."""
    import pandas as pd

    table = pd.DataFrame(summary["evaluation"])
    how = "trained" if summary.get("trained_now", True) else "read from the cache"
    lines = [f"trained on {summary['data']}"]
    if summary["source"] == "arena demonstrations":
        lines.append(
            f"  the hierarchy that 'mirror-analysis reproduce --preset {summary['preset']}' "
            f"trains for seed {summary['seed']} (cache {summary['cache_dir']}, model "
            f"{summary['model_sha256'][:12]})"
        )
    elif summary["source"] == "toy stream":
        lines.append(
            "  (a stand-in for tests and physics-free demos; without --toy or --data, train "
            "uses arena demonstrations)"
        )
    lines.append(
        f"  {summary['hm_samples']} HM and {summary['som_samples']} SOM training examples "
        f"(config {summary['config_hash']}, seed {summary['seed']}); {how} in "
        f"{summary['fit_seconds']} s"
    )
    if summary["hm_reconstruction_error_first_last"] is not None:
        err0, err1 = summary["hm_reconstruction_error_first_last"]
        lines.append(
            f"  HM reconstruction error (first chunk -> last chunk): {err0:.3f} -> {err1:.3f}"
        )
    lines += [
        f"held-out test on {summary['test_rows']} rows ({summary['test_data']}):",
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
    from mirror_analysis._validation import check_table
    from mirror_analysis.model.demonstrations import DEMONSTRATION_COLUMNS
    from mirror_analysis.model.demonstrations import (
        check_demonstrations as check_network_demonstrations,
    )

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
    import pandas as pd

    what = f"{flag} {path}"
    if not Path(path).exists():
        raise ValueError(f"{what} does not exist; {_DATA_EXPECTED}")
    try:
        data = pd.read_parquet(path)
    except _read_errors() as exc:
        raise ValueError(
            f"{what} cannot be read as Parquet (truncated or corrupted?): "
            f"{type(exc).__name__}: {str(exc).strip()}; {_DATA_EXPECTED}"
        ) from exc
    return check_demonstrations(data, codes, what)


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The parser of the command (built without importing the model or the arena)."""
    parser = CommandParser(prog=prog, description=DESCRIPTION)
    add_preset(parser, note="; with --data or --toy, only its network")
    add_seed(
        parser,
        "the network (its initial weights and, by default, its demonstrations: those of seed "
        "S of 'mirror-analysis reproduce')",
    )
    data = parser.add_mutually_exclusive_group()
    data.add_argument(
        "--data",
        type=Path,
        metavar="FILE",
        help="train a new network on this demonstration table (.parquet, from "
        "'mirror-analysis demonstrate'; 80 %% train, 20 %% held out) (default: the arena "
        "demonstrations of the preset and seed, recorded or read from the cache)",
    )
    data.add_argument(
        "--toy",
        action="store_true",
        help=f"train a new network on the toy stream: {TOY_ROWS[0]:,} random toy states "
        "labelled by a toy teacher (mirror_analysis.synthetic), not demonstrations; for "
        "tests and physics-free demos",
    )
    add_workers(
        parser, "processes recording the arena demonstrations (not used with --data or --toy)"
    )
    add_cache_dir(
        parser, " of the arena demonstrations and the trained network (not with --data or --toy)"
    )
    parser.add_argument(
        "--out", metavar="FILE", help="write the trained model here (.npz) (default: not saved)"
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    return parser


def main(argv: list[str] | None = None, prog: str = PROG) -> int:
    """Run the subcommand; returns the exit code (2, with one line, for a refused argument).

    Every argument is checked before training: the preset and seed (by the parser), ``--out``
    (writable, :func:`~analyses.cli_checks.check_output_file`), ``--data``
    (:func:`read_demonstrations`) and, for the arena demonstrations, ``--cache-dir``
    (:func:`~analyses.common.check_cache`).
    """
    args = build_parser(prog).parse_args(argv)
    from mirror_analysis import preset

    try:
        out = check_output_file(args.out, "--out") if args.out is not None else None
        if args.data is None and not args.toy:
            subject = _subject(args)
        else:
            config = preset(args.preset).replace(seed=args.seed)
            if args.toy:
                data, test = toy_data(config)
            else:
                data, test = read_demonstrations(args.data, config.codes), None
    except (ValueError, RuntimeError) as exc:
        return usage_error(prog, exc)
    if args.data is None and not args.toy:
        summary = run_subject(subject, out=out)
    elif args.toy:
        summary = run(
            config,
            data,
            test,
            out=out,
            progress=not args.quiet,
            source="toy stream",
            description=f"the toy stream: {len(data)} random toy states "
            "(mirror_analysis.synthetic), not demonstrations",
            held_out=f"{len(test)} more random toy states",
        )
    else:
        summary = run(
            config,
            data,
            out=out,
            progress=not args.quiet,
            description=f"the demonstration table {args.data}: the first "
            f"{int(0.8 * len(data))} of its {len(data)} rows",
            held_out="its last 20 % of rows",
        )
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0


def _subject(args: argparse.Namespace) -> Subject:
    """The reproduction's subject of ``--preset`` and ``--seed``, its cache checked."""
    from sim_bullet import resolve_cache_dir

    from .common import check_cache, reproduce_config
    from .subjects import Subject

    config = reproduce_config(args.preset)
    cache = check_cache(resolve_cache_dir(args.cache_dir))
    return Subject(config, args.seed, cache, demo_workers=args.workers, progress=not args.quiet)


if __name__ == "__main__":
    _PROG = "python -m analyses.train"
    raise SystemExit(run_interruptible(_PROG, lambda: main(prog=_PROG)))
