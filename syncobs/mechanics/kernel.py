"""The compiled Moreau–Jean midpoint kernel of DESIGN §2–§4.

One source for both paths: :func:`advance` moves one communication step (the
FMUs call it), :func:`run_record` a whole record offline; both call the same
:func:`_step`, so the two agree to round-off.

Everything is passed as flat arrays and read by offset, so that a call from
Python costs a fraction of a microsecond and a step no array bookkeeping:

``consts`` (float64)
    ``h, tol, alpha`` then, row-major, ``A_u (n,n), A_F (n,r), A_q (n,n),
    H (n,c), MinvH (n,c), G (c,c), w (m), eps (m), bound (p), XW (n,m),
    S (m,m), delta (m), k_c (m), d_c (m)`` with ``c = m + p``, ``H = [W W_T]``,
    ``M̃ = M + h/2 C`` (damping at the midpoint velocity), ``A_u = M̃⁻¹(M − h/2 C)``,
    ``A_F = h M̃⁻¹B``, ``A_q = h M̃⁻¹K``, ``MinvH = M̃⁻¹H``, ``G = Hᵀ M̃⁻¹ H``,
    ``bound = h μ λ_N``, ``XW = X⁻¹W``, ``S = Wᵀ X⁻¹ W`` (X the jump metric);
    built by :class:`syncobs.mechanics.moreau.MoreauJean`.
    In compliant mode with sub-steps a second set for the sample period follows
    the first (the coarse set, at ``dims[8]``; 0 when there is none).
``dims`` (int64)
    ``n, r, m, p, mode, jump, delta_auto, max_iter, coarse``.
``state`` (float64, ``2n + 3m + 1``)
    ``q (n), u (n), g_pre (m), chi_prev (m), impacts (m), unconverged``.
``work`` (float64, ``2n + 6c + 2n + 3m + 1``) and ``iwork`` (int64, ``c``)
    scratch, preallocated by the caller.
"""

import numpy as np
from numba import njit

__all__ = [
    "MODE_GEOMETRIC",
    "MODE_SWITCHED",
    "MODE_COMPLIANT",
    "STICK_VELOCITY",
    "state_size",
    "work_sizes",
    "const_offsets",
    "solve_box_lcp",
    "moreau_step",
    "advance",
    "advance_outputs",
    "fmu_offsets",
    "advance_fmu",
    "run_record",
    "active_set",
    "project_positions",
]

MODE_GEOMETRIC = 0
"""Active set from the contact distance at the midpoint, g(q_M) ≤ 0 (the rigid plant)."""
MODE_SWITCHED = 1
"""Active set from the external switching signal χ (the observer)."""
MODE_COMPLIANT = 2
"""No unilateral constraint; a Kelvin–Voigt force acts while g(q_M) < 0 (the compliant plant)."""
STICK_VELOCITY = 1e-12
"""Tangential velocity below which a friction contact counts as stuck (the solver leaves
round-off, ~1e-18 m/s, in a stuck step), m/s."""


def state_size(n: int, m: int) -> int:
    """Length of the flat state vector."""
    return 2 * n + 3 * m + 1


def work_sizes(n: int, m: int, p: int) -> tuple[int, int]:
    """Lengths of the float and int scratch arrays (the step's scratch and a saved state)."""
    c = m + p
    return 2 * n + 6 * c + state_size(n, m), max(c, 1)


@njit(cache=True, error_model="numpy")
def const_offsets(dims):
    """Offsets in ``consts`` of ``A_u, A_F, A_q, H, MinvH, G, w, eps, bound, XW, S, delta, k_c, d_c``."""
    n, r, m, p = dims[0], dims[1], dims[2], dims[3]
    c = m + p
    o_au = 3
    o_af = o_au + n * n
    o_aq = o_af + n * r
    o_h = o_aq + n * n
    o_mh = o_h + n * c
    o_g = o_mh + n * c
    o_w = o_g + c * c
    o_eps = o_w + m
    o_bound = o_eps + m
    o_xw = o_bound + p
    o_s = o_xw + n * m
    o_delta = o_s + m * m
    o_kc = o_delta + m
    o_dc = o_kc + m
    return (o_au, o_af, o_aq, o_h, o_mh, o_g, o_w, o_eps, o_bound, o_xw, o_s, o_delta, o_kc, o_dc, o_dc + m)


