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
                "Fig. 3: the input codes (x, y, phi population codes; the words; the motor units)",
            ),
            report.figure(
                "fig4a_motor_fields",
                plot_motor_fields(net),
                "Fig. 4a: the four motor units' receptive fields on the HM sheet",
            ),
            report.figure(
                "fig4b_som_fields",
                plot_som_fields(net, units),
                f"Fig. 4b: SOM units {units} (neighbours on one row) on the HM sheet, "
                "motor fields outlined",
            ),
            "Overlap (cosine) of each shown SOM unit's HM field with each motor field; the "
            "best match per unit:",
            report.table("fig4b_overlap", best),
            report.figure(
                "fig5_recognition_sequence",
                plot_activation_sequence(
                    rec_frames, rec_shapes, "Fig. 5: observation of 'go'", step_labels=labels
                ),
                "Fig. 5: recognition of ten 'go' steps (teacher's actions below)",
            ),
            "Words recognised at the ten steps: " + ", ".join(map(str, recognised)) + ".",
            report.figure(
                "fig6_performance_sequence",
                plot_activation_sequence(
                    perf_frames, perf_shapes, "Fig. 6: performance of 'go'", step_labels=labels
                ),
                "Fig. 6: performance in the same ten states (HM step 1, SOM, HM step 2, motor)",
            ),
        ]
    )
    report.section(NAME, TITLE, __doc__.split("\n\n", 1)[1].strip() + "\n\n" + body)
    return {"fig4b_units": units, "fig5_words": [str(w) for w in recognised]}


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
