"""The paper's figures of the network: Fig. 3 (input codes), Fig. 4 (receptive fields), and
Figs. 5-6 (activation sequences of a ten-step 'go' episode in recognition and performance).

Drawn from the network of the first seed.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mirror_analysis.plots import (
    motor_fields,
    plot_activation_sequence,
    plot_input_codes,
    plot_motor_fields,
    plot_som_fields,
)
from mirror_analysis.reproduction.activations import activation_frames

from .entry import entry_points
from .report import Report
from .subjects import Subject

NAME = "figures"
TITLE = "Figures 3-6: codes, receptive fields, activation sequences"
SEQUENCE = 10


def go_sequence(demos: pd.DataFrame, before: int = 6, after: int = 4) -> pd.DataFrame:
    """Ten steps of a 'go' episode: ``before`` forward steps, then ``after`` turning steps
    (the situation of the paper's Figs. 5 and 6); any ten 'go' steps if there is none."""
    go = demos[demos["behaviour"] == "go"]
    for _, ep in go.groupby("episode", sort=True):
        acts = ep["action"].to_numpy()
        for k in range(before, len(acts) - after + 1):
            if (acts[k - before : k] == "forward").all() and (
                acts[k : k + after] != "forward"
            ).all():
                return ep.iloc[k - before : k + after]
    return go.iloc[:SEQUENCE]


def som_units_for_go(net, sequence: pd.DataFrame) -> list[int]:
    """Four neighbouring SOM units active in the sequence (Fig. 4b): the winners' row."""
    rec = net.perform(net.encode_demonstrations(sequence).vision, list(sequence["behaviour"]))
    k = int(np.bincount(np.asarray(rec.som_winner)).argmax())
    cols = net.som.config.n_cols
    row, col = divmod(k, cols)
    start = min(max(0, col - 1), cols - 4)
    return [row * cols + c for c in range(start, start + 4)]


def overlap_table(net, units: list[int]) -> pd.DataFrame:
    """How strongly each SOM unit's HM field overlaps each motor unit's field (cosine)."""
    fields = motor_fields(net).reshape(4, -1)
    rows = []
    for k in units:
        w = np.asarray(net.som.W[k, net.layout.hidden], dtype=np.float64)
        for m, f in zip(("forward", "backward", "right", "left"), fields, strict=True):
            cos = float(w @ f / (np.linalg.norm(w) * np.linalg.norm(f) + 1e-12))
            rows.append({"som_unit": k, "motor_unit": m, "overlap": cos})
    return pd.DataFrame(rows)


def section(report: Report, subject: Subject) -> dict[str, object]:
    net = subject.network
    seq = go_sequence(subject.test_demonstrations)
    units = som_units_for_go(net, seq)
    labels = [f"{a[0]}" for a in seq["action"]]
    rec_frames, rec_shapes = activation_frames(net, seq, "recognition")
    perf_frames, perf_shapes = activation_frames(net, seq, "performance")
    recognised = net.recognise(net.encode_demonstrations(seq).vision, list(seq["action"])).word
    overlap = overlap_table(net, units)
    best = overlap.loc[overlap.groupby("som_unit")["overlap"].idxmax()]
    body = "\n\n".join(
        [
            report.figure(
                "fig3_input_codes",
                plot_input_codes(net.config.codes),
                "Fig. 3: the network's inputs. Left: the vision code of one example state, x, "
                "y and phi each a population code (a Gaussian hill of activation over its "
                "input units). Middle: the three words, 4 phonemes (rows) x 20 phonetic "
                "features (columns), black = active. Right: the motor input of each action "
                "(rows) on the four motor units (columns), one unit active at a time.",
            ),
            report.figure(
                "fig4a_motor_fields",
                plot_motor_fields(net),
                f"Fig. 4a, seed {subject.seed}: each motor unit's receptive field on the HM "
                f"sheet ({' x '.join(map(str, net.hm.grid_shape))} units), the top-down weight "
                "W_td from every HM unit to that motor unit; darker = stronger, one grey scale "
                "for the four panels (colour bar).",
            ),
            report.figure(
                "fig4b_som_fields",
                plot_som_fields(net, units),
                f"Fig. 4b, seed {subject.seed}: SOM units {units} (neighbours on one row of "
                "the SOM sheet, the row of the most frequent winner in the 'go' steps of "
                "Figs. 5-6): each unit's weights from the HM sheet, darker = stronger, one "
                "grey scale (colour bar). Coloured outlines: the four motor units' receptive "
                "fields of Fig. 4a, where each reaches 50 % of its largest weight.",
            ),
            "Overlap (cosine) of each shown SOM unit's HM field with each motor field; the "
            "best match per unit:",
            report.table("fig4b_overlap", best),
            report.figure(
                "fig5_recognition_sequence",
                plot_activation_sequence(
                    rec_frames, rec_shapes, "Fig. 5: observation of 'go'", step_labels=labels
                ),
                "Fig. 5: recognition of ten consecutive 'go' steps of a held-out "
                "demonstration (vision and the teacher's motor input, language omitted), one "
                "column per step. Column titles: the teacher's action (f = forward, b = "
                "backward, r = turn right, l = turn left). Rows: the HM area's activation; "
                "the SOM winner (drawn as a Gaussian of width 1 unit around it on the SOM "
                "sheet); the language area reconstructed from the winner's weights (4 "
                "phonemes x 20 features), which is compared with the three words. Each row "
                "has its own grey scale, white 0 to black its largest value (colour bars).",
            ),
            "Words this network recognises at the ten steps: "
            + ", ".join(map(str, recognised))
            + ".",
            report.figure(
                "fig6_performance_sequence",
                plot_activation_sequence(
                    perf_frames, perf_shapes, "Fig. 6: performance of 'go'", step_labels=labels
                ),
                "Fig. 6: performance in the same ten states, from vision and the instruction "
                "'go' without motor input. Rows: HM step 1, the HM area from vision alone; "
                "the SOM winner (a Gaussian of width 1 unit around it); HM step 2, the HM "
                "area reconstructed from the SOM winner; the four motor units it drives (f = "
                "forward, b = backward, r = turn right, l = turn left; the most active one "
                "is the action performed). Column titles: the teacher's action in that "
                "state. Each row has its own grey scale, white 0 to black its largest value "
                "(colour bars).",
            ),
        ]
    )
    n = subject.config.seeds
    drawn = (
        f"Drawn from one network, seed {subject.seed}, the first of the report's {n} seeds: "
        "the figures, the table and the words below are this network's, not means over seeds."
        if n > 1
        else f"Drawn from the report's one network, seed {subject.seed}."
    )
    report.section(NAME, TITLE, drawn + "\n\n" + body)
    return {"fig4b_units": units, "fig5_words": [str(w) for w in recognised]}


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
