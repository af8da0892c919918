"""The main job: ``mirror-analysis reproduce``.

At this stage of the project it trains the hierarchy at the preset's scale (``paper``: the
paper's sizes and 500,000 examples per layer) on the toy stream of
:mod:`mirror_analysis.synthetic`, or on a demonstration table given with ``--data``, and
prints recognition and performance on held-out data; the arena pipeline (demonstrations,
Table 1, figures) replaces the toy stream next.
"""

from __future__ import annotations

from . import train


def main(argv: list[str] | None = None) -> int:
    return train.main(argv, prog="mirror-analysis reproduce")
