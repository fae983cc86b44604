"""Helpers shared by the tests (importable as ``helpers``: tests/ is on sys.path under pytest)."""

import os
import shutil
import subprocess

import numpy as np

from syncobs import ModulatedExcitation

H_PAPER = 5e-5
"""20 kHz, the paper's sampling rate."""


def excitation_record(duration: float, h: float = H_PAPER, seed: int = 1) -> np.ndarray:
    """The §5 excitation sampled at t_k = k h, shape (N,)."""
    n = int(round(duration / h)) + 1
    return ModulatedExcitation(duration, seed=seed).force(np.arange(n) * h)


def run_shipped(name: str, folder, stop: float, native: bool = False):
    """Run a shipped scenario to ``folder/<name>.mcap`` with ``folder`` as the working directory
    (its measurement stage writes under runs/ there); returns the log's path."""
    import os
    from pathlib import Path

    from syncobs.cosim import load_scenario, run_scenario

    folder = Path(folder)
    old = os.getcwd()
    os.chdir(folder)
    try:
        scenario = load_scenario(name).with_stop(stop).with_output(folder / f"{name}.mcap").with_native(native)
        result = run_scenario(scenario, force=True)
    finally:
        os.chdir(old)
    assert result.ok, result.reason
    return folder / f"{name}.mcap"


def force_rates(F: np.ndarray, h: float) -> np.ndarray:
    """(F_{k+1} − F_k) / h per sample, 0 at the last: the F_rate an FMU gets for input_hold "foh"."""
    F = np.asarray(F, dtype=float).reshape(len(F), -1)
    rates = np.zeros_like(F)
    rates[:-1] = (F[1:] - F[:-1]) / h
    return rates


def replay_doc(tmp_path, data, **changes) -> dict:
    """A scenario document: the native MeasurementReplay of ``data`` feeding a SyncObserver (F, chi) for
    0.01 s at 20 kHz, its log in ``tmp_path``; ``changes`` replace top-level keys."""
    doc = {"name": "replayed", "step": H_PAPER, "stop": 0.01, "output": str(tmp_path / "run.mcap"), "native": True,
           "instances": {"replay": {"fmu": "MeasurementReplay", "parameters": {"file": str(data)}},
                         "observer": {"fmu": "SyncObserver"}},
           "connections": ["replay.F -> observer.F", "replay.chi -> observer.chi"]}
    doc.update(changes)
    return doc


def unhealthy_replay(folder, duration: float = 8.0, stamp_lag: int = 5, clean: bool = False) -> dict:
    """A scenario document whose observer (gate 6, stamp_latency 2) meets every health event: a twin record whose
    χ after 5/8 of it comes from a third of the record later (events that no longer fit: onsets rejected,
    synchronization lost), its time stamps ``stamp_lag`` samples late (dropped); ``clean``: the record as measured
    (the observer ends synchronized). The measurement ``folder/<name>.csv``, the log ``folder/<name>.mcap``."""
    import dataclasses

    from syncobs import TwinExperiment, write_csv

    name = "clean" if clean else "unhealthy"
    exp = TwinExperiment(duration=duration)
    _, meas = exp.measure()
    if not clean:
        chi = np.array(meas.chi)
        n = len(meas.t)
        cut = n // 2 + n // 8
        chi[cut:] = np.roll(np.asarray(meas.chi), n // 3, axis=0)[cut:]
        stamps = np.asarray(meas.t_collision)
        late = np.vstack([np.full((stamp_lag, stamps.shape[1]), -1.0), stamps[:-stamp_lag]])
        meas = dataclasses.replace(meas, chi=chi, t_collision=late)
    write_csv(meas, folder / f"{name}.csv")
    doc = replay_doc(folder, folder / f"{name}.csv", name=name, stop=float(meas.t[-1]), step=exp.h,
                     output=str(folder / f"{name}.mcap"), compare={"measurement": "replay", "estimates": ["observer"]})
    doc["instances"]["observer"]["parameters"] = {"gate": 6.0, "stamp_latency": 2}
    doc["connections"] = doc["connections"] + ["replay.t_collision -> observer.t_collision"]
    return doc


def scenario_toml(doc: dict) -> str:
    """A scenario document of :func:`replay_doc` as TOML text (strings, numbers, Booleans, lists of strings and
    the tables of instances and compare)."""
    import json

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return "{" + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + "}"

    lines = [f"{k} = {value(v)}" for k, v in doc.items() if k not in ("instances", "compare")]
    if "compare" in doc:
        lines += ["", "[compare]"] + [f"{k} = {value(v)}" for k, v in doc["compare"].items()]
    for name, inst in doc["instances"].items():
        lines += ["", f"[instances.{name}]"] + [f"{k} = {value(v)}" for k, v in inst.items()]
    return "\n".join(lines) + "\n"


def decoded_messages(path, topic: str) -> list:
    """(log_time, publish_time, message) of a topic of an MCAP file, the messages decoded by the protobuf runtime
    from the file's own schema (not by our decoders)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    from mcap.reader import make_reader

    out = []
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        classes = {}
        for schema, channel, message in reader.iter_messages(topics=[topic]):
            if schema.id not in classes:
                pool = descriptor_pool.DescriptorPool()
                for f in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                    pool.Add(f)
                classes[schema.id] = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
            out.append((message.log_time, message.publish_time, classes[schema.id].FromString(message.data)))
    return out


def comma_locale(folder):
    """A locale whose decimal point is a comma, and the environment that makes it available: an
    installed one, or de_DE.UTF-8 compiled into folder by localedef (no root needed); None if neither."""
    installed = subprocess.run(["locale", "-a"], capture_output=True, text=True).stdout.split() if shutil.which("locale") else []
    for name in ("de_DE.utf8", "fr_FR.utf8", "de_DE.UTF-8", "fr_FR.UTF-8"):
        if name in installed:
            return name, dict(os.environ)
    if shutil.which("localedef") is None:
        return None
    subprocess.run(["localedef", "-i", "de_DE", "-f", "UTF-8", str(folder / "de_DE.UTF-8")], capture_output=True)
    if not (folder / "de_DE.UTF-8").exists():
        return None
    return "de_DE.UTF-8", dict(os.environ, LOCPATH=str(folder))
