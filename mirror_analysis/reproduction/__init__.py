"""The reproduction of the paper: its experiments and the one-step networks it compares with.

- :mod:`~mirror_analysis.reproduction.states`: the test states, their codes and checks, shared.
- :mod:`~mirror_analysis.reproduction.table1`: Table 1, the student's errors per behaviour and unit.
- :mod:`~mirror_analysis.reproduction.recognition`: recognition, its accuracy and confusion.
- :mod:`~mirror_analysis.reproduction.word_sensitivity`: does the motor output change with the word.
- :mod:`~mirror_analysis.reproduction.activations`: the activation sequences of Figs. 5 and 6.
- :mod:`~mirror_analysis.reproduction.error_tables`: Table 1 and recognition errors, bootstrapped.
- :mod:`~mirror_analysis.reproduction.onestep`: the one-step HM and SOM networks (Fig. 2a).
- :mod:`~mirror_analysis.reproduction.separate_units`: the one-step SOM's units per word.
- :mod:`~mirror_analysis.reproduction.language_bias`: the one-step HM's fixed word drive.
"""
