"""The one-step (3-to-1) architecture of the paper's Fig. 2a, and its two failure modes.

One hidden area over all three modalities at once, input ``[language (80), vision (96),
motor (4)]``:

- :class:`OneStepSOM`: a winner-take-all Kohonen map (the associator of the authors'
  IJCNN 2004 paper). Any unit must "explain" all modalities, so inputs that differ only in
  the word need separate units (:func:`units_per_word_situation` counts them).
- :class:`OneStepHM`: a Helmholtz machine trained by wake-sleep. A word's bottom-up drive
  onto the hidden units, ``W_bu[:, language] @ word``, is one fixed vector whatever the
  situation (:func:`language_bias` measures its size and its effect on the motor output).

Tests of both mirror the hierarchy's (DESIGN.md section 7): recognition presents
``[0, vision, motor]`` and reads the language part of the reconstruction; performance
presents ``[word, vision, 0]`` and reads the motor part.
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
    check_table,
)
from mirror_analysis._version import __version__
from mirror_analysis.model.config import CodeConfig, NetworkConfig
from mirror_analysis.model.encoding import (
    ACTIONS,
    WORDS,
    encode_vision,
    encode_word,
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
from mirror_analysis.model.network import MirrorNetwork, TrainingCodes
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
        made when it is trained on (:class:`~mirror_analysis.model.network.CodeStream`).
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


# -- failure mode 1: the one-step SOM needs separate units per word-situation pair -------
def situation_labels(
    data: pd.DataFrame,
    bins: tuple[int, int, int] = (4, 4, 4),
    codes: CodeConfig | None = None,
) -> pd.Series:
    """A label per step: the teacher's vision cell and action, e.g. ``'x1-y3-p0:forward'``.

    The vision frame is cut into ``bins`` equal cells of x over ``CodeConfig.x_range``, y
    over ``y_range`` (of ``codes``, default :class:`CodeConfig`) and phi over ``(-pi, pi]``;
    the situation is the cell plus the teacher's
    action. Two steps with one situation but different words are what a winner-take-all map
    must represent twice.
    """
    check_table(data, ("vision_x", "vision_y", "vision_phi", "action"))
    if len(bins) != 3 or any(
        isinstance(b, bool) or not isinstance(b, (int, np.integer)) or b < 1 for b in bins
    ):
        raise ValueError(f"bins must be three positive integers, got {bins!r}")
    c = codes if codes is not None else CodeConfig()
    ranges = (c.x_range, c.y_range, (-np.pi, np.pi))
    cells = []
    for col, n, (low, high) in zip(
        ("vision_x", "vision_y", "vision_phi"), bins, ranges, strict=True
    ):
        v = as_float_array(data[col].to_numpy(), col)
        if col == "vision_phi":
            v = np.pi - (np.pi - v) % (2 * np.pi)
        cells.append(np.clip(((v - low) / (high - low) * n).astype(int), 0, n - 1))
    labels = [
        f"x{a}-y{b}-p{p}:{act}"
        for a, b, p, act in zip(*cells, data["action"].astype(str), strict=True)
    ]
    return pd.Series(labels, index=data.index, name="situation")


def _hierarchy_winners(net: MirrorNetwork, codes: TrainingCodes) -> np.ndarray:
    r = net.hm.infer(np.concatenate([codes.vision, codes.motor], axis=1))
    i = np.concatenate([codes.language.astype(r.dtype), r], axis=1)
    return np.argmin(net.som.distances(i), axis=1)


def training_winners(
    model: OneStepSOM | MirrorNetwork, data: pd.DataFrame, *, chunk_size: int = 4096
) -> np.ndarray:
    """The SOM unit that represents each fully presented step (word, vision and motor).

    One-step SOM: the winner of ``[word, vision, motor]``. Hierarchy: the SOM winner of
    ``[word, r]`` with ``r`` the HM response to ``[vision, motor]`` (its training input).
    Computed ``chunk_size`` steps at a time, so memory does not grow with the table (50,000
    steps at once took 1.1 GB for the hierarchy's activations and distances).
    """
    if isinstance(model, OneStepSOM):
        inputs = model.input_stream(data)

        def winners(steps: np.ndarray) -> np.ndarray:
            return model.winners(inputs(steps)[0])
    elif isinstance(model, MirrorNetwork):
        stream = model.code_stream(data)

        def winners(steps: np.ndarray) -> np.ndarray:
            return _hierarchy_winners(model, stream(steps))
    else:
        raise ValueError(f"model must be a OneStepSOM or a MirrorNetwork, got {type(model)!r}")
    n = len(data)
    parts = [winners(np.arange(a, min(a + chunk_size, n))) for a in range(0, n, chunk_size)]
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)


def units_per_word_situation(
    model_som: OneStepSOM,
    data: pd.DataFrame,
    *,
    hierarchy: MirrorNetwork | None = None,
    bins: tuple[int, int, int] = (4, 4, 4),
) -> pd.DataFrame:
    """Count the winning units per (word, situation) and the units shared between words.

    Parameters
    ----------
    model_som
        A trained one-step SOM.
    data
        Demonstration steps (the table of :meth:`MirrorNetwork.fit`).
    hierarchy
        Optionally a trained hierarchy: the same counts for its SOM area, for comparison.
    bins
        Vision-cell grid of :func:`situation_labels`.

    Returns
    -------
    pandas.DataFrame
        One row per model (``model`` = ``'one-step SOM'`` / ``'hierarchy SOM'``):
        ``n_units`` on the map, ``units_used`` (distinct winners), ``pairs`` (distinct
        word-situation pairs), ``units_per_pair`` (mean distinct winners per pair),
        ``shared_units`` (units winning for more than one word), ``shared_fraction``
        (shared / used), ``multiword_situations`` (situations observed with >= 2 words)
        and ``separate_fraction`` (share of those where the words' winner sets are
        disjoint: the situation is represented once per word).
    """
    labels = situation_labels(data, bins, model_som.config.codes)
    models: list[tuple[str, Any, int]] = [("one-step SOM", model_som, model_som.som.n_units)]
    if hierarchy is not None:
        models.append(("hierarchy SOM", hierarchy, hierarchy.som.n_units))
    rows = [_unit_counts(name, training_winners(m, data), data, labels, n) for name, m, n in models]
    return pd.DataFrame(rows)


def _unit_counts(
    name: str, winners: np.ndarray, data: pd.DataFrame, labels: pd.Series, n_units: int
) -> dict[str, Any]:
    frame = pd.DataFrame(
        {
            "word": data["behaviour"].astype(str).to_numpy(),
            "situation": labels.to_numpy(),
            "unit": winners,
        }
    )
    per_pair = frame.groupby(["word", "situation"])["unit"].nunique()
    words_per_unit = frame.groupby("unit")["word"].nunique()
    shared = int((words_per_unit > 1).sum())
    separate, multi = 0, 0
    for _, group in frame.groupby("situation"):
        sets = [set(g["unit"]) for _, g in group.groupby("word")]
        if len(sets) < 2:
            continue
        multi += 1
        union = set().union(*sets)
        separate += int(sum(len(s) for s in sets) == len(union))
    return {
        "model": name,
        "n_units": int(n_units),
        "units_used": len(words_per_unit),
        "pairs": len(per_pair),
        "units_per_pair": float(per_pair.mean()),
        "shared_units": shared,
        "shared_fraction": shared / len(words_per_unit),
        "multiword_situations": multi,
        "separate_fraction": separate / multi if multi else float("nan"),
    }


# -- failure mode 2: the one-step HM's language bias is the same in every situation ------
def language_bias(
    model_hm: OneStepHM, vision_codes: np.ndarray, words: tuple[str, ...] = WORDS
) -> pd.DataFrame:
    """The word's bottom-up drive on the one-step HM and what it does, state by state.

    For each state ``s`` and word ``w``: the word drive ``W_bu[:, language] @ w`` (one
    fixed vector per word, identical in every state), the vision drive
    ``W_bu[:, vision] @ v_s`` (the motor input is absent during performance), and the
    change the word makes against no word (language input 0): in the hidden code,
    ``|r(w, v_s) - r(0, v_s)|``, and in the motor output.

    Returns
    -------
    pandas.DataFrame
        Long form, one row per (state, word): ``state, word, word_drive, vision_drive``
        (L2 norms), ``drive_ratio`` (word / vision), ``r_change``, ``motor_change`` (L2),
        ``motor_change_<unit>`` (the signed change of each motor unit) and ``action``.
        Summarise across states with :func:`language_bias_summary`.
    """
    if not isinstance(model_hm, OneStepHM):
        raise ValueError(f"model_hm must be a OneStepHM, got {type(model_hm)!r}")
    v, _ = as_batch(vision_codes, "vision", model_hm.layout.n_vision)
    lay = model_hm.layout
    W = model_hm.hm.W_bu.astype(np.float64)
    vision_drive = np.linalg.norm(v @ W[:, lay.vision].T, axis=1)
    base = model_hm.perform(v, np.zeros((len(v), lay.n_language)))
    parts = []
    for w in words:
        code = encode_word(w, model_hm.config.codes)
        word_drive = float(np.linalg.norm(W[:, lay.language] @ code))
        perf = model_hm.perform(v, [w] * len(v))
        dm = np.asarray(perf.motor) - np.asarray(base.motor)
        part = pd.DataFrame(
            {
                "state": np.arange(len(v)),
                "word": w,
                "word_drive": word_drive,
                "vision_drive": vision_drive,
                "drive_ratio": word_drive / np.maximum(vision_drive, 1e-300),
                "r_change": np.linalg.norm(np.asarray(perf.hm_r) - np.asarray(base.hm_r), axis=1),
                "motor_change": np.linalg.norm(dm, axis=1),
                "action": np.asarray(perf.action).astype(str),
            }
        )
        for k, unit in enumerate(ACTIONS):
            part[f"motor_change_{unit}"] = dm[:, k]
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def word_motor_effect(
    model: Any, vision_codes: np.ndarray, words: tuple[str, ...] = WORDS
) -> pd.DataFrame:
    """The signed change of the motor output that each word causes, against no word.

    Works for any model whose ``perform`` accepts language codes (zeros = no word):
    :class:`MirrorNetwork`, :class:`OneStepHM`, :class:`OneStepSOM`. Returns one row per
    (state, word) with ``motor_change`` (L2) and ``motor_change_<unit>``.
    """
    v = as_float_array(vision_codes, "vision_codes")
    if v.ndim != 2 or len(v) == 0:
        raise ValueError(f"vision_codes must have shape (n, n_vision) with n >= 1, got {v.shape}")
    base = np.asarray(model.perform(v, np.zeros((len(v), N_LANGUAGE))).motor, dtype=np.float64)
    parts = []
    for w in words:
        if w not in WORDS:
            raise ValueError(f"unknown word {w!r}; expected one of {WORDS}")
        dm = np.asarray(model.perform(v, [w] * len(v)).motor, dtype=np.float64) - base
        part = pd.DataFrame(
            {"state": np.arange(len(v)), "word": w, "motor_change": np.linalg.norm(dm, axis=1)}
        )
        for k, unit in enumerate(ACTIONS):
            part[f"motor_change_{unit}"] = dm[:, k]
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def language_bias_summary(effect: pd.DataFrame) -> pd.DataFrame:
    """How situation-dependent a word's effect on the motor output is, per word.

    ``effect`` is :func:`language_bias` or :func:`word_motor_effect` output. Per word:
    ``motor_change_mean`` and ``motor_change_sd`` (across states), ``direction_consistency``
    (mean cosine between each state's motor-change vector and the mean change vector: 1
    means the word pushes the motor units the same way in every situation, the paper's
    failure mode) and, where present, ``drive_ratio_mean``.
    """
    unit_cols = [f"motor_change_{u}" for u in ACTIONS]
    missing = [c for c in ["word", "motor_change", *unit_cols] if c not in effect.columns]
    if missing:
        raise ValueError(f"effect lacks columns {missing}; it has {list(effect.columns)}")
    if len(effect) == 0:
        raise ValueError("effect has no rows")
    rows = []
    for word, group in effect.groupby("word", sort=False):
        dm = group[unit_cols].to_numpy(np.float64)
        mean = dm.mean(axis=0)
        norms = np.linalg.norm(dm, axis=1) * np.linalg.norm(mean)
        ok = norms > 0
        cos = (dm[ok] @ mean) / norms[ok]
        row = {
            "word": word,
            "n_states": len(group),
            "motor_change_mean": float(group["motor_change"].mean()),
            "motor_change_sd": float(group["motor_change"].std(ddof=1)) if len(group) > 1 else 0.0,
            "direction_consistency": float(cos.mean()) if ok.any() else float("nan"),
        }
        if "drive_ratio" in group:
            row["drive_ratio_mean"] = float(group["drive_ratio"].mean())
        rows.append(row)
    return pd.DataFrame(rows)
