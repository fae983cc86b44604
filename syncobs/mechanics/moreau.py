"""The Moreau–Jean midpoint integrator of docs/design.md §2 as a Python object over the native core.

:class:`MoreauJean` hands the system's raw matrices and its settings to the C core, which
checks them and computes everything constant once per system and step (``M̃⁻¹``, the
Delassus matrix, the jump projector), and owns the state the core advances. The plant,
the observer and the FMUs all use it.
"""

from __future__ import annotations

import ctypes
import weakref
from dataclasses import dataclass, field

import numpy as np

from .. import native
from ..native import tables as _tables  # noqa: F401 - native.tables, read below
from .._checks import as_chi, as_collision_inputs, as_native, as_samples
from ..exceptions import ParameterRangeError, ShapeError
from ..model import VibroImpactSystem
from ..trajectory import Trajectory, sample_times

__all__ = ["ContactSolverOptions", "MoreauJean", "OnsetGate", "INPUT_HOLDS", "CONTACT_STIFFNESS", "RUN_OUTPUTS"]

CONTACT_STIFFNESS = float(native.named("default")["contact_stiffness"])
"""The default stiffness k_c of the compliant stop, N/m (SO_CONTACT_STIFFNESS of syncobs.h: about 0.3 ms of
contact for the paper's mass 2)."""


@dataclass(frozen=True)
class ContactSolverOptions:
    """Settings of the per-step contact solver (projected Gauss–Seidel).

    Attributes
    ----------
    tol : float
        Relative tolerance ``‖ΔP‖ ≤ tol ‖P‖`` over a sweep (docs/design.md §2: 1e-12).
    alpha : float
        Relaxation in ``r = α / diag(G)``, in (0, 2).
    max_iter : int
        Sweeps before the step is counted as unconverged.
    """

    tol: float = 1e-12
    alpha: float = 1.0
    max_iter: int = 1000

    def __post_init__(self) -> None:
        for name in ("tol", "alpha", "max_iter"):  # the core's ranges (so_check_setting), the FMUs' check
            native.tables.check_setting("options", name, getattr(self, name))


RUN_OUTPUTS = ("q", "u", "g", "g_pre", "jumped", "impacts", "closed", "onset", "count", "rejected", "rejected_g",
               "gate", "synchronized")
"""What :meth:`MoreauJean.run` can record per sample, in the order of so_run_record_gated's outputs."""
_RUN_OUTPUT_TYPES = {"jumped": (np.int8, ctypes.c_int8), "impacts": (np.int64, ctypes.c_int64),
                     "closed": (np.int8, ctypes.c_int8), "synchronized": (np.int8, ctypes.c_int8)}
_FLOAT64 = (np.float64, ctypes.c_double)

_SWITCHED_OUTPUTS = ("g", "g_pre", "jumped", "impacts", "closed", "onset", "gate", "synchronized")
"""What :meth:`MoreauJean.simulate` reads of an observer's record (and the onset gate's rejected and rejected_g,
where the gate can act)."""
_PLANT_OUTPUTS = ("g", "impacts", "closed", "onset", "count")
"""What :meth:`MoreauJean.simulate` reads of a plant's record."""

INPUT_HOLDS = ("foh", "zoh")
"""How F enters a step (docs/design.md §2)."""


RECOMMENDED_GATE = 6.0
"""The onset gate to use where the contact signal can glitch (a multiple of the robust |g_pre| scale)."""


