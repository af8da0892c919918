"""Training: what each subject learned from, and how well each area fits held-out data."""

from __future__ import annotations

import numpy as np
import pandas as pd

from mirror_analysis.stats.summary import summarise

from .entries import cached_frame
from .entry import entry_points
from .report import Report
from .subjects import Subject

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("reproduction", 10)

NAME = "training"
TITLE = "Training"


def fit_quality(subject: Subject) -> pd.DataFrame:
    net = subject.network
    demos, test = subject.demonstrations, subject.test_demonstrations
    codes = net.encode_demonstrations(test)
    z = np.concatenate([codes.vision, codes.motor], axis=1)
    r = net.hm.infer(z)
    recon = float(np.mean(np.sum((z - net.hm.reconstruct(r)) ** 2, axis=1)))
    i = np.concatenate([codes.language, r], axis=1)
    lengths = demos.groupby(["episode", "behaviour"]).size().groupby("behaviour").mean()
    row = {
        "seed": subject.seed,
        "train_steps": len(demos),
        "test_steps": len(test),
        "hm_samples": net.hm.n_samples_seen_,
        "som_samples": net.som.n_samples_seen_,
        "hm_reconstruction_error": recon,
        "som_quantisation_error": net.som.quantisation_error(i),
        "som_topographic_error": net.som.topographic_error(i),
        "som_units_used": len(np.unique(net.som.winner(i))),
    }
    for b, v in lengths.items():
        row[f"mean_length_{b}"] = float(v)
    return pd.DataFrame([row])


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    return {"training": cached_frame(subject.result_entry(NAME), lambda: fit_quality(subject))}


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    data = frames["training"]
    measures = [c for c in data.columns if c != "seed"]
    summary = pd.concat(
        [summarise(data.assign(measure=m), m, ["measure"]) for m in measures], ignore_index=True
    )
    first = data.iloc[0]
    n = int(data["seed"].nunique())
    body = "\n\n".join(
        [
            ("Each seed" if n > 1 else "The one seed")
            + f" learned from its own {int(first['train_steps']):,} demonstration steps "
            f"recorded in the arena ({int(first['hm_samples']):,} HM and "
            f"{int(first['som_samples']):,} SOM training examples) and was tested on "
            f"{int(first['test_steps']):,} held-out steps of another seed stream. Errors are "
            "measured on the held-out steps: the HM's squared reconstruction error of "
            "z = (vision, motor), the SOM's quantisation error and topographic error on "
            "i = (language, r), and the mean length of each behaviour in the training data "
            "(the paper: about 25 steps). The table gives "
            + ("this seed's values." if n < 2 else f"means over {n} seeds with 95 % intervals."),
            report.table("training", summary),
        ]
    )
    report.section(NAME, TITLE, body)
    return {"training": summary.to_dict(orient="records")}


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
