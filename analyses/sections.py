"""Which experiments the report has: each script's own declaration of its place in it.

An experiment is one file, ``analyses/<name>.py``, with the top-level line
``SECTION = (group, rank)``; :func:`declared_sections` reads those lines from the sources
(without importing the scripts, which sit above the pipeline) and gives the pipeline its
lists of experiments in report order.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

#: The groups of per-seed experiments, in report order.
GROUPS = ("reproduction", "probing")
#: Figures 3-6 of the paper (``analyses/figures.py``): one section from seed 0, no per-seed part.
FIGURES = "figures"
#: The table of the paper's claims, tested on the probing sections' per-seed values.
CLAIMS = "claims"


#: A script's declaration of its place in the report, a top-level line of its source.
_SECTION_LINE = re.compile(r"^SECTION = (.+?)\s*$", re.M)


def declared_sections(folder: Path = Path(__file__).parent) -> dict[str, tuple[str, ...]]:
    """The experiment scripts of each group, in report order, as they declare themselves.

    An experiment is one file, ``analyses/<name>.py``, whose top level states
    ``SECTION = (group, rank)`` (a group of :data:`GROUPS`, an integer rank giving its place
    in the report). The declarations are read from the source, without importing the
    scripts (which sit above the pipeline).
    """
    found: dict[str, list[tuple[int, str]]] = {g: [] for g in GROUPS}
    for path in sorted(folder.glob("*.py")):
        # one line at the top level; only that line is parsed (this runs at every import)
        for declared in _SECTION_LINE.findall(path.read_text()):
            value = ast.literal_eval(declared)
            if (
                not isinstance(value, tuple)
                or len(value) != 2
                or value[0] not in GROUPS
                or not isinstance(value[1], int)
            ):
                raise ValueError(
                    f"{path.name} declares SECTION = {declared}; expected (group, integer "
                    f"rank) with a group of {GROUPS}"
                )
            found[value[0]].append((value[1], path.stem))
    for group, entries in found.items():
        ranks = [rank for rank, _ in entries]
        if len(set(ranks)) != len(ranks):
            raise ValueError(
                f"two experiments of {group!r} declare the same rank: {sorted(entries)}"
            )
    return {group: tuple(name for _, name in sorted(entries)) for group, entries in found.items()}


def all_sections() -> tuple[str, ...]:
    """Every section of the report in its order: the reproduction's experiments,
    :data:`FIGURES`, the probing experiments and :data:`CLAIMS`."""
    declared = declared_sections()
    return (*declared["reproduction"], FIGURES, *declared["probing"], CLAIMS)
