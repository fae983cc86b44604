"""ImpactPlant FMU: the rigid or compliant plant of docs/design.md §4 (input F; outputs q, u, g, chi)."""

from syncobs.fmi.slave import SyncobsSlave as Fmi2Slave


class ImpactPlant(Fmi2Slave):
    model_name = "ImpactPlant"
