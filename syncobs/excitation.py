"""The modulated excitation of docs/design.md §5, eq. (16).

.. math::

    V(t) = a(t) \\sin \\varphi(t), \\quad \\varphi(t) = \\int_0^t \\omega(s)\\, ds,
    \\quad F(t) = k_{sh} V(t)

with a(t) and ω(t) smooth random modulations inside their ranges. The phase is
the integral of ω (the paper's ``ω(t)·t`` would sweep faster than ω). Each
modulation is a monotone cubic (PCHIP) interpolant through random knots: C¹,
and it never leaves the range of its knots. The phase integral is exact (the
antiderivative of the interpolant).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._checks import as_positive
from .exceptions import ParameterRangeError

__all__ = ["ModulatedExcitation"]


def _check_range(name: str, lo_hi: tuple[float, float]) -> tuple[float, float]:
    lo, hi = (float(v) for v in lo_hi)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
        raise ParameterRangeError(f"{name} = {lo_hi} must be a range 0 ≤ low ≤ high")
    return lo, hi


@dataclass(frozen=True)
class ModulatedExcitation:
    """The shaker voltage of eq. (16) and the force it makes.

    Parameters
    ----------
    duration : float
        Length of the record, s (the modulations are defined on [0, duration]).
    seed : int
        Seed of the random knots: the same seed gives the same excitation.
    amplitude : (float, float)
        Range of a(t), V (paper: 2.5–5 V).
    omega : (float, float)
        Range of ω(t), rad/s (paper: 12π–20π).
    knot_interval : float
        Time between random knots of the modulations, s.
    gain : float
        Shaker gain k_sh, N/V.
    """

    duration: float
    seed: int = 0
    amplitude: tuple[float, float] = (2.5, 5.0)
    omega: tuple[float, float] = (12.0 * math.pi, 20.0 * math.pi)
    knot_interval: float = 2.0
    gain: float = 1.0

    def __post_init__(self) -> None:
        as_positive("duration", self.duration)
        as_positive("knot_interval", self.knot_interval)
        if not math.isfinite(self.gain):
            raise ParameterRangeError(f"gain = {self.gain} must be finite")
        object.__setattr__(self, "amplitude", _check_range("amplitude", self.amplitude))
        object.__setattr__(self, "omega", _check_range("omega", self.omega))

    def _modulations(self):
        from scipy.interpolate import PchipInterpolator  # here, not at the top: scipy is 0.4 s of importing syncobs

        rng = np.random.default_rng(self.seed)
        n_knots = int(math.ceil(self.duration / self.knot_interval)) + 2
        knots = np.arange(n_knots) * self.knot_interval
        a = PchipInterpolator(knots, rng.uniform(*self.amplitude, n_knots))
        w = PchipInterpolator(knots, rng.uniform(*self.omega, n_knots))
        return a, w

    def voltage(self, t) -> np.ndarray:
        """V(t) = a(t) sin φ(t), V; t in s, any shape within [0, duration]."""
        a, w = self._modulations()
        t = np.asarray(t, dtype=float)
        phase = w.antiderivative()(t) - w.antiderivative()(0.0)
        return a(t) * np.sin(phase)

    def amplitude_at(self, t) -> np.ndarray:
        """a(t), V."""
        return self._modulations()[0](np.asarray(t, dtype=float))

    def omega_at(self, t) -> np.ndarray:
        """ω(t), rad/s."""
        return self._modulations()[1](np.asarray(t, dtype=float))

    def force(self, t) -> np.ndarray:
        """F(t) = k_sh V(t), N."""
        return self.gain * self.voltage(t)
