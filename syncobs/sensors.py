"""Sensor models of docs/design.md §4: what the laboratory measures of the real system.

Each effect is optional and seeded:

- contact signal χ from the contact distance, ``χ_k = [g(q_k) ≤ threshold]``,
  delivered ``delay`` seconds late (rounded to whole samples);
- white noise on q, u and F;
- the force high-pass of the paper's DAQ: a first-order high-pass of cut-off
  ``f_c`` (0.5 Hz) acting on F, optionally inverted in post-processing with a
  cut-off ``f_c'``; with ``f_c' ≠ f_c`` a residual error of roughly
  ``|f_c − f_c'| / f`` of the force at frequency f remains (the paper: ~2 %).
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

import numpy as np

from . import native
from ._checks import as_native, as_nonnegative
from .exceptions import ParameterRangeError, ShapeError
from .measurement import Measurement
from .trajectory import Trajectory

__all__ = ["SensorModel", "highpass", "inverse_highpass"]


def _highpass_pole(cutoff: float, h: float) -> float:
    return math.exp(-2.0 * math.pi * cutoff * h)


def highpass(x: np.ndarray, cutoff: float, h: float) -> np.ndarray:
    """First-order high-pass ``y' = x' − 2π f_c y`` along axis 0, input switched on at t_0.

    Exact for an input that changes in steps at the samples:
    ``y_k = a y_{k−1} + x_k − x_{k−1}``, ``a = exp(−2π f_c h)``, ``x_{−1} = y_{−1} = 0``.
    """
    a = _highpass_pole(cutoff, h)
    return native.first_order_filter(x, 1.0, -1.0, -a)


def inverse_highpass(y: np.ndarray, cutoff: float, h: float) -> np.ndarray:
    """The exact inverse of :func:`highpass` for the same cut-off: ``x_k = x_{k−1} + y_k − a y_{k−1}``."""
    a = _highpass_pole(cutoff, h)
    return native.first_order_filter(y, 1.0, -a, -1.0)


@dataclass(frozen=True)
class SensorModel:
    """How the real system is measured.

    Parameters
    ----------
    chi_threshold : float
        χ = 1 while ``g ≤ chi_threshold``, m (0: contact detected while the stop is compressed).
    chi_delay : float
        Detection delay of χ, s (rounded to whole samples, ≥ 0).
    chi_jitter : float
        Extra delay of each detected collision, uniform in [0, chi_jitter] s (whole samples).
    noise_q, noise_u, noise_F : float
        Standard deviations of white noise on q (m), u (m/s) and F (N).
    force_highpass : float
        Cut-off of the DAQ's first-order high-pass on F, Hz (0: none).
    force_highpass_inverse : float
        Cut-off assumed when inverting that high-pass, Hz (0: not inverted).
    force_gain_error : float
        Relative error of the force sensor's gain: the measured F is (1 + error) F.
    seed : int
        Seed of the noise.
    """

    chi_threshold: float = 0.0
    chi_delay: float = 0.0
    chi_jitter: float = 0.0
    noise_q: float = 0.0
    noise_u: float = 0.0
    noise_F: float = 0.0
    force_highpass: float = 0.0
    force_highpass_inverse: float = 0.0
    force_gain_error: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("chi_delay", "chi_jitter", "noise_q", "noise_u", "noise_F", "force_highpass",
                     "force_highpass_inverse"):
            as_nonnegative(name, getattr(self, name))
        if not math.isfinite(self.chi_threshold):
            raise ParameterRangeError(f"chi_threshold = {self.chi_threshold} must be finite")
        if not (math.isfinite(self.force_gain_error) and self.force_gain_error > -1.0):
            raise ParameterRangeError(f"force_gain_error = {self.force_gain_error} must be finite and > -1")

    def measure(self, real: Trajectory) -> Measurement:
        """The measurement of a trajectory of the real system (same samples), by the native core's
        sensor stage (``so_measure``; the noise from its seeded generator, drawn per sample for F,
        then q, then u, as the plant FMU draws it).

        Raises
        ------
        ShapeError
            Fields of ``real`` whose shapes do not fit together (t (N,), q and u (N, n), g (N, m), F
            (N, r)), or fewer than two samples (no sample period).
        ParameterRangeError
            A sample period ``t[1] − t[0]`` that is not positive and finite.
        """
        t = as_native("real.t", real.t, ("N",))
        N = t.shape[0]
        if N < 2:
            raise ShapeError(f"real.t has {N} sample; the sensor stage needs two or more (its sample period)")
        h = float(t[1] - t[0])
        if not (h > 0.0 and math.isfinite(h)):
            raise ParameterRangeError(f"real.t must increase in steps of its sample period; t[1] − t[0] = {h}")
        q = as_native("real.q", real.q, (N, "n"))
        n = q.shape[1]
        arrays = [q, as_native("real.u", real.u, (N, n)), as_native("real.g", real.g, (N, "m")),
                  as_native("real.F", real.F, (N, "r"))]
        m, r = arrays[2].shape[1], arrays[3].shape[1]
        dims = native.dims_array(n, r, m, 0)
        layout = native.Layout("sensors", dims)
        block = layout.new()
        values = {"chi_threshold": self.chi_threshold, "chi_delay": round(self.chi_delay / h),
                  "chi_jitter": round(self.chi_jitter / h), "noise_q": self.noise_q, "noise_u": self.noise_u,
                  "noise_F": self.noise_F, "gain": 1.0 + self.force_gain_error, "seed": self.seed,
                  "highpass_pole": _highpass_pole(self.force_highpass, h) if self.force_highpass > 0.0 else 0.0,
                  "inverse_pole": (_highpass_pole(self.force_highpass_inverse, h)
                                   if self.force_highpass > 0.0 and self.force_highpass_inverse > 0.0 else 0.0)}
        for name, view in layout.views(block).items():
            view[:] = values[name]
        q, u, F = np.empty((N, n)), np.empty((N, n)), np.empty((N, r))
        chi = np.empty((N, m), dtype=np.int8)
        if native.lib().so_measure(native.pointer(dims, ctypes.c_int32), N, native.pointer(block),
                                   *(native.pointer(a) for a in arrays), native.pointer(q), native.pointer(u),
                                   native.pointer(F), native.pointer(chi, ctypes.c_int8)) != native.status("ok"):
            raise MemoryError("the native core could not allocate the sensor stage's scratch space")
        collisions = t_collision = None
        if real.onsets is not None and real.t_impact is not None:  # the DAQ's counter and edge capture
            collisions = as_native("real.onsets", real.onsets, (N, m), np.int64)
            t_impact = as_native("real.t_impact", real.t_impact, (N, m))
            t_collision = np.where(np.isnan(t_impact), -1.0, t_impact)
        return Measurement(t=real.t.copy(), F=F, chi=chi, q=q, u=u, collisions=collisions, t_collision=t_collision)
