"""Recording the teacher's demonstrations: the table the network learns from.

The stream is cut into fixed segments of ``segment_steps`` control steps. Segment ``i`` is
seeded by ``numpy.random.SeedSequence(seed, spawn_key=(i,))``, starts fresh (a new arena, a
'go' episode from a random start state) and finishes the episode running when it reaches its
quota; the table is the concatenation of the segments, truncated to ``n_steps`` rows. The split
never depends on the number of worker processes, so the result is bit-identical for any
``workers``.
"""

from __future__ import annotations

import json
import logging
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ._cache import (
    SCHEMA_VERSION,
    atomic_write,
    config_hash,
    package_version,
    read_entry,
    resolve_cache_dir,
    sidecar_path,
    write_entry,
)
from .arena import Arena, ArenaConfig
from .docking import DOCKING_SCHEMA, DockingPolicy, load_or_train_docking
from .embodiment import KinematicTwin
from .geometry import vision_frame_unchecked
from .teacher import TEACHER_SCHEMA, Teacher, TeacherConfig
from .vocabulary import ACTION_INDEX, ACTIONS, BEHAVIOURS, SITUATION_COLUMNS
from .workers import cap_workers, process_map

logger = logging.getLogger(__name__)

COLUMNS: tuple[str, ...] = ("episode", "step", *SITUATION_COLUMNS, "action", "direction_change")
MODES: tuple[str, ...] = ("jump", "continue")
BACKENDS: tuple[str, ...] = ("bullet", "twin")
_B_INDEX = {b: i for i, b in enumerate(BEHAVIOURS)}


@dataclass(frozen=True)
class DemonstrationConfig:
    """Everything that determines a demonstration table (all of it enters the cache key).

    Parameters
    ----------
    n_steps : int
        Number of rows (control steps).
    seed : int
        Root seed of the segment streams.
    mode : {'jump', 'continue'}
        'jump': at a change of behaviour the robot is re-placed at a random start state of the
        next behaviour (as the authors did); 'continue': it goes on from where it is.
    segment_steps : int
        Steps per independently seeded segment.
    backend : {'bullet', 'twin'}
        PyBullet physics (default) or the kinematic twin.
    teacher : TeacherConfig
        Its 'auto' settings are resolved here (:meth:`TeacherConfig.for_mode`): in jump
        mode 'leave_front' and the docking learner trained from the authors' placements, in
        continue mode 'pick_zone' and the learner trained from any heading.
    arena : ArenaConfig
    """

    n_steps: int
    seed: int
    mode: str = "jump"
    segment_steps: int = 2000
    backend: str = "bullet"
    teacher: TeacherConfig = field(default_factory=TeacherConfig)
    arena: ArenaConfig = field(default_factory=ArenaConfig)

    def __post_init__(self) -> None:
        if isinstance(self.n_steps, bool) or not isinstance(self.n_steps, int | np.integer):
            raise ValueError(f"n_steps={self.n_steps!r}; expected a positive integer")
        if self.n_steps < 1:
            raise ValueError(f"n_steps={self.n_steps!r}; expected a positive integer")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise ValueError(f"seed={self.seed!r}; expected a non-negative integer")
        if self.seed < 0:
            raise ValueError(f"seed={self.seed!r}; expected a non-negative integer")
        if self.mode not in MODES:
            raise ValueError(f"mode={self.mode!r}; expected one of {MODES}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend={self.backend!r}; expected one of {BACKENDS}")
        object.__setattr__(self, "teacher", self.teacher.for_mode(self.mode))
        if self.teacher.go_end == "leave_front" and self.mode != "jump":
            raise ValueError(
                "go_end='leave_front' needs mode='jump' ('pick' cannot start where 'go' ends)"
            )
        if not (isinstance(self.segment_steps, int) and self.segment_steps >= 1):
            raise ValueError(f"segment_steps={self.segment_steps!r}; expected an integer >= 1")

    @property
    def n_segments(self) -> int:
        """Number of segments."""
        return math.ceil(self.n_steps / self.segment_steps)

    def key(self) -> dict[str, Any]:
        """The cache key (JSON-serialisable)."""
        d = asdict(self)
        d["n_steps"] = int(self.n_steps)
        d["seed"] = int(self.seed)
        d["arena"] = self.arena.as_dict()
        d["teacher"] = self.teacher.as_dict()
        return {
            "kind": "demonstrations",
            "schemas": code_schemas(),
            "version": package_version(),
            **d,
        }


