"""SyncObserver FMU: the synchronization observer of docs/design.md §3 (inputs F, chi; outputs q, u, g, g_pre, impacts)."""

from syncobs.fmi.slave import SyncobsSlave as Fmi2Slave


class SyncObserver(Fmi2Slave):
    model_name = "SyncObserver"
