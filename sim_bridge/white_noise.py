"""White sensor noise, drawn in blocks: what a plant's ``measured_state`` and the campaign's sensor add.

N(0, sigma_i) on each of the twelve state components, independently per sample. Drawn ``BLOCK`` samples at a
time: the same numbers in the same order as one ``standard_normal(12)`` per sample (NumPy's Generator fills a
block in sequence), at a fraction of the cost of a draw per sample: the bridge takes four or five samples a
lockstep tick (``tests/test_white_noise.py`` holds the two equal bit for bit).
"""

from __future__ import annotations

import operator
from collections.abc import Iterable, Sequence

import numpy as np

from rasmc_offboard.core.types import VehicleState


class WhiteNoise:
    __slots__ = ("_block", "_j", "_rng", "_sigma")

    BLOCK = 1024

    def __init__(self, sigma: Sequence[float], rng: np.random.Generator) -> None:
        self._sigma = np.asarray(sigma, dtype=float)
        self._rng = rng
        self._block: list[list[float]] = []
        self._j = 0

    def added_to(self, values: Iterable[float]) -> VehicleState:
        """``values`` (the twelve components of a true state, in ``VehicleState`` order) plus the next sample."""
        if self._j == len(self._block):
            self._block = (self._rng.standard_normal((self.BLOCK, 12)) * self._sigma).tolist()
            self._j = 0
        row = self._block[self._j]
        self._j += 1
        return VehicleState(*map(operator.add, values, row))
