"""Statistics over seeds (subjects): intervals and summaries, and the claims protocol.

- :mod:`~mirror_analysis.stats.summary`: Student-t intervals, tidy summaries, FDR and odds
  ratios.
- :mod:`~mirror_analysis.stats.claims`: claims declared before computing, one test over
  seeds, Holm-corrected.
"""
