"""The two entry points every experiment script has: ``run(config)`` and ``main(argv)``.

``run, main = entry_points(NAME)`` in ``analyses/<NAME>.py``; both go through
:mod:`analyses.pipeline` with ``only=[NAME]``. The scripts are above the pipeline: it knows
them by name and imports each one when it runs (:func:`analyses.pipeline.script`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from .cli_checks import experiment_description
from .pipeline import cli_main
from .pipeline import run as run_experiments


def _title(name: str) -> str | None:
    """The ``TITLE`` of the script of ``name``: imported as ``analyses.<name>``, or run as
    ``python -m analyses.<name>`` (then ``__main__``)."""
    for key in (f"analyses.{name}", "__main__"):
        module = sys.modules.get(key)
        if getattr(module, "NAME", None) == name:
            return getattr(module, "TITLE", None)
    return None


def entry_points(name: str) -> tuple[Callable[..., dict[str, Any]], Callable[..., int]]:
    """``run(config, **options)`` and ``main(argv)`` of the experiment ``name``."""

    def run(config: Any, **options: Any) -> dict[str, Any]:
        return run_experiments(config, only=[name], **options)

    def main(argv: list[str] | None = None) -> int:
        return cli_main(
            argv,
            prog=f"python -m analyses.{name}",
            only=[name],
            description=experiment_description(name, _title(name)),
        )

    run.__doc__ = (
        f"The experiment {name!r} alone, for every seed of ``config`` (a "
        "``ReproduceConfig``): its report section and the summary (``options`` as "
        ":func:`analyses.pipeline.run`)."
    )
    main.__doc__ = f"The command line of {name!r}: run it alone and write its report section."
    return run, main
