"""One implementation behind ``mirror-analysis reproduce`` and every experiment script.

``run`` computes the requested experiments for every seed (in parallel, cached) and writes
their report sections; ``cli_main`` is the command line of ``reproduce`` and of each script
in ``analyses/`` (which passes ``only=[its name]``, through :mod:`analyses.entry`).

The pipeline knows the experiments by name (:data:`REPRODUCTION`, ``figures``,
:data:`PROBING`) and imports the script ``analyses/<name>.py`` of each one when it runs
(:func:`script`): the scripts are above the pipeline, which never imports them by module;
the names come from the scripts' declarations (:mod:`analyses.sections`).
"""

from __future__ import annotations

import argparse
import functools
import importlib
import importlib.metadata
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import mirror_analysis
from mirror_analysis._threads import single_blas_thread
from mirror_analysis.stats.claims import KINDS, VALUE_COLUMNS, evaluate, headline
from sim_bullet.workers import cap_workers, usable_cpus

from .cli_checks import folder_argument, run_interruptible
from .common import (
    DEFAULT_OUT,
    REPRODUCE_PRESETS,
    ReproduceConfig,
    check_cache,
    reproduce_config,
    teacher_for,
)
from .engines import Concurrent, connect_scheduler, run_seeds
from .registry import REGISTRY
from .report import (
    Report,
    check_writable,
    figure_and_table_files,
    read_report_summary,
    report_files,
)
from .sections import declared_sections
from .subjects import TRAINING_STAGES, Subject

_DECLARED = declared_sections()
#: The experiments of the reproduction (``analyses/<name>.py``), imported when they run.
REPRODUCTION = _DECLARED["reproduction"]
#: Figures 3-6 of the paper (``analyses/figures.py``): one section from seed 0, no per-seed part.
FIGURES = "figures"
#: The probing experiments (``analyses/<name>.py``), imported when they run.
PROBING = _DECLARED["probing"]
CLAIMS = "claims"
#: Family-wise level of each kind of the claims registry (Holm).
CLAIMS_ALPHA = 0.05
SECTIONS = (*REPRODUCTION, FIGURES, *PROBING, CLAIMS)
DEFAULT_SECTIONS = (*REPRODUCTION, FIGURES)


#: How the stage timings name the training of each model kind.
MODEL_TITLES = {
    "hierarchy-hm": "hierarchy HM area",
    "hierarchy": "hierarchy SOM area",
    "onestep-som": "one-step SOM",
    "onestep-hm": "one-step HM",
    "hierarchy-literal-som": "literal-schedule SOM",
}


def models_of(module: Any) -> tuple[str, ...]:
    """The model kinds a per-seed experiment uses (``TRAINED_MODELS``; default the hierarchy)."""
    return tuple(getattr(module, "TRAINED_MODELS", ("hierarchy",)))


def script(name: str) -> Any:
    """The script ``analyses/<name>.py`` of the experiment ``name``, imported by name."""
    return importlib.import_module(f"analyses.{name}")


def experiment(name: str) -> Any:
    """The module of a per-seed experiment (``per_seed``, ``section``), or None."""
    if name in REPRODUCTION or name in PROBING:
        return script(name)
    return None


