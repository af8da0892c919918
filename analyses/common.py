"""What every experiment of the reproduction shares: its configuration and its cache folder.

A reproduction (:class:`ReproduceConfig`) is a network preset, a number of subjects (seeds)
and the size of every test; each subject's random streams derive from its seed
(:func:`derived_seed`); :data:`LITERAL_SIGMA_KNOTS` is the paper's SOM schedule read
literally. Every stage is cached by a hash of everything that determines it, so a second run
recomputes nothing and an interrupted run resumes from the last finished stage: here are the
cache folder's format, the code schemas every key holds (:func:`code_schemas`), the check of
the folder before any work (:func:`check_cache`) and the demonstrations' teacher
(:func:`teacher_for`). The entries of the cache are :mod:`analyses.entries`; the subjects,
one seed's demonstrations and networks, :mod:`analyses.subjects`. Seeds run in parallel
through joblib (processes on this machine) or on a Dask cluster; each seed's work is
deterministic, so the engine never changes a result.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import mirror_analysis
from mirror_analysis import NetworkConfig, preset
from mirror_analysis.model.modelfile import atomic_write_bytes

from .cli_checks import MAX_SEEDS
from .report import check_writable

CACHE_FORMAT = "mirror-analysis-cache"
#: The cache folder's layout (every entry a data file plus a JSON sidecar with its key and
#: SHA-256). Entries of other package versions or code schemas may sit side by side: their
#: keys differ, so they are never used, and ``mirror-analysis cache prune`` removes them.
CACHE_SCHEMA = 2
#: Bumped whenever an experiment's protocol changes, so cached results are recomputed.
RESULTS_SCHEMA = 5
#: Bumped whenever a probing protocol changes, so cached probing results are recomputed.
PROBING_SCHEMA = 6
#: Bumped whenever a training algorithm's arithmetic changes, so cached models are retrained.
MODELS_SCHEMA = 4


class CacheVersionError(RuntimeError):
    """The cache folder was written with another layout, or is not a cache folder."""


def code_schemas() -> dict[str, int]:
    """Every code schema an artefact of the cache can be computed with, by name.

    An entry whose recorded schemas differ from these (or whose package version differs) is
    stale: never used, and removed by ``mirror-analysis cache prune``.
    """
    from mirror_analysis.model.modelfile import SCHEMA_VERSION as MODEL_FILE_SCHEMA
    from sim_bullet.demonstrations import code_schemas as sim_schemas

    return {
        **sim_schemas(),
        "model_file": MODEL_FILE_SCHEMA,
        "models": MODELS_SCHEMA,
        "results": RESULTS_SCHEMA,
        "probing": PROBING_SCHEMA,
    }


@dataclass(frozen=True)
class ReproduceConfig:
    """One reproduction: the network preset and the size of every test.

    Parameters
    ----------
    preset
        Network preset (``paper`` or ``quick``).
    seeds
        Number of subjects (seeds 0 .. seeds-1).
    demo_steps
        Training demonstration steps per seed (recorded in the arena).
    test_steps
        Held-out demonstration steps per seed (recognition test).
    table1_steps
        Performance steps per behaviour in the Table 1 protocol (paper: 1000).
    closed_loop_episodes
        Closed-loop episodes per behaviour and seed.
    mode
        Demonstration continuity mode (``jump``: re-placed at a change of behaviour, as the
        authors did; ``continue``).
    """

    preset: str = "paper"
    seeds: int = 1
    demo_steps: int = 500_000
    test_steps: int = 10_000
    table1_steps: int = 1000
    closed_loop_episodes: int = 20
    mode: str = "jump"
    network: NetworkConfig = field(default_factory=lambda: preset("paper"))

    def __post_init__(self) -> None:
        if self.preset not in REPRODUCE_PRESETS:
            raise ValueError(
                f"unknown preset {self.preset!r}; expected one of {tuple(REPRODUCE_PRESETS)}"
            )
        for name in ("seeds", "demo_steps", "test_steps", "table1_steps", "closed_loop_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.seeds > MAX_SEEDS:
            raise ValueError(f"seeds must be at most {MAX_SEEDS}, got {self.seeds!r}")
        if self.mode not in ("jump", "continue"):
            raise ValueError(f"unknown mode {self.mode!r}; expected 'jump' or 'continue'")

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["network"] = self.network.to_dict()
        return out

    def hash(self) -> str:
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def for_seed(self, seed: int) -> NetworkConfig:
        return self.network.replace(seed=int(seed))


REPRODUCE_PRESETS: dict[str, dict[str, Any]] = {
    "paper": {
        "demo_steps": 500_000,
        "test_steps": 10_000,
        "table1_steps": 1000,
        "closed_loop_episodes": 20,
    },
    "quick": {
        "demo_steps": 20_000,
        "test_steps": 2_000,
        "table1_steps": 200,
        "closed_loop_episodes": 4,
    },
}


def reproduce_config(name: str = "paper", *, seeds: int = 1, **changes: Any) -> ReproduceConfig:
    """The reproduction preset ``name`` (network preset of the same name) with changes."""
    if name not in REPRODUCE_PRESETS:
        raise ValueError(f"unknown preset {name!r}; expected one of {tuple(REPRODUCE_PRESETS)}")
    values = {**REPRODUCE_PRESETS[name], **changes}
    return ReproduceConfig(preset=name, seeds=seeds, network=preset(name), **values)


def derived_seed(seed: int, stream: str) -> int:
    """A 32-bit seed for one named random stream of one subject."""
    words = [int(seed), *(ord(c) for c in stream)]
    return int(np.random.SeedSequence(words).generate_state(1)[0])


#: The SOM schedule read literally from the paper ("sigma = 12 ... a fast linear reduction
#: to 0.1 ... finer training with sigma from 1 to 0.01"): 12 -> 0.1 over the first 10 % of
#: the steps, a jump back to 1, then 1 -> 0.01. The model kind ``hierarchy-literal-som`` is
#: the hierarchy's trained HM area under a SOM area trained with it.
LITERAL_SIGMA_KNOTS: tuple[tuple[float, float], ...] = (
    (0.0, 12.0),
    (0.1, 0.1),
    (0.1 + 1e-9, 1.0),
    (1.0, 0.01),
)


# -- the cache -----------------------------------------------------------------------------
def check_cache(cache_dir: Path) -> Path:
    """Create or check the cache folder and its manifest, before any work starts.

    Raises
    ------
    ValueError
        ``cache_dir`` is a file, or a folder that cannot be written.
    CacheVersionError
        The folder holds a manifest of another format or layout.
    """
    cache_dir = Path(cache_dir)
    if cache_dir.exists() and not cache_dir.is_dir():
        raise ValueError(f"--cache-dir {cache_dir} is a file; expected a folder")
    try:
        check_writable(cache_dir, "the cache")
    except PermissionError as exc:
        reason = exc.__cause__.strerror if isinstance(exc.__cause__, OSError) else exc
        raise ValueError(
            f"--cache-dir {cache_dir} cannot be written ({reason}); expected a writable folder"
        ) from exc
    manifest = cache_dir / "manifest.json"
    want = {"format": CACHE_FORMAT, "schema": CACHE_SCHEMA}
    if manifest.exists():
        try:
            found = json.loads(manifest.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise CacheVersionError(f"cache manifest {manifest} is unreadable: {exc}") from exc
        if not isinstance(found, dict) or {k: found.get(k) for k in want} != want:
            found = found if isinstance(found, dict) else {}
            raise CacheVersionError(
                f"the cache at {cache_dir} was written by {found.get('format')} with layout "
                f"schema {found.get('schema')}; this is mirror-analysis "
                f"{mirror_analysis.__version__} (layout schema {CACHE_SCHEMA}). Use another "
                "--cache-dir or empty that one ('mirror-analysis cache clear')."
            )
    else:
        atomic_write_bytes(manifest, lambda fh: fh.write(json.dumps(want).encode()))
    return cache_dir


@functools.cache
def teacher_for(mode: str, cache_dir: Path) -> Any:
    """The demonstrations' teacher for ``mode`` (its 'go' end condition depends on it),
    with the docking learner from the same cache as the demonstrations."""
    from sim_bullet import DemonstrationConfig
    from sim_bullet.teacher import Teacher

    config = DemonstrationConfig(n_steps=1, seed=0, mode=mode).teacher
    return Teacher(config, cache_dir=cache_dir)