@njit(cache=True, error_model="numpy", inline="always")
def _pgs(G, ldg, off_g, idx, nact, buf, o_y0, o_lo, o_hi, o_p, tol, alpha, max_iter):
    """Projected Gauss–Seidel on the active unknowns; see :func:`solve_box_lcp`.

    G is read row-major at ``off_g`` with row length ``ldg``; ``y0, lo, hi, P``
    are ``buf[o_y0 + a]`` etc. (one scratch buffer, no array views in the hot loop).
    """
    coupled = False
    for a in range(nact):
        for b in range(nact):
            if b != a and G[off_g + idx[a] * ldg + idx[b]] != 0.0:
                coupled = True
    for it in range(max_iter):
        d2 = 0.0
        p2 = 0.0
        for a in range(nact):
            row = off_g + idx[a] * ldg
            y = buf[o_y0 + a]
            for b in range(nact):
                y += G[row + idx[b]] * buf[o_p + b]
            old = buf[o_p + a]
            new = old - alpha * y / G[row + idx[a]]
            if new < buf[o_lo + a]:
                new = buf[o_lo + a]
            elif new > buf[o_hi + a]:
                new = buf[o_hi + a]
            d = new - old
            d2 += d * d
            p2 += new * new
            buf[o_p + a] = new
        if not coupled or d2 <= tol * tol * p2:
            return it + 1
    return max_iter + 1


@njit(cache=True, error_model="numpy")
def solve_box_lcp(G, y0, lo, hi, P, tol, alpha, max_iter):
    """Projected Gauss–Seidel for the box-constrained LCP of one step.

    Find ``P`` with ``lo ≤ P ≤ hi`` and, for ``y = y0 + G P``:
    ``P_a = lo_a ⇒ y_a ≥ 0``, ``P_a = hi_a ⇒ y_a ≤ 0``, otherwise ``y_a = 0``.
    Normal contacts (Newton, DESIGN §2) have ``lo = 0, hi = ∞`` and ``y0`` the
    free ``ξ = γ(u_f) + ε γ(u_k)``; friction contacts ``∓h μ λ_N`` and ``y0``
    the free γ_T.

    Each sweep is ``P_a ← proj[lo_a, hi_a](P_a − α y_a / G_aa)`` (r = α / diag G);
    it stops when ``‖ΔP‖ ≤ tol ‖P‖`` over a sweep, or after one sweep when G is
    diagonal (that sweep is then exact for α = 1).

    Parameters
    ----------
    G : ndarray, shape (c, c)
        Delassus matrix ``Hᵀ M̃⁻¹ H`` of the unknowns.
    y0, lo, hi : ndarray, shape (c,)
        Free local velocity (m/s) and impulse bounds (N s).
    P : ndarray, shape (c,)
        Impulses, N s: start value in, solution out.
    tol, alpha : float
    max_iter : int

    Returns
    -------
    int
        Sweeps done; ``max_iter + 1`` when not converged.
    """
    c = y0.shape[0]
    buf = np.empty(4 * c)
    buf[0:c] = y0
    buf[c:2 * c] = lo
    buf[2 * c:3 * c] = hi
    buf[3 * c:4 * c] = P
    idx = np.arange(c)
    sweeps = _pgs(G.ravel(), c, 0, idx, c, buf, 0, c, 2 * c, 3 * c, tol, alpha, max_iter)
    P[:] = buf[3 * c:4 * c]
    return sweeps


