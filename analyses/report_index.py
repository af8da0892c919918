"""The report's index: what the run found, how to read it, and how it was made.

The index (``README.md`` of a report folder) opens with "What this run found" (each
experiment's ``headline(results, seeds)`` sentences beside the paper's, then what this number
of seeds cannot show), then how to read the numbers (:func:`preamble`), the sections, and
"How this report was made" (:func:`provenance_section`: every run that wrote into the
folder). A later run of the same configuration and inputs adds its sections and its run
beside the earlier ones (:func:`merge_earlier`).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pandas as pd

from mirror_analysis.stats.claims import headline as claims_headline

from . import wording
from .claims import claims_family_seeds
from .common import ReproduceConfig
from .report import figure_and_table_files, markdown_table
from .sections import all_sections


def preamble(config: ReproduceConfig) -> str:
    """What the report is made of and how to read its numbers."""
    seeds = config.seeds
    reading = (
        "With one seed no interval or spread can be estimated: those columns are left out "
        "of the tables below (the CSV files keep them, empty), and no difference is tested."
        if seeds == 1
        else "Intervals are 95 % Student-t intervals over seeds, on the logit scale of their "
        "range for bounded quantities (rates, shares and errors per 1000 steps), so they "
        "never leave it."
    )
    return (
        f"Preset `{config.preset}`, {wording.seeds(seeds)}: each seed is a subject with its own "
        f"{config.demo_steps:,} demonstration steps recorded in the arena (`{config.mode}` "
        f"mode) and its own initial weights; configuration hash `{config.hash()}`. "
        f"{reading} How the report was made (commands, times, package versions) is at its "
        "end; the machine-readable summary is `summary.json`."
    )


def found_section(config: ReproduceConfig, summary: dict[str, Any], modules: Iterable[Any]) -> str:
    """'What this run found': the headline sentences of the experiments' ``modules`` that
    have one (in the order of their ``HEADLINE_RANK``) beside the paper's, then what this
    number of seeds cannot show."""
    results, seeds = summary["results"], config.seeds
    ranked = sorted((m for m in modules if hasattr(m, "headline")), key=lambda m: m.HEADLINE_RANK)
    net = config.network
    hm_n, som_n = net.training.hm_samples, net.training.som_samples
    examples = f"{hm_n:,}" if hm_n == som_n else f"{hm_n:,} (HM) and {som_n:,} (SOM)"
    sentences = [
        f"This run trained {seeds} hierarch{'y' if seeds == 1 else 'ies'} of the "
        f"`{config.preset}` preset ({net.hm.n_rows} x {net.hm.n_cols} HM area, "
        f"{net.som.n_rows} x {net.som.n_cols} SOM area, {examples} training examples per "
        "layer), one per seed, on arena "
        "demonstrations (the paper: 32 x 32, 24 x 24, about 500,000 examples)."
    ]
    for module in ranked:
        sentences += module.headline(results, seeds)
    if "claims" in results:
        sentences.append(claims_headline(pd.DataFrame(results["claims"])))
    sentences.append(limits(seeds, claims_family_seeds(), "claims" in results))
    return "## What this run found\n\n" + " ".join(sentences)


def limits(seeds: int, needed: int, claims_shown: bool) -> str:
    """What ``seeds`` seeds cannot show, in one sentence."""
    claims = "" if claims_shown else f"; the paper's claims need at least {needed} seeds"
    if seeds == 1:
        return (
            "This is one seed, one trained network: no number here has an interval, so "
            "none says how the model varies with its demonstrations and initial weights, "
            f"and no difference between behaviours, conditions or the paper is tested{claims} "
            "(`--seeds 10`)."
        )
    if seeds < needed:
        return f"With {seeds} seeds the intervals are wide{claims}."
    return (
        f"The intervals are over {seeds} seeds: they show how the results vary with the "
        "demonstrations and the initial weights, not with the reading of the paper's "
        "unpublished test placements (section 'table1_readings'), and differences "
        "smaller than their width are not resolved."
    )


def provenance_section(summary: dict[str, Any]) -> str:
    """How the report was made: every run that wrote into it, and the package versions."""
    rows = []
    for i, run_ in enumerate(summary.get("runs", []), start=1):
        stages = run_.get("stage_seconds_summed_over_seeds") or {}
        longest = sorted(stages.items(), key=lambda kv: -float(kv[1]))[:3]
        rows.append(
            {
                "run": i,
                "command": f"`{run_.get('command', 'not recorded')}`",
                "finished (UTC)": run_.get("finished", "not recorded"),
                "wall time": f"{float(run_.get('wall_seconds', float('nan'))):.0f} s",
                "engine": f"{run_.get('engine', '?')}, {run_.get('workers', '?')} worker(s)",
                "sections": ", ".join(run_.get("experiments", [])),
                "longest stages (summed over seeds)": ", ".join(
                    f"{k} {float(v):.0f} s" for k, v in longest
                ),
            }
        )
    last = (summary.get("runs") or [{}])[-1].get("versions", {})
    versions_text = ", ".join(f"{k} {v}" for k, v in last.items())
    return "\n\n".join(
        [
            "## How this report was made",
            "Every run that wrote into this folder, oldest first (a later run of the same "
            "configuration and inputs adds its sections and keeps the earlier ones; its "
            "stage times are in `summary.json`, `runs`):",
            markdown_table(pd.DataFrame(rows)),
            f"Package versions of the last run: {versions_text}.",
        ]
    )


def merge_earlier(
    earlier: dict[str, Any] | None, summary: dict[str, Any], out: Path
) -> tuple[dict[str, Any], list[str]]:
    """Keep the sections an earlier run of the same configuration wrote into the folder.

    The earlier run must have the same configuration hash, seeds and package version, and
    every input both runs used must have the same content key; otherwise none of its
    sections are kept. Returns the merged summary and the earlier report's files that are
    neither kept nor rewritten (to be removed, so the folder never mixes two runs).
    """
    if earlier is None:
        return summary, []
    files = earlier.get("files")
    if not isinstance(files, dict):  # a report of an earlier version: it owned all of these
        files = {n: [f"{n}.md"] for n in earlier.get("experiments", [])}
        files["figures and tables"] = figure_and_table_files(out)
    same = all(earlier.get(k) == summary[k] for k in ("config_hash", "seeds", "package_version"))
    if same:
        before, now = earlier.get("inputs") or {}, summary["inputs"]
        same = isinstance(before, dict) and all(
            before.get(seed, {}).get(name, key) == key
            for seed, keys in now.items()
            for name, key in keys.items()
        )
    rewritten = {f for fs in summary["files"].values() for f in fs}
    if not same:
        stale = [f for fs in files.values() for f in fs if f not in rewritten]
        return summary, stale
    kept = [n for n in earlier.get("experiments", []) if n not in summary["experiments"]]
    merged = dict(summary)
    merged["runs"] = [*earlier_runs(earlier), *summary["runs"]]
    merged["experiments"] = [n for n in all_sections() if n in {*kept, *summary["experiments"]}]
    merged["results"] = {**earlier.get("results", {}), **summary["results"]}
    merged["inputs"] = {
        seed: {**(earlier.get("inputs") or {}).get(seed, {}), **keys}
        for seed, keys in summary["inputs"].items()
    }
    merged["files"] = {**{n: files.get(n, []) for n in kept}, **summary["files"]}
    return merged, []


def earlier_runs(earlier: dict[str, Any]) -> list[dict[str, Any]]:
    """The runs recorded in an earlier report's summary (a report written before runs were
    recorded one by one gives one run, whose command is not known)."""
    runs = earlier.get("runs")
    if isinstance(runs, list):
        return [r for r in runs if isinstance(r, dict)]
    keys = ("engine", "workers", "wall_seconds", "stage_seconds_summed_over_seeds", "versions")
    return [
        {
            "command": "not recorded",
            "experiments": earlier.get("experiments", []),
            **{k: earlier[k] for k in keys if k in earlier},
        }
    ]
