"""MeasurementReplay FMU: a measurement file of docs/design.md §8 played back; its variables are its record's
(syncobs.fmi.interface.FMUS), its outputs those fmu_replay.c declares."""

from syncobs.fmi.slave import SyncobsSlave as Fmi2Slave


class MeasurementReplay(Fmi2Slave):
    model_name = "MeasurementReplay"