# ---------------------------------------------------------------------------- one segment
def run_segment(
    cfg: DemonstrationConfig,
    index: int,
    quota: int,
    docking_policy: DockingPolicy | None = None,
) -> dict[str, np.ndarray]:
    """Run segment ``index`` until at least ``quota`` steps and the end of that episode.

    Every episode starts with :meth:`Teacher.reset_episode` ('go''s turning state cleared).
    The recording's first 'lift' lasts :meth:`Teacher.first_lift_steps` (20 + U{0..9}), drawn
    from segment 0's generator when that 'lift' starts; every other 'lift' lasts
    ``lift_steps`` (40). Only segment 0 holds the recording's first 'lift': the segments are an
    artefact of seeding (they make the table independent of the worker count), and a short
    first 'lift' in every segment would make "first times" frequent (one in every
    ``segment_steps`` steps) where the authors have one per recording.

    The PyBullet world is :meth:`Arena.shared`'s, rebuilt as new for the segment: one physics
    client serves the segments a process runs, with the results of a new client per segment.
    """
    rng = np.random.default_rng(np.random.SeedSequence(int(cfg.seed), spawn_key=(int(index),)))
    teacher = Teacher(cfg.teacher, cfg.arena.geometry, docking_policy=docking_policy)
    geom = cfg.arena.geometry
    emb = Arena.shared(cfg.arena) if cfg.backend == "bullet" else KinematicTwin(geometry=geom)
    # Per step only the state, its vision frame (flat: x, y, phi, x, ...; floats, which the
    # garbage collector does not track) and the action are kept; the episode, step and
    # behaviour columns follow from the episodes' behaviours and lengths.
    states: list[float] = []
    visions: list[float] = []
    actions: list[str] = []
    episodes: list[tuple[int, int]] = []  # (behaviour index, length)
    add_state, add_vision, add_action = states.extend, visions.extend, actions.append
    apply, end_status = emb.apply, teacher.end_status
    try:
        behaviour = "go"
        state = emb.reset(teacher.sample_start_state(behaviour, rng))
        rows = 0
        first_lift = index == 0  # the recording's first 'lift' is in segment 0
        policies = {
            "go": teacher.go_action,
            "pick": teacher.pick_action,
            "lift": teacher.lift_action,
        }
        while rows < quota:
            lift_steps = None
            if behaviour == "lift" and first_lift:
                lift_steps = teacher.first_lift_steps(rng)
                first_lift = False
            teacher.reset_episode(behaviour, lift_steps=lift_steps)
            policy = policies[behaviour]
            steps = 0
            while True:
                action = policy(state)
                add_state(state)
                add_vision(vision_frame_unchecked(state, behaviour, geom))
                add_action(action)
                state = apply(action)
                steps += 1
                status = end_status(behaviour, state, steps)
                if status is not None:
                    break
            rows += steps
            episodes.append((_B_INDEX[behaviour], steps))
            behaviour = teacher.next_behaviour(behaviour, status)
            if cfg.mode == "jump":
                state = emb.reset(teacher.sample_start_state(behaviour, rng))
    except BaseException:
        emb.close()  # the next segment connects anew
        raise
    b_index, lengths = (np.array(v, dtype=np.int64) for v in zip(*episodes, strict=True))
    firsts = np.cumsum(lengths) - lengths  # row of each episode's first step
    x, y, phi = np.array(states, dtype=np.float64).reshape(-1, 3).T
    vx, vy, vp = np.array(visions, dtype=np.float64).reshape(-1, 3).T
    return {
        "episode": np.repeat(np.arange(len(lengths), dtype=np.int64), lengths),
        "step": np.arange(rows, dtype=np.int64) - np.repeat(firsts, lengths),
        "behaviour": np.repeat(b_index, lengths).astype(np.int8),
        "x": np.ascontiguousarray(x),
        "y": np.ascontiguousarray(y),
        "phi": np.ascontiguousarray(phi),
        "vision_x": np.ascontiguousarray(vx),
        "vision_y": np.ascontiguousarray(vy),
        "vision_phi": np.ascontiguousarray(vp),
        "action": np.array([ACTION_INDEX[a] for a in actions], dtype=np.int8),
    }


def _assemble(cfg: DemonstrationConfig, segments: list[dict[str, np.ndarray]]) -> pd.DataFrame:
    offset = 0
    parts = []
    for seg in segments:
        seg = dict(seg)
        seg["episode"] = seg["episode"] + offset
        offset = int(seg["episode"][-1]) + 1
        parts.append(seg)
    cat = {k: np.concatenate([p[k] for p in parts])[: cfg.n_steps] for k in parts[0]}
    act = cat["action"]
    change = np.zeros(len(act), dtype=bool)
    change[1:] = act[1:] != act[:-1]
    df = pd.DataFrame(
        {
            "episode": cat["episode"],
            "step": cat["step"],
            "behaviour": np.asarray(BEHAVIOURS, dtype=object)[cat["behaviour"]],
            "x": cat["x"],
            "y": cat["y"],
            "phi": cat["phi"],
            "vision_x": cat["vision_x"],
            "vision_y": cat["vision_y"],
            "vision_phi": cat["vision_phi"],
            "action": np.asarray(ACTIONS, dtype=object)[act],
            "direction_change": change,
        },
        columns=list(COLUMNS),
    )
    return df