@single_blas_thread
def seed_job(
    seed: int,
    *,
    config: ReproduceConfig,
    cache_dir: Path,
    names: tuple[str, ...],
    workers: int,
    progress: bool,
) -> dict[str, pd.DataFrame]:
    """Every stage for one subject; returns its result tables and stage timings.

    ``workers`` processes record the demonstrations, then as many threads train the
    networks side by side (:class:`~analyses.engines.Concurrent`); each experiment starts
    as soon as the networks it needs are trained. BLAS runs on one thread, in process as in
    a worker: a float32 product can round differently with another number of threads.
    Whatever ``workers``, the results are bit-identical.
    """
    subject = Subject(config, seed, cache_dir, demo_workers=workers, progress=progress)
    timings = []

    def stage(name: str, fn: Any) -> Any:
        t0 = time.perf_counter()
        out = fn()
        timings.append({"seed": seed, "stage": name, "seconds": time.perf_counter() - t0})
        return out

    stage("demonstrations", lambda: (subject.demonstrations, subject.test_demonstrations))
    modules = {name: experiment(name) for name in names}
    modules = {name: m for name, m in modules.items() if m is not None}
    used = {k for m in modules.values() for k in models_of(m)}
    needed = used | {before for k in used for before in TRAINING_STAGES[k]}
    kinds = [k for k in TRAINING_STAGES if k in needed]  # in the order handed to the threads
    frames: dict[str, pd.DataFrame] = {}
    with Concurrent(workers) as trainings:
        for kind in kinds:
            trainings.submit(
                kind,
                lambda k=kind: stage(f"train {MODEL_TITLES[k]}", lambda: subject.model(k)),
                after=TRAINING_STAGES[kind],
            )
        # each experiment once its models are trained: those needing the hierarchy alone first
        ready = sorted(modules, key=lambda n: max(kinds.index(k) for k in models_of(modules[n])))
        for name in ready:
            for kind in models_of(modules[name]):
                trainings.result(kind)
            frames.update(stage(name, lambda m=modules[name]: m.per_seed(subject)))
    frames["timings"] = pd.DataFrame(timings)
    frames["inputs"] = pd.DataFrame(
        [{"seed": seed, "input": k, "key": v} for k, v in sorted(subject.keys.items())],
        columns=["seed", "input", "key"],
    )
    return frames


