"""ImpactPlant FMU: the rigid or compliant plant of docs/design.md §4; its variables are its record's
(syncobs.fmi.interface.FMUS), its outputs those fmu_plant.c declares."""

from syncobs.fmi.slave import SyncobsSlave as Fmi2Slave


class ImpactPlant(Fmi2Slave):
    model_name = "ImpactPlant"
