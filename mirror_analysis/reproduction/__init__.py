"""The reproduction of the paper: its experiments and the one-step networks it compares with.

- :mod:`~mirror_analysis.reproduction.experiments`: the paper's experiments (Table 1,
  recognition, word sensitivity, the error tables), as pandas DataFrames.
- :mod:`~mirror_analysis.reproduction.onestep`: the one-step HM and SOM networks of the
  paper's comparison of architectures.
"""
