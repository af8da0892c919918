"""The one input layout used everywhere, with named slices.

``z`` is the HM area's input: vision (x, y, phi population codes) then the 4 motor units.
``i`` is the SOM area's input: the 4 x 20 language region (row-major) then the HM activation
``r``. Every module slices through these names, never through numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

from mirror_analysis.model.config import CodeConfig, HMConfig

N_MOTOR = 4
N_PHONEME_ROWS = 4
N_PHONEME_FEATURES = 20
N_LANGUAGE = N_PHONEME_ROWS * N_PHONEME_FEATURES


@dataclass(frozen=True)
class InputLayout:
    """Sizes and slices of ``z = [x, y, phi, motor]`` and ``i = [language, r]``."""

    n_x: int = 36
    n_y: int = 36
    n_phi: int = 24
    n_hidden: int = 1024
    n_motor: int = N_MOTOR
    n_language: int = N_LANGUAGE

    @classmethod
    def from_config(cls, codes: CodeConfig, hm: HMConfig) -> InputLayout:
        return cls(n_x=codes.n_x, n_y=codes.n_y, n_phi=codes.n_phi, n_hidden=hm.n_units)

    # -- z: the HM area's input -------------------------------------------------------
    @property
    def x(self) -> slice:
        return slice(0, self.n_x)

    @property
    def y(self) -> slice:
        return slice(self.n_x, self.n_x + self.n_y)

    @property
    def phi(self) -> slice:
        return slice(self.n_x + self.n_y, self.n_vision)

    @property
    def n_vision(self) -> int:
        return self.n_x + self.n_y + self.n_phi

    @property
    def vision(self) -> slice:
        return slice(0, self.n_vision)

    @property
    def motor(self) -> slice:
        return slice(self.n_vision, self.n_z)

    @property
    def n_z(self) -> int:
        return self.n_vision + self.n_motor

    # -- i: the SOM area's input ------------------------------------------------------
    @property
    def language(self) -> slice:
        return slice(0, self.n_language)

    @property
    def hidden(self) -> slice:
        return slice(self.n_language, self.n_i)

    @property
    def n_i(self) -> int:
        return self.n_language + self.n_hidden
