"""pythonfmu 0.7's wrapper libraries torn down before the process exits.

The wrapper keeps the interpreter's state in a global ``std::shared_ptr<PyState>``. At
``exit()``, glibc runs the C++ exit handlers first (``__run_exit_handlers``: the shared_ptr's
destructor releases the PyState, freeing its control block, without clearing the pointer),
then the libraries' destructors (``_dl_fini``: the wrapper's ``onLibraryUnload`` calls
``finalizePythonInterpreter()``, ``pyState = nullptr``, which releases the freed control block
a second time: an atomic decrement in freed heap memory). Depending on what the allocator put
there, nothing shows, or glibc aborts (``corrupted double-linked list``, ``free(): corrupted
unsorted chunks``). ``dlclose`` runs the two in the right order, but the first pythonfmu
wrapper a process loads is never unloaded: it defines the ``STB_GNU_UNIQUE`` symbols of
libstdc++'s templates, which makes glibc mark it NODELETE.

:func:`finalize_pythonfmu_libraries` calls ``finalizePythonInterpreter()`` of every loaded
wrapper while the process is intact: the pointer is cleared, the PyState released once, and
the late ``onLibraryUnload`` finds it empty. In a Python host (fmpy) the wrapper did not start
the interpreter and does not finalize it; the call only releases the PyState. Registered with
:mod:`atexit` by :mod:`syncobs.cosim.fmilog` (every host of FMUs in syncobs imports it); Linux
only (on Windows ``DllMain`` runs before the DLL's destructors, and pythonfmu has no macOS port).
"""

from __future__ import annotations

import _ctypes
import ctypes
import os
import sys

from ..native.declarations import declare, typed

__all__ = ["FINALIZER", "finalize_pythonfmu_libraries", "loaded_pythonfmu_libraries"]

FINALIZER = "finalizePythonInterpreter"
"""The extern "C" function of the pythonfmu wrapper that releases its interpreter state."""


class _DlPhdrInfo(ctypes.Structure):
    """The leading fields of ``struct dl_phdr_info`` (<link.h>): load address and ``l_name``."""

    _fields_ = [("dlpi_addr", ctypes.c_void_p), ("dlpi_name", ctypes.c_char_p)]


class _DlInfo(ctypes.Structure):
    """``Dl_info`` (<dlfcn.h>), filled by ``dladdr``."""

    _fields_ = [("dli_fname", ctypes.c_char_p), ("dli_fbase", ctypes.c_void_p),
                ("dli_sname", ctypes.c_char_p), ("dli_saddr", ctypes.c_void_p)]


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(_DlPhdrInfo), ctypes.c_size_t, ctypes.c_void_p)
"""The callback of ``dl_iterate_phdr``: ``int callback(struct dl_phdr_info *info, size_t size, void *data)``."""


@declare
def dl_iterate_phdr(callback: _CALLBACK, data: ctypes.c_void_p) -> ctypes.c_int: ...
@declare
def dladdr(addr: ctypes.c_void_p, info: ctypes.POINTER(_DlInfo)) -> ctypes.c_int: ...
@declare
def finalizePythonInterpreter() -> None: ...


def _loaded_object_names() -> list[bytes]:
    """The names (as passed to ``dlopen``) of the shared objects loaded in this process."""
    libc = ctypes.CDLL(None)
    names: list[bytes] = []

    def collect(info, size, data):
        name = info.contents.dlpi_name
        if name:
            names.append(name)
        return 0

    typed(libc, dl_iterate_phdr)(_CALLBACK(collect), None)
    return names


def _own_finalizer(name: bytes):
    """``(handle, finalizer)`` of the loaded object ``name`` if it defines the finalizer itself
    (not through a dependency), else ``None``. The handle is a reference taken with
    ``RTLD_NOLOAD`` (nothing is loaded), to be released with ``dlclose``."""
    try:
        lib = ctypes.CDLL(name.decode("utf-8", "surrogateescape"), mode=os.RTLD_NOW | os.RTLD_NOLOAD)
    except OSError:
        return None
    try:
        fn = typed(lib, finalizePythonInterpreter)
    except AttributeError:
        _ctypes.dlclose(lib._handle)
        return None
    info = _DlInfo()
    libc = ctypes.CDLL(None)
    if not typed(libc, dladdr)(ctypes.cast(fn, ctypes.c_void_p), ctypes.byref(info)) or info.dli_fname != name:
        _ctypes.dlclose(lib._handle)
        return None
    return lib._handle, fn


def _wrappers():
    """``(name, handle, finalizer)`` of each loaded pythonfmu wrapper; release each handle."""
    for name in _loaded_object_names():
        own = _own_finalizer(name)
        if own is not None:
            yield (name.decode("utf-8", "surrogateescape"), *own)


def loaded_pythonfmu_libraries() -> list[str]:
    """The loaded shared objects that define ``finalizePythonInterpreter`` (pythonfmu wrappers)."""
    if not sys.platform.startswith("linux"):
        return []
    found = []
    for name, handle, _ in _wrappers():
        _ctypes.dlclose(handle)
        found.append(name)
    return found


def finalize_pythonfmu_libraries() -> int:
    """Call ``finalizePythonInterpreter()`` of every loaded pythonfmu wrapper library.

    Call it after the last ``fmi2FreeInstance`` of those libraries (at exit); an instance
    created afterwards starts a new state, which the exit would again tear down in the wrong
    order. Returns the number of libraries finalized (0 off Linux).
    """
    if not sys.platform.startswith("linux"):
        return 0
    count = 0
    for _, handle, finalize in _wrappers():
        finalize()
        _ctypes.dlclose(handle)
        count += 1
    return count
