"""``python -m mirror_analysis``: the same as the ``mirror-analysis`` command."""

from .cli import main

raise SystemExit(main())
