"""The hierarchy: HM area (vision + motor) under the SOM area (language + HM activation).

Training (paper 2.2-2.4): the HM area first, by wake-sleep on ``z = [vision, motor]``; then
the SOM area on ``i = [language, r]`` with ``r`` the trained HM's response to the same ``z``.
Tests (paper 2.4; docs/paper_to_code.md, section 2.4):

- :meth:`MirrorNetwork.recognise` (language omitted): ``r = f(W_bu [vision, motor])``; the
  SOM winner of ``[0, r]``; the winner's language weights (the formal top-down weights);
  the nearest word.
- :meth:`MirrorNetwork.perform` (motor omitted): step 1, ``r1 = f(W_bu [vision, 0])``; the
  SOM winner of ``[word, r1]``; step 2, ``r2`` = the winner's HM weights; the motor rows of
  ``W_td r2``; the most active motor unit.

Both return every intermediate activation, batch-first, for the probing toolkit; both are
computed, stage by stage, by :mod:`mirror_analysis.model.passes`, the one definition of the
passes (with perturbations, hooks and a pass from an earlier one).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from mirror_analysis._validation import (
    NotFittedError,
    as_float_array,
    check_fitted,
    check_table,
)
from mirror_analysis._version import __version__
from mirror_analysis.model import passes
from mirror_analysis.model.config import NetworkConfig
from mirror_analysis.model.demonstrations import (
    DEMONSTRATION_COLUMNS,
    CodeStream,
    TrainingCodes,
    check_demonstrations,
)
from mirror_analysis.model.encoding import (
    encode_motor,
    encode_vision,
    encode_word,
)
from mirror_analysis.model.hm import HMArea
from mirror_analysis.model.layout import InputLayout
from mirror_analysis.model.modelfile import (
    ModelFileError,
    check_model_metadata,
    read_model_file,
    write_model_file,
)
from mirror_analysis.model.passes import Hook, Performance, Recognition
from mirror_analysis.model.perturb import Perturbation, PerturbationSet
from mirror_analysis.model.som import SOMArea

MODEL_FORMAT = "mirror-analysis/MirrorNetwork"


class MirrorNetwork:
    """The HM/SOM hierarchy of the paper, configured by a :class:`NetworkConfig`.

    Attributes
    ----------
    hm : HMArea
        The HM area ("F5").
    som : SOMArea
        The SOM area ("F6").
    layout : InputLayout
        Named slices of ``z`` and ``i``.
    is_fitted_ : bool
        Whether :meth:`fit` has run (or a trained model was loaded).
    """

    def __init__(self, config: NetworkConfig | None = None) -> None:
        self.config = config if config is not None else NetworkConfig()
        if not isinstance(self.config, NetworkConfig):
            raise ValueError(f"config must be a NetworkConfig, got {self.config!r}")
        c = self.config
        self.layout = InputLayout.from_config(c.codes, c.hm)
        hm_seed, som_seed = np.random.SeedSequence(c.seed).spawn(2)
        self.hm = HMArea(self.layout.n_z, c.hm, seed=hm_seed, dtype=c.training.dtype)
        self.som = SOMArea(self.layout.n_i, c.som, seed=som_seed, dtype=c.training.dtype)
        self.is_fitted_ = False

    # -- data ----------------------------------------------------------------------------
    def encode_demonstrations(self, data: pd.DataFrame) -> TrainingCodes:
        """Encode a demonstration table (docs/arena.md section 8) into training codes.

        Uses the vision-frame columns ``vision_x, vision_y, vision_phi``, ``action``,
        ``behaviour`` (the word) and, if present, ``direction_change`` for the 5x boost.
        """
        check_table(data, DEMONSTRATION_COLUMNS, "demonstration table")
        codes = self.config.codes
        vision = encode_vision(
            data["vision_x"].to_numpy(float),
            data["vision_y"].to_numpy(float),
            data["vision_phi"].to_numpy(float),
            codes,
        )
        motor = encode_motor(list(data["action"]), codes)
        language = encode_word(list(data["behaviour"]), codes)
        if "direction_change" in data.columns:
            change = data["direction_change"].to_numpy(bool)
        else:
            change = np.zeros(len(data), dtype=bool)
        boost = self.config.hm.direction_change_boost
        return TrainingCodes(vision, motor, language, np.where(change, boost, 1.0))

    def code_stream(self, data: pd.DataFrame | TrainingCodes) -> CodeStream:
        """The training codes of a demonstration table (or of codes), encoded on demand.

        The table is checked whole first
        (:func:`~mirror_analysis.model.demonstrations.check_demonstrations`), codes by their
        shapes and values, so bad input is refused before any training starts.
        """
        if isinstance(data, TrainingCodes):
            self._training_arrays(data)  # refuses wrong shapes and non-finite codes
            return CodeStream(len(data), data.rows)
        table = check_demonstrations(data, self.config.codes)
        columns = [*DEMONSTRATION_COLUMNS]
        if "direction_change" in table.columns:
            columns.append("direction_change")
        table = table[columns].reset_index(drop=True)
        return CodeStream(len(table), lambda rows: self.encode_demonstrations(table.iloc[rows]))

    # -- training ------------------------------------------------------------------------
    def _training_arrays(
        self, data: pd.DataFrame | TrainingCodes
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``Z = [vision, motor]`` (HM precision), ``language`` (SOM precision), ``lr_scale``."""
        codes = data if isinstance(data, TrainingCodes) else self.encode_demonstrations(data)
        lay = self.layout
        vision = as_float_array(codes.vision, "vision", shape=(None, lay.n_vision))
        n = len(vision)
        motor = as_float_array(codes.motor, "motor", shape=(n, lay.n_motor))
        language = as_float_array(codes.language, "language", shape=(n, lay.n_language))
        lr_scale = as_float_array(codes.lr_scale, "lr_scale", shape=(n,))
        if n == 0:
            raise ValueError("no training samples")
        Z = np.concatenate([vision, motor], axis=1).astype(self.hm.dtype)
        return Z, language.astype(self.som.dtype), lr_scale

    def fit(
        self,
        data: pd.DataFrame | TrainingCodes,
        *,
        progress: bool = True,
    ) -> MirrorNetwork:
        """Train the HM area, then the SOM area (:meth:`fit_som`), on a demonstration table
        or codes.

        The numbers of examples per layer are ``config.training.hm_samples`` and
        ``som_samples``, taken in stream order and cycling when the data is shorter.
        """
        stream = self.code_stream(data)
        self._fit_hm(stream, progress)
        return self._fit_som(stream, progress)

    def fit_hm(
        self,
        data: pd.DataFrame | TrainingCodes,
        *,
        progress: bool = True,
    ) -> MirrorNetwork:
        """Train the HM area alone, by wake-sleep on ``z = [vision, motor]``: the first stage
        of :meth:`fit` (``config.training.hm_samples`` examples). :meth:`fit_som` then
        completes the network exactly as :meth:`fit` would have."""
        self._fit_hm(self.code_stream(data), progress)
        return self

    def _fit_hm(self, stream: CodeStream, progress: bool) -> None:
        """The HM stage on the codes of ``stream``."""

        def hm_inputs(steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            Z, _, lr_scale = self._training_arrays(stream(steps))
            return Z, lr_scale

        t = self.config.training
        self.hm.fit_stream(hm_inputs, n_samples=t.hm_samples, **t.loop_options, progress=progress)

    def fit_som(
        self,
        data: pd.DataFrame | TrainingCodes,
        *,
        progress: bool = True,
    ) -> MirrorNetwork:
        """Train the SOM area alone, on ``i = [language, r]`` with ``r`` the trained HM's
        response to the same ``z``; the HM area is left as it is.

        This is the second stage of :meth:`fit`; called on its own (e.g. on a network made by
        :meth:`from_hm`) it trains the SOM from its current weights with
        ``config.training.som_samples`` examples and ``config.som``'s schedule.

        Raises
        ------
        NotFittedError
            The HM area has not been trained (nor loaded trained).
        """
        if self.hm.n_samples_seen_ < 1:
            raise NotFittedError(
                f"This {type(self).__name__}'s HM area is not trained yet; call fit() or "
                "start from a trained network's HM area (MirrorNetwork.from_hm)"
            )
        return self._fit_som(self.code_stream(data), progress)

    def _fit_som(self, stream: CodeStream, progress: bool) -> MirrorNetwork:
        """The SOM stage on the codes of ``stream``."""

        def som_inputs(steps: np.ndarray) -> np.ndarray:
            Z, language, _ = self._training_arrays(stream(steps))
            return np.concatenate([language, self.hm.infer(Z)], axis=1)

        t = self.config.training
        self.som.fit_stream(
            som_inputs,
            n_samples=t.som_samples,
            **t.loop_options,
            progress=progress,
        )
        self.is_fitted_ = True
        return self

    @classmethod
    def from_hm(cls, source: MirrorNetwork, config: NetworkConfig | None = None) -> MirrorNetwork:
        """A network holding a copy of ``source``'s trained HM area and an untrained SOM area.

        ``config`` (default ``source.config``) may differ from ``source.config`` only in the
        SOM area (``config.som``) and its number of examples (``training.som_samples``); the
        SOM starts from the initial weights of ``config.seed``, as in a fresh network. Train
        it with :meth:`fit_som`.

        Raises
        ------
        ValueError
            ``source`` is not a :class:`MirrorNetwork`, or ``config`` differs from its
            configuration elsewhere than in the SOM area.
        NotFittedError
            ``source``'s HM area is not trained.
        """
        if not isinstance(source, MirrorNetwork):
            raise ValueError(f"source must be a MirrorNetwork, got {source!r:.80}")
        config = source.config if config is None else config
        if not isinstance(config, NetworkConfig):
            raise ValueError(f"config must be a NetworkConfig, got {config!r:.80}")
        theirs = source.config
        same_hm = config.replace(
            som=theirs.som,
            training=dataclasses.replace(config.training, som_samples=theirs.training.som_samples),
        )
        if same_hm != theirs:
            differs = sorted(k for k, v in same_hm.to_dict().items() if v != theirs.to_dict()[k])
            raise ValueError(
                f"config differs from the source network's in {differs}; only 'som' and "
                "'training.som_samples' may differ from the network whose HM area is shared"
            )
        if source.hm.n_samples_seen_ < 1:
            raise NotFittedError(
                f"the source {type(source).__name__}'s HM area is not trained; fit it first"
            )
        net = cls(config)
        net.hm.W_bu[...] = source.hm.W_bu
        net.hm.W_td[...] = source.hm.W_td
        net.hm.n_samples_seen_ = source.hm.n_samples_seen_
        net.hm.reconstruction_error_ = np.array(source.hm.reconstruction_error_, copy=True)
        return net

    # -- tests of the network ------------------------------------------------------------
    def perturbations(
        self, perturbations: Iterable[Perturbation], n_rows: int | None = None
    ) -> PerturbationSet:
        """``perturbations`` checked against this network's sheet sizes (and, given
        ``n_rows``, their row masks against a batch of that many rows)."""
        lay = self.layout
        sizes = {
            "HM.r": lay.n_hidden,
            "HM.r1": lay.n_hidden,
            "HM.r2": lay.n_hidden,
            "SOM.distance": self.som.n_units,
            "motor.output": lay.n_motor,
            "language.top_down": lay.n_language,
        }
        return PerturbationSet(perturbations, sizes, n_rows)

    def recognise(
        self,
        vision: np.ndarray,
        motor: np.ndarray | str,
        *,
        perturbations: Iterable[Perturbation] = (),
        hooks: Mapping[str, Hook] | None = None,
        start: Recognition | None = None,
    ) -> Recognition:
        """Recognition with language omitted: which word does the network report?

        ``vision`` is a code ``(96,)`` or ``(n, 96)``; ``motor`` a motor code (or action
        name[s]) for the same rows; ``perturbations`` act at the sites ``HM.r``,
        ``SOM.distance`` and ``language.top_down`` (:mod:`mirror_analysis.model.perturb`);
        ``hooks`` (stage name -> callable) see or replace a stage's value; ``start`` (an
        earlier pass of the same inputs) makes the pass compute only what it changes. The
        pass itself: :mod:`mirror_analysis.model.passes`.

        Raises
        ------
        NotFittedError
            If the network is neither trained nor loaded from a trained model.
        """
        return passes.recognise(
            self,
            vision,
            motor,
            perturbations=perturbations,
            hooks=hooks,
            start=start,
        )

    def perform(
        self,
        vision: np.ndarray,
        word: str | list[str] | np.ndarray,
        *,
        perturbations: Iterable[Perturbation] = (),
        hooks: Mapping[str, Hook] | None = None,
        start: Performance | None = None,
    ) -> Performance:
        """Performance with motor omitted: which action does a word instruction produce?

        ``vision`` is a code ``(96,)`` or ``(n, 96)``; ``word`` a word, a list of words or
        a language code ``(80,)``/``(n, 80)`` (e.g. zeros for a no-language control);
        ``perturbations`` act at the sites ``HM.r1``, ``SOM.distance``, ``HM.r2`` and
        ``motor.output`` (:mod:`mirror_analysis.model.perturb`). ``reconstruction`` is ``W_td r2``
        of the (perturbed) ``r2``; ``motor`` its motor rows after any motor perturbation.
        ``hooks`` and ``start`` as in :meth:`recognise`.

        Raises
        ------
        NotFittedError
            If the network is neither trained nor loaded from a trained model.
        """
        return passes.perform(
            self,
            vision,
            word,
            perturbations=perturbations,
            hooks=hooks,
            start=start,
        )

    def act(
        self,
        x: float,
        y: float,
        phi: float,
        word: str,
        *,
        perturbations: Iterable[Perturbation] = (),
    ) -> str:
        """The action for one vision-frame state and instruction (closed-loop helper).

        Raises
        ------
        NotFittedError
            If the network is neither trained nor loaded from a trained model.
        """
        check_fitted(self)
        vision = encode_vision(x, y, phi, self.config.codes)
        return str(self.perform(vision, word, perturbations=perturbations).action)

    # -- model files ---------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write weights and metadata to one ``.npz`` file, atomically."""
        meta = {
            "format": MODEL_FORMAT,
            "package_version": __version__,
            "config": self.config.to_dict(),
            "config_hash": self.config.hash(),
            "seed": self.config.seed,
            "is_fitted": self.is_fitted_,
            "hm_samples_seen": self.hm.n_samples_seen_,
            "som_samples_seen": self.som.n_samples_seen_,
        }
        arrays = {"hm_W_bu": self.hm.W_bu, "hm_W_td": self.hm.W_td, "som_W": self.som.W}
        return write_model_file(path, arrays, meta)

    @classmethod
    def load(cls, path: str | Path) -> MirrorNetwork:
        """Read a model written by :meth:`save`; refuses foreign, corrupted or newer files.

        Raises
        ------
        ModelFileError
            If the file is not a model of this class, or an array or metadata value is
            malformed.
        """
        arrays, meta = read_model_file(path, MODEL_FORMAT)
        config_dict, fitted, seen = check_model_metadata(
            meta, path, ("hm_samples_seen", "som_samples_seen")
        )
        try:
            config = NetworkConfig.from_dict(config_dict)
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"{path} has an invalid configuration: {exc}") from exc
        net = cls(config)
        for name, target in (
            ("hm_W_bu", net.hm.W_bu),
            ("hm_W_td", net.hm.W_td),
            ("som_W", net.som.W),
        ):
            if name not in arrays:
                raise ModelFileError(f"{path} lacks the array {name!r}")
            arr = arrays[name]
            if arr.shape != target.shape or arr.dtype != target.dtype:
                raise ModelFileError(
                    f"{path}: array {name!r} has shape {arr.shape} and dtype {arr.dtype}, but "
                    f"its configuration needs {target.shape} {target.dtype}"
                )
            if not np.all(np.isfinite(arr)):
                raise ModelFileError(f"{path}: array {name!r} holds non-finite weights")
            target[...] = arr
        net.is_fitted_ = fitted
        net.hm.n_samples_seen_ = seen["hm_samples_seen"]
        net.som.n_samples_seen_ = seen["som_samples_seen"]
        return net
