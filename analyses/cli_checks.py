"""The commands' parsers, the checks they run on their arguments before any work starts,
and how they fail.

A refused argument ends a command with one line on standard error naming the value and
what was expected (:func:`usage_error`, and :class:`CommandParser` for argparse's own usage
errors) and the exit status 2 of a usage error, before anything is trained or recorded.
Every command's parser is a :class:`CommandParser`, whose help shows each option's default
(:class:`HelpFormatter`); the parser of ``reproduce``, ``probe`` and the experiment scripts is
:func:`reproduce_parser`. This module imports nothing heavy (neither the model, nor the
arena, nor pandas), so that ``--help`` and a usage error answer at once.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from mirror_analysis._signals import sigterm_as_interrupt
from sim_bullet.workers import usable_cpus

from .sections import all_sections

#: Exit status of a refused argument (as argparse's own usage errors).
USAGE_ERROR = 2
#: The presets of the commands (``analyses.common.REPRODUCE_PRESETS``, each with the
#: network preset of its name, ``mirror_analysis.model.config.PRESETS``), named here so that a
#: parser is built without importing the model (a test holds them equal).
PRESETS = ("paper", "quick")
#: What ``--preset`` chooses between, for the help texts.
PRESET_HELP = (
    "'paper' (the paper's network: 32 x 32 HM and 24 x 24 SOM areas, 500,000 training "
    "examples per layer, 500,000 demonstration steps per seed) or 'quick' (the same network "
    "with 40,000 examples per layer, 20,000 demonstration steps per seed)"
)
#: The largest number of subjects of one run (each seed is minutes of training).
MAX_SEEDS = 1000
#: The default report folder.
DEFAULT_OUT = Path("mirror-analysis-report")
#: What ``--cache-dir`` is when it is not given (``sim_bullet.resolve_cache_dir(None)``).
CACHE_DEFAULT = "$MIRROR_ANALYSIS_CACHE or ~/.cache/mirror-analysis"


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help that ends each option with ``(default: ...)``, except where that says nothing.

    A flag (default off), an option whose default is None (its help says what None means)
    and a help text that already states its default get no suffix.
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if (
            not action.option_strings
            or action.default is None
            or action.default is False
            or action.default is argparse.SUPPRESS
            or "(default" in text
        ):
            return text
        return f"{text} (default: %(default)s)"


class CommandParser(argparse.ArgumentParser):
    """The parser of every command: help with defaults, and usage errors in one line.

    A usage error (an unknown option, a value of the wrong type, a missing argument) prints
    ``'<prog>: error: <message> (see '<prog> --help')'`` as one line on standard error and
    exits with status 2, without argparse's usage dump. Subcommands' parsers are of the same
    class.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(
            USAGE_ERROR, f"{self.prog}: error: {one_line(message)} (see '{self.prog} --help')\n"
        )


def one_line(message: object) -> str:
    """``message`` as one line: its non-blank lines joined by ``'; '``."""
    lines = [part.strip() for part in str(message).splitlines() if part.strip()]
    return "; ".join(lines)


def usage_error(prog: str, message: object) -> int:
    """Print ``'<prog>: error: <message>'`` as one line on standard error; return 2.

    Parameters
    ----------
    prog
        The command, e.g. ``'mirror-analysis train'``.
    message
        What was refused (an exception or a string), made one line by :func:`one_line`.

    Returns
    -------
    int
        :data:`USAGE_ERROR`, for ``return usage_error(prog, exc)`` in a ``main``.
    """
    print(f"{prog}: error: {one_line(message)}", file=sys.stderr)
    return USAGE_ERROR


def _existing_ancestor(path: Path) -> Path:
    """The nearest of ``path``'s parents that exists (``'.'`` at worst)."""
    for parent in path.parents:
        if parent.exists():
            return parent
    return Path(".")  # pragma: no cover - a relative path's last parent is '.'


def check_output_file(path: str | os.PathLike[str] | None, flag: str) -> Path:
    """Refuse an output file path that cannot be written, before any work starts.

    The check tries what the write will do: it creates and removes a probe file in the
    file's folder (or, if the folder does not exist yet, in its nearest existing parent,
    where the write will create it). A real attempt rather than ``os.access``: as root
    permission bits do not refuse a write, and ``os.access`` does not know read-only
    file systems. Nothing is left behind and no folder is created.

    Parameters
    ----------
    path
        The file the command will write (its folder may not exist yet).
    flag
        The option that named it, e.g. ``'--out'``, used in the messages.

    Returns
    -------
    pathlib.Path
        ``path`` as a path.

    Raises
    ------
    ValueError
        If ``path`` is empty, is a directory, lies below a file, or its folder cannot be
        written; the message names ``flag``, the path and what was expected.
    """
    if path is None or not os.fspath(path).strip():
        raise ValueError(f"{flag} is empty; expected a file path")
    out = Path(os.fspath(path))
    if out.is_dir():
        raise ValueError(f"{flag} {out} is a directory; expected a file path")
    folder = out.parent if out.parent.exists() else _existing_ancestor(out)
    if not folder.is_dir():
        raise ValueError(f"{flag} {out}: {folder} is a file; expected a path in a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=f".{out.name}.", suffix=".probe")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ValueError(
            f"{flag} {out}: cannot write in {folder} ({exc.strerror or exc}); "
            "expected a writable folder"
        ) from exc
    return out


def folder_argument(flag: str) -> Any:
    """An argparse type: a folder path, refusing the empty string (an unset variable), which
    would otherwise mean the current folder."""

    def parse(text: str) -> Path:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{flag} is empty; expected a folder path")
        return Path(text)

    return parse


