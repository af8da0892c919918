"""What every experiment of the reproduction shares: configuration, subjects, cache, engines.

A *subject* is one seed: its own demonstrations (recorded in the PyBullet arena), its own
held-out demonstrations and its own trained networks. Every stage is cached by a hash of
everything that determines it, so a second run recomputes nothing and an interrupted run
resumes from the last finished stage. Seeds run in parallel through joblib (processes on this
machine) or on a Dask cluster; each seed's work is deterministic, so the engine never changes
a result.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import mirror_analysis
from mirror_analysis import MirrorNetwork, NetworkConfig, preset
from mirror_analysis.model.modelfile import atomic_write_bytes
from mirror_analysis.reproduction.onestep import OneStepHM, OneStepSOM
from sim_bullet._cache import CacheEntryError, read_entry, sidecar_path, write_entry

from .report import check_writable

log = logging.getLogger("mirror_analysis.reproduce")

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
MODELS_SCHEMA = 3
#: The largest number of subjects of one run (each seed is minutes of training).
MAX_SEEDS = 1000
DEFAULT_OUT = Path("mirror-analysis-report")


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


def key_of(*parts: Any) -> str:
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


@dataclass(frozen=True)
class Entry:
    """One cache entry: where it lives, its key, and what its sidecar records.

    ``record`` names everything the entry was computed from: the code schemas, the package
    version and the content keys of its inputs; the key is the hash of all of it.
    """

    path: Path
    key: str
    record: dict[str, Any]

    @classmethod
    def make(cls, folder: Path, kind: str, name: str, suffix: str, **what: Any) -> Entry:
        record = {
            "kind": kind,
            "name": name,
            "package_version": mirror_analysis.__version__,
            **what,
        }
        record = json.loads(json.dumps(record, sort_keys=True, default=str))  # as stored
        key = key_of(record)
        return cls(folder / f"{name}-{key}{suffix}", key, {**record, "key": key})


def cached_frame(entry: Entry, compute: Callable[[], pd.DataFrame]) -> pd.DataFrame:
    """A cached table whose sidecar, checksum and columns check out, or compute and store it.

    A damaged or foreign entry is reported (a warning) and recomputed, never used.
    """
    if entry.path.exists() or sidecar_path(entry.path).exists():
        try:
            record = read_entry(entry.path, entry.key, entry.record)
            frame = pd.read_parquet(entry.path)
            if list(frame.columns) != record.get("columns") or len(frame) != record.get("rows"):
                raise CacheEntryError(
                    f"{entry.path.name} has columns {list(frame.columns)} and {len(frame)} rows,"
                    f" its sidecar {record.get('columns')} and {record.get('rows')}"
                )
            return frame
        except Exception as exc:
            log.warning("cached result %s is unusable (%s); recomputing it", entry.path, exc)
    frame = compute()
    record = {**entry.record, "columns": [str(c) for c in frame.columns], "rows": len(frame)}
    write_entry(entry.path, lambda p: frame.to_parquet(p, index=False), record)
    return frame


def cached_frames(
    entries: dict[str, Entry], compute: Callable[[], dict[str, pd.DataFrame]]
) -> dict[str, pd.DataFrame]:
    """Tables computed together by ``compute()`` (keyed like ``entries``), cached one by one.

    ``compute`` runs at most once, and only if some table is not in the cache yet.
    """
    memo: dict[str, pd.DataFrame] = {}

    def part(key: str) -> pd.DataFrame:
        if not memo:
            memo.update(compute())
        return memo[key]

    return {key: cached_frame(entry, lambda k=key: part(k)) for key, entry in entries.items()}


def load_cached_model(
    entry: Entry, cls: Any, *, config_hash: str, seed: int
) -> tuple[Any, str] | None:
    """The cached model of ``entry`` if it checks out, else None (and nothing is trained).

    The entry's sidecar and checksum must match; the model must load, be fitted, and carry the
    configuration hash and seed asked for. Anything else (an untrained network, another
    seed's model, a malformed file) is a warning, and None. Returns the model and its content
    key (the SHA-256 of its file).
    """
    if not (entry.path.exists() or sidecar_path(entry.path).exists()):
        return None
    try:
        record = read_entry(entry.path, entry.key, entry.record)
        model = cls.load(entry.path)
        problems = [
            f"{what} {found!r}, expected {want!r}"
            for what, found, want in (
                ("config hash", model.config.hash(), config_hash),
                ("seed", model.config.seed, seed),
                ("fitted", model.is_fitted_, True),
            )
            if found != want
        ]
        if problems:
            raise CacheEntryError("; ".join(problems))
        return model, record["sha256"]
    except Exception as exc:  # any failure to validate: retrain, never use
        log.warning("cached model %s is unusable (%s); retraining it", entry.path, exc)
        return None


def cached_model(
    entry: Entry, cls: Any, build: Callable[[], Any], *, config_hash: str, seed: int
) -> tuple[Any, str]:
    """A cached model checked against what it must be (:func:`load_cached_model`), or a
    newly built, trained and saved one. Returns the model and its content key."""
    found = load_cached_model(entry, cls, config_hash=config_hash, seed=seed)
    if found is not None:
        return found
    model = build()
    digest = write_entry(entry.path, model.save, entry.record)
    return model, digest


# -- subjects -------------------------------------------------------------------------------
#: What a result of a subject is computed from, unless its experiment says otherwise: the
#: hierarchy, both demonstration streams and the teacher (closed loop).
RESULT_INPUTS: tuple[str, ...] = ("demonstrations", "test_demonstrations", "hierarchy", "teacher")
MODEL_KINDS: dict[str, Any] = {
    "hierarchy": MirrorNetwork,
    "onestep-som": OneStepSOM,
    "onestep-hm": OneStepHM,
    "hierarchy-literal-som": MirrorNetwork,
}
#: The training stages of a subject, in the order they are handed to the threads, with the
#: stages each one trains from. ``hierarchy-hm`` is the hierarchy's HM area (its first
#: stage, no model file of its own): the hierarchy's SOM area and the literal-schedule SOM
#: area both train on it, side by side; every other model trains from the demonstrations.
TRAINING_STAGES: dict[str, tuple[str, ...]] = {
    "hierarchy-hm": (),
    "onestep-hm": (),
    "hierarchy": ("hierarchy-hm",),
    "hierarchy-literal-som": ("hierarchy-hm",),
    "onestep-som": (),
}
#: The :class:`Subject` attribute of each training stage whose name is not the stage's.
MODEL_ATTRIBUTES: dict[str, str] = {"hierarchy": "network"}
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


@dataclass
class Subject:
    """One seed: its demonstrations and networks, each computed once and cached.

    Every artefact is keyed by the content keys of what it is computed from (see
    :meth:`input_key`), so a change anywhere upstream recomputes everything downstream.
    """

    config: ReproduceConfig
    seed: int
    cache_dir: Path
    demo_workers: int = 1
    progress: bool = False
    #: In-memory results shared by the experiments of one job (e.g. the probing recording).
    memo: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)
    #: Content keys of the inputs used so far (name -> SHA-256), see :meth:`input_key`.
    keys: dict[str, str] = field(default_factory=dict, repr=False, compare=False)

    def record(self, n_steps: int, stream: str) -> pd.DataFrame:
        """Demonstrations of the named seed stream (recorded once, then from the cache)."""
        from sim_bullet import record_demonstrations

        return record_demonstrations(
            n_steps,
            seed=derived_seed(self.seed, stream),
            mode=self.config.mode,
            workers=self.demo_workers,
            cache_dir=self.cache_dir,
            progress=self.progress,
        )

    @functools.cached_property
    def demonstrations(self) -> pd.DataFrame:
        return self.record(self.config.demo_steps, "train")

    @functools.cached_property
    def test_demonstrations(self) -> pd.DataFrame:
        return self.record(self.config.test_steps, "test")

    def _model_entry(self, kind: str) -> tuple[Entry, NetworkConfig]:
        """The cache entry of the model of ``kind`` and its network configuration.

        Its key holds the configuration (for the literal-schedule network, with the literal
        SOM schedule), the seed, the model schemas, the package version and the content key
        of the demonstrations. The literal-schedule network's HM area is the hierarchy's,
        which the same configuration, seed and demonstrations determine bit for bit.
        """
        net_config = self.config.for_seed(self.seed)
        if kind == "hierarchy-literal-som":
            som = dataclasses.replace(net_config.som, sigma_knots=LITERAL_SIGMA_KNOTS)
            net_config = net_config.replace(som=som)
        entry = Entry.make(
            self.cache_dir / "models",
            "model",
            kind,
            ".npz",
            schemas={k: v for k, v in code_schemas().items() if k in ("models", "model_file")},
            config=net_config.to_dict(),
            inputs={"demonstrations": self.input_key("demonstrations")},
        )
        return entry, net_config

    def _train(self, kind: str) -> Any:
        staged = self.__dict__.get("hierarchy_hm")
        if kind == "hierarchy" and staged is not None and staged.is_fitted_:
            return staged  # read whole from the cache by hierarchy_hm: not read twice
        entry, net_config = self._model_entry(kind)
        if kind == "hierarchy":  # the SOM stage on the trained HM area

            def build() -> Any:
                return self.hierarchy_hm.fit_som(self.demonstrations, progress=self.progress)
        elif kind == "hierarchy-literal-som":  # the hierarchy's HM, its SOM trained again

            def build() -> Any:
                return MirrorNetwork.from_hm(self.hierarchy_hm, net_config).fit_som(
                    self.demonstrations, progress=self.progress
                )
        else:

            def build() -> Any:
                return MODEL_KINDS[kind](net_config).fit(
                    self.demonstrations, progress=self.progress
                )

        model, digest = cached_model(
            entry, MODEL_KINDS[kind], build, config_hash=net_config.hash(), seed=int(self.seed)
        )
        self.keys[kind] = digest
        return model

    @functools.cached_property
    def hierarchy_hm(self) -> MirrorNetwork:
        """The hierarchy with its HM area trained: the cached hierarchy, or its first stage.

        Not yet trained, this is a network whose SOM area :attr:`network` then trains in
        place (:meth:`MirrorNetwork.fit_hm`, then :meth:`MirrorNetwork.fit_som`, is
        :meth:`MirrorNetwork.fit`); meanwhile the literal-schedule network copies its HM area.
        """
        entry, net_config = self._model_entry("hierarchy")
        found = load_cached_model(
            entry, MirrorNetwork, config_hash=net_config.hash(), seed=int(self.seed)
        )
        if found is not None:
            self.keys["hierarchy"] = found[1]
            return found[0]
        return MirrorNetwork(net_config).fit_hm(self.demonstrations, progress=self.progress)

    @functools.cached_property
    def network(self) -> MirrorNetwork:
        return self._train("hierarchy")

    @functools.cached_property
    def onestep_som(self) -> OneStepSOM:
        return self._train("onestep-som")

    @functools.cached_property
    def onestep_hm(self) -> OneStepHM:
        return self._train("onestep-hm")

    @functools.cached_property
    def hierarchy_literal_som(self) -> MirrorNetwork:
        """The hierarchy's HM area under a SOM area trained with :data:`LITERAL_SIGMA_KNOTS`."""
        return self._train("hierarchy-literal-som")

    def model(self, kind: str) -> Any:
        """The model of ``kind`` (a stage of :data:`TRAINING_STAGES`), loaded or trained once."""
        if kind not in TRAINING_STAGES:
            raise ValueError(
                f"unknown model kind {kind!r}; expected one of {tuple(TRAINING_STAGES)}"
            )
        return getattr(self, MODEL_ATTRIBUTES.get(kind, kind.replace("-", "_")))

    @property
    def teacher(self) -> Any:
        """The teacher exactly as configured for this subject's demonstrations."""
        return teacher_for(self.config.mode, self.cache_dir)

    def input_key(self, name: str) -> str:
        """The content key of one input (computing or loading it first if need be).

        ``demonstrations`` / ``test_demonstrations``: the SHA-256 of the verified table;
        ``hierarchy``, ``onestep-som``, ``onestep-hm``: the SHA-256 of the verified model
        file; ``teacher``: the teacher's rules and docking learner.
        """
        if name not in self.keys:
            if name in ("demonstrations", "test_demonstrations"):
                table = getattr(self, name)
                if "sha256" not in table.attrs:
                    raise RuntimeError(f"the {name} of seed {self.seed} carry no content key")
                self.keys[name] = table.attrs["sha256"]
            elif name in MODEL_KINDS:
                self.model(name)  # loads or trains it, which records its key
            elif name == "teacher":
                self.keys[name] = teacher_key(self.config.mode, self.cache_dir)
            else:
                raise ValueError(f"unknown input {name!r}; expected one of {INPUT_NAMES}")
        return self.keys[name]

    def rng(self, stream: str) -> np.random.Generator:
        return np.random.default_rng(derived_seed(self.seed, stream))

    def result_entry(
        self,
        name: str,
        *,
        inputs: tuple[str, ...] = RESULT_INPUTS,
        schemas: tuple[str, ...] = ("results",),
        settings: dict[str, Any] | None = None,
    ) -> Entry:
        """The cache entry of one result table of this subject.

        Its key holds the reproduction configuration, the seed, ``settings`` (e.g. the
        probing configuration), the named code ``schemas``, the package version and the
        content keys of ``inputs``.
        """
        current = code_schemas()
        return Entry.make(
            self.cache_dir / "results",
            "result",
            name,
            ".parquet",
            schemas={k: current[k] for k in schemas},
            config=self.config.to_dict(),
            seed=int(self.seed),
            settings=settings or {},
            inputs={k: self.input_key(k) for k in inputs},
        )


INPUT_NAMES: tuple[str, ...] = ("demonstrations", "test_demonstrations", *MODEL_KINDS, "teacher")


def teacher_key(mode: str, cache_dir: Path) -> str:
    """The content key of the teacher of ``mode``: its configuration, its rules' schema and
    its docking learner."""
    from sim_bullet.demonstrations import code_schemas as sim_schemas

    teacher = teacher_for(mode, cache_dir)
    policy = teacher.docking

    return key_of(
        "teacher",
        mode,
        teacher.config.as_dict(),
        sim_schemas(),
        policy.content_key() if hasattr(policy, "content_key") else None,
    )


@functools.cache
def teacher_for(mode: str, cache_dir: Path) -> Any:
    """The demonstrations' teacher for ``mode`` (its 'go' end condition depends on it),
    with the docking learner from the same cache as the demonstrations."""
    from sim_bullet import DemonstrationConfig
    from sim_bullet.teacher import Teacher

    config = DemonstrationConfig(n_steps=1, seed=0, mode=mode).teacher
    return Teacher(config, cache_dir=cache_dir)
