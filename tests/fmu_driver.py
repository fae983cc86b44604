"""A small fmpy driver for the built FMUs in the tests: value references resolved by name."""

from __future__ import annotations

import itertools
import shutil
import tempfile

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from syncobs.cosim import fmilog


_COUNTER = itertools.count()


class Driver:
    """One FMU instance under fmpy, with get/set by variable name."""

    def __init__(self, fmu_path, instance_name="instance", unzipdir=None):
        self.md = read_model_description(str(fmu_path))
        self._own_dir = unzipdir is None
        self.unzipdir = unzipdir or extract(str(fmu_path), tempfile.mkdtemp(prefix="fmu_"))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.instance_name = f"{instance_name}#{next(_COUNTER)}"
        self.messages = fmilog.messages_of(self.instance_name)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.instance_name)
        self.fmu.instantiate(loggingOn=True, callbacks=fmilog.CALLBACKS)

    def log_text(self):
        """Everything the FMU logged, one message a line."""
        return "\n".join(message for _, message in self.messages)

    def vr(self, name):
        return self.vars[name].valueReference

    def set(self, **values):
        for name, value in values.items():
            self.set_value(name, value)

    def set_value(self, name, value):
        v = self.vars[name]
        if v.type == "Real":
            self.fmu.setReal([v.valueReference], [float(value)])
        elif v.type == "Integer":
            self.fmu.setInteger([v.valueReference], [int(value)])
        elif v.type == "Enumeration":  # an item's name or its value
            items = {item.name: int(item.value) for item in v.declaredType.items}
            self.fmu.setInteger([v.valueReference], [items[value] if isinstance(value, str) else int(value)])
        elif v.type == "Boolean":
            self.fmu.setBoolean([v.valueReference], [bool(value)])
        else:
            self.fmu.setString([v.valueReference], [str(value)])

    def get(self, name):
        v = self.vars[name]
        if v.type == "Real":
            return self.fmu.getReal([v.valueReference])[0]
        if v.type in ("Integer", "Enumeration"):
            return self.fmu.getInteger([v.valueReference])[0]
        if v.type == "Boolean":
            return self.fmu.getBoolean([v.valueReference])[0]
        return self.fmu.getString([v.valueReference])[0]

    def get_many(self, names):
        return np.array([self.get(n) for n in names], dtype=float)

    def initialize(self, start_time=0.0, **params):
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.set(**params)
        self.fmu.exitInitializationMode()

    def step(self, t, dt):
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=dt)

    def close(self):
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()
            if self._own_dir:
                shutil.rmtree(self.unzipdir, ignore_errors=True)