@dataclass(frozen=True)
class OnsetGate:
    """The observer's onset gate and synchronization signal (docs/design.md §3, implausible onsets).

    Per contact the core keeps a robust scale ``s`` of the accepted pre-impact gaps, an exponentially
    weighted mean ``s ← s + w (|g_pre| − s)`` (``w = max(1/n, 1/8)`` over the n-th accepted collision:
    a plain mean over the first eight). Once ``warmup`` collisions of the contact are accepted, an onset
    with ``|g_pre| > max(gate · s, floor)`` is rejected: no constraint closed, no jump, the contact kept
    open while its level stays closed, counted (``rejected``) with its g_pre. Four rejections in a row
    start the contact's warm-up again (a slave that lost the events takes them again).

    ``synchronized`` holds, per sample, whether every contact that has had onsets is warm, its ``s``
    within ``sync_multiple · floor`` and its weighted share of rejected onsets (weight 1/8) at most
    ``sync_rejected``; false before the first collision.

    The default rejects nothing (``gate = 0``): it keeps the statistics and the synchronization signal.
    Rejecting (:data:`RECOMMENDED_GATE`, 6) pays where the contact signal glitches (5–10 % false onsets cost
    ≤ 13 % of e_q instead of 50–130 %), and costs where the model is off: a slave that drifts meets real onsets
    beyond the gate and lets them go (on 4 twin draws of 50 whose K observer lost to the open-loop simulation,
    e_q 3.2–9.0 % gated against 2.4–7.5 % without).

    Attributes
    ----------
    gate : float
        Multiple of the robust scale beyond which an onset is rejected (≥ 0; 0 or inf: none rejected).
    floor : float
        The noise floor of g_pre, m: the gate is never below it (≥ 0).
    warmup : int
        Accepted collisions of a contact before its gate acts (≥ 0).
    sync_multiple : float
        ``synchronized`` needs the robust scale within this multiple of ``floor`` (≥ 0).
    sync_rejected : float
        ``synchronized`` needs at most this weighted share of onsets rejected, in [0, 1].
    """

    gate: float = 0.0
    floor: float = 2e-4
    warmup: int = 10
    sync_multiple: float = 2.0
    sync_rejected: float = 0.25

    def __post_init__(self) -> None:
        for name, value in self.options().items():  # the core's ranges (so_check_setting), the FMUs' check
            native.tables.check_setting("options", name, value)

    def options(self) -> dict[str, float]:
        """The core's option fields (syncobs.h SO_OPTION_FIELDS)."""
        return {"gate": float(self.gate), "gate_floor": float(self.floor), "gate_warmup": float(self.warmup),
                "sync_multiple": float(self.sync_multiple), "sync_rejected": float(self.sync_rejected)}


_NO_GATE = {"gate": 0.0, "gate_floor": 0.0, "gate_warmup": 0, "sync_multiple": 0.0, "sync_rejected": 0.0}


class _NativeIntegrator:
    """An ``so_integrator`` of the native core, freed with its owner."""

    def __init__(self, system: VibroImpactSystem, options: dict[str, float]) -> None:
        lib = native.lib()
        self.dims = native.dims_array(system.n, system.r, system.m, system.p)
        self.model_layout = native.Layout("model", self.dims)
        option_layout = native.Layout("options", self.dims)
        self.options = option_layout.new()
        for name, view in option_layout.views(self.options).items():
            view[:] = options[name]
        self.model = model = self.model_layout.new()   # the raw model block, as the core took it
        for name, view in self.model_layout.views(model).items():
            view[:] = np.ravel(getattr(system, name))
        err = ctypes.create_string_buffer(512)
        handle = lib.so_integrator_new(native.pointer(self.dims, ctypes.c_int32), native.pointer(model),
                                       native.pointer(self.options), err, len(err))
        if not handle:
            raise ParameterRangeError(f"{system.name}: {err.value.decode()}")
        self.handle = ctypes.c_void_p(handle)
        self._finalizer = weakref.finalize(self, lib.so_integrator_free, self.handle)
        info_layout = native.Layout("info", self.dims)
        info = info_layout.new()
        lib.so_integrator_info(self.handle, native.pointer(info))
        self.info = {name: float(v[0]) for name, v in info_layout.views(info).items()}
        self.state_layout = native.Layout("state", self.dims)
        self.work_bytes = int(lib.so_work_bytes(native.pointer(self.dims, ctypes.c_int32)))


