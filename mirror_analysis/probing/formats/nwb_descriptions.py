"""What an NWB file of a recording calls its contents and how it describes them.

The names of the probes' time series (:func:`series_name`) and the format tag of the file's
``notes`` (:data:`NOTES_FORMAT`), which the writer (:mod:`mirror_analysis.probing.formats.nwb`)
and the
reader (:mod:`mirror_analysis.probing.formats.nwb_read`) share; the descriptions the writer gives
the
areas (:data:`AREAS`), the signals (:data:`SIGNALS`) and the table columns
(:func:`describe_column`).
"""

from __future__ import annotations

#: The format tag of the JSON ``notes`` of a file written by
#: :func:`~mirror_analysis.probing.formats.nwb.write_nwb`.
NOTES_FORMAT = "mirror-analysis-nwb"

#: What each area of the network is, for the descriptions of its time series and unit tables.
AREAS = {
    "HM": "F5 analogue: the Helmholtz machine's hidden area (HM area)",
    "SOM": "F6 analogue: the self-organising map (SOM area)",
    "language": "the language area's top-down reconstruction of the phoneme code",
    "motor": "the motor area: the motor rows of the HM's generative weights times r2",
    "input": "the input code given to the network",
}
#: The unit and the meaning of each probe's signal.
SIGNALS = {
    "HM.r": ("activation", "recognition pass: HM activation from vision + motor input"),
    "HM.r1": ("activation", "performance step 1: HM activation from vision (+ language)"),
    "HM.r2": ("activation", "performance step 2: the SOM winner's HM weights"),
    "SOM.distance": ("distance (a.u.)", "each SOM unit's distance to its input"),
    "SOM.winner": ("unit index", "the winning SOM unit (flat index row * n_cols + col)"),
    "language.top_down": ("activation", "the winner's language weights"),
    "motor.output": ("activation", "motor output, one column per action"),
    "input.vision": ("activation", "vision code (x, y, phi hills)"),
    "input.motor": ("activation", "motor code of the teacher's action"),
    "input.language": ("activation", "phoneme code of the instruction"),
}


#: The descriptions of the columns of the trials, units and unit tables.
COLUMN_DESCRIPTIONS = {
    "block": "recording block in this file (0 = the first; see intervals/perturbations)",
    "perturbation": "the perturbations of the block's network ('none' = intact)",
    "condition": "input condition: observation, execution, vision_only, motor_only, "
    "language_only or null (mirror_analysis.probing.probes)",
    "episode": "episode (trial) id in the held-out demonstrations",
    "step": "step within the episode",
    "behaviour": "the behaviour the step comes from (go, pick, lift)",
    "instruction": "the word given as language input ('' where none)",
    "teacher_action": "the teacher's action at this step (the observed motor command)",
    "produced_action": "the network's action in this condition ('' in a recognition pass)",
    "x": "robot's distance from the front wall (arena units, 1 unit = 3 cm)",
    "y": "robot's lateral offset (arena units; y < 0 toward the right wall)",
    "phi": "robot's heading (rad; 0 = facing the front wall)",
    "vision_x": "perceived x (relative to the nearest wall)",
    "vision_y": "perceived y (relative to the nearest wall)",
    "vision_phi": "perceived phi (relative to the nearest wall)",
    "direction_change": "whether the teacher's action differs from the previous step's",
    "start_time": "start of the step (s)",
    "stop_time": "end of the step (s)",
    "unit": "flat index on the sheet (row * n_cols + col): the column of the time series",
    "row": "sheet row",
    "col": "sheet column",
    "cls": "unit class (mirror_analysis.probing.units: mirror, canonical, purely_motor, visual, "
    "unmodulated)",
    "in_motor_rf": "inside some motor unit's receptive field (generative weights)",
}


def series_name(probe: str) -> str:
    """The NWB name of a probe's time series (``'HM.r'`` -> ``'HM_r'``)."""
    return probe.replace(".", "_")


def describe_column(col: str) -> str:
    """The description of a table column (its own, or one of a classification column)."""
    if col.startswith("rf_"):
        return f"inside the receptive field of the motor unit '{col[3:]}' (generative weights)"
    return COLUMN_DESCRIPTIONS.get(col, f"{col} (mirror_analysis.probing.units)")
