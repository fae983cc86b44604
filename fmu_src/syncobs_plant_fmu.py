"""ImpactPlant FMU: the rigid or compliant plant of DESIGN §4 (input F; outputs q, u, g, chi)."""

from syncobs.fmi.interface import DEFAULT_STEP, plant_interface
from syncobs.fmi.runtime import PlantCore
from syncobs.fmi.slave import SyncobsSlave as Fmi2Slave
from syncobs.fmi.slave import load_resource_model


class ImpactPlant(Fmi2Slave):
    description = "Vibro-impact plant with rigid (Newton) or compliant (Kelvin-Voigt) stops and a contact sensor (syncobs)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.model = load_resource_model(self.resources)
        self.register_specs(plant_interface(self.model))
        for j in range(self.model.r):
            self.bind_input(f"F[{j + 1}]", "F", j)

    def make_core(self, values, start_time):
        return PlantCore(self.model, values, start_time)

    def default_step(self):
        return DEFAULT_STEP