@njit(cache=True, error_model="numpy")
def _solve_small(A, b, x):
    """Solve ``A x = b`` for a small dense A (Gaussian elimination, partial pivoting; A is overwritten)."""
    s = b.shape[0]
    for i in range(s):
        x[i] = b[i]
    for col in range(s):
        piv = col
        for row in range(col + 1, s):
            if abs(A[row, col]) > abs(A[piv, col]):
                piv = row
        if piv != col:
            for k in range(s):
                tmp = A[col, k]
                A[col, k] = A[piv, k]
                A[piv, k] = tmp
            tmp = x[col]
            x[col] = x[piv]
            x[piv] = tmp
        for row in range(col + 1, s):
            f = A[row, col] / A[col, col]
            for k in range(col, s):
                A[row, k] -= f * A[col, k]
            x[row] -= f * x[col]
    for i in range(s - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, s):
            acc -= A[i, k] * x[k]
        x[i] = acc / A[i, i]


@njit(cache=True, error_model="numpy")
def _position_jump(consts, off, dims, state, work, o_rise, iwork):
    """Record g_pre and apply the position jump of DESIGN §3 at the rising edges.

    ``q⁺ = q⁻ − X⁻¹W_J (W_Jᵀ X⁻¹ W_J)⁻¹ g_J(q⁻)`` over the contacts J of the
    edges with ``|g_pre,i| > δ_i``, ``δ_i = delta_i (+ h |γ_i(u⁻)| when automatic)``.
    ``work[o_rise + i]`` is 0 at an edge and NaN elsewhere on entry; g_pre on exit.
    """
    n, m, p = dims[0], dims[2], dims[3]
    c = m + p
    jump, delta_auto = dims[5], dims[6]
    h = consts[0]
    o_h, o_w, o_delta = off[3], off[6], off[11]
    nj = 0
    for i in range(m):
        if np.isnan(work[o_rise + i]):
            continue
        g = consts[o_w + i]
        gam = 0.0
        for k in range(n):
            g += consts[o_h + k * c + i] * state[k]
            gam += consts[o_h + k * c + i] * state[n + k]
        work[o_rise + i] = g
        tol_i = consts[o_delta + i]
        if delta_auto:
            tol_i += h * abs(gam)
        if jump and abs(g) > tol_i:
            iwork[nj] = i
            nj += 1
    if nj > 0:
        _project(consts, off, dims, state, work, o_rise, iwork, nj)


@njit(cache=True, error_model="numpy")
def _project(consts, off, dims, state, values, o_val, contacts, nj):
    """``q ← q − X⁻¹W_J (W_Jᵀ X⁻¹ W_J)⁻¹ g_J`` for the nj contacts J in ``contacts``,
    ``g_J`` read from ``values[o_val + i]`` (the contact distances at q)."""
    n, m = dims[0], dims[2]
    o_xw, o_s = off[9], off[10]
    if nj == 1:
        i = contacts[0]
        z = values[o_val + i] / consts[o_s + i * m + i]
        for k in range(n):
            state[k] -= consts[o_xw + k * m + i] * z
        return
    A = np.empty((nj, nj))
    b = np.empty(nj)
    z = np.empty(nj)
    for a in range(nj):
        b[a] = values[o_val + contacts[a]]
        for e in range(nj):
            A[a, e] = consts[o_s + contacts[a] * m + contacts[e]]
    _solve_small(A, b, z)
    for a in range(nj):
        for k in range(n):
            state[k] -= consts[o_xw + k * m + contacts[a]] * z[a]


@njit(cache=True, error_model="numpy")
def project_positions(consts, dims, state, contacts):
    """The position jump alone: project the q of ``state`` onto ``{g_J = 0}`` (J = ``contacts``)
    in the metric the constants were built with (DESIGN §3)."""
    off = const_offsets(dims)
    n, m, p = dims[0], dims[2], dims[3]
    c = m + p
    g = np.empty(m)
    for i in range(m):
        acc = consts[off[6] + i]
        for k in range(n):
            acc += consts[off[3] + k * c + i] * state[k]
        g[i] = acc
    _project(consts, off, dims, state, g, 0, contacts, contacts.shape[0])


