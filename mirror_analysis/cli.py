"""The ``mirror-analysis`` command: a thin dispatcher to the experiment scripts.

Each subcommand is the ``main(argv)`` of one module in ``analyses/`` (the layer that wires
the world to the network). Modules are imported only when their command runs, so importing
``mirror_analysis`` never loads a physics engine.
"""

from __future__ import annotations

import importlib
import sys

from mirror_analysis._signals import sigterm_as_interrupt
from mirror_analysis._version import __version__

COMMANDS: dict[str, tuple[str, str]] = {
    "reproduce": ("analyses.reproduce", "the main job: train the hierarchy and report its tests"),
    "probe": ("analyses.probe", "probe the trained networks like recorded cortices"),
    "train": ("analyses.train", "train one network on a demonstration table (or a toy stream)"),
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

    SIGTERM ends a command as Ctrl-C does; either gives the exit status 130.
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
            f"mirror-analysis: unknown command {name!r}; expected one of {tuple(COMMANDS)}",
            file=sys.stderr,
        )
        return 2
    sigterm_as_interrupt()
    try:
        module = importlib.import_module(COMMANDS[name][0])
        return int(module.main(rest) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
