"""An independent, exact event-driven reference solver for frictionless vibro-impact systems.

Between impacts the linear system

    q' = u,    M u' + C u + K q = B F        (F constant)

is solved exactly with the matrix exponential of the augmented first-order system

    z = (q, u, 1),    z' = Z z,    Z = [[0, I, 0], [-M⁻¹K, -M⁻¹C, M⁻¹B F], [0, 0, 0]],

so that z(t_a + τ) = expm(Z τ) z(t_a). Impacts are the instants where a contact
distance g_i = W_iᵀ q + w_i crosses zero from above: a coarse scan on a fine time
grid brackets them (including grazing dips that go below zero and come back
between two grid points, found from the sign change of γ_i = W_iᵀ u), and
``scipy.optimize.brentq`` on the exact solution locates them to ~1e-15 s. At an
impact of contact i the generalized Newton law

    u⁺ = u⁻ + M⁻¹W_i (W_iᵀM⁻¹W_i)⁻¹ (−(1 + ε_i) γ_i⁻)

is applied (one contact at a time; enough for the m = 1 presets).

Nothing here comes from ``syncobs``: a system is only read for its arrays
``M, C, K, B, W, w, restitution`` (friction, if any, is ignored — use μ = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

__all__ = ["AccumulationError", "EventDrivenSolution", "ExactEventDriven"]


class AccumulationError(RuntimeError):
    """Impacts closer together than the accumulation guard (a Zeno sequence)."""


@dataclass
class EventDrivenSolution:
    """Exact samples and the impact record.

    Attributes
    ----------
    t : ndarray (N,)       requested sample times, s
    q, u : ndarray (N, n)  exact state at t (post-impact if t is an impact instant)
    impact_times : ndarray (E,)       impact instants, s
    impact_contacts : ndarray (E,)    index of the contact that closed
    gamma_minus, gamma_plus : ndarray (E,)   contact velocity before / after, m/s
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    impact_times: np.ndarray
    impact_contacts: np.ndarray
    gamma_minus: np.ndarray
    gamma_plus: np.ndarray

    @property
    def n_impacts(self) -> int:
        return int(self.impact_times.size)

    def distance_to_impacts(self, t: np.ndarray) -> np.ndarray:
        """For each time in t, the distance (s) to the nearest impact instant (inf if none)."""
        t = np.asarray(t, dtype=float)
        if self.impact_times.size == 0:
            return np.full(t.shape, np.inf)
        return np.min(np.abs(t[:, None] - self.impact_times[None, :]), axis=1)