@njit(cache=True, error_model="numpy", inline="always")
def _active_set(consts, off, dims, state, chi, row, out, o_out):
    """Contacts closed for the step that starts at ``state``: ``out[o_out + i]`` = 1.0 or 0.0.

    Geometric mode: ``g_i(q + h/2 u) ≤ 0``; switched mode: ``χ_i = 1``;
    compliant mode: ``g_i(q) ≤ 0`` (the stop is being compressed).
    """
    n, m, p, mode = dims[0], dims[2], dims[3], dims[4]
    c = m + p
    h = consts[0]
    o_h, o_w = off[3], off[6]
    for i in range(m):
        if mode == MODE_SWITCHED:
            out[o_out + i] = 1.0 if chi[row, i] > 0.5 else 0.0
            continue
        g = consts[o_w + i]
        for k in range(n):
            qk = state[k]
            if mode == MODE_GEOMETRIC:
                qk += 0.5 * h * state[n + k]
            g += consts[o_h + k * c + i] * qk
        out[o_out + i] = 1.0 if g <= 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def active_set(consts, dims, state, chi, out):
    """Contacts closed for the step that starts at ``state``, into ``out`` (shape (m,)); χ of shape (m,)."""
    _active_set(consts, const_offsets(dims), dims, state, chi.reshape((1, -1)), 0, out, 0)


@njit(cache=True, error_model="numpy", inline="always")
def _step(consts, off, dims, state, F, chi, row, work, iwork):
    """One Moreau–Jean midpoint step of DESIGN §2, in place on ``state``.

    .. math::

        q_M = q_k + \\tfrac{h}{2} u_k, \\quad
        M (u_{k+1} - u_k) = h (B F_k - C (u_k + u_{k+1})/2 - K q_M) + W_A P_A + W_T P_T,
        \\quad q_{k+1} = q_M + \\tfrac{h}{2} u_{k+1}

    with ``0 ≤ P_i ⊥ γ_i(u_{k+1}) + ε_i γ_i(u_k) ≥ 0`` on the active set A and
    ``−P_Tj ∈ h μ_j λ_Nj Sign(γ_Tj(u_{k+1}))``. In switched mode a rising edge
    of χ first records g_pre and applies the position jump (DESIGN §3). In
    compliant mode the force ``λ = −k_c g − d_c γ`` acts while ``g(q_M) < 0``.

    Returns the number of active unilateral contacts in the step.
    """
    n, r, m, p = dims[0], dims[1], dims[2], dims[3]
    mode, max_iter = dims[4], dims[7]
    c = m + p
    h, tol, alpha = consts[0], consts[1], consts[2]
    o_au, o_af, o_aq, o_h, o_mh, o_g, o_w, o_eps, o_bound = off[0], off[1], off[2], off[3], off[4], off[5], \
        off[6], off[7], off[8]
    o_kc, o_dc = off[12], off[13]
    s_gpre, s_chi, s_imp, s_unc = 2 * n, 2 * n + m, 2 * n + 2 * m, 2 * n + 3 * m
    w_qm, w_uf, w_y0, w_lo, w_hi, w_p = 0, n, 2 * n, 2 * n + c, 2 * n + 2 * c, 2 * n + 3 * c
    w_closed, w_rise = 2 * n + 4 * c, 2 * n + 5 * c

    # closed contacts and rising edges (collisions) at t_k
    _active_set(consts, off, dims, state, chi, row, work, w_closed)
    n_edges = 0
    for i in range(m):
        if work[w_closed + i] > 0.5 and state[s_chi + i] < 0.5:
            work[w_rise + i] = 0.0
            state[s_imp + i] += 1.0
            n_edges += 1
        else:
            work[w_rise + i] = np.nan
        state[s_chi + i] = work[w_closed + i]
    if n_edges > 0 and mode == MODE_SWITCHED:
        _position_jump(consts, off, dims, state, work, w_rise, iwork)
        for i in range(m):
            if not np.isnan(work[w_rise + i]):
                state[s_gpre + i] = work[w_rise + i]

    # free flight: u_f = M̃⁻¹ ((M − h/2 C) u + h (B F − K q_M)),  M̃ = M + h/2 C
    for k in range(n):
        work[w_qm + k] = state[k] + 0.5 * h * state[n + k]
    for k in range(n):
        acc = 0.0
        for l in range(n):
            acc += consts[o_au + k * n + l] * state[n + l] - consts[o_aq + k * n + l] * work[w_qm + l]
        for l in range(r):
            acc += consts[o_af + k * r + l] * F[row, l]
        work[w_uf + k] = acc
    if mode == MODE_COMPLIANT:
        for i in range(m):
            g = consts[o_w + i]
            gam = 0.0
            for k in range(n):
                g += consts[o_h + k * c + i] * work[w_qm + k]
                gam += consts[o_h + k * c + i] * state[n + k]
            if g < 0.0:
                lam = -consts[o_kc + i] * g - consts[o_dc + i] * gam
                for k in range(n):
                    work[w_uf + k] += h * lam * consts[o_mh + k * c + i]

    # contact problem on the closed normal contacts and the friction contacts
    nact = 0
    n_normal = 0
    if mode != MODE_COMPLIANT:
        for i in range(m):
            if work[w_closed + i] > 0.5:
                gam_k = 0.0
                gam_f = 0.0
                for k in range(n):
                    gam_k += consts[o_h + k * c + i] * state[n + k]
                    gam_f += consts[o_h + k * c + i] * work[w_uf + k]
                iwork[nact] = i
                work[w_y0 + nact] = gam_f + consts[o_eps + i] * gam_k
                work[w_lo + nact] = 0.0
                work[w_hi + nact] = np.inf
                nact += 1
        n_normal = nact
    for j in range(p):
        b = consts[o_bound + j]
        if b > 0.0:
            col = m + j
            gam_f = 0.0
            for k in range(n):
                gam_f += consts[o_h + k * c + col] * work[w_uf + k]
            iwork[nact] = col
            work[w_y0 + nact] = gam_f
            work[w_lo + nact] = -b
            work[w_hi + nact] = b
            nact += 1
    if nact > 0:
        for a in range(nact):
            work[w_p + a] = 0.0
        sweeps = _pgs(consts, c, o_g, iwork, nact, work, w_y0, w_lo, w_hi, w_p, tol, alpha, max_iter)
        if sweeps > max_iter:
            state[s_unc] += 1.0
        for a in range(nact):
            col = iwork[a]
            for k in range(n):
                work[w_uf + k] += consts[o_mh + k * c + col] * work[w_p + a]

    for k in range(n):
        state[n + k] = work[w_uf + k]
        state[k] = work[w_qm + k] + 0.5 * h * work[w_uf + k]
    return n_normal


