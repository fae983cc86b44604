"""A bank of switched slaves: copies of one observer that differ only in their model matrices.

They share the inputs (F, χ and the collision inputs) and the settings of a template
:class:`~syncobs.mechanics.MoreauJean`, and are advanced record segment by record segment,
so that their matrices can be changed between segments while their states carry on
(the adaptive observer of DESIGN §11 runs its perturbed slaves this way).
"""

from __future__ import annotations

import ctypes
import weakref

import numpy as np

from .. import native
from ..exceptions import ShapeError
from .moreau import MoreauJean

__all__ = ["SlaveBank"]


def _free_all(handles: list) -> None:
    lib = native.lib()
    for handle in handles:
        if handle is not None:
            lib.so_integrator_free(handle)


class SlaveBank:
    """``S`` switched slaves with the settings of ``template`` and their own model matrices.

    Parameters
    ----------
    template : MoreauJean
        Switched mode; its step, jump, tolerance, solver and input hold are every slave's.
    matrices : sequence of dict
        Per slave, the model fields (``M`` … ``lambda_N``, as from
        :meth:`~syncobs.model.VibroImpactSystem.scaled_matrices`) with the template's shapes.
    q0, u0 : array_like, shape (n,), optional
        Every slave's initial state (zeros by default).
    """

    def __init__(self, template: MoreauJean, matrices, q0=None, u0=None) -> None:
        if template.mode != "switched":
            raise ShapeError("a slave bank is made of switched (observer) slaves")
        self.template = template
        self._native = template._native
        self._handles: list = []
        self._finalizer = weakref.finalize(self, _free_all, self._handles)
        for m in matrices:
            self._handles.append(self._native.new_handle(m))
        self.size = len(self._handles)
        self.states = [template.new_state(q0, u0) for _ in range(self.size)]

    def retune(self, index: int, matrices: dict[str, np.ndarray]) -> None:
        """Give slave ``index`` other model matrices; its state carries on."""
        handle = self._native.new_handle(matrices)
        old, self._handles[index] = self._handles[index], handle
        native.lib().so_integrator_free(old)

    def run(self, index: int, F, Fdot, chi, counts, t_collision, t0: float, out: dict[str, np.ndarray]) -> None:
        """Advance slave ``index`` over a segment of samples ``t0 + k h``, k = 0 … N−1 (the last one
        only recorded, not stepped: the next segment starts with it), writing ``out``'s rows.

        Parameters
        ----------
        F, Fdot : ndarray, shape (N, r), contiguous (``Fdot`` may be None)
        chi : ndarray, shape (N, m)
        counts, t_collision : ndarray, shape (N, m), or None
        out : dict
            Contiguous ``q``, ``u`` (N, n), ``g``, ``g_pre`` (N, m) float arrays, ``jumped``,
            ``closed`` (N, m) int8 and ``impacts`` (N, m) int64, as in :meth:`MoreauJean.run`.
        """
        lib = native.lib()
        ptr = native.pointer
        if lib.so_run_record(self._handles[index], ptr(self.states[index]), ptr(F), _opt(Fdot), ptr(chi),
                             _opt(counts), _opt(t_collision), float(t0), F.shape[0], ptr(out["q"]), ptr(out["u"]),
                             ptr(out["g"]), ptr(out["g_pre"]), ptr(out["jumped"], ctypes.c_int8),
                             ptr(out["impacts"], ctypes.c_int64), ptr(out["closed"], ctypes.c_int8), None, None):
            raise MemoryError("the native core could not allocate its scratch space")


def _opt(a):
    return None if a is None else native.pointer(a)