def int_argument(minimum: int, maximum: int | None = None) -> Any:
    """An argparse type: an integer in ``minimum`` .. ``maximum`` (no upper bound if None).

    A value that is not an integer is argparse's ``invalid int value: 'two'``; one out of
    range says the range, e.g. ``argument --seeds: 0; expected an integer >= 1``.
    """
    expected = f">= {minimum}" if maximum is None else f"in {minimum} .. {maximum}"

    def parse(text: str) -> int:
        value = int(text)  # a ValueError: argparse says "invalid int value"
        if value < minimum or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"{value}; expected an integer {expected}")
        return value

    parse.__name__ = "int"
    return parse


def preset_argument(text: str) -> str:
    """An argparse type: the name of a preset of :data:`PRESETS`."""
    if text not in PRESETS:
        raise argparse.ArgumentTypeError(f"unknown preset {text!r}; expected one of {PRESETS}")
    return text


def run_interruptible(prog: str, body: Callable[[], int]) -> int:
    """Run a command's ``body``; SIGTERM ends it as Ctrl-C does, with the exit status 130.

    The entries ``python -m analyses.<script>`` reach their ``main`` without the
    ``mirror-analysis`` dispatcher (which does the same), so each ``main`` goes through this.
    """
    sigterm_as_interrupt()
    try:
        return body()
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


# -- the parser of reproduce, probe and the experiment scripts --------------------------
#: The description of ``mirror-analysis reproduce``.
REPRODUCE_DESCRIPTION = (
    "Record demonstrations in the PyBullet arena, train the hierarchy (and the networks it is "
    "compared with) for seeds 0 .. N-1, run every test of the paper and write the report."
)
#: The description of ``mirror-analysis probe``.
PROBE_DESCRIPTION = (
    "Probe the trained networks of 'mirror-analysis reproduce' (training them first if the "
    "cache lacks them) like recorded cortices, for seeds 0 .. N-1, and add the probing "
    "sections and the table of the paper's claims to the report."
)


def experiment_description(name: str, title: str | None = None) -> str:
    """The description of ``python -m analyses.<name>``: the one experiment it runs."""
    what = f"'{name}' ({title})" if title else f"'{name}'"
    return (
        f"Run the experiment {what} alone, for seeds 0 .. N-1, and write its section of the "
        "report (the networks of 'mirror-analysis reproduce', from the cache or trained first)."
    )


# -- the options several commands share: one definition each -----------------------------
def add_preset(parser: argparse.ArgumentParser, note: str = "") -> None:
    """``--preset NAME`` (default ``paper``); ``note`` is appended to its help."""
    parser.add_argument(
        "--preset",
        type=preset_argument,
        default="paper",
        metavar="NAME",
        help=f"the configuration: {PRESET_HELP}{note}",
    )


def add_seeds(parser: argparse.ArgumentParser, note: str) -> None:
    """``--seeds N``: a count of subjects, seeds 0 .. N-1 (a single seed is ``--seed``)."""
    parser.add_argument(
        "--seeds",
        type=int_argument(1, MAX_SEEDS),
        default=1,
        metavar="N",
        help=f"number of subjects: seeds 0 .. N-1, {note}",
    )


def add_seed(parser: argparse.ArgumentParser, what: str) -> None:
    """``--seed S``: one seed (a count of subjects is ``--seeds``)."""
    parser.add_argument(
        "--seed", type=int_argument(0), default=0, metavar="S", help=f"the one seed of {what}"
    )


def add_workers(parser: argparse.ArgumentParser, what: str) -> None:
    """``--workers N`` (default: every usable CPU); ``what`` says what runs on them."""
    cpus = usable_cpus()
    parser.add_argument(
        "--workers",
        type=int_argument(1),
        default=cpus,
        metavar="N",
        help=f"{what} (default: every usable CPU, {cpus} here)",
    )


def add_cache_dir(parser: argparse.ArgumentParser, note: str = "") -> None:
    """``--cache-dir DIR`` (default ``$MIRROR_ANALYSIS_CACHE`` or ``~/.cache/...``)."""
    parser.add_argument(
        "--cache-dir",
        type=folder_argument("--cache-dir"),
        metavar="DIR",
        help=f"cache folder{note} (default: {CACHE_DEFAULT})",
    )


def reproduce_parser(prog: str, description: str, *, with_only: bool) -> CommandParser:
    """The parser of ``reproduce`` (``with_only``: also ``--only`` and ``--with-probing``),
    ``probe`` and each experiment script; built without importing the pipeline."""
    parser = CommandParser(prog=prog, description=description)
    add_preset(parser)
    add_seeds(parser, "each with its own demonstrations and initial weights")
    add_workers(
        parser,
        "seeds in parallel processes, or for one seed the processes recording its "
        "demonstrations and the threads training its networks; 1 runs everything in turn",
    )
    parser.add_argument(
        "--out",
        type=folder_argument("--out"),
        default=DEFAULT_OUT,
        metavar="DIR",
        help=f"report folder, never the committed reports/ (default: ./{DEFAULT_OUT})",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a report of another preset, seeds or package version in --out",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the seeds on the Dask cluster at ADDRESS, e.g. tcp://host:8786 (default: "
        "none, processes on this machine as --workers says; needs the [dask] extra)",
    )
    add_cache_dir(parser)
    parser.add_argument(
        "--json", action="store_true", help="print the summary as JSON, not the report's path"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    if with_only:
        names = all_sections()
        parser.add_argument(
            "--only",
            nargs="+",
            choices=names,
            metavar="NAME",
            help=f"run only these experiments, some of: {', '.join(names)} (default: every "
            "experiment of the reproduction and the figures; with --with-probing also the "
            "probing ones and the claims)",
        )
        parser.add_argument(
            "--with-probing",
            action="store_true",
            help="also run the probing experiments and test the paper's claims (as "
            "'mirror-analysis probe' does)",
        )
    return parser