@njit(cache=True, error_model="numpy")
def moreau_step(consts, dims, state, F, chi, work, iwork):
    """One Moreau–Jean midpoint step in place on ``state`` (see :func:`_step`).

    Parameters
    ----------
    consts, dims, state, work, iwork : ndarray
        See the module docstring.
    F : ndarray, shape (r,)
        Inputs held over the step, N.
    chi : ndarray, shape (m,)
        Switching signal held over the step (used in switched mode), 0 or 1.

    Returns
    -------
    int
        Number of active unilateral contacts in the step.
    """
    return _step(consts, const_offsets(dims), dims, state, F.reshape((1, -1)), chi.reshape((1, -1)), 0, work, iwork)


@njit(cache=True, error_model="numpy", inline="always")
def _stays_open(consts, off, dims, state, saved, o_saved):
    """Whether a coarse step of H kept every stop open and every friction contact in one
    state: ``g_i > 0`` at ``q_k``, at the midpoint ``q_k + H/2 u_k`` (so no contact force
    acted) and at ``q_{k+1} + H min(γ_i(u_{k+1}), 0)`` (it does not close within another
    sample); each friction contact stuck (``|γ_T| ≤`` :data:`STICK_VELOCITY`) at both ends or
    sliding the same way at both ends (stick–slip transitions are first order in the step)."""
    n, m, p = dims[0], dims[2], dims[3]
    c = m + p
    H = consts[0]
    o_h, o_w = off[3], off[6]
    for i in range(m):
        g0 = consts[o_w + i]
        g1 = consts[o_w + i]
        gam0 = 0.0
        gam1 = 0.0
        for k in range(n):
            hk = consts[o_h + k * c + i]
            g0 += hk * saved[o_saved + k]
            gam0 += hk * saved[o_saved + n + k]
            g1 += hk * state[k]
            gam1 += hk * state[n + k]
        if g0 <= 0.0 or g0 + 0.5 * H * gam0 <= 0.0 or g1 + H * min(gam1, 0.0) <= 0.0:
            return False
    for j in range(p):
        if consts[off[8] + j] <= 0.0:
            continue
        gam0 = 0.0
        gam1 = 0.0
        for k in range(n):
            hk = consts[o_h + k * c + m + j]
            gam0 += hk * saved[o_saved + n + k]
            gam1 += hk * state[n + k]
        stuck0 = abs(gam0) <= STICK_VELOCITY
        stuck1 = abs(gam1) <= STICK_VELOCITY
        if stuck0 != stuck1 or (not stuck0 and gam0 * gam1 < 0.0):
            return False
    return True


