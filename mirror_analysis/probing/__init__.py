"""The probing toolkit: the trained network studied as a neurophysiologist studies a cortex.

Recordings, at the top of the package:

- :mod:`~mirror_analysis.probing.probes`: :func:`~mirror_analysis.probing.probes.record` and
  the :class:`~mirror_analysis.probing.probes.Recording` of every signal of the passes over
  trials and conditions;
- :mod:`~mirror_analysis.probing.conditions`: the conditions and what each can record;
- :mod:`~mirror_analysis.probing.responses`: each area's responses in a recording, its
  baseline, step labels and sheet positions (shared by the analyses below).

The analyses, one subpackage each (each package's ``__init__`` gathers its public names):

- :mod:`~mirror_analysis.probing.units`: mirror, canonical, purely motor and visual HM
  units, motor receptive fields, congruence;
- :mod:`~mirror_analysis.probing.maps`: the SOM area's selectivity maps, bindings and
  quality;
- :mod:`~mirror_analysis.probing.population`: decoding, representational similarity,
  subspace alignment;
- :mod:`~mirror_analysis.probing.views`: time-resolved views (time courses, rasters,
  tuning curves);
- :mod:`~mirror_analysis.probing.stimulation`: electrode-like stimulation, dose-response,
  thresholds, the direct path and the F6 switch;
- :mod:`~mirror_analysis.probing.lesions`: ablations, their deficits and dissociations;
- :mod:`~mirror_analysis.probing.formats`: recordings in the field's formats (xarray,
  Parquet, NWB).

Every probe, stimulation and lesion runs through the model's one definition of the passes
(:mod:`mirror_analysis.model.passes`); the weights are never changed.
"""
