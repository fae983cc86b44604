"""MeasurementReplay FMU: a measurement file of DESIGN §8 played back (outputs F, chi, q, u)."""

from pathlib import Path

from syncobs.fmi.interface import replay_interface
from syncobs.fmi.runtime import ReplayCore
from syncobs.fmi.slave import SyncobsSlave as Fmi2Slave
from syncobs.fmi.slave import embedded_data_file, load_resource_model


class MeasurementReplay(Fmi2Slave):
    description = "Replay of a logged measurement (t, F, chi, q, u) at the communication points (syncobs)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.model = load_resource_model(self.resources)
        self.embedded = embedded_data_file(self.resources)
        self.register_specs(replay_interface(self.model.r, self.model.m, self.model.n))

    def make_core(self, values, start_time):
        path = values["file"] or self.embedded
        if not path:
            raise ValueError("no data file: set the parameter 'file' (none was embedded at build time)")
        return ReplayCore(Path(path), values["interpolation"], self.model.n, self.model.r, self.model.m,
                          start_time)
