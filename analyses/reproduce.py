"""The main job: ``mirror-analysis reproduce``.

Records demonstrations in the PyBullet arena, trains the hierarchy (and the one-step
networks it is compared with) for every seed, runs every test of the paper and writes the
report (Markdown, PNG figures, CSV tables, ``summary.json``). See ``analyses/pipeline.py``.
The arguments are parsed before the pipeline is imported, so ``--help`` answers at once.
"""

from __future__ import annotations

from .cli_checks import REPRODUCE_DESCRIPTION, reproduce_parser

PROG = "mirror-analysis reproduce"


def main(argv: list[str] | None = None) -> int:
    args = reproduce_parser(PROG, REPRODUCE_DESCRIPTION, with_only=True).parse_args(argv)
    from .pipeline import cli_main

    return cli_main(argv, prog=PROG, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
