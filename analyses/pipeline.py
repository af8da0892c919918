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
import datetime
import functools
import importlib
import importlib.metadata
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any

import pandas as pd

import mirror_analysis
from mirror_analysis._threads import single_blas_thread
from mirror_analysis.progress import progress_bar
from sim_bullet.workers import cap_workers

from .claims import claims_section
from .cli_checks import (
    DEFAULT_OUT,
    REPRODUCE_DESCRIPTION,
    one_line,
    reproduce_parser,
    run_interruptible,
)
from .common import (
    ReproduceConfig,
    check_cache,
    reproduce_config,
    teacher_for,
)
from .engines import Concurrent, connect_scheduler, run_seeds
from .report import (
    Report,
    check_writable,
    read_report_summary,
    report_files,
)
from .report_index import found_section, merge_earlier, preamble, provenance_section
from .sections import CLAIMS, FIGURES, all_sections, declared_sections
from .subjects import STAGE_TITLES, TRAINING_STAGES, Subject

_DECLARED = declared_sections()
#: The experiments of the reproduction (``analyses/<name>.py``), imported when they run.
REPRODUCTION = _DECLARED["reproduction"]
#: The probing experiments (``analyses/<name>.py``), imported when they run.
PROBING = _DECLARED["probing"]
SECTIONS = all_sections()
DEFAULT_SECTIONS = (*REPRODUCTION, FIGURES)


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
                lambda k=kind: stage(f"train {STAGE_TITLES[k]}", lambda: subject.model(k)),
                after=TRAINING_STAGES[kind],
            )
        # each experiment once its models are trained: those needing the hierarchy alone first
        ready = sorted(modules, key=lambda n: max(kinds.index(k) for k in models_of(modules[n])))
        with progress_bar(len(ready), f"seed {seed}: experiments", progress, "experiment") as bar:
            for name in ready:
                for kind in models_of(modules[name]):
                    trainings.result(kind)
                bar.set_postfix_str(name)
                frames.update(stage(name, lambda m=modules[name]: m.per_seed(subject)))
                bar.update(1)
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
    command: str | None = None,
) -> dict[str, Any]:
    """Run the experiments ``only`` for every seed and write the report.

    The default is the reproduction (every section but the probing ones); ``with_probing``
    adds the probing experiments and the table of the paper's claims. Sections written
    earlier into ``out`` by a run of the same configuration, package version and inputs
    stay in the report's index, and the earlier runs stay in its provenance
    (``summary['runs']``: per run its ``command``, when it finished, its engine, wall time
    and stage times). A folder holding the report of another configuration is refused
    unless ``overwrite`` (then that report's files are replaced); a folder holding other
    files of the report's names (e.g. a repository's README.md) is always refused.
    ``command`` is how the run was asked for (the command line), as the provenance shows it.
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
    earlier = check_report_folder(out, identity, overwrite=overwrite, preset=config.preset)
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
        results = run_seeds(job, seeds, workers=workers, scheduler=client, progress=progress)
    finally:
        if client is not None and client is not scheduler:
            client.close()
    frames = {key: pd.concat([r[key] for r in results], ignore_index=True) for key in results[0]}
    report = Report(out)
    findings: dict[str, Any] = {}
    with progress_bar(len(names), "report sections", progress, "section") as bar:
        for name in sorted(names, key=lambda n: n == CLAIMS):  # the claims read the others
            bar.set_postfix_str(name)
            if name == FIGURES:
                findings.update(script(FIGURES).section(report, Subject(config, 0, cache)))
            elif name == CLAIMS:
                claims_rng = Subject(config, 0, cache).rng("claims")
                findings.update(claims_section(report, findings, claims_rng))
            else:
                findings.update(experiment(name).section(report, frames))
            bar.update(1)
    timings = frames["timings"].groupby("stage", sort=False)["seconds"].sum().round(2)
    inputs = {
        str(seed): dict(zip(group["input"], group["key"], strict=True))
        for seed, group in frames["inputs"].groupby("seed", sort=True)
    }
    this_run = {
        "command": command or "analyses.pipeline.run (Python)",
        "finished": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "experiments": list(names),
        "engine": "dask" if client is not None else ("joblib" if parallel else "in-process"),
        "workers": workers,
        "wall_seconds": round(time.perf_counter() - t0, 2),
        "stage_seconds_summed_over_seeds": timings.to_dict(),
        "versions": versions(),
    }
    summary = {
        "config": config.to_dict(),
        **identity,
        "experiments": list(names),
        **({"probing": probing_settings(config)} if set(PROBING) & set(names) else {}),
        "runs": [this_run],
        "inputs": inputs,
        "files": report.files,
        "results": findings,
    }
    summary, stale = merge_earlier(earlier, summary, out)
    report.remove(stale)
    ran = [m for m in map(experiment, summary["experiments"]) if m is not None]
    report.write_index(
        "Reproduction report",
        "\n\n".join([found_section(config, summary, ran), preamble(config)]),
        summary,
        SECTIONS,
        closing=provenance_section(summary),
    )
    return summary


def check_report_folder(
    out: Path, identity: dict[str, Any], *, overwrite: bool, preset: str | None = None
) -> dict[str, Any] | None:
    """Check the report folder before any work; returns the earlier report's summary, if any.

    ``identity`` is the run's ``config_hash``, ``seeds`` and ``package_version`` (the
    top-level keys of ``summary.json``); ``preset``, the run's preset, is named beside the
    earlier report's (its ``config['preset']``) when they differ.

    Raises
    ------
    ValueError
        The folder holds files of the report's names that no report of this package wrote
        (e.g. a repository's README.md), or the report of another configuration, seeds or
        package version while ``overwrite`` is false.
    PermissionError
        The folder cannot be created or written, or is a file.
    """
    out = Path(out)
    check_writable(out, flag="--out")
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
        config = earlier.get("config")
        before = config.get("preset") if isinstance(config, dict) else None
        differs = []
        if before is not None and preset is not None and before != preset:
            differs.append(f"preset {before!r} (now {preset!r})")

        def shown(key: str, value: Any) -> str:  # seeds [0, 1, 2] -> 'seeds 0 .. 2'
            if key == "seeds" and isinstance(value, list) and value == list(range(len(value))):
                return {0: "no seeds", 1: "seed 0"}.get(len(value), f"seeds 0 .. {len(value) - 1}")
            return f"seeds {value}" if key == "seeds" else str(value)

        names = {"config_hash": "configuration hash ", "package_version": "package version "}
        for key in identity:  # another preset already says that the configuration differs
            if found[key] != identity[key] and not (key == "config_hash" and differs):
                was, now = shown(key, found[key]), shown(key, identity[key])
                differs.append(f"{names.get(key, '')}{was} (now {now})")
        raise ValueError(
            f"--out {out} holds the report of another run: {', '.join(differs)}; pass "
            "--overwrite to replace it, or choose another --out"
        )
    return earlier


def probing_settings(config: ReproduceConfig) -> dict[str, Any]:
    """The probing configuration of the preset (``analyses.probing.PROBE_PRESETS``)."""
    from .probing import PROBE_PRESETS

    return PROBE_PRESETS[config.preset].to_dict()


def versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "mirror-analysis": mirror_analysis.__version__}
    for name in ("numpy", "scipy", "pandas", "numba", "pybullet", "matplotlib", "seaborn"):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:  # pragma: no cover
            out[name] = "not installed"
    return out


def build_parser(
    prog: str, with_only: bool, description: str | None = None
) -> argparse.ArgumentParser:
    """The parser of ``reproduce`` (``with_only``), ``probe`` and each experiment script:
    :func:`analyses.cli_checks.reproduce_parser` (``description``: default reproduce's)."""
    return reproduce_parser(prog, description or REPRODUCE_DESCRIPTION, with_only=with_only)


def cli_main(
    argv: list[str] | None,
    prog: str,
    only: list[str] | None = None,
    *,
    description: str | None = None,
    args: argparse.Namespace | None = None,
) -> int:
    """The command line of ``reproduce``, ``probe`` (``only``: its experiments) and each
    experiment script (``only=[name]``); ``args``: already parsed by :func:`build_parser`
    (the commands parse before importing the pipeline, so that ``--help`` answers at once).
    """
    parser = build_parser(prog, with_only=only is None, description=description)
    if args is None:
        args = parser.parse_args(argv)
    command = " ".join([prog, *(sys.argv[1:] if argv is None else argv)])
    return run_interruptible(prog, lambda: _cli_run(parser, args, prog, only, command))


def _cli_run(parser: argparse.ArgumentParser, args: Any, prog: str, only: Any, command: str) -> int:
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
            command=command,
        )
    except (ValueError, PermissionError, RuntimeError) as exc:
        parser.exit(2, f"{prog}: error: {one_line(exc)}\n")
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        index = (args.out / "README.md").resolve()
        print(f"report written to {index} in {summary['runs'][-1]['wall_seconds']:.0f} s")
    return 0
