"""The ``mirror-analysis`` command: a thin dispatcher to the experiment scripts.

Each subcommand is the ``main(argv)`` of one module in ``analyses/`` (the layer that wires
the world to the network). Modules are imported only when their command runs, so importing
``mirror_analysis`` never loads a physics engine; this module imports nothing heavy either
(``mirror-analysis --help`` answers at once), and each command builds its parser before it
imports the model or the arena.
"""

from __future__ import annotations

import importlib
import sys

from mirror_analysis._signals import sigterm_as_interrupt
from mirror_analysis._version import __version__

COMMANDS: dict[str, tuple[str, str]] = {
    "reproduce": ("analyses.reproduce", "the main job: train the hierarchy and report its tests"),
    "probe": ("analyses.probe", "probe the trained networks like recorded cortices"),
    "train": ("analyses.train", "train one network on arena demonstrations and measure it"),
    "demonstrate": ("analyses.demonstrate", "record teacher demonstrations in the PyBullet arena"),
    "export": ("analyses.export", "export the recordings as NWB files (needs the [nwb] extra)"),
    "cache": ("analyses.cache", "inspect, prune or clear the cache"),
}


def _usage() -> str:
    lines = [
        "usage: mirror-analysis [--version] <command> [options]",
        "",
        "commands:",
        *(f"  {name:<12} {help_}" for name, (_, help_) in COMMANDS.items()),
        "",
        "Run 'mirror-analysis <command> --help' for a command's options.",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script and of ``python -m mirror_analysis``.

    SIGTERM ends a command as Ctrl-C does; either gives the exit status 130. The exit
    status is returned, also for ``--help`` (0) and usage errors (2), which argparse ends
    with ``SystemExit``.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0 if args else 2
    if args[0] == "--version":
        print(f"mirror-analysis {__version__}")
        return 0
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        print(
            f"mirror-analysis: error: unknown command {name!r}; expected one of "
            f"{tuple(COMMANDS)} (see 'mirror-analysis --help')",
            file=sys.stderr,
        )
        return 2
    sigterm_as_interrupt()
    try:
        module = importlib.import_module(COMMANDS[name][0])
        return int(module.main(rest) or 0)
    except SystemExit as exc:  # argparse: --help, or a usage error (already printed)
        if exc.code is None or isinstance(exc.code, int):
            return exc.code or 0
        print(exc.code, file=sys.stderr)  # as the interpreter would
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
