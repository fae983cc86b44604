"""SyncObserver FMU: the synchronization observer of DESIGN §3 (inputs F, chi; outputs q, u, g, g_pre, impacts)."""

from syncobs.fmi.interface import DEFAULT_STEP, observer_interface
from syncobs.fmi.runtime import ObserverCore
from syncobs.fmi.slave import SyncobsSlave as Fmi2Slave
from syncobs.fmi.slave import load_resource_model


class SyncObserver(Fmi2Slave):
    description = "Synchronization-based state observer using only collision time information (syncobs)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.model = load_resource_model(self.resources)
        self.register_specs(observer_interface(self.model))
        for j in range(self.model.r):
            self.bind_input(f"F[{j + 1}]", "F", j)
        for i in range(self.model.m):
            self.bind_input(f"chi[{i + 1}]", "chi", i)

    def make_core(self, values, start_time):
        return ObserverCore(self.model, values, start_time)

    def default_step(self):
        return DEFAULT_STEP
