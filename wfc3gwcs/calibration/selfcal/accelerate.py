"""Anderson acceleration (type II) of a fixed-point iteration ``x -> f(x)`` on vectors.

The plain iterations of both stages converge geometrically but slowly (the master frame
re-absorbs most of the error each time); both use this one accelerator.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Anderson"]


class Anderson:
    """Anderson acceleration with a memory of ``memory`` steps (0: plain iteration).

    :meth:`step` takes the current iterate ``x`` and the plain update ``f(x)`` and returns
    the next iterate. If the mixing coefficients blow up (``|gamma| > max_gamma``) the
    history is dropped and the plain update returned.
    """

    def __init__(self, memory: int = 5, *, rcond: float = 1e-10, max_gamma: float = 50.0):
        self.memory = int(memory)
        self.rcond = rcond
        self.max_gamma = max_gamma
        self._f: list[np.ndarray] = []
        self._g: list[np.ndarray] = []

    def step(self, x: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Return the accelerated next iterate from ``x`` and its plain update ``f``."""
        if self.memory < 1:
            return f
        g = f - x
        self._f.append(f)
        self._g.append(g)
        if len(self._g) > self.memory + 1:
            self._f.pop(0)
            self._g.pop(0)
        if len(self._g) < 2:
            return f
        dg = np.diff(np.array(self._g), axis=0).T
        df = np.diff(np.array(self._f), axis=0).T
        gamma, *_ = np.linalg.lstsq(dg, g, rcond=self.rcond)
        if not np.all(np.isfinite(gamma)) or np.abs(gamma).max() > self.max_gamma:
            self._f, self._g = [f], [g]
            return f
        return f - df @ gamma
