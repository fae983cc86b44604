"""SyncObserver FMU: the synchronization observer of docs/design.md §3; its variables are its record's
(syncobs.fmi.interface.FMUS), its outputs those fmu_observer.c declares."""

from syncobs.fmi.slave import SyncobsSlave as Fmi2Slave


class SyncObserver(Fmi2Slave):
    model_name = "SyncObserver"
