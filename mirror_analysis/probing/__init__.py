"""The probing toolkit: the trained network studied as a neurophysiologist studies a cortex.

- :mod:`~mirror_analysis.probing.probes`: recordings (:class:`Recording`) of every signal of
  the passes over trials and conditions.
- :mod:`~mirror_analysis.probing.classify`: mirror and canonical HM units, motor fields.
- :mod:`~mirror_analysis.probing.selectivity`: SOM selectivity maps and their statistics.
- :mod:`~mirror_analysis.probing.population`: population analyses (decoding, RSA, subspaces).
- :mod:`~mirror_analysis.probing.views`: time-resolved views (tuning, time courses).
- :mod:`~mirror_analysis.probing.stimulation`: electrode-like stimulation.
- :mod:`~mirror_analysis.probing.lesions`: ablations and their deficits.
- :mod:`~mirror_analysis.probing.conditions`: the conditions and what each can record.
- :mod:`~mirror_analysis.probing.export`, :mod:`~mirror_analysis.probing.nwb` and
  :mod:`~mirror_analysis.probing.nwb_read`: recordings in the field's formats (xarray,
  Parquet, NWB).

Every probe and perturbation runs through the model's one definition of the passes
(:mod:`mirror_analysis.model.passes`); the weights are never changed.
"""
