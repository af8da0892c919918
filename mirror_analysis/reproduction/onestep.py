"""The one-step (3-to-1) architecture of the paper's Fig. 2a: one hidden area over everything.

One hidden area over all three modalities at once, input ``[language (80), vision (96),
motor (4)]`` (:class:`OneStepLayout`):

- :class:`OneStepSOM`: a winner-take-all Kohonen map (the associator of the authors'
  IJCNN 2004 paper).
- :class:`OneStepHM`: a Helmholtz machine trained by wake-sleep.

Tests of both mirror the hierarchy's (docs/paper_to_code.md): recognition presents
``[0, vision, motor]`` and reads the language part of the reconstruction; performance
presents ``[word, vision, 0]`` and reads the motor part. Their two failure modes are measured
in :mod:`mirror_analysis.reproduction.separate_units` (the map needs separate units per word)
and :mod:`mirror_analysis.reproduction.language_bias` (the HM's word drive is one fixed vector).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import (
    as_batch,
    as_float_array,
    check_fitted,
)
from mirror_analysis._version import __version__
from mirror_analysis.model.config import NetworkConfig
from mirror_analysis.model.demonstrations import TrainingCodes
from mirror_analysis.model.encoding import (
    ACTIONS,
    WORDS,
    encode_vision,
    language_rows,
    motor_rows,
    word_distances,
)
from mirror_analysis.model.hm import HMArea
from mirror_analysis.model.layout import N_LANGUAGE, N_MOTOR
from mirror_analysis.model.modelfile import (
    ModelFileError,
    check_model_metadata,
    read_model_file,
    write_model_file,
)
from mirror_analysis.model.network import MirrorNetwork
from mirror_analysis.model.som import SOMArea


@dataclass(frozen=True)
class OneStepLayout:
    """Slices of the one-step input ``[language, vision, motor]``."""

    n_vision: int = 96
    n_language: int = N_LANGUAGE
    n_motor: int = N_MOTOR

    @property
    def language(self) -> slice:
        return slice(0, self.n_language)

    @property
    def vision(self) -> slice:
        return slice(self.n_language, self.n_language + self.n_vision)

    @property
    def motor(self) -> slice:
        return slice(self.n_language + self.n_vision, self.n_inputs)

    @property
    def n_inputs(self) -> int:
        return self.n_language + self.n_vision + self.n_motor


@dataclass(frozen=True)
class OneStepRecognition:
    """Recognition by a one-step model (batch-first).

    ``som_winner`` is the winning unit (one-step SOM; ``None`` for the HM), ``hm_r`` the
    hidden activation (one-step HM; ``None`` for the SOM), ``language`` the top-down
    language activation, ``word_distance`` its distance to each of ``WORDS``, ``word``
    the nearest word.
    """

    language: np.ndarray
    word_distance: np.ndarray
    word: np.ndarray
    som_winner: np.ndarray | None = None
    hm_r: np.ndarray | None = None


@dataclass(frozen=True)
class OneStepPerformance:
    """Performance by a one-step model (batch-first): ``motor`` activations, ``action``."""

    motor: np.ndarray
    action: np.ndarray
    som_winner: np.ndarray | None = None
    hm_r: np.ndarray | None = None


def _finish(cls: type, single: bool, **values: np.ndarray | None) -> Any:
    out: dict[str, Any] = {}
    for f in fields(cls):
        v = values.get(f.name)
        if v is None:
            out[f.name] = None
            continue
        v = np.asarray(v)
        if single:
            v = v[0].copy() if v.ndim > 1 else (v[0].item() if v.dtype != object else v[0])
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
        out[f.name] = v
    return cls(**out)


class _OneStepBase:
    """Shared encoding and input assembly of the one-step models.

    ``recognise``, ``perform`` and ``act`` raise :class:`~mirror_analysis.NotFittedError`
    until the model is trained (``fit``) or loaded from a trained model (``load``).
    """

    def __init__(self, config: NetworkConfig | None = None) -> None:
        self.config = config if config is not None else NetworkConfig()
        if not isinstance(self.config, NetworkConfig):
            raise ValueError(f"config must be a NetworkConfig, got {self.config!r}")
        c = self.config.codes
        self.layout = OneStepLayout(n_vision=c.n_x + c.n_y + c.n_phi)
        self.is_fitted_ = False

    def encode_demonstrations(self, data: pd.DataFrame) -> TrainingCodes:
        """The demonstration table as codes (same rules as :class:`MirrorNetwork`)."""
        return _encoder(self.config).encode_demonstrations(data)

    def training_inputs(self, data: pd.DataFrame | TrainingCodes) -> tuple[np.ndarray, np.ndarray]:
        """The ``(n, 180)`` training inputs ``[language, vision, motor]`` and the lr scales."""
        codes = data if isinstance(data, TrainingCodes) else self.encode_demonstrations(data)
        lay = self.layout
        vision = as_float_array(codes.vision, "vision", shape=(None, lay.n_vision))
        n = len(vision)
        if n == 0:
            raise ValueError("no training samples")
        motor = as_float_array(codes.motor, "motor", shape=(n, lay.n_motor))
        language = as_float_array(codes.language, "language", shape=(n, lay.n_language))
        lr_scale = as_float_array(codes.lr_scale, "lr_scale", shape=(n,))
        return np.concatenate([language, vision, motor], axis=1), lr_scale

    def input_stream(
        self, data: pd.DataFrame | TrainingCodes
    ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """``steps -> (inputs, lr scales)`` of :meth:`training_inputs`, encoded on demand.

        The data is checked whole first; the codes of each chunk of training steps are
        made when it is trained on (:class:`~mirror_analysis.model.demonstrations.CodeStream`).
        """
        stream = _encoder(self.config).code_stream(data)
        return lambda steps: self.training_inputs(stream(steps))

    def recognition_input(self, vision: object, motor: object) -> tuple[np.ndarray, bool]:
        """``[0, vision, motor]`` for recognition (``motor`` codes or action names)."""
        v, single = as_batch(vision, "vision", self.layout.n_vision)
        m = motor_rows(motor, len(v), self.config.codes)
        zeros = np.zeros((len(v), self.layout.n_language))
        return np.concatenate([zeros, v, m], axis=1), single

    def performance_input(self, vision: object, word: object) -> tuple[np.ndarray, bool]:
        """``[word, vision, 0]`` for performance (``word`` names or language codes)."""
        v, single = as_batch(vision, "vision", self.layout.n_vision)
        lang = language_rows(word, len(v), self.config.codes)
        zeros = np.zeros((len(v), self.layout.n_motor))
        return np.concatenate([lang, v, zeros], axis=1), single

    def _words(self, language: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        wd = word_distances(language, self.config.codes)
        return wd, np.asarray(WORDS, dtype=object)[np.argmin(wd, axis=1)]

    def act(self, x: float, y: float, phi: float, word: str) -> str:
        """The action for one vision-frame state and instruction (closed-loop helper).

        Raises
        ------
        NotFittedError
            If the model is neither trained nor loaded from a trained model.
        """
        check_fitted(self)
        return str(self.perform(encode_vision(x, y, phi, self.config.codes), word).action)

    def perform(self, vision: object, word: object) -> OneStepPerformance:  # pragma: no cover
        raise NotImplementedError

    # -- model files ---------------------------------------------------------------------
    _FORMAT = ""

    def _arrays(self) -> dict[str, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def save(self, path: str | Path) -> Path:
        """Write weights and metadata to one ``.npz`` file, atomically (no pickles)."""
        meta = {
            "format": self._FORMAT,
            "package_version": __version__,
            "config": self.config.to_dict(),
            "config_hash": self.config.hash(),
            "seed": self.config.seed,
            "is_fitted": self.is_fitted_,
        }
        return write_model_file(path, self._arrays(), meta)

    @classmethod
    def load(cls, path: str | Path) -> Any:
        """Read a model written by :meth:`save`; refuses foreign, corrupted or newer files."""
        arrays, meta = read_model_file(path, cls._FORMAT)
        config, fitted, _ = check_model_metadata(meta, path)
        try:
            model = cls(NetworkConfig.from_dict(config))
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"{path} has an invalid configuration: {exc}") from exc
        for name, target in model._arrays().items():
            arr = arrays.get(name)
            if arr is None or arr.shape != target.shape or arr.dtype != target.dtype:
                raise ModelFileError(
                    f"{path}: array {name!r} is missing or does not match its configuration "
                    f"({target.shape} {target.dtype})"
                )
            if not np.all(np.isfinite(arr)):
                raise ModelFileError(f"{path}: array {name!r} holds non-finite weights")
            target[...] = arr
        model.is_fitted_ = fitted
        return model


def _encoder(config: NetworkConfig) -> MirrorNetwork:
    # the hierarchy's encoder is the single definition of the demonstration codes; building
    # a network only to encode is cheap next to training and keeps one rule for both
    return MirrorNetwork(config)


class OneStepSOM(_OneStepBase):
    """Fig. 2a with a winner-take-all hidden area: one Kohonen map over all modalities.

    The grid is ``config.som`` (the paper's 24 x 24 by default); training uses
    ``config.training.som_samples`` examples and the SOM's sigma schedule.

    Attributes
    ----------
    som : SOMArea
        The map over the 180 inputs.
    """

    _FORMAT = "mirror-analysis/OneStepSOM"

    def __init__(self, config: NetworkConfig | None = None) -> None:
        super().__init__(config)
        c = self.config
        self.som = SOMArea(
            self.layout.n_inputs,
            c.som,
            seed=np.random.SeedSequence(c.seed),
            dtype=c.training.dtype,
        )

    def fit(self, data: pd.DataFrame | TrainingCodes, *, progress: bool = True) -> OneStepSOM:
        """Train the map on ``[language, vision, motor]`` of every demonstration step."""
        inputs = self.input_stream(data)
        t = self.config.training
        self.som.fit_stream(
            lambda steps: inputs(steps)[0],
            n_samples=t.som_samples,
            **t.loop_options,
            progress=progress,
        )
        self.is_fitted_ = True
        return self

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"som_W": self.som.W}

    def winners(self, inputs: np.ndarray) -> np.ndarray:
        """Winning unit of each ``(n, 180)`` input."""
        return np.atleast_1d(np.argmin(self.som.distances(np.atleast_2d(inputs)), axis=1))

    def recognise(self, vision: object, motor: object) -> OneStepRecognition:
        """Winner of ``[0, vision, motor]`` -> its language weights -> the nearest word."""
        check_fitted(self)
        i, single = self.recognition_input(vision, motor)
        winner = self.winners(i)
        language = self.som.W[winner, self.layout.language].astype(np.float64)
        wd, word = self._words(language)
        return _finish(
            OneStepRecognition,
            single,
            som_winner=winner,
            language=language,
            word_distance=wd,
            word=word,
        )

    def perform(self, vision: object, word: object) -> OneStepPerformance:
        """Winner of ``[word, vision, 0]`` -> its motor weights -> the most active unit."""
        check_fitted(self)
        i, single = self.performance_input(vision, word)
        winner = self.winners(i)
        motor = self.som.W[winner, self.layout.motor].astype(np.float64)
        action = np.asarray(ACTIONS, dtype=object)[np.argmax(motor, axis=1)]
        return _finish(OneStepPerformance, single, som_winner=winner, motor=motor, action=action)


class OneStepHM(_OneStepBase):
    """Fig. 2a with a distributed hidden area: one Helmholtz machine over all modalities.

    Sizes and rates are ``config.hm``; ``config.training.hm_samples`` wake-sleep steps,
    with the wake rate boosted on direction changes as in the hierarchy.

    Attributes
    ----------
    hm : HMArea
        The Helmholtz machine over the 180 inputs.
    """

    _FORMAT = "mirror-analysis/OneStepHM"

    def __init__(self, config: NetworkConfig | None = None) -> None:
        super().__init__(config)
        c = self.config
        self.hm = HMArea(
            self.layout.n_inputs,
            c.hm,
            seed=np.random.SeedSequence(c.seed),
            dtype=c.training.dtype,
        )

    def fit(self, data: pd.DataFrame | TrainingCodes, *, progress: bool = True) -> OneStepHM:
        """Wake-sleep on ``[language, vision, motor]`` of every demonstration step."""
        t = self.config.training
        self.hm.fit_stream(
            self.input_stream(data),
            n_samples=t.hm_samples,
            **t.loop_options,
            progress=progress,
        )
        self.is_fitted_ = True
        return self

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"hm_W_bu": self.hm.W_bu, "hm_W_td": self.hm.W_td}

    def recognise(self, vision: object, motor: object) -> OneStepRecognition:
        """r = f(W_bu [0, v, m]) -> language part of W_td r -> the nearest word."""
        check_fitted(self)
        z, single = self.recognition_input(vision, motor)
        r = self.hm.infer(z)
        language = self.hm.reconstruct(r)[:, self.layout.language].astype(np.float64)
        wd, word = self._words(language)
        return _finish(
            OneStepRecognition, single, hm_r=r, language=language, word_distance=wd, word=word
        )

    def perform(self, vision: object, word: object) -> OneStepPerformance:
        """r = f(W_bu [word, v, 0]) -> motor part of W_td r -> the most active unit."""
        check_fitted(self)
        z, single = self.performance_input(vision, word)
        r = self.hm.infer(z)
        motor = self.hm.reconstruct(r)[:, self.layout.motor].astype(np.float64)
        action = np.asarray(ACTIONS, dtype=object)[np.argmax(motor, axis=1)]
        return _finish(OneStepPerformance, single, hm_r=r, motor=motor, action=action)