@dataclass(frozen=True, eq=False)
class MoreauJean:
    """Moreau–Jean midpoint scheme (θ = ½) for a :class:`VibroImpactSystem`.

    .. math::

        q_M = q_k + \\tfrac{h}{2} u_k, \\quad
        M (u_{k+1} - u_k) = h \\big(B F_k - C \\tfrac{u_k + u_{k+1}}{2} - K q_M\\big)
        + W_A P_A + W_T P_T, \\quad q_{k+1} = q_M + \\tfrac{h}{2} u_{k+1}

    The damping acts at the midpoint velocity (docs/design.md §2): second order between impacts and an
    exact discrete dissipation inequality, at no extra cost.

    Parameters
    ----------
    system : VibroImpactSystem
    h : float
        Kernel step, s. With ``substeps`` > 1 this is the sample period and the
        kernel runs at ``h / substeps``.
    mode : {"geometric", "switched", "compliant"}
        How the active set is found: from ``g(q_M) ≤ 0`` (rigid plant), from the
        input χ (observer), or none with a Kelvin–Voigt force (compliant plant).
    jump : {"K", "M", "none"}
        Position jump at rising edges of χ (switched mode only).
    jump_tolerance : float or array_like of shape (m,) or None
        δ of docs/design.md §3, m. ``None``: ``δ_i = h |γ_i(u⁻)|``; a number: that fixed δ.
    jump_tolerance_auto : bool or None
        Add ``h |γ_i(u⁻)|`` to the fixed δ; default: only when ``jump_tolerance`` is None.
    contact_stiffness : float
        Kelvin–Voigt stiffness k_c of the compliant stop, N/m.
    substeps : int
        Kernel steps per sample.
    adaptive : bool
        Compliant mode with sub-steps: take a sample in one step of h while every
        stop stays open (it does not close within the sample or the next at the
        velocity it ends with), and sub-step only near contact.
    input_hold : {"foh", "zoh"}
        F over a step: ``"foh"`` (default) the force at the step's midpoint, ``½ (F_k + F_{k+1})``
        offline (second order between impacts; an FMU gets it from the input derivative the master
        passes); ``"zoh"`` F_k held (first order).
    solver : ContactSolverOptions
    locate_impacts : bool
        Geometric mode: an impact is located inside its step, at the instant t_c where the free partial
        step reaches ``g_i = 0``, and applied there (partial step to t_c, Newton's law at t_c, partial step
        on), the way the observer applies a time-stamped collision (docs/design.md §3). Default False: the plain
        Moreau–Jean step with the contact closed.
    stamp_latency : int
        Switched mode: how many samples late a time stamp may come and still be applied (the observer
        takes the samples since its impact again, in 0 … 64; docs/design.md §3). A later stamp is counted in
        ``stamps_dropped``. The same bound is the window in which a level edge, a counter rise and a
        stamp are merged into one collision.
    onset_gate : OnsetGate or None
        Switched mode: the onset gate and the synchronization signal (docs/design.md §3); None (default): no onset
        is rejected and ``synchronized`` stays false.
    """

    system: VibroImpactSystem
    h: float
    mode: str = "geometric"
    jump: str = "K"
    jump_tolerance: float | np.ndarray | None = None
    jump_tolerance_auto: bool | None = None
    contact_stiffness: float = CONTACT_STIFFNESS
    substeps: int = 1
    adaptive: bool = True
    solver: ContactSolverOptions = field(default_factory=ContactSolverOptions)
    input_hold: str = "foh"
    locate_impacts: bool = False
    stamp_latency: int = 20
    onset_gate: OnsetGate | None = None
    jump_metric: str = field(init=False)
    _native: _NativeIntegrator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # the names are Python's; the ranges of the numbers are the core's so_check_settings (the FMUs' check)
        h = float(self.h)
        modes, jumps = native.named("mode"), native.named("jump")
        if self.mode not in modes:
            raise ParameterRangeError(f"mode {self.mode!r} is not one of {', '.join(modes)}")
        if self.jump not in jumps:
            raise ParameterRangeError(f"jump {self.jump!r} is not one of {', '.join(jumps)}")
        if self.input_hold not in INPUT_HOLDS:
            raise ParameterRangeError(f"input_hold {self.input_hold!r} is not one of {', '.join(INPUT_HOLDS)}")
        m = self.system.m
        delta = np.broadcast_to(np.asarray(0.0 if self.jump_tolerance is None else self.jump_tolerance,
                                           dtype=float), (m,)).copy()
        auto = self.jump_tolerance is None if self.jump_tolerance_auto is None else bool(self.jump_tolerance_auto)
        opts = self.solver
        integ = _NativeIntegrator(self.system, {
            "h": h, "mode": modes[self.mode], "jump": jumps[self.jump], "jump_tolerance": delta,
            "jump_tolerance_auto": float(auto), "contact_stiffness": float(self.contact_stiffness),
            "substeps": float(self.substeps), "adaptive": float(bool(self.adaptive)), "tol": opts.tol,
            "alpha": opts.alpha, "max_iter": opts.max_iter, "locate_impacts": float(bool(self.locate_impacts)),
            "stamp_latency": float(self.stamp_latency),
            **(self.onset_gate.options() if self.onset_gate is not None else _NO_GATE),
        })
        object.__setattr__(self, "h", h)
        object.__setattr__(self, "substeps", int(self.substeps))
        object.__setattr__(self, "stamp_latency", int(self.stamp_latency))
        object.__setattr__(self, "_native", integ)
        object.__setattr__(self, "jump_metric", {v: k for k, v in jumps.items()}[int(integ.info["jump_metric"])])

    def __reduce__(self):
        return (_rebuild, (self.system, self.h, self.mode, self.jump, self.jump_tolerance, self.jump_tolerance_auto,
                           self.contact_stiffness, self.substeps, self.adaptive, self.solver, self.input_hold,
                           self.locate_impacts, self.stamp_latency, self.onset_gate))

    @property
    def kernel_step(self) -> float:
        """The step the kernel takes, ``h / substeps``, s."""
        return self._native.info["kernel_step"]

    # -- state ---------------------------------------------------------------
    def new_state(self, q0=None, u0=None) -> np.ndarray:
        """A state block of the core at ``(q0, u0)`` (zeros by default), no contact closed yet."""
        n = self.system.n
        layout = self._native.state_layout
        state = layout.new()
        layout.view(state, "q")[:] = self._vector("q0", q0, n)
        layout.view(state, "u")[:] = self._vector("u0", u0, n)
        layout.view(state, "onset_time")[:] = -1.0  # no onset yet
        layout.view(state, "count_seen")[:] = -1.0  # no counter value yet
        layout.view(state, "stamp_time")[:] = -1.0  # no time stamp yet
        return state

    def new_work(self) -> np.ndarray:
        """Scratch space for :meth:`advance` (one per caller)."""
        return np.zeros(self._native.work_bytes, dtype=np.uint8)

    @staticmethod
    def _vector(name: str, value, length: int) -> np.ndarray:
        if value is None:
            return np.zeros(length)
        a = np.asarray(value)
        if a.size != length:
            raise ShapeError(f"{name} has {a.size} entries, expected {length}")
        a = as_native(name, a.reshape(-1), (length,))
        if not np.all(np.isfinite(a)):
            raise ShapeError(f"{name} has non-finite entries")
        return a

    def split_state(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Named views into a state block (``SO_STATE_FIELDS`` of syncobs.h): q, u, g_pre, jumped,
        chi_prev, impacts, unconverged."""
        return self._native.state_layout.views(state)

    def project(self, q, contacts) -> np.ndarray:
        """The observer's position jump alone: ``q − X⁻¹W_J (W_Jᵀ X⁻¹ W_J)⁻¹ g_J(q)``.

        Parameters
        ----------
        q : array_like, shape (n,)
        contacts : sequence of int
            The contacts J to close (0-based).

        Returns
        -------
        ndarray, shape (n,)
            The projection of q onto ``{g_J = 0}`` in the metric of :attr:`jump_metric` (K or M).
        """
        if self.jump == "none":
            raise ParameterRangeError("jump 'none' has no projection")
        contacts = as_native("contacts", np.asarray(contacts).reshape(-1), ("c",), np.int32)
        if contacts.size == 0 or np.any((contacts < 0) | (contacts >= self.system.m)) \
                or np.unique(contacts).size != contacts.size:
            raise ShapeError(f"contacts {contacts.tolist()} must be distinct indices in 0…{self.system.m - 1}")
        out = self._vector("q", q, self.system.n).copy()
        if native.lib().so_project(self._native.handle, native.pointer(out), native.pointer(contacts, ctypes.c_int32),
                                   contacts.size) != native.status("ok"):
            raise ShapeError(f"the contacts {contacts.tolist()} cannot be closed together")
        return out

    # -- running -------------------------------------------------------------
    def advance(self, state: np.ndarray, F: np.ndarray, chi: np.ndarray, work: np.ndarray, nsamples: int = 1,
                Fdot: np.ndarray | None = None, counts: np.ndarray | None = None,
                stamps: np.ndarray | None = None) -> None:
        """``nsamples`` samples (``substeps`` kernel steps each) with F (r values) and χ (m values)
        held, in place on ``state``; ``work`` from :meth:`new_work`. ``Fdot`` (r): dF/dt over the
        samples (the steps then use F at their midpoints); ``counts`` (m): the collision counters;
        ``stamps`` (m): the time of each contact's latest onset relative to this sample's t (NaN: none)."""
        r, m = self.system.r, self.system.m
        state = self._state(state)
        work = as_native("work", work, ("bytes",), np.uint8, in_place=True)
        if work.nbytes < self._native.work_bytes:
            raise ShapeError(f"work has {work.nbytes} bytes, expected {self._native.work_bytes} (from new_work())")
        if int(nsamples) != nsamples or nsamples < 0:
            raise ParameterRangeError(f"nsamples = {nsamples} must be an integer ≥ 0")
        F = as_native("F", np.atleast_1d(F), (r,), finite=True)
        chi = as_native("chi", np.atleast_1d(chi), (m,), finite=True)
        extra = [None if a is None else as_native(name, np.atleast_1d(a), (size,))
                 for name, a, size in (("Fdot", Fdot, r), ("counts", counts, m), ("stamps", stamps, m))]
        native.lib().so_advance(self._native.handle, native.pointer(state), native.pointer(F),
                                _optional(extra[0]), native.pointer(chi), _optional(extra[1]), _optional(extra[2]),
                                int(nsamples), work.ctypes.data)

    def _state(self, state) -> np.ndarray:
        """A state block of this integrator (from :meth:`new_state`), which the core advances in place."""
        return as_native("state", state, (self._native.state_layout.size,), in_place=True)

    def run(self, state: np.ndarray, F: np.ndarray, chi: np.ndarray, Fdot: np.ndarray | None = None,
            counts: np.ndarray | None = None, t_collision: np.ndarray | None = None,
            t0: float = 0.0, outputs=None) -> dict[str, np.ndarray]:
        """Run a whole record from ``state`` (advanced in place).

        Parameters
        ----------
        state : ndarray
            From :meth:`new_state`.
        F : ndarray, shape (N, r)
            Inputs at the samples, N.
        chi : ndarray, shape (N, m)
            Switching signal at the samples (switched mode; ignored otherwise).
        Fdot : ndarray, shape (N, r), optional
            dF/dt over each sample (None: F held).
        counts : ndarray, shape (N, m), optional
            Collision counters (a rise is a collision even without a closed χ sample).
        t_collision : ndarray, shape (N, m), optional
            Time of each contact's latest onset, s (negative: none), at ``t_k = t0 + k h``.
        t0 : float
            Time of the first sample, s.
        outputs : iterable of str, optional
            The outputs to record, names of :data:`RUN_OUTPUTS` (``q`` and ``u`` always are); default: all.
            Each output costs its memory, written once per sample: a caller records what it reads.

        Returns
        -------
        dict
            ``q``, ``u`` (N, n); ``g``, ``g_pre`` (NaN before the first collision) (N, m); ``jumped``,
            ``closed`` (int8) and ``impacts`` (int64) (N, m); ``onset`` and ``count`` (N, m), at t_k before
            its sample: the time of each contact's latest onset (a plant's impact, an observer's applied
            collision) since the start (−1 before one), s, and the onsets so far; the onset gate's
            ``rejected`` (onsets rejected so far), ``rejected_g`` (the g_pre of the latest, NaN before one),
            ``gate`` (the gate in force, m; inf while it does not act) (N, m) and ``synchronized`` (N,), int8,
            after the sample's collisions. Only those of ``outputs``.

        Raises
        ------
        ShapeError
            An array of another shape than above (F, chi, Fdot, counts, t_collision), none with fewer
            than one sample, or a non-finite F, chi, Fdot or counts; chi not 0/1.
        NativeArrayError
            A state that is not this integrator's float64 block (it is advanced in place), or an element
            type that does not convert losslessly to float64.
        ParameterRangeError
            An output not in :data:`RUN_OUTPUTS`.
        """
        if outputs is None:
            outputs = RUN_OUTPUTS
        else:
            outputs = tuple(outputs)
            unknown = sorted(set(outputs) - set(RUN_OUTPUTS))
            if unknown:
                raise ParameterRangeError(f"outputs {', '.join(map(repr, unknown))}: not among "
                                          f"{', '.join(RUN_OUTPUTS)}")
        sysm = self.system
        state = self._state(state)
        F = as_samples("F", F, sysm.r)
        N = F.shape[0]
        chi = as_chi(chi, sysm.m, N)
        Fdot = None if Fdot is None else as_samples("Fdot", Fdot, sysm.r, N)
        counts = None if counts is None else as_samples("counts", counts, sysm.m, N)
        t_collision = None if t_collision is None else as_native("t_collision", t_collision, (N, sysm.m))
        return self._run(state, F, chi, Fdot, counts, t_collision, t0, outputs)

    def _run(self, state, F, chi, Fdot, counts, t_collision, t0, outputs=RUN_OUTPUTS) -> dict[str, np.ndarray]:
        """:meth:`run` with its arguments checked (``outputs`` names of :data:`RUN_OUTPUTS`)."""
        N = F.shape[0]
        n, m = self.system.n, self.system.m
        wanted = {"q", "u", *outputs}
        out = {name: np.empty((N, n) if name in ("q", "u") else (N,) if name == "synchronized" else (N, m),
                              dtype=_RUN_OUTPUT_TYPES.get(name, _FLOAT64)[0])
               for name in RUN_OUTPUTS if name in wanted}
        pointers = [native.pointer(out[name], _RUN_OUTPUT_TYPES.get(name, _FLOAT64)[1]) if name in out else None
                    for name in RUN_OUTPUTS]
        if native.lib().so_run_record_gated(self._native.handle, native.pointer(state), native.pointer(F),
                                            _optional(Fdot), native.pointer(chi), _optional(counts),
                                            _optional(t_collision), float(t0), N, *pointers) != native.status("ok"):
            raise MemoryError("the native core could not allocate its scratch space")
        return out

    def force_rates(self, F: np.ndarray) -> np.ndarray | None:
        """dF/dt over each sample for :attr:`input_hold`: ``(F_{k+1} − F_k) / h`` ("foh"; 0 at the last
        sample), or None ("zoh")."""
        if self.input_hold == "zoh":
            return None
        rates = np.zeros_like(F)
        rates[:-1] = (F[1:] - F[:-1]) / self.h
        return rates

    def simulate(self, F, chi=None, q0=None, u0=None, t0: float = 0.0, label: str = "", collisions=None,
                 t_collision=None) -> Trajectory:
        """Run a record from ``(q0, u0)`` at ``t0`` and return it as a :class:`Trajectory`.

        Parameters
        ----------
        F : array_like, shape (N,) or (N, r)
            Inputs at the samples ``t_k = t0 + k h``, N (over a step: :attr:`input_hold`).
        chi : array_like, shape (N, m) or (N,), optional
            Switching signal, 0/1 (switched mode; required there).
        q0, u0 : array_like, shape (n,), optional
            Initial state (zeros by default).
        collisions : array_like, shape (N, m), optional
            Switched mode: a counter of contact onsets (a DAQ counter channel); a rise is a collision
            even if χ was never sampled closed.
        t_collision : array_like, shape (N, m), optional
            With ``collisions``: the time of the latest onset, s; the impact is then placed inside the
            sample it happened in (docs/design.md §3).
        """
        sysm = self.system
        F = as_samples("F", F, sysm.r)
        N = F.shape[0]
        if chi is None:
            if self.mode == "switched":
                raise ShapeError("the switched mode needs the contact signal chi")
            chi = np.zeros((N, sysm.m))
        else:
            chi = as_chi(chi, sysm.m, N)
        t = sample_times(N, self.h, t0)
        counts, tc = as_collision_inputs(collisions, t_collision, sysm.m, N)
        state = self.new_state(q0, u0)
        rates = self.force_rates(F)
        switched = self.mode == "switched"
        if not switched:
            out = self._run(state, F, chi, rates, counts, tc, t0, _PLANT_OUTPUTS)
        elif self.onset_gate is not None and self.onset_gate.gate > 0.0:
            out = self._run(state, F, chi, rates, counts, tc, t0, _SWITCHED_OUTPUTS + ("rejected", "rejected_g"))
        else:
            # without a gate only a NaN g_pre is rejected: the record is taken again with the rejections' columns
            out = self._run(state, F, chi, rates, counts, tc, t0, _SWITCHED_OUTPUTS)
            if self.split_state(state)["rejected"].any():
                state = self.new_state(q0, u0)
                out = self._run(state, F, chi, rates, counts, tc, t0, _SWITCHED_OUTPUTS + ("rejected", "rejected_g"))
        return Trajectory(
            t=t,
            q=out["q"],
            u=out["u"],
            g=out["g"],
            chi=out["closed"],
            F=F,
            g_pre=out["g_pre"] if switched else None,
            impacts=out["impacts"],
            collisions=self._collisions(out["impacts"], out["g_pre"], out["jumped"], out["onset"], t0)
            if switched else None,
            t_impact=None if switched else np.where(out["onset"] >= 0.0, t0 + out["onset"], np.nan),
            onsets=None if switched else out["count"].astype(np.int64),
            unconverged_steps=int(self.split_state(state)["unconverged"][0]),
            stamps_dropped=self.split_state(state)["stamps_dropped"].astype(np.int64) if switched else None,
            rejected=self.split_state(state)["rejected"].astype(np.int64) if switched else None,
            rejections=_rejections(out.get("rejected"), out.get("rejected_g"), out["gate"], t0, self.h)
            if switched else None,
            synchronized=out["synchronized"].view(bool) if switched else None,
            gate=out["gate"] if switched else None,
            label=label,
        )

    def _collisions(self, impacts, g_pre, jumped, onset, t0) -> np.ndarray:
        """One row per collision applied before the last sample (the samples where the count rose): k, contact,
        t (t_k), t_c (the instant it was applied at: t_k, or inside a sample for a time-stamped one), located
        (t_c from a time stamp), g_pre, jumped. A collision first applied at t_k and placed by its stamp up to
        ``stamp_latency`` samples later is described as placed: t_c, g_pre and jumped as the record holds them
        then (before the contact's next collision). ``onset`` None (not recorded): t_c NaN, located False."""
        N = impacts.shape[0]
        ks, contacts = np.nonzero(_rises(impacts))
        keep = ks < N - 1
        ks, contacts = ks[keep], contacts[keep]
        order = np.lexsort((ks, contacts))
        ks, contacts = ks[order], contacts[order]
        following = np.full(ks.size, N - 1)
        same = contacts[1:] == contacts[:-1]
        following[:-1][same] = ks[1:][same]
        settled = np.minimum(np.minimum(following, ks + self.stamp_latency + 2), N - 1)
        rows = np.zeros(ks.size, dtype=[("k", np.int64), ("contact", np.int64), ("t", float), ("t_c", float),
                                        ("located", bool), ("g_pre", float), ("jumped", bool)])
        rows["k"], rows["contact"] = ks, contacts
        rows["t"] = t0 + ks * self.h
        if onset is None:
            rows["t_c"] = np.nan
        else:
            since = onset[settled, contacts]
            rows["t_c"] = t0 + since
            rows["located"] = np.abs(since - ks * self.h) > 1e-9 * self.h
        rows["g_pre"] = g_pre[settled - 1, contacts]
        rows["jumped"] = jumped[settled - 1, contacts] != 0
        return rows[np.lexsort((rows["contact"], rows["k"]))]


def _rejections(rejected, rejected_g, gate, t0: float, h: float) -> np.ndarray:
    """One row per onset the gate rejected (the samples where the count rose): k, contact, t (t_k), g_pre (the
    predicted gap, m) and gate (the gate it exceeded, m: the gate in force before that sample). ``rejected`` None
    (not recorded: none was rejected): no rows."""
    if rejected is None:
        ks = contacts = np.zeros(0, dtype=np.intp)
    else:
        ks, contacts = np.nonzero(_rises(rejected))
    rows = np.zeros(ks.size, dtype=[("k", np.int64), ("contact", np.int64), ("t", float), ("g_pre", float),
                                    ("gate", float)])
    rows["k"], rows["contact"], rows["t"] = ks, contacts, t0 + ks * h
    if ks.size:
        rows["g_pre"] = rejected_g[ks, contacts]
        rows["gate"] = np.where(ks > 0, gate[np.maximum(ks - 1, 0), contacts], np.inf)
    return rows


def _rises(counts: np.ndarray) -> np.ndarray:
    """Where a count (N, m) rose: sample 0 against 0, sample k against sample k − 1 (bool, N × m)."""
    rose = np.empty(counts.shape, dtype=bool)
    np.greater(counts[:1], 0, out=rose[:1])
    np.greater(counts[1:], counts[:-1], out=rose[1:])
    return rose


def _optional(a: np.ndarray | None):
    return None if a is None else native.pointer(a)


def _rebuild(*args) -> MoreauJean:
    return MoreauJean(*args)