@njit(cache=True, error_model="numpy")
def _coarse_sample(coarse, off, dims, state, F, chi, row, work, iwork):
    """One step of the sample period with the coarse set, kept if :func:`_stays_open`,
    else undone. Not inlined: a second inlined copy of the step slows the fine loop down."""
    n, m, p = dims[0], dims[2], dims[3]
    ns = 2 * n + 3 * m + 1
    o_saved = 2 * n + 6 * (m + p)
    for i in range(ns):
        work[o_saved + i] = state[i]
    _step(coarse, off, dims, state, F, chi, row, work, iwork)
    if _stays_open(coarse, off, dims, state, work, o_saved):
        return True
    for i in range(ns):
        state[i] = work[o_saved + i]
    return False


@njit(cache=True, error_model="numpy", inline="always")
def _sample(fine, coarse, off, dims, state, F, chi, row, substeps, work, iwork):
    """One sample: ``substeps`` kernel steps of ``fine``, or, with a coarse set (compliant
    mode), one step of the sample period while the stops stay open (:func:`_coarse_sample`)."""
    if coarse.shape[0] > 0 and _coarse_sample(coarse, off, dims, state, F, chi, row, work, iwork):
        return
    for _ in range(substeps):
        _step(fine, off, dims, state, F, chi, row, work, iwork)


@njit(cache=True, error_model="numpy", inline="always")
def _split(consts, dims, off):
    """The fine constants and the coarse ones (empty without a coarse set)."""
    end = off[14]
    if dims[8] > 0:
        return consts[:end], consts[end:]
    return consts[:end], consts[end:end]


@njit(cache=True, error_model="numpy")
def advance(consts, dims, state, F, chi, nsamples, substeps, work, iwork):
    """``nsamples`` samples of ``substeps`` kernel steps (see :func:`_sample`) with F
    (shape (1, r)) and χ (shape (1, m)) held: one communication step of an FMU."""
    off = const_offsets(dims)
    fine, coarse = _split(consts, dims, off)
    for _ in range(nsamples):
        _sample(fine, coarse, off, dims, state, F, chi, 0, substeps, work, iwork)


@njit(cache=True, error_model="numpy")
def advance_outputs(consts, dims, state, F, chi, nsamples, substeps, work, iwork, out, chi_threshold):
    """:func:`advance`, then the FMU outputs at the new time into ``out`` (length ``2n + 3m``):
    ``q, u, g(q)``, then g_pre (switched mode) or the contact signal (geometric mode: the
    active set of the next step; compliant mode: ``g ≤ chi_threshold``), then the impact count."""
    off = const_offsets(dims)
    fine, coarse = _split(consts, dims, off)
    for _ in range(nsamples):
        _sample(fine, coarse, off, dims, state, F, chi, 0, substeps, work, iwork)
    n, m, p, mode = dims[0], dims[2], dims[3], dims[4]
    c = m + p
    for k in range(2 * n):
        out[k] = state[k]
    for i in range(m):
        g = consts[off[6] + i]
        for k in range(n):
            g += consts[off[3] + k * c + i] * state[k]
        out[2 * n + i] = g
        if mode == MODE_COMPLIANT:
            out[2 * n + m + i] = 1.0 if g <= chi_threshold else 0.0
        out[2 * n + 2 * m + i] = state[2 * n + 2 * m + i]
    if mode == MODE_SWITCHED:
        for i in range(m):
            out[2 * n + m + i] = state[2 * n + i]
    elif mode == MODE_GEOMETRIC:
        _active_set(consts, off, dims, state, chi, 0, out, 2 * n + m)


