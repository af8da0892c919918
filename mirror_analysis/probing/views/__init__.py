"""Views of a recording, what a physiologist plots before any statistics, as one namespace.

Every view takes a :class:`~mirror_analysis.probing.probes.Recording` (and, where classes
enter, the unit-class frame of :func:`mirror_analysis.probing.units.classes.classify_units`) and
returns a long-form pandas DataFrame (``seed, area, signal, condition``, the view's keys,
``value``). The views are split by topic; this package is their entry point, so that ``from
mirror_analysis.probing import views`` reaches every public name of every part (the report's
``probe_views`` section, the tutorial and the tests use it so). It holds no code of its own:

- :mod:`mirror_analysis.probing.views.time_courses`: event-aligned time courses of each unit class,
  and population trajectories in one principal-component space;
- :mod:`mirror_analysis.probing.views.rasters`: unit x step and class x step heatmaps;
- :mod:`mirror_analysis.probing.views.tuning`: tuning curves over the robot's state, and each HM
  unit's response in execution, in observation and to the scene;
- :mod:`mirror_analysis.probing.views.frames`: what the views share (the trial structure, the
  class populations, the long frames).

The model has rates, not spikes: every value is an activation (or a distance), and a
"raster" or "PSTH" here is a mean of activations, never a count. Responses follow
:mod:`mirror_analysis.probing.responses`: HM activations (``HM.r`` in the recognition
conditions, ``HM.r2`` in execution and language only), SOM ``-distance`` (signal
``'-distance'``: larger is nearer). :func:`~mirror_analysis.probing.views.tuning.tuning_curves`
records a named probe as it is.
"""

from __future__ import annotations

from mirror_analysis.probing.views.frames import (
    ALL,
    unit_class_labels,
)
from mirror_analysis.probing.views.rasters import (
    class_raster,
    typical_episodes,
    unit_raster,
)
from mirror_analysis.probing.views.time_courses import (
    DEFAULT_CONDITIONS,
    EVENTS,
    LAGS,
    MIN_EPISODES,
    N_COMPONENTS,
    TIME_COURSE_COLUMNS,
    alignment_events,
    population_trajectories,
    time_courses,
)
from mirror_analysis.probing.views.tuning import (
    RESPONSE_TESTS,
    TUNING_COLUMNS,
    TUNING_FEATURES,
    bin_edges,
    observation_execution,
    tuning_curves,
)

__all__ = [
    "ALL",
    "DEFAULT_CONDITIONS",
    "EVENTS",
    "LAGS",
    "MIN_EPISODES",
    "N_COMPONENTS",
    "RESPONSE_TESTS",
    "TIME_COURSE_COLUMNS",
    "TUNING_COLUMNS",
    "TUNING_FEATURES",
    "alignment_events",
    "bin_edges",
    "class_raster",
    "observation_execution",
    "population_trajectories",
    "time_courses",
    "tuning_curves",
    "typical_episodes",
    "unit_class_labels",
    "unit_raster",
]
