"""MeasurementReplay FMU: a measurement file of docs/design.md §8 played back (outputs F, chi, q, u)."""

from syncobs.fmi.slave import SyncobsSlave as Fmi2Slave


class MeasurementReplay(Fmi2Slave):
    model_name = "MeasurementReplay"