class ExactEventDriven:
    """Exact event-driven integration of a frictionless linear vibro-impact system.

    Parameters
    ----------
    system
        Any object with numpy fields ``M, C, K, B, W, w, restitution``.
    F : array_like, shape (r,) or scalar
        Constant input.
    scan_dt : float
        Grid of the coarse zero-crossing scan, s.
    min_impact_separation : float
        Accumulation guard: raise :class:`AccumulationError` if two impacts are
        closer than this, s.
    """

    def __init__(self, system, F, scan_dt: float = 2e-5, min_impact_separation: float = 1e-9,
                 chunk: int = 512):
        M = np.asarray(system.M, dtype=float)
        C = np.asarray(system.C, dtype=float)
        K = np.asarray(system.K, dtype=float)
        B = np.asarray(system.B, dtype=float).reshape(M.shape[0], -1)
        self.W = np.asarray(system.W, dtype=float).reshape(M.shape[0], -1)
        self.w = np.asarray(system.w, dtype=float).reshape(-1)
        self.eps = np.asarray(system.restitution, dtype=float).reshape(-1)
        n = M.shape[0]
        self.n = n
        F = np.broadcast_to(np.asarray(F, dtype=float).reshape(-1), (B.shape[1],))
        Minv = np.linalg.inv(M)
        Z = np.zeros((2 * n + 1, 2 * n + 1))
        Z[:n, n:2 * n] = np.eye(n)
        Z[n:2 * n, :n] = -Minv @ K
        Z[n:2 * n, n:2 * n] = -Minv @ C
        Z[n:2 * n, 2 * n] = Minv @ (B @ F)
        self.Z = Z
        self.Minv = Minv
        self.scan_dt = float(scan_dt)
        self.min_sep = float(min_impact_separation)
        self.chunk = int(chunk)
        self._block = 64
        self._powers: dict[float, np.ndarray] = {}

    # -- exact flow ----------------------------------------------------------
    def flow(self, z0: np.ndarray, tau) -> np.ndarray:
        """Exact augmented states z(τ) from z0 = (q, u, 1); τ scalar → (2n+1,), array → (k, 2n+1)."""
        tau_arr = np.asarray(tau, dtype=float)
        if tau_arr.ndim == 0:
            return expm(self.Z * float(tau_arr)) @ z0
        if tau_arr.size == 0:
            return np.zeros((0, z0.size))
        Phi = expm(self.Z[None, :, :] * tau_arr[:, None, None])
        return Phi @ z0

    def flow_grid(self, z0: np.ndarray, tau0: float, dtau: float, count: int) -> np.ndarray:
        """Exact z(τ0 + j·dτ), j = 0 … count−1, shape (count, 2n+1).

        Anchors every L = 64 points come from expm(Z τ) z0 directly and the
        points between from the precomputed expm(Z j dτ), j < L: each sample is
        two matrix-exponential products away from z0, so nothing accumulates.
        """
        L = self._block
        if count <= 0:
            return np.zeros((0, z0.size))
        key = float(dtau)
        P = self._powers.get(key)
        if P is None:
            P = expm(self.Z[None, :, :] * (np.arange(L) * dtau)[:, None, None])
            if len(self._powers) >= 4:  # the scan step and the sample step alternate: keep a few
                self._powers.pop(next(iter(self._powers)))
            self._powers[key] = P
        n_blocks = -(-count // L)
        anchors = self.flow(z0, tau0 + np.arange(n_blocks) * (L * dtau))  # (B, 2n+1)
        z = np.einsum("jab,kb->kja", P, anchors).reshape(n_blocks * L, -1)
        return z[:count]

    def _flow_samples(self, z0: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Exact z at the offsets τ; a uniform grid goes through :meth:`flow_grid`."""
        if tau.size > 2 * self._block:
            d = np.diff(tau)
            dtau = (tau[-1] - tau[0]) / (tau.size - 1)
            if np.max(np.abs(d - dtau)) <= 1e-9 * dtau:
                # off-grid deviations of the requested times are < 1e-9·dτ (round-off of k·h)
                return self.flow_grid(z0, float(tau[0]), float(dtau), tau.size)
        return self.flow(z0, tau)

    def _gap(self, z: np.ndarray) -> np.ndarray:
        return z[..., :self.n] @ self.W + self.w

    def _gamma(self, z: np.ndarray) -> np.ndarray:
        return z[..., self.n:2 * self.n] @ self.W

    # -- events ----------------------------------------------------------------
    def _first_crossing_in(self, z0, i, ta, tb, ga, gb, gam_a, gam_b):
        """Earliest τ in (ta, tb] where g_i crosses zero from above, or None."""
        gfun = lambda s: float(self._gap(self.flow(z0, s))[i])  # noqa: E731
        kw = dict(xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
        if ga > 0.0 and gb <= 0.0:
            if gfun(ta) <= 0.0:  # only after an impact, where g(0) was taken as open
                raise AccumulationError("a contact closes again within one scan step of its impact")
            return brentq(gfun, ta, tb, **kw)
        # a dip below zero and back between two grid points: the minimum of g is
        # where γ = W_iᵀu changes sign from − to +
        if gam_a < 0.0 < gam_b:
            vfun = lambda s: float(self._gamma(self.flow(z0, s))[i])  # noqa: E731
            s_min = brentq(vfun, ta, tb, **kw)
            if gfun(s_min) < 0.0 and ga > 0.0:
                return brentq(gfun, ta, s_min, **kw)
        return None

    def _next_impact(self, z0: np.ndarray, horizon: float, just_impacted: int | None):
        """(τ, i) of the next impact within ``horizon`` after the segment start, or None."""
        m = self.W.shape[1]
        dt = self.scan_dt
        n_total = int(np.ceil(horizon / dt))
        start = 0
        z_prev = z0
        while start < n_total:
            stop = min(start + self.chunk, n_total)
            taus = np.minimum(np.arange(start + 1, stop + 1) * dt, horizon)
            zs = self.flow_grid(z0, (start + 1) * dt, dt, stop - start)
            if taus[-1] < (stop) * dt:  # the last point clipped to the horizon
                zs[-1] = self.flow(z0, taus[-1])
            g = np.vstack([self._gap(z_prev)[None, :], self._gap(zs)])
            gam = np.vstack([self._gamma(z_prev)[None, :], self._gamma(zs)])
            tgrid = np.concatenate([[start * dt], taus])
            if start == 0 and just_impacted is not None:
                # the contact that just closed sits at g ≈ 0 with γ⁺ ≥ 0: it is open
                g[0, just_impacted] = np.abs(g[0, just_impacted]) + 1e-300
            best = None
            for i in range(m):
                cand = np.flatnonzero(((g[:-1, i] > 0.0) & (g[1:, i] <= 0.0))
                                      | ((gam[:-1, i] < 0.0) & (gam[1:, i] > 0.0) & (g[:-1, i] > 0.0)))
                for j in cand:
                    if best is not None and tgrid[j] >= best[0]:
                        break
                    tau = self._first_crossing_in(z0, i, tgrid[j], tgrid[j + 1], g[j, i], g[j + 1, i],
                                                  gam[j, i], gam[j + 1, i])
                    if tau is not None:
                        if best is None or tau < best[0]:
                            best = (tau, i)
                        break
            if best is not None:
                return best
            z_prev = zs[-1]
            start = stop
        return None

    def _impact(self, z: np.ndarray, i: int) -> np.ndarray:
        n = self.n
        Wi = self.W[:, i]
        MinvW = self.Minv @ Wi
        gamma_m = float(Wi @ z[n:2 * n])
        z = z.copy()
        z[n:2 * n] += MinvW * (-(1.0 + self.eps[i]) * gamma_m) / float(Wi @ MinvW)
        return z

    # -- driver ----------------------------------------------------------------
    def solve(self, q0, u0, t_samples, t0: float = 0.0) -> EventDrivenSolution:
        """Integrate from (q0, u0) at t0 to max(t_samples); exact states at t_samples (sorted, ≥ t0)."""
        n = self.n
        t_samples = np.asarray(t_samples, dtype=float)
        if np.any(np.diff(t_samples) < 0.0) or (t_samples.size and t_samples[0] < t0):
            raise ValueError("t_samples must be sorted and ≥ t0")
        t_end = float(t_samples[-1]) if t_samples.size else t0
        z = np.concatenate([np.asarray(q0, dtype=float), np.asarray(u0, dtype=float), [1.0]])
        if np.any(self._gap(z) < 0.0):
            raise ValueError("initial state penetrates a contact")
        out = np.empty((t_samples.size, 2 * n + 1))
        times, contacts, gm, gp = [], [], [], []
        t_seg, just = t0, None
        while True:
            ev = self._next_impact(z, t_end - t_seg, just)
            t_next = t_end if ev is None else t_seg + ev[0]
            # samples in [t_seg, t_next) from this segment (and t_end itself on the last one)
            lo = np.searchsorted(t_samples, t_seg, side="left")
            hi = np.searchsorted(t_samples, t_next, side="right" if ev is None else "left")
            if hi > lo:
                out[lo:hi] = self._flow_samples(z, t_samples[lo:hi] - t_seg)
            if ev is None:
                break
            tau, i = ev
            z_minus = self.flow(z, tau)
            if times and t_next - times[-1] < self.min_sep:
                raise AccumulationError(
                    f"impacts at {times[-1]:.15g} s and {t_next:.15g} s are closer than {self.min_sep:g} s")
            if not self._gamma(z_minus)[i] < 0.0:
                raise AccumulationError(
                    f"contact {i} reaches g = 0 at {t_next:.15g} s without approaching "
                    f"(γ⁻ = {self._gamma(z_minus)[i]:.3g} m/s): grazing or persistent contact, "
                    "which this reference does not model")
            z_plus = self._impact(z_minus, i)
            times.append(t_next)
            contacts.append(i)
            gm.append(float(self._gamma(z_minus)[i]))
            gp.append(float(self._gamma(z_plus)[i]))
            z, t_seg, just = z_plus, t_next, i
        return EventDrivenSolution(
            t=t_samples, q=out[:, :n].copy(), u=out[:, n:2 * n].copy(),
            impact_times=np.array(times), impact_contacts=np.array(contacts, dtype=int),
            gamma_minus=np.array(gm), gamma_plus=np.array(gp),
        )
