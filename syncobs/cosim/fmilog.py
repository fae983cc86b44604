"""FMU log messages, routed per instance.

fmpy's native logger proxy formats the FMU's printf-style message but keeps only
the Python logger registered last, process-wide. So every instance here shares
one callbacks structure, made once and never freed, whose logger files each
message under its instance name.

Importing this module also registers :func:`syncobs.fmi.teardown.finalize_pythonfmu_libraries`
with :mod:`atexit`: a process that ran a pythonfmu FMU then exits without pythonfmu's
teardown releasing freed memory (see that module).
"""

from __future__ import annotations

import atexit
from ctypes import byref

from fmpy import calloc, free
from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

from ..fmi.teardown import finalize_pythonfmu_libraries

__all__ = ["CALLBACKS", "messages_of", "forget", "STATUS_NAMES", "logger3"]

STATUS_NAMES = ("ok", "warning", "discard", "error", "fatal", "pending")

_MESSAGES: dict[str, list[tuple[int, str]]] = {}
MAX_MESSAGES = 1000
"""Messages kept per instance; beyond that only warnings and worse are kept."""


def _route(env, name, status, category, message) -> None:
    key = name.decode("utf-8", "replace") if name else ""
    kept = _MESSAGES.setdefault(key, [])
    if len(kept) < MAX_MESSAGES or status >= 1:
        kept.append((int(status), message.decode("utf-8", "replace") if message else ""))


CALLBACKS = fmi2CallbackFunctions()
"""Pass as ``callbacks=`` to fmpy's ``instantiate``; messages land in :func:`messages_of`."""
CALLBACKS.logger = fmi2CallbackLoggerTYPE(_route)
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
addLoggerProxy(byref(CALLBACKS))
atexit.register(finalize_pythonfmu_libraries)


def messages_of(instance: str) -> list[tuple[int, str]]:
    """The (status, message) pairs logged so far by the instance of that name (a live list)."""
    return _MESSAGES.setdefault(instance, [])


def forget(instance: str) -> None:
    """Drop the messages of an instance."""
    _MESSAGES.pop(instance, None)


def logger3(instance: str):
    """The FMI 3.0 ``logMessage`` of an instance (fmpy's ``FMU3Slave.instantiate(logMessage=…)``, which keeps it):
    its messages land in :func:`messages_of`."""
    key = instance.encode()

    def log_message(env, status, category, message) -> None:
        _route(env, key, status, category, message)

    return log_message