def _attrs(cfg: DemonstrationConfig, key_hash: str) -> dict[str, Any]:
    g = cfg.arena.geometry
    return {
        "arena_units": {
            "unit_m": g.unit_m,
            "depth": g.depth,
            "width": g.width,
            "description": "1 unit = 3 cm; x from the front wall, y lateral (y<0 right), phi rad",
        },
        "seed": int(cfg.seed),
        "mode": cfg.mode,
        "backend": cfg.backend,
        "package_version": package_version(),
        "schema_version": SCHEMA_VERSION,
        "config_hash": key_hash,
        "n_steps": int(cfg.n_steps),
        "segment_steps": int(cfg.segment_steps),
        "pick_controller": cfg.teacher.pick_controller,
    }


def generate(
    cfg: DemonstrationConfig,
    *,
    workers: int = 1,
    progress: bool = True,
    docking_policy: DockingPolicy | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    cache: bool = True,
    label: str = "",
) -> pd.DataFrame:
    """Generate the table for ``cfg`` (no table cache; see :func:`record_demonstrations`).

    ``workers`` is capped at the segments and the usable CPUs
    (:func:`~sim_bullet.workers.cap_workers`); the workers end with this process, whatever
    ends it (:func:`~sim_bullet.workers.process_map`).
    """
    workers = cap_workers(workers, "workers", tasks=cfg.n_segments)
    if docking_policy is None:
        docking_policy = docking_for(cfg, cache_dir=cache_dir, cache=cache)
    quotas = [
        min(cfg.segment_steps, cfg.n_steps - i * cfg.segment_steps) for i in range(cfg.n_segments)
    ]
    bar = None
    if progress:
        from tqdm import tqdm

        desc = f"demonstrations ({cfg.mode})"
        bar = tqdm(total=cfg.n_steps, desc=f"{label}: {desc}" if label else desc, unit="step")
    segments: list[dict[str, np.ndarray]] = []
    try:
        if workers == 1:
            for i, q in enumerate(quotas):
                segments.append(run_segment(cfg, i, q, docking_policy))
                if bar is not None:
                    bar.update(q)
        else:
            tasks = [(cfg, i, q, docking_policy) for i, q in enumerate(quotas)]
            with process_map(run_segment, tasks, workers) as results:
                for q, seg in zip(quotas, results, strict=True):
                    segments.append(seg)
                    if bar is not None:
                        bar.update(q)
    finally:
        if bar is not None:
            bar.close()
    df = _assemble(cfg, segments)
    df.attrs.update(_attrs(cfg, demonstrations_key(cfg, docking_policy)))
    return df


# ---------------------------------------------------------------------------- cache
def code_schemas() -> dict[str, int]:
    """The versions of the code that a demonstration table is computed by."""
    return {"sim_bullet": SCHEMA_VERSION, "teacher": TEACHER_SCHEMA, "docking": DOCKING_SCHEMA}


def docking_for(
    cfg: DemonstrationConfig, *, cache_dir=None, cache: bool = True
) -> DockingPolicy | None:
    """The docking learner the teacher of ``cfg`` uses ('pick'), or None (scripted)."""
    if not cfg.teacher.uses_learner:
        return None
    return load_or_train_docking(
        cfg.teacher.docking, cfg.arena.geometry, cache_dir=cache_dir, cache=cache
    )


def demonstrations_key(cfg: DemonstrationConfig, docking_policy: DockingPolicy | None) -> str:
    """The key of the table of ``cfg``: its configuration, the code schemas and the content
    key of the docking learner its teacher runs (a retrained learner records anew)."""
    docking = docking_policy.content_key() if docking_policy is not None else None
    return config_hash({**cfg.key(), "docking_policy": docking})


def demonstration_cache_path(
    cfg: DemonstrationConfig, cache_dir=None, *, docking_policy: DockingPolicy | None = None
) -> Path:
    """Parquet path of the cached table for ``cfg`` (the docking learner from the cache
    unless given)."""
    if docking_policy is None:
        docking_policy = docking_for(cfg, cache_dir=cache_dir)
    key = demonstrations_key(cfg, docking_policy)
    return resolve_cache_dir(cache_dir) / "demonstrations" / f"demos-{key}.parquet"