def run(
    config: ReproduceConfig,
    *,
    out: Path = DEFAULT_OUT,
    only: list[str] | None = None,
    with_probing: bool = False,
    workers: int = 1,
    scheduler: str | Any | None = None,
    cache_dir: Path | None = None,
    progress: bool = True,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Run the experiments ``only`` for every seed and write the report.

    The default is the reproduction (every section but the probing ones); ``with_probing``
    adds the probing experiments and the table of the paper's claims. Sections written
    earlier into ``out`` by a run of the same configuration, package version and inputs
    stay in the report's index. A folder holding the report of another configuration is
    refused unless ``overwrite`` (then that report's files are replaced); a folder holding
    other files of the report's names (e.g. a repository's README.md) is always refused.
    """
    if only is None:
        names = DEFAULT_SECTIONS + ((*PROBING, CLAIMS) if with_probing else ())
    else:
        names = tuple(only)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        raise ValueError(f"unknown experiment(s) {unknown}; expected some of {SECTIONS}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    seeds = list(range(config.seeds))
    identity = {
        "config_hash": config.hash(),
        "seeds": seeds,
        "package_version": mirror_analysis.__version__,
    }
    earlier = check_report_folder(out, identity, overwrite=overwrite)
    from sim_bullet import resolve_cache_dir

    cache = check_cache(resolve_cache_dir(cache_dir))
    client = connect_scheduler(scheduler) if scheduler is not None else None
    workers = cap_workers(workers, "workers")
    parallel = client is not None or (workers > 1 and len(seeds) > 1)
    job = functools.partial(
        seed_job,
        config=config,
        cache_dir=cache,
        names=names,
        workers=1 if parallel else workers,
        progress=progress and not parallel,
    )
    t0 = time.perf_counter()
    try:
        teacher_for(config.mode, cache)  # trains the docking learner once, before any worker
        results = run_seeds(job, seeds, workers=workers, scheduler=client)
    finally:
        if client is not None and client is not scheduler:
            client.close()
    frames = {key: pd.concat([r[key] for r in results], ignore_index=True) for key in results[0]}
    report = Report(out)
    findings: dict[str, Any] = {}
    for name in names:
        module = experiment(name)
        if module is not None:
            findings.update(module.section(report, frames))
    if FIGURES in names:
        findings.update(script(FIGURES).section(report, Subject(config, 0, cache)))
    if CLAIMS in names:
        claims_rng = Subject(config, 0, cache).rng("claims")
        findings.update(claims_section(report, findings, claims_rng))
    timings = frames["timings"].groupby("stage", sort=False)["seconds"].sum().round(2)
    inputs = {
        str(seed): dict(zip(group["input"], group["key"], strict=True))
        for seed, group in frames["inputs"].groupby("seed", sort=True)
    }
    summary = {
        "config": config.to_dict(),
        **identity,
        "experiments": list(names),
        **({"probing": probing_settings(config)} if set(PROBING) & set(names) else {}),
        "engine": "dask" if client is not None else ("joblib" if parallel else "in-process"),
        "workers": workers,
        "wall_seconds": round(time.perf_counter() - t0, 2),
        "stage_seconds_summed_over_seeds": timings.to_dict(),
        "versions": versions(),
        "inputs": inputs,
        "files": report.files,
        "results": findings,
    }
    summary, stale = merge_earlier(earlier, summary, out)
    report.remove(stale)
    report.write_index("Reproduction report", preamble(config, summary), summary, SECTIONS)
    return summary


def check_report_folder(
    out: Path, identity: dict[str, Any], *, overwrite: bool
) -> dict[str, Any] | None:
    """Check the report folder before any work; returns the earlier report's summary, if any.

    Raises
    ------
    ValueError
        The folder holds files of the report's names that no report of this package wrote
        (e.g. a repository's README.md), or the report of another configuration, seeds or
        package version while ``overwrite`` is false.
    """
    out = Path(out)
    check_writable(out)
    earlier = read_report_summary(out)
    if earlier is None:
        clash = sorted(p.name for p in report_files(out) if p.exists())
        if clash:
            raise ValueError(
                f"--out {out} holds {', '.join(clash)}, which no mirror-analysis report wrote; "
                "expected an empty or new folder, or one holding a report"
            )
        return None
    found = {k: earlier.get(k) for k in identity}
    if found != identity and not overwrite:
        differs = ", ".join(
            f"{k} {found[k]!r} (now {identity[k]!r})" for k in identity if found[k] != identity[k]
        )
        raise ValueError(
            f"--out {out} holds the report of another run ({differs}); pass --overwrite to "
            "replace it, or choose another folder"
        )
    return earlier


def probing_settings(config: ReproduceConfig) -> dict[str, Any]:
    """The probing configuration of the preset (``analyses.probing.PROBE_PRESETS``)."""
    from .probing import PROBE_PRESETS

    return PROBE_PRESETS[config.preset].to_dict()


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
    merged["experiments"] = [n for n in SECTIONS if n in {*kept, *summary["experiments"]}]
    merged["results"] = {**earlier.get("results", {}), **summary["results"]}
    merged["inputs"] = {
        seed: {**(earlier.get("inputs") or {}).get(seed, {}), **keys}
        for seed, keys in summary["inputs"].items()
    }
    merged["files"] = {**{n: files.get(n, []) for n in kept}, **summary["files"]}
    return merged, []


def claims_section(
    report: Report, findings: dict[str, Any], rng: np.random.Generator
) -> dict[str, Any]:
    """The registry of the paper's claims, tested on every probing section's per-seed values.

    Every section that ran contributes its ``claim_values_<section>``; the registered
    claims of sections that did not run are left out. One sign-flip test over seeds per
    row (equivalence tests for "no effect" claims), Holm-corrected within each kind.
    """
    ran = [k.removeprefix("claim_values_") for k in findings if k.startswith("claim_values_")]
    if not ran:
        raise ValueError("no probing section reported claim values; run the probing experiments")
    values = pd.DataFrame(
        [row for key, rows in findings.items() if key.startswith("claim_values_") for row in rows],
        columns=list(VALUE_COLUMNS),
    )
    entries = [c for section in REGISTRY if section in ran for c in REGISTRY[section]]
    table = evaluate(entries, values, alpha=CLAIMS_ALPHA, rng=rng)
    shown = table.drop(columns=["kind"])
    parts = [
        "The registry of `analyses/registry.py`, declared before anything is computed: per "
        "row the paper's sentence, the per-seed quantity and its test. Seeds are subjects: "
        "each row is one exact sign-flip test over the seeds' values (an equivalence test, "
        "TOST, with the margin stated for the claims that something does not happen), "
        f"Holm-corrected within each kind at alpha = {CLAIMS_ALPHA:g}. The estimate is the "
        "mean over seeds with its 95 % interval (on the logit scale for rates and "
        "fractions). 'needs >= N seeds' means the family's first Holm step cannot be "
        "reached with fewer seeds: neither pass nor fail.",
        headline(table),
    ]
    titles = {
        "claim": "Claims the paper makes about its model (counted in the headline)",
        "consistency check": "Consistency checks: these follow from the architecture",
        "analogy": "Analogies: the paper's sentence is about primate cortex",
    }
    for kind in KINDS:
        rows = shown[table["kind"] == kind]
        if len(rows):
            name = "claims" if kind == "claim" else f"claims_{kind.replace(' ', '_')}"
            parts += [f"**{titles[kind]}**", report.table(name, rows)]
    report.section(CLAIMS, "The paper's claims, tested", "\n\n".join(parts))
    return {"claims": table.to_dict(orient="records")}


def versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "mirror-analysis": mirror_analysis.__version__}
    for name in ("numpy", "scipy", "pandas", "numba", "pybullet", "matplotlib", "seaborn"):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:  # pragma: no cover
            out[name] = "not installed"
    return out


def preamble(config: ReproduceConfig, summary: dict[str, Any]) -> str:
    stages = ", ".join(
        f"{k} {v:.0f} s" for k, v in summary["stage_seconds_summed_over_seeds"].items()
    )
    return (
        f"Preset `{config.preset}`, {config.seeds} seed(s) (each its own demonstrations and "
        f"initial weights), demonstrations in `{config.mode}` mode; configuration hash "
        f"`{summary['config_hash']}`. Generated by `mirror-analysis reproduce` in "
        f"{summary['wall_seconds']:.0f} s ({summary['engine']}, {summary['workers']} worker(s)); "
        f"stage times summed over seeds: {stages}. Intervals are 95 % Student-t intervals over "
        "seeds, on the logit scale of their range for bounded quantities (rates, shares and "
        "errors per 1000 steps), so they never leave it. Machine-readable summary: "
        "`summary.json`."
    )


def build_parser(prog: str, with_only: bool) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--preset", default="paper", help=f"one of {tuple(REPRODUCE_PRESETS)}")
    parser.add_argument("--seeds", type=int, default=1, help="number of subjects (seeds)")
    parser.add_argument(
        "--workers",
        type=int,
        default=usable_cpus(),
        help="seeds in parallel processes, or for one seed the processes recording its "
        "demonstrations and the threads training its networks (default: every usable CPU, "
        f"{usable_cpus()} here); 1 runs everything in turn",
    )
    parser.add_argument(
        "--out",
        type=folder_argument("--out"),
        default=DEFAULT_OUT,
        help=f"report folder (default ./{DEFAULT_OUT}; never the committed reports/)",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a report of another configuration in --out",
    )
    parser.add_argument("--scheduler", help="Dask scheduler address (runs seeds on it)")
    parser.add_argument(
        "--cache-dir",
        type=folder_argument("--cache-dir"),
        help="cache folder (default $MIRROR_ANALYSIS_CACHE or ~/.cache/mirror-analysis)",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    if with_only:
        parser.add_argument("--only", nargs="+", choices=SECTIONS, help="run only these")
        parser.add_argument(
            "--with-probing",
            action="store_true",
            help="also run the probing experiments (as 'mirror-analysis probe' does)",
        )
    return parser


def cli_main(argv: list[str] | None, prog: str, only: list[str] | None = None) -> int:
    parser = build_parser(prog, with_only=only is None)
    args = parser.parse_args(argv)
    return run_interruptible(prog, lambda: _cli_run(parser, args, prog, only))


def _cli_run(parser: argparse.ArgumentParser, args: Any, prog: str, only: Any) -> int:
    try:
        config = reproduce_config(args.preset, seeds=args.seeds)
        summary = run(
            config,
            out=args.out,
            only=only or getattr(args, "only", None),
            with_probing=getattr(args, "with_probing", False),
            workers=args.workers,
            scheduler=args.scheduler,
            cache_dir=args.cache_dir,
            progress=not args.quiet,
            overwrite=args.overwrite,
        )
    except (ValueError, PermissionError, RuntimeError) as exc:
        parser.exit(2, f"{prog}: error: {exc}\n")
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        index = (args.out / "README.md").resolve()
        print(f"report written to {index} in {summary['wall_seconds']:.0f} s")
    return 0
