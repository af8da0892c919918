"""``mirror-analysis probe``: every probing experiment on the reproduction's trained networks.

Uses the cached demonstrations and networks of ``mirror-analysis reproduce`` (training them
first if the cache lacks them), runs the probing experiments (``analyses/probe_*.py``) for
every seed and adds their sections, and the table of the paper's claims, to the report; the
sections an earlier ``reproduce`` of the same configuration wrote into the folder stay in
its index. ``mirror-analysis reproduce --with-probing`` runs both in one go. The arguments
are parsed before the pipeline is imported, so ``--help`` answers at once.
"""

from __future__ import annotations

from .cli_checks import PROBE_DESCRIPTION, reproduce_parser

PROG = "mirror-analysis probe"


def main(argv: list[str] | None = None) -> int:
    args = reproduce_parser(PROG, PROBE_DESCRIPTION, with_only=False).parse_args(argv)
    from .pipeline import CLAIMS, PROBING, cli_main

    return cli_main(
        argv, prog=PROG, only=[*PROBING, CLAIMS], description=PROBE_DESCRIPTION, args=args
    )


if __name__ == "__main__":
    raise SystemExit(main())
