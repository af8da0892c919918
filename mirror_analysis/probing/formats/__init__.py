"""Recordings in the field's formats: xarray, Parquet read-back and NWB 2 files.

- :mod:`~mirror_analysis.probing.formats.export`: what every format shares (the recording's
  metadata, its parts as read from a file), xarray and Parquet;
- :mod:`~mirror_analysis.probing.formats.nwb`: writing NWB files;
- :mod:`~mirror_analysis.probing.formats.nwb_read`: reading them back;
- :mod:`~mirror_analysis.probing.formats.nwb_descriptions`: the names and descriptions both use.

A lower layer than :mod:`mirror_analysis.probing.probes`: these modules never import it (a
recording is taken by its attributes); the :class:`~mirror_analysis.probing.probes.Recording`
methods ``to_parquet``, ``to_xarray``, ``to_nwb`` and ``from_*`` are the entry points.
"""
