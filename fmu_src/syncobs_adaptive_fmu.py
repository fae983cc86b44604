"""AdaptiveSyncObserver FMU: the synchronization observer that adapts its model parameters from the
pre-impact gaps (docs/design.md §11); its variables are its record's (syncobs.fmi.interface.FMUS), its outputs
those fmu_adaptive.c declares."""

from syncobs.fmi.slave import SyncobsSlave as Fmi2Slave


class AdaptiveSyncObserver(Fmi2Slave):
    model_name = "AdaptiveSyncObserver"
