"""``mirror-analysis export``: every subject's recording as an NWB 2 file, one file per seed.

As a lab stores one recording session per file, each seed (subject) of a reproduction gets
``sub-seed<seed>_ses-<preset>.nwb`` in the ``--nwb`` folder, holding three blocks on one
clock:

0. the intact network in every condition (:data:`mirror_analysis.probing.probes.CONDITIONS`) over
   the probing trials (held-out episodes, ``analyses.probing.trials``);
1. an electrode-like stimulation: :data:`STIMULATION_CURRENT` injected into the net input
   of the subject's mirror units at both performance steps (``HM.r1`` and ``HM.r2``), and
   into ``HM.r`` in recognition, in observation and execution;
2. a lesion: the mirror units silenced at every HM site, in observation and execution.

The blocks' perturbations are the file's ``intervals/perturbations``; the HM units carry
their class and motor-field membership (``analyses.probing.unit_classes``). The cached
networks of ``mirror-analysis reproduce`` are used (trained first if the cache lacks them).
``--spikes`` adds the seeded Poisson readout of the HM rates as the ``units`` table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .cli_checks import (
    CommandParser,
    add_cache_dir,
    add_preset,
    add_seeds,
    folder_argument,
    run_interruptible,
    usage_error,
)

if TYPE_CHECKING:
    from mirror_analysis.probing.probes import Recording

    from .subjects import Subject

# The model, the probing and the arena are imported when the command runs, not for its
# parser: ``--help`` answers at once.

PROG = "mirror-analysis export"
#: The description of the command.
DESCRIPTION = (
    "Export each subject's recording (seeds 0 .. N-1 of 'mirror-analysis reproduce') as one "
    "NWB 2 file: the intact network in every condition, an electrode-like stimulation and a "
    "lesion of its mirror units (needs the [nwb] extra)."
)
#: Current (net-input units) of the export's stimulation block: the middle of the probing
#: doses (``ProbeConfig.doses``, 0 .. 3).
STIMULATION_CURRENT = 1.0
#: Conditions of the perturbed blocks: action observation and execution.
PERTURBED_CONDITIONS = ("observation", "execution")
#: The class whose units the perturbed blocks stimulate and lesion
#: (one of :data:`mirror_analysis.probing.units.classes.CLASSES`).
PERTURBED_CLASS = "mirror"


def file_name(seed: int, preset: str) -> str:
    """``sub-seed<seed>_ses-<preset>.nwb`` (the DANDI layout's subject and session labels)."""
    return f"sub-seed{seed}_ses-{preset}.nwb"


def step_seconds() -> float:
    """One control step of the arena (s): the clock of the exported files."""
    from sim_bullet.arena import ArenaConfig

    arena = ArenaConfig()
    return arena.substeps * arena.time_step


def blocks(subject: Subject) -> list[Recording]:
    """The intact recording, then the stimulated and lesioned ones (none if the subject has
    no mirror units)."""
    from mirror_analysis.model.perturb import Perturbation, Perturbed, lesion
    from mirror_analysis.probing.probes import record

    from .probing import class_units, recording, trials

    net, rows = subject.network, trials(subject)
    out = [recording(subject)]
    units = class_units(subject, PERTURBED_CLASS)
    if units.size == 0:
        return out
    current = [
        Perturbation(site, units, "current", STIMULATION_CURRENT)
        for site in ("HM.r", "HM.r1", "HM.r2")
    ]
    for perturbations in (current, lesion(units)):
        out.append(
            record(Perturbed(net, perturbations), rows, PERTURBED_CONDITIONS, seed=subject.seed)
        )
    return out


def export_seed(subject: Subject, folder: Path, *, spikes: bool, overwrite: bool) -> Path:
    """Write the subject's NWB file into ``folder``; returns its path."""
    from mirror_analysis.probing.formats.nwb import write_nwb

    from .probing import unit_classes

    classes = unit_classes(subject)
    units = classes[classes["definition"] == "field"]
    return write_nwb(
        blocks(subject),
        folder / file_name(subject.seed, subject.config.preset),
        units=units,
        config={
            "reproduction": subject.config.to_dict(),
            "network": subject.config.for_seed(subject.seed).to_dict(),
        },
        step_seconds=step_seconds(),
        spikes=subject.rng("spikes") if spikes else None,
        overwrite=overwrite,
    )


def build_parser() -> argparse.ArgumentParser:
    parser = CommandParser(prog=PROG, description=DESCRIPTION)
    parser.add_argument(
        "--nwb",
        type=folder_argument("--nwb"),
        required=True,
        metavar="DIR",
        help="output folder of the NWB files, one per seed: sub-seed<seed>_ses-<preset>.nwb",
    )
    add_preset(parser, note=" (the networks of 'mirror-analysis reproduce' of that preset)")
    add_seeds(parser, "one file each")
    add_cache_dir(parser)
    parser.add_argument(
        "--spikes",
        action="store_true",
        help="add a seeded Poisson spike readout of the HM rates (the units table)",
    )
    parser.add_argument(
        "--overwrite", action="store_true", help="replace NWB files that exist in --nwb"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars, no summary")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_interruptible(PROG, lambda: _run(args))


def _run(args: Any) -> int:
    from mirror_analysis.probing.formats.export import MissingExtraError, check_target, require
    from mirror_analysis.progress import progress_bar

    from .common import check_cache, reproduce_config, teacher_for
    from .report import check_writable
    from .subjects import Subject

    try:
        require("pynwb")
        config = reproduce_config(args.preset, seeds=args.seeds)
        targets = [args.nwb / file_name(s, config.preset) for s in range(config.seeds)]
        for target in targets:  # refuse before any work
            try:
                check_target(target, args.overwrite)
            except FileExistsError as exc:  # the library names its argument, we our flag
                raise FileExistsError(f"{target} exists; pass --overwrite to replace it") from exc
        check_writable(args.nwb, "the NWB files", flag="--nwb")
    except (MissingExtraError, FileExistsError, PermissionError, ValueError) as exc:
        return usage_error(PROG, exc)
    from sim_bullet import resolve_cache_dir

    cache = check_cache(resolve_cache_dir(args.cache_dir))
    teacher_for(config.mode, cache)
    t0 = time.perf_counter()
    written = []
    with progress_bar(config.seeds, "export", not args.quiet, unit="seed") as bar:
        for seed in range(config.seeds):
            subject = Subject(config, seed, cache, progress=not args.quiet)
            written.append(
                export_seed(subject, args.nwb, spikes=args.spikes, overwrite=args.overwrite)
            )
            bar.update(1)
    sizes = {p.name: round(p.stat().st_size / 1e6, 1) for p in written}
    if not args.quiet:
        print(json.dumps({"files_mb": sizes, "seconds": round(time.perf_counter() - t0, 1)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