def write_demonstrations(df: pd.DataFrame, path: str | os.PathLike[str]) -> None:
    """Write a table to Parquet atomically, keeping ``df.attrs`` in the file's metadata.

    ``pandas.read_parquet`` gives the columns back; the metadata is under the schema key
    ``mirror_analysis`` (JSON).
    """
    atomic_write(Path(path), lambda p: _write_parquet(p, df))


def _write_parquet(path: Path, df: pd.DataFrame) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"mirror_analysis"] = json.dumps(df.attrs, sort_keys=True).encode()
    pq.write_table(table.replace_schema_metadata(meta), path)


def _record(cfg: DemonstrationConfig, key: str) -> dict[str, Any]:
    """The sidecar record of the table of ``cfg`` with key ``key`` (without its checksum)."""
    return {**json.loads(json.dumps(cfg.key())), "kind": "demonstrations", "key": key}


def _read_cached(path: Path, cfg: DemonstrationConfig, key: str) -> pd.DataFrame:
    import pyarrow.parquet as pq

    record = read_entry(path, key, _record(cfg, key))
    table = pq.read_table(path)
    attrs = json.loads(table.schema.metadata[b"mirror_analysis"])
    if attrs.get("config_hash") != key:
        raise ValueError("embedded configuration hash does not match")
    df = table.to_pandas()
    if tuple(df.columns) != COLUMNS or len(df) != cfg.n_steps:
        raise ValueError("columns or row count do not match")
    df.attrs.clear()
    df.attrs.update(attrs)
    df.attrs["sha256"] = record["sha256"]
    return df


def record_demonstrations(
    n_steps: int,
    *,
    seed: int,
    mode: str = "jump",
    workers: int = 1,
    cache_dir: str | os.PathLike[str] | None = None,
    cache: bool = True,
    progress: bool = True,
    teacher_config: TeacherConfig | None = None,
    arena_config: ArenaConfig | None = None,
    segment_steps: int = 2000,
    backend: str = "bullet",
    label: str = "",
) -> pd.DataFrame:
    """Record ``n_steps`` control steps of the teacher looping go -> pick -> lift -> go.

    Parameters
    ----------
    n_steps : int
        Rows of the table.
    seed : int
        Root seed; the same seed gives a bit-identical table whatever ``workers``.
    mode : {'jump', 'continue'}
        Re-place the robot at random at a change of behaviour, or continue physically.
    workers : int
        Worker processes (``concurrent.futures.ProcessPoolExecutor``, spawn context; one
        physics client each). The result does not depend on it.
    cache_dir : path, optional
        Cache root (default ``$MIRROR_ANALYSIS_CACHE`` or ``~/.cache/mirror-analysis``).
    cache : bool
        Read and write the Parquet cache (keyed by the hash of the whole configuration).
    progress : bool
        Show a tqdm progress bar.
    label : str
        What the demonstrations are for, named on the progress bar (e.g. ``'seed 0,
        training'``).
    teacher_config, arena_config : optional
        Teacher and physics configuration (default: the documented defaults).
    segment_steps : int
        Steps per independently seeded segment.
    backend : {'bullet', 'twin'}
        PyBullet (default) or the kinematic twin.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`; metadata in ``df.attrs``.
    """
    cfg = DemonstrationConfig(
        n_steps=n_steps,
        seed=seed,
        mode=mode,
        segment_steps=segment_steps,
        backend=backend,
        teacher=teacher_config if teacher_config is not None else TeacherConfig(),
        arena=arena_config if arena_config is not None else ArenaConfig(),
    )
    if not cache:  # the docking learner's own cache stays in use
        return generate(cfg, workers=workers, progress=progress, cache_dir=cache_dir, label=label)
    docking_policy = docking_for(cfg, cache_dir=cache_dir)
    key = demonstrations_key(cfg, docking_policy)
    path = demonstration_cache_path(cfg, cache_dir, docking_policy=docking_policy)
    if path.exists() or sidecar_path(path).exists():
        try:
            return _read_cached(path, cfg, key)
        except Exception as exc:  # any failure to validate: rebuild, never use
            logger.warning("demonstration cache %s is invalid (%s); rebuilding", path, exc)
    df = generate(
        cfg,
        workers=workers,
        progress=progress,
        docking_policy=docking_policy,
        cache_dir=cache_dir,
        label=label,
    )
    record = _record(cfg, key)
    df.attrs["sha256"] = write_entry(path, lambda p: _write_parquet(p, df), record)
    return df
