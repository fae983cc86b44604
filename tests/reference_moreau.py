"""A second implementation of the Moreau–Jean midpoint step of docs/design.md §2–§3, written from the
equations with dense numpy and an exact contact solver (enumeration of the box LCP), slow and
plain: the reference the native core is checked against."""

import itertools

import numpy as np


def enumerate_box_lcp(G, y0, lo, hi):
    """All 3^c assignments {lower, free, upper}; the one that satisfies the box LCP
    (P_a = lo_a ⇒ y_a ≥ 0, P_a = hi_a ⇒ y_a ≤ 0, otherwise y_a = 0, for y = y0 + G P).
    With dependent contact directions P is not unique (G P is): the first solution found."""
    c = len(y0)
    for assign in itertools.product((0, 1, 2), repeat=c):
        P = np.zeros(c)
        fixed = [i for i in range(c) if assign[i] != 1]
        free = [i for i in range(c) if assign[i] == 1]
        for i in fixed:
            P[i] = lo[i] if assign[i] == 0 else hi[i]
        if not np.all(np.isfinite(P[fixed])):
            continue
        if free:
            rhs = -(y0[free] + G[np.ix_(free, fixed)] @ P[fixed])
            try:
                P[free] = np.linalg.solve(G[np.ix_(free, free)], rhs)
            except np.linalg.LinAlgError:  # dependent directions (a stop along a friction guide): another assignment
                continue
        y = y0 + G @ P
        tol = 1e-10 * (1 + np.max(np.abs(y0)))
        ok = np.all(P >= lo - tol) and np.all(P <= hi + tol)
        for i in range(c):
            if assign[i] == 0 and y[i] < -tol:
                ok = False
            if assign[i] == 2 and y[i] > tol:
                ok = False
            if assign[i] == 1 and not (lo[i] - tol <= P[i] <= hi[i] + tol):
                ok = False
        if ok:
            return P
    raise AssertionError("no solution found by enumeration")


def run(system, h, F, chi=None, q0=None, u0=None, jump=True, input_hold="foh"):
    """q, u at the samples of a record: geometric mode (chi None, the rigid plant) or switched
    mode (the observer, with the K-metric position jump at rising edges of chi, tolerance
    h |γ(u⁻)|); the force of step k is ½ (F_k + F_{k+1}) ("foh") or F_k ("zoh")."""
    n, m = system.n, system.m
    M, C, K, B, W, WT = system.M, system.C, system.K, system.B, system.W, system.W_T
    Mt = M + 0.5 * h * C
    H = np.hstack([W, WT])
    F = np.asarray(F, dtype=float).reshape(len(F), -1)
    q = np.zeros(n) if q0 is None else np.array(q0, dtype=float)
    u = np.zeros(n) if u0 is None else np.array(u0, dtype=float)
    closed_prev = np.zeros(m, dtype=bool)
    bound = h * system.mu * system.lambda_N
    qs, us = np.empty((len(F), n)), np.empty((len(F), n))
    for k in range(len(F)):
        qs[k], us[k] = q, u
        if k == len(F) - 1:
            break
        if chi is None:
            closed = system.gap(q + 0.5 * h * u) <= 0.0
        else:
            closed = np.asarray(chi[k], dtype=bool).reshape(m)
            for i in np.flatnonzero(closed & ~closed_prev):
                g = system.gap(q)[i]
                if jump and abs(g) > h * abs(W[:, i] @ u):
                    KW = np.linalg.solve(K, W[:, i])
                    q = q - KW * g / (W[:, i] @ KW)
        closed_prev = closed
        qm = q + 0.5 * h * u
        Fk = 0.5 * (F[k] + F[k + 1]) if input_hold == "foh" else F[k]
        uf = np.linalg.solve(Mt, (M - 0.5 * h * C) @ u + h * (B @ Fk - K @ qm))
        rows, y0, lo, hi = [], [], [], []
        for i in np.flatnonzero(closed):
            rows.append(i)
            y0.append(W[:, i] @ uf + system.restitution[i] * (W[:, i] @ u))
            lo.append(0.0)
            hi.append(np.inf)
        for j in range(system.p):
            if bound[j] > 0.0:
                rows.append(m + j)
                y0.append(WT[:, j] @ uf)
                lo.append(-bound[j])
                hi.append(bound[j])
        if rows:
            HA = H[:, rows]
            MinvHA = np.linalg.solve(Mt, HA)
            P = enumerate_box_lcp(HA.T @ MinvHA, np.array(y0), np.array(lo), np.array(hi))
            uf = uf + MinvHA @ P
        u = uf
        q = qm + 0.5 * h * u
    return qs, us
