"""Subjects: one seed's demonstrations and trained networks, each computed once and cached.

A *subject* is one seed: its own demonstrations (recorded in the PyBullet arena), its own
held-out demonstrations and its own trained networks (:class:`Subject`, with the model kinds
and the training stages they come in); every artefact is keyed by the content keys of what
it is computed from, so a change anywhere upstream recomputes everything downstream.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis import MirrorNetwork, NetworkConfig
from mirror_analysis.progress import labelled
from mirror_analysis.reproduction.onestep import OneStepHM, OneStepSOM

from .common import (
    LITERAL_SIGMA_KNOTS,
    ReproduceConfig,
    code_schemas,
    derived_seed,
    teacher_for,
)
from .entries import Entry, cached_model, key_of, load_cached_model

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
#: The network each training stage trains, as progress bars and stage timings name it.
NETWORK_NAMES: dict[str, str] = {
    "hierarchy-hm": "hierarchy",
    "hierarchy": "hierarchy",
    "hierarchy-literal-som": "literal-schedule hierarchy",
    "onestep-som": "one-step SOM network",
    "onestep-hm": "one-step HM network",
}
#: What each training stage trains, as the stage timings name it.
STAGE_TITLES: dict[str, str] = {
    "hierarchy-hm": "hierarchy: HM area",
    "hierarchy": "hierarchy: SOM area",
    "hierarchy-literal-som": "literal-schedule hierarchy: SOM area",
    "onestep-som": "one-step SOM network",
    "onestep-hm": "one-step HM network",
}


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

    def record(self, n_steps: int, stream: str, label: str | None = None) -> pd.DataFrame:
        """Demonstrations of the named seed stream (recorded once, then from the cache);
        ``label`` (default: the stream's name) names them on the progress bar."""
        from sim_bullet import record_demonstrations

        return record_demonstrations(
            n_steps,
            seed=derived_seed(self.seed, stream),
            mode=self.config.mode,
            workers=self.demo_workers,
            cache_dir=self.cache_dir,
            progress=self.progress,
            label=f"seed {self.seed}, {label or stream}",
        )

    @functools.cached_property
    def demonstrations(self) -> pd.DataFrame:
        return self.record(self.config.demo_steps, "train", "training")

    @functools.cached_property
    def test_demonstrations(self) -> pd.DataFrame:
        return self.record(self.config.test_steps, "test", "held-out")

    def _labelled(self, kind: str) -> Any:
        """Progress bars of this thread named after the seed and the network of ``kind``."""
        return labelled(f"seed {self.seed}, {NETWORK_NAMES[kind]}")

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

        with self._labelled(kind):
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
        demonstrations = self.demonstrations
        with self._labelled("hierarchy-hm"):
            return MirrorNetwork(net_config).fit_hm(demonstrations, progress=self.progress)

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
