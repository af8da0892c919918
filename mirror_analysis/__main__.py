"""``python -m mirror_analysis``: the same as the ``mirror-analysis`` command."""

from mirror_analysis.cli import main

raise SystemExit(main())
