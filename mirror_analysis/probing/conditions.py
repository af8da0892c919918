"""The conditions of a recording: what each presents to the network and what it can record.

Below :mod:`mirror_analysis.probing.probes` (which records them) and the formats
(:mod:`mirror_analysis.probing.formats.export`, :mod:`mirror_analysis.probing.formats.nwb`), which
label the
recordings with them. Conditions (docs/probes.md, the physiology experiment):

- ``observation``: recognition input, vision + the teacher's motor command, language silent;
- ``execution``: performance input, vision + the instruction, motor silent (steps 1 and 2);
- ``vision_only``: vision alone (motor and language silent): scene presentation;
- ``motor_only``: the teacher's motor command alone (vision and language silent): the
  observed action without the scene;
- ``language_only``: the instruction alone (vision and motor silent);
- ``null``: every input silent, the baseline (f(0) = 1/65 on the HM area, not 0).
"""

from __future__ import annotations

CONDITIONS = ("observation", "execution", "vision_only", "motor_only", "language_only", "null")

#: The targets of a recognition pass and of a performance pass: (area, signal) pairs.
RECOGNITION_TARGETS = (
    ("HM", "r"),
    ("SOM", "distance"),
    ("SOM", "winner"),
    ("language", "top_down"),
)
PERFORMANCE_TARGETS = (
    ("HM", "r1"),
    ("SOM", "distance"),
    ("SOM", "winner"),
    ("HM", "r2"),
    ("motor", "output"),
)
#: The input codes of a condition (silenced inputs are zeros), recordable in every one.
INPUT_TARGETS = (("input", "vision"), ("input", "motor"), ("input", "language"))
#: Conditions given as a recognition pass; all others are performance passes.
RECOGNITION_CONDITIONS = ("observation", "vision_only", "motor_only")
#: Conditions that give the instruction (the word) as input.
INSTRUCTED_CONDITIONS = ("execution", "language_only")
#: What each condition lets each area record.
PROBEABLE: dict[str, tuple[tuple[str, str], ...]] = {
    c: (RECOGNITION_TARGETS if c in RECOGNITION_CONDITIONS else PERFORMANCE_TARGETS) + INPUT_TARGETS
    for c in CONDITIONS
}