@njit(cache=True, error_model="numpy")
def fmu_offsets(dims):
    """Where :func:`advance_fmu` keeps its arrays in ``floats``: the offsets of F (r), χ (m),
    work, out (2n + 3m) and chi_threshold (1) after the state, and the total length."""
    n, r, m, p = dims[0], dims[1], dims[2], dims[3]
    o_f = 2 * n + 3 * m + 1
    o_chi = o_f + r
    o_work = o_chi + m
    o_out = o_work + 2 * n + 6 * (m + p) + 2 * n + 3 * m + 1
    o_thr = o_out + 2 * n + 3 * m
    return o_f, o_chi, o_work, o_out, o_thr, o_thr + 1


@njit(cache=True, error_model="numpy")
def advance_fmu(consts, ints, floats, nsamples):
    """:func:`advance_outputs` with its arrays packed in two, for the FMUs' doStep (a call
    from Python costs per argument): ``ints`` = dims (9), substeps, iwork; ``floats`` =
    state, F, χ, work, out, chi_threshold at the offsets of :func:`fmu_offsets`."""
    dims = ints[:9]
    r, m = dims[1], dims[2]
    o_f, o_chi, o_work, o_out, o_thr, _ = fmu_offsets(dims)
    advance_outputs(consts, dims, floats[:o_f], floats[o_f:o_chi].reshape((1, r)),
                    floats[o_chi:o_work].reshape((1, m)), nsamples, ints[9], floats[o_work:o_out], ints[10:],
                    floats[o_out:o_thr], floats[o_thr])


@njit(cache=True, error_model="numpy")
def run_record(consts, dims, state, F, chi, substeps, q_out, u_out, g_pre_out, impacts_out, closed_out,
               work, iwork):
    """Run a whole record: sample k of the outputs is the state at ``t_k``.

    Parameters
    ----------
    F : ndarray, shape (N, r)
        Inputs at the samples; ``F[k]`` is held over ``[t_k, t_{k+1}]`` (``F[N-1]`` is unused).
    chi : ndarray, shape (N, m)
        Switching signal at the samples (switched mode).
    substeps : int
        Kernel steps per sample (the fine set's h is the sample period / substeps; see :func:`_sample`).
    q_out, u_out : ndarray, shape (N, n)
    g_pre_out, impacts_out, closed_out : ndarray, shape (N, m)
        Held g_pre after the edge at t_k, impact count, and contacts closed at t_k
        (at the last sample no step is taken: its edge is counted, no jump is made).
    """
    N = F.shape[0]
    n, m = dims[0], dims[2]
    off = const_offsets(dims)
    fine, coarse = _split(consts, dims, off)
    for k in range(N):
        for i in range(n):
            q_out[k, i] = state[i]
            u_out[k, i] = state[n + i]
        if k == N - 1:
            _active_set(fine, off, dims, state, chi, k, closed_out[k], 0)
            for i in range(m):
                edge = closed_out[k, i] > 0.5 and state[2 * n + m + i] < 0.5
                g_pre_out[k, i] = state[2 * n + i]
                impacts_out[k, i] = state[2 * n + 2 * m + i] + (1.0 if edge else 0.0)
            break
        coarse_done = coarse.shape[0] > 0 and _coarse_sample(coarse, off, dims, state, F, chi, k, work, iwork)
        for s in range(1 if coarse_done else substeps):
            if not coarse_done:
                _step(fine, off, dims, state, F, chi, k, work, iwork)
            if s == 0:
                for i in range(m):
                    closed_out[k, i] = state[2 * n + m + i]
                    g_pre_out[k, i] = state[2 * n + i]
                    impacts_out[k, i] = state[2 * n + 2 * m + i]
