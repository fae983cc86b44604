"""What the FMUs compute, without pythonfmu: one core per FMU, driven by the FMU
scripts (and testable on its own).

A core is made at exit-initialization from the parameter values, advances with
:meth:`do_step` by whole internal steps ``t_k = t0 + k h`` (an integer counter),
and exposes its outputs in :attr:`out` (a float array, indexed by the names in
:attr:`out_index`). :meth:`get_state` / :meth:`set_state` give the full internal
state as JSON-compatible data, for FMU state rollback and serialization.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ParameterRangeError
from ..measurement import read_measurement
from ..mechanics import JUMP_OPTIONS, MoreauJean
from ..mechanics import kernel
from ..model import VibroImpactSystem
from .interface import system_from_parameters

__all__ = ["FMUError", "ObserverCore", "PlantCore", "ReplayCore", "steps_in"]

_TIME_RTOL = 1e-9


class FMUError(RuntimeError):
    """A call the FMU cannot carry out (bad step, data exhausted); the message is logged."""


def steps_in(step_size: float, h: float) -> int:
    """Whole internal steps in a communication step; raises :class:`FMUError` otherwise."""
    if not (step_size > 0.0 and math.isfinite(step_size)):
        raise FMUError(f"communication step {step_size!r} must be positive")
    n = int(round(step_size / h))
    if n < 1 or abs(n * h - step_size) > _TIME_RTOL * max(step_size, h) * 10:
        raise FMUError(f"communication step {step_size!r} s is not a whole multiple of the internal step h = {h!r} s")
    return n


def _vector(values: dict[str, Any], name: str, length: int) -> np.ndarray:
    return np.array([float(values[f"{name}[{i + 1}]"]) for i in range(length)])


def _positive(values: dict[str, Any], name: str) -> float:
    v = float(values[name])
    if not (v > 0.0 and math.isfinite(v)):
        raise ParameterRangeError(f"parameter {name} = {v!r} must be positive and finite")
    return v


def _nonnegative(values: dict[str, Any], name: str) -> float:
    v = float(values[name])
    if not (v >= 0.0 and math.isfinite(v)):
        raise ParameterRangeError(f"parameter {name} = {v!r} must be finite and >= 0")
    return v


class _SteppingCore:
    """Time bookkeeping shared by the observer and the plant: ``t = t0 + k h``.

    :attr:`out` holds ``q, u, g`` then g_pre or χ, then the impact count
    (:func:`syncobs.mechanics.kernel.advance_outputs`); :attr:`F` and :attr:`chi`
    are the held inputs, shape (1, r) and (1, m).
    """

    def __init__(self, integrator: MoreauJean, q0: np.ndarray, u0: np.ndarray, t0: float,
                 chi_threshold: float = 0.0) -> None:
        self.integrator = integrator
        self.system = integrator.system
        self.h = integrator.h
        self.t0 = float(t0)
        self.k = 0
        # state, F, chi, work and out are views of the two arrays that kernel.advance_fmu takes
        r, m = self.system.r, self.system.m
        o_f, o_chi, o_work, o_out, o_thr, end = kernel.fmu_offsets(integrator.dims)
        work, iwork = integrator.new_work()
        self._ints = np.concatenate([integrator.dims, [integrator.substeps], iwork]).astype(np.int64)
        self._floats = np.zeros(end)
        self.state = self._floats[:o_f]
        self.state[:] = integrator.new_state(q0, u0)
        self.F = self._floats[o_f:o_chi].reshape(1, r)
        self.chi = self._floats[o_chi:o_work].reshape(1, m)
        self.out = self._floats[o_out:o_thr]
        self.chi_threshold = float(chi_threshold)
        self._floats[o_thr] = self.chi_threshold
        self._consts = integrator.consts
        self._last_step = (None, 0)
        self._advance(0)

    @property
    def time(self) -> float:
        """Current time ``t0 + k h``, s."""
        return self.t0 + self.k * self.h

    def _steps(self, current_time: float, step_size: float) -> int:
        now = self.t0 + self.k * self.h
        if abs(current_time - now) > _TIME_RTOL * max(abs(now), 1.0) + 1e-3 * self.h:
            raise FMUError(f"doStep at t = {current_time!r} s, but the FMU is at t = {now!r} s")
        if self._last_step[0] != step_size:
            self._last_step = (step_size, steps_in(step_size, self.h))
        return self._last_step[1]

    def _advance(self, nsteps: int) -> None:
        kernel.advance_fmu(self._consts, self._ints, self._floats, nsteps)
        self.k += nsteps

    def _base_state(self) -> dict[str, Any]:
        return {"k": self.k, "t0": self.t0, "state": self.state.tolist(), "F": self.F.tolist(),
                "chi": self.chi.tolist(), "out": self.out.tolist()}

    def _set_base_state(self, s: dict[str, Any]) -> None:
        self.k = int(s["k"])
        self.t0 = float(s["t0"])
        self.state[:] = s["state"]
        self.F[:] = s["F"]
        self.chi[:] = s["chi"]
        self.out[:] = s["out"]

    def get_state(self) -> dict[str, Any]:
        """The full internal state as JSON-compatible data."""
        return self._base_state()

    def set_state(self, s: dict[str, Any]) -> None:
        """Restore :meth:`get_state`."""
        self._set_base_state(s)


class ObserverCore(_SteppingCore):
    """The synchronization observer of DESIGN §3 behind the SyncObserver FMU.

    Outputs ``q, u, g, g_pre, impacts``; g_pre and impacts change in the doStep
    that sees the rising edge of χ (one communication step after the offline
    record, which files them under the sample of the edge).
    """

    def __init__(self, template: VibroImpactSystem, values: dict[str, Any], t0: float = 0.0) -> None:
        system = system_from_parameters(template, values)
        jump = str(values["jump"])
        if jump not in JUMP_OPTIONS:
            raise ParameterRangeError(f"parameter jump = {jump!r} is not one of {', '.join(JUMP_OPTIONS)}")
        delta = _nonnegative(values, "jump_tolerance")
        integ = MoreauJean(system, _positive(values, "h"), mode="switched", jump=jump, jump_tolerance=delta,
                           jump_tolerance_auto=bool(values["jump_tolerance_auto"]))
        super().__init__(integ, _vector(values, "q0", system.n), _vector(values, "u0", system.n), t0)
        n, m = system.n, system.m
        names = ([f"q[{i + 1}]" for i in range(n)] + [f"u[{i + 1}]" for i in range(n)]
                 + [f"g[{i + 1}]" for i in range(m)] + [f"g_pre[{i + 1}]" for i in range(m)]
                 + [f"impacts[{i + 1}]" for i in range(m)])
        self.out_index = {name: j for j, name in enumerate(names)}
        self.jump_metric = integ.jump_metric

    def do_step(self, current_time: float, step_size: float) -> None:
        """Advance ``[t, t + Δ]`` with F and χ held (set :attr:`F`, :attr:`chi` before)."""
        self._advance(self._steps(current_time, step_size))


class PlantCore(_SteppingCore):
    """The rigid or compliant plant of DESIGN §4 with its χ sensor and noise, behind the ImpactPlant FMU.

    Outputs ``q, u`` (with the sensor noise), ``g`` (noise-free) and χ: for the
    rigid plant the contact closed in the coming step (``g(q + h/2 u) ≤ 0``),
    for the compliant plant ``g ≤ chi_threshold``; χ is delayed by
    ``round(chi_delay / h)`` steps.
    """

    def __init__(self, template: VibroImpactSystem, values: dict[str, Any], t0: float = 0.0) -> None:
        system = system_from_parameters(template, values)
        contact = str(values["contact"])
        h = _positive(values, "h")
        substeps = int(values["substeps"])
        if substeps < 1:
            raise ParameterRangeError(f"parameter substeps = {substeps} must be >= 1")
        if contact == "rigid":
            integ = MoreauJean(system, h, mode="geometric")
        elif contact == "compliant":
            integ = MoreauJean(system, h, mode="compliant", substeps=substeps,
                               contact_stiffness=_positive(values, "contact_stiffness"))
        else:
            raise ParameterRangeError(f"parameter contact = {contact!r} is not one of rigid, compliant")
        threshold = float(values["chi_threshold"])
        if not math.isfinite(threshold):
            raise ParameterRangeError(f"parameter chi_threshold = {threshold!r} must be finite")
        self.delay = int(round(_nonnegative(values, "chi_delay") / h))
        self.noise_q = _nonnegative(values, "noise_q")
        self.noise_u = _nonnegative(values, "noise_u")
        self.rng = np.random.default_rng(int(values["seed"]))
        n, m = system.n, system.m
        self.chi_history = np.zeros((self.delay + 1, m))
        super().__init__(integ, _vector(values, "q0", system.n), _vector(values, "u0", system.n), t0, threshold)
        self.contact = contact
        self._ideal_sensors = not self.delay and self.noise_q == 0.0 and self.noise_u == 0.0
        names = ([f"q[{i + 1}]" for i in range(n)] + [f"u[{i + 1}]" for i in range(n)]
                 + [f"g[{i + 1}]" for i in range(m)] + [f"chi[{i + 1}]" for i in range(m)])
        self.out_index = {name: j for j, name in enumerate(names)}
        self._sensors()

    def _push_chi(self) -> None:
        """Move the contact signal of the current step into the delay line and output the delayed one."""
        if not self.delay:
            return
        n, m = self.system.n, self.system.m
        chi = self.out[2 * n + m:2 * n + 2 * m]
        self.chi_history = np.roll(self.chi_history, 1, axis=0)
        self.chi_history[0] = chi
        chi[:] = self.chi_history[-1] if self.k >= self.delay else 0.0

    def _sensors(self) -> None:
        self._push_chi()
        n = self.system.n
        if self.noise_q > 0.0:
            self.out[:n] += self.rng.normal(0.0, self.noise_q, n)
        if self.noise_u > 0.0:
            self.out[n:2 * n] += self.rng.normal(0.0, self.noise_u, n)

    def do_step(self, current_time: float, step_size: float) -> None:
        """Advance ``[t, t + Δ]`` with F held; a delayed χ moves one entry per internal step."""
        nsteps = self._steps(current_time, step_size)
        if self._ideal_sensors:
            self._advance(nsteps)
            return
        if not self.delay:
            self._advance(nsteps)
        else:
            for i in range(nsteps):
                self._advance(1)
                if i < nsteps - 1:
                    self._push_chi()
        self._sensors()

    def get_state(self) -> dict[str, Any]:
        s = self._base_state()
        s.update(chi_history=self.chi_history.tolist(), rng=self.rng.bit_generator.state)
        return s

    def set_state(self, s: dict[str, Any]) -> None:
        self._set_base_state(s)
        self.chi_history = np.array(s["chi_history"], dtype=float).reshape(self.chi_history.shape)
        self.rng.bit_generator.state = s["rng"]


class ReplayCore:
    """A measurement record played back at the communication points, behind the MeasurementReplay FMU.

    Reals are held (the last sample at or before t) or linearly interpolated;
    χ is always held. Outputs the sample values at ``t`` after each step.
    """

    def __init__(self, path: str | Path, interpolation: str, n: int, r: int, m: int, t0: float = 0.0) -> None:
        if interpolation not in ("hold", "linear"):
            raise ParameterRangeError(f"parameter interpolation = {interpolation!r} is not one of hold, linear")
        meas = read_measurement(path, n=n)
        if meas.F.shape[1] != r or meas.chi.shape[1] != m:
            raise FMUError(f"{path}: {meas.F.shape[1]} force and {meas.chi.shape[1]} chi columns, "
                           f"the FMU was built for {r} and {m}")
        self.measurement = meas
        self.interpolation = interpolation
        self.has_state = meas.q is not None
        self.n, self.r, self.m = n, r, m
        # the samples in output order: F, chi, then q, u
        self._table = np.hstack([meas.F, meas.chi.astype(float)] + ([meas.q, meas.u] if self.has_state else []))
        self._chi_cols = slice(r, r + m)
        names = ([f"F[{j + 1}]" for j in range(r)] + [f"chi[{i + 1}]" for i in range(m)]
                 + [f"q[{i + 1}]" for i in range(n)] + [f"u[{i + 1}]" for i in range(n)])
        self.out_index = {name: j for j, name in enumerate(names)}
        self.out = np.zeros(len(names))
        self.t0 = float(t0)
        self.h_data = meas.h
        self._t_first = float(meas.t[0])
        self._last = len(meas) - 1
        t_last = float(meas.t[-1])
        self._t_end = t_last + 1e-9 * max(abs(t_last), 1.0) + 1e-6 * self.h_data
        self.time = self.t0
        if self.t0 < meas.t[0] - 1e-9 * max(abs(meas.t[0]), meas.h):
            raise FMUError(f"{path}: the data start at t = {meas.t[0]!r} s, after the start time {self.t0!r} s")
        self._update()

    def _update(self) -> None:
        pos = (self.time - self._t_first) / self.h_data
        k = int(pos + 1e-9) if pos > -1e-9 else 0  # floor for the times at or after the first sample
        if k > self._last:
            k = self._last
        frac = pos - k
        row = self._table[k]
        width = row.shape[0]  # without q, u in the data their outputs stay 0
        if self.interpolation == "linear" and k < self._last and frac > 1e-9:
            self.out[:width] = (1.0 - frac) * row + frac * self._table[k + 1]
            self.out[self._chi_cols] = row[self._chi_cols]
        else:
            self.out[:width] = row

    def do_step(self, current_time: float, step_size: float) -> None:
        """Move to ``t + Δ``; refuses to go past the last sample."""
        if not (step_size > 0.0 and math.isfinite(step_size)):
            raise FMUError(f"communication step {step_size!r} must be positive")
        end = current_time + step_size
        if end > self._t_end:
            raise FMUError(f"step to t = {end!r} s goes past the end of the data (last sample at "
                           f"{float(self.measurement.t[-1])!r} s)")
        self.time = end
        self._update()

    def get_state(self) -> dict[str, Any]:
        return {"time": self.time}

    def set_state(self, s: dict[str, Any]) -> None:
        self.time = float(s["time"])
        self._update()

