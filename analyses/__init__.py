"""Experiments that wire ``sim_bullet`` (the world) to ``mirror_analysis`` (the network).

Each module is one experiment with a ``run(...)`` function and a thin ``main(argv)`` CLI; the
``mirror-analysis`` command dispatches to them.
"""
