"""The native FMUs at their limits (issue 20, nothing silently lost): a master that adds up its time,
damaged or foreign FMU states, a communication step beyond the stated bound, a collision counter beyond
the FMI Integer range."""

import ctypes
import struct
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from syncobs import Measurement, write_csv
from syncobs.exceptions import MeasurementFileError
from syncobs.fmi.build import build_fmus
from syncobs.measurement import read_csv

from fmu_driver import Driver

ROOT = Path(__file__).resolve().parents[1]
H = 5e-5
MAX_STEPS_PER_DOSTEP = 1 << 20
"""The bound docs/fmus.md states: internal steps of h in one fmi2DoStep."""


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    out = tmp_path_factory.mktemp("native")
    return {p.stem: p for p in build_fmus(ROOT / "fmu_src", out, native=True)}


def _record(N, seed=3):
    """A measurement of N samples of H whose every sample differs from its neighbours: F random, chi and the
    counter changing every few samples, t_collision at the latest rise."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) * H
    F = rng.normal(0.0, 10.0, (N, 1))
    chi = (rng.random((N, 1)) < 0.3).astype(np.int8)
    rises = np.concatenate([[0], np.diff(chi[:, 0]) > 0]).astype(np.int64)
    collisions = np.cumsum(rises)[:, None]
    onset = np.where(rises > 0, t, -1.0)
    t_collision = np.maximum.accumulate(onset)[:, None]
    return Measurement(t=t, F=F, chi=chi, collisions=collisions, t_collision=t_collision)


# -- 1. a master that adds up its time ----------------------------------------------------------------------------

def _vrs(d, names):
    return [d.vr(n) for n in names]


def _master(native, csv, meas, steps, summed, interpolation):
    """Replay, observer and plant stepped by H for `steps` steps, the time of each doStep t = t + H (summed) or
    t = k H; the observer and the plant fed from the record itself (not the replay), so that each FMU is tested
    alone. The outputs after every step, per FMU."""
    replay, obs, plant = (Driver(native[n], f"{'summed' if summed else 'counted'}-{n}")
                          for n in ("MeasurementReplay", "SyncObserver", "ImpactPlant"))
    replay.initialize(file=str(csv), interpolation=interpolation)
    obs.initialize()
    plant.initialize(**{"contact": "rigid", "q0[2]": 1.5e-3, "u0[2]": 0.1})
    rp_real = _vrs(replay, ["F[1]", "F_rate[1]", "t_collision[1]"])
    rp_int, rp_bool = _vrs(replay, ["collisions[1]"]), _vrs(replay, ["chi[1]"])
    obs_real = _vrs(obs, ["q[1]", "q[2]", "u[1]", "u[2]", "g[1]", "g_pre[1]"])
    pl_real = _vrs(plant, ["q[1]", "q[2]", "u[1]", "u[2]", "g[1]", "t_collision[1]"])
    obs_in_real, obs_in_bool, obs_in_int = (_vrs(obs, ["F[1]", "t_collision[1]"]), _vrs(obs, ["chi[1]"]),
                                            _vrs(obs, ["collisions[1]"]))
    obs_int, pl_int, pl_in = _vrs(obs, ["impacts[1]"]), _vrs(plant, ["collisions[1]"]), _vrs(plant, ["F[1]"])
    out = {"replay": np.empty((steps, 5)), "observer": np.empty((steps, 7)), "plant": np.empty((steps, 7))}
    F, chi, count, tc = meas.F[:, 0], meas.chi[:, 0], meas.collisions[:, 0], meas.t_collision[:, 0]
    t = 0.0
    for k in range(steps):
        obs.fmu.setReal(obs_in_real, [F[k], tc[k]])
        obs.fmu.setBoolean(obs_in_bool, [bool(chi[k])])
        obs.fmu.setInteger(obs_in_int, [int(count[k])])
        plant.fmu.setReal(pl_in, [F[k]])
        for d in (replay, obs, plant):
            d.fmu.doStep(t, H)
        t = t + H if summed else (k + 1) * H
        out["replay"][k, :3] = replay.fmu.getReal(rp_real)
        out["replay"][k, 3] = replay.fmu.getInteger(rp_int)[0]
        out["replay"][k, 4] = replay.fmu.getBoolean(rp_bool)[0]
        out["observer"][k, :6] = obs.fmu.getReal(obs_real)
        out["observer"][k, 6] = obs.fmu.getInteger(obs_int)[0]
        out["plant"][k, :6] = plant.fmu.getReal(pl_real)
        out["plant"][k, 6] = plant.fmu.getInteger(pl_int)[0]
    for d in (replay, obs, plant):
        d.close()
    return out, t


@pytest.mark.parametrize("interpolation", ["hold", "linear"])
def test_a_master_that_adds_up_its_time_gets_the_outputs_of_one_that_counts(native, tmp_path, interpolation):
    steps = 100_000
    meas = _record(steps + 2)
    csv = tmp_path / "m.csv"
    write_csv(meas, csv)
    summed, t_summed = _master(native, csv, meas, steps, True, interpolation)
    counted, _ = _master(native, csv, meas, steps, False, interpolation)
    assert t_summed != steps * H  # the summed time did drift
    # the replay after step k holds sample k + 1 (an independent reference: the record itself)
    F, rate = meas.F[1:steps + 1, 0], (meas.F[2:steps + 2, 0] - meas.F[1:steps + 1, 0]) / meas.h
    np.testing.assert_array_equal(counted["replay"][:, 0], F)
    np.testing.assert_array_equal(counted["replay"][:, 3], meas.collisions[1:steps + 1, 0])
    np.testing.assert_array_equal(summed["replay"][:, 0], F)
    np.testing.assert_allclose(summed["replay"][:, 1], rate, rtol=1e-12)
    np.testing.assert_array_equal(summed["replay"][:, 2], meas.t_collision[1:steps + 1, 0])
    np.testing.assert_array_equal(summed["replay"][:, 3], meas.collisions[1:steps + 1, 0])
    np.testing.assert_array_equal(summed["replay"][:, 4], meas.chi[1:steps + 1, 0])
    for name in ("replay", "observer", "plant"):
        np.testing.assert_array_equal(summed[name], counted[name], name)
    assert counted["observer"][-1, 6] > 100 and counted["plant"][-1, 6] > 0


# -- 2. FMU states: checked before they are trusted ---------------------------------------------------------------

STATE_HEADER = struct.Struct("<8sIIQQQQQ")
"""The serialized FMU state (fmi2.c): magic 'SYNCOBST', format version, header size, the FMU kind's tag
(FNV-1a 64 of its name), then the byte counts of the values, the strings, the kind's state and the
payload; the payload; an FNV-1a 64 checksum over header and payload."""


def _fnv1a64(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def _seal(body: bytes) -> bytes:
    """Header and payload with their checksum (a crafted state that passes the checksum)."""
    return body + struct.pack("<Q", _fnv1a64(body))


def _stepped(driver, native, name, steps=200):
    d = driver(native[name], name)
    params = {"SyncObserver": {"q0[1]": 1e-3}, "ImpactPlant": {"q0[2]": 1.5e-3, "u0[2]": 0.1, "noise_q": 1e-6}}
    d.initialize(**params[name])
    for k in range(steps):
        d.set_value("F[1]", np.sin(0.01 * k))
        d.step(k * H, H)
    return d


def _continue(d, k0, steps=200):
    rows = []
    for k in range(k0, k0 + steps):
        d.set_value("F[1]", np.sin(0.01 * k))
        d.step(k * H, H)
        rows.append(d.get_many(["q[1]", "q[2]", "u[1]", "u[2]"]))
    return np.array(rows)


def _refused(d, blob):
    """Deserialize and set: either call may refuse; both must not crash, and the refusal is an fmi2Error."""
    with pytest.raises(FMICallException, match="status 3"):
        state = d.fmu.deSerializeFMUstate(bytes(blob))
        try:
            d.fmu.setFMUstate(state)
        finally:
            d.fmu.freeFMUstate(state)


@pytest.mark.parametrize("name", ["SyncObserver", "ImpactPlant"])
def test_damaged_truncated_and_foreign_states_are_refused_and_the_instance_goes_on(native, driver, name):
    d = _stepped(driver, native, name)
    other = _stepped(driver, native, "ImpactPlant" if name == "SyncObserver" else "SyncObserver")
    blob = bytes(d.fmu.serializeFMUstate(d.fmu.getFMUstate()))
    reference = _continue(d, 200)
    for pos in (len(blob) // 2, len(blob) - 20):  # whatever the layout: a flipped bit anywhere is refused
        bad = bytearray(blob)
        bad[pos] ^= 0x08
        _refused(d, bad)
    magic, version, header_size, tag, nvalues, nstrings, nkind, npayload = STATE_HEADER.unpack_from(blob)
    assert magic == b"SYNCOBST" and len(blob) == header_size + npayload + 8
    assert npayload == nvalues + nstrings + nkind and nkind > 0
    assert _fnv1a64(blob[:-8]) == struct.unpack("<Q", blob[-8:])[0]  # an independent checksum agrees
    kind_start = header_size + nvalues + nstrings
    damaged = {
        "header bit": (12, 0x04),                # the header size
        "tag bit": (16, 0x01),
        "values bit": (header_size + 8 * 3 + 6, 0x10),
        "kind state bit": (kind_start + 8 * 1 + 7, 0x40),  # an exponent bit of the second state value
        "checksum bit": (len(blob) - 1, 0x80),
    }
    for what, (pos, bit) in damaged.items():
        bad = bytearray(blob)
        bad[pos] ^= bit
        _refused(d, bad)
    _refused(d, blob[:-1])
    _refused(d, blob[:header_size + 8])
    _refused(d, blob + b"\0")
    _refused(d, bytes(other.fmu.serializeFMUstate(other.fmu.getFMUstate())))  # another FMU kind
    nan = bytearray(blob[:-8])
    nan[kind_start + 8:kind_start + 16] = struct.pack("<d", float("nan"))
    _refused(d, _seal(bytes(nan)))  # the checksum is right, the state is not finite
    nan = bytearray(blob[:-8])
    struct.pack_into("<d", nan, header_size + 8 * d.vr("F[1]"), float("nan"))
    _refused(d, _seal(bytes(nan)))  # an input no fmi2SetReal would take
    assert "F[1] = nan" in d.log_text()
    crafted = bytearray(blob[:-8])  # a foreign kind's tag, checksum right
    crafted[16:24] = struct.pack("<Q", tag ^ 1)
    _refused(d, _seal(bytes(crafted)))
    assert "checksum" in d.log_text() and "not finite" in d.log_text()
    # after all that, the state still restores bit for bit and the instance steps on
    good = d.fmu.deSerializeFMUstate(blob)
    d.fmu.setFMUstate(good)
    d.fmu.freeFMUstate(good)
    np.testing.assert_array_equal(_continue(d, 200), reference)


def test_a_crafted_state_that_claims_a_model_it_does_not_carry_is_refused(native, driver):
    d = driver(native["SyncObserver"])
    blob = bytearray(d.fmu.serializeFMUstate(d.fmu.getFMUstate())[:-8])  # instantiated: no model yet
    assert struct.unpack_from("<II", blob, 56) == (0, 0)  # mode instantiated, no model
    struct.pack_into("<I", blob, 56, 2)  # step mode, with its checksum right: a doStep would find no model
    _refused(d, _seal(bytes(blob)))
    struct.pack_into("<II", blob, 56, 0, 1)  # a model in instantiated mode
    _refused(d, _seal(bytes(blob)))
    assert "inconsistent" in d.log_text()
    d.initialize()
    d.step(0.0, H)


def test_a_state_pointer_not_made_by_get_fmu_state_is_refused(native, driver):
    d = _stepped(driver, native, "SyncObserver")
    plant = _stepped(driver, native, "ImpactPlant")
    blob = bytes(d.fmu.serializeFMUstate(d.fmu.getFMUstate()))
    reference = _continue(d, 200)
    buffer = ctypes.create_string_buffer(blob, len(blob))
    # what a host could hand over: a struct of (size, bytes) that points at a genuine serialized state
    lookalike = (ctypes.c_uint64 * 4)(len(blob), ctypes.addressof(buffer), len(blob), ctypes.addressof(buffer))
    with pytest.raises(FMICallException, match="status 3"):
        d.fmu.setFMUstate(ctypes.c_void_p(ctypes.addressof(lookalike)))
    with pytest.raises(FMICallException, match="status 3"):
        d.fmu.setFMUstate(plant.fmu.getFMUstate())  # another FMU's state
    assert "not an FMU state made by fmi2GetFMUstate" in d.log_text()
    good = d.fmu.deSerializeFMUstate(blob)
    d.fmu.setFMUstate(good)
    np.testing.assert_array_equal(_continue(d, 200), reference)


# -- 3. a communication step beyond the stated bound --------------------------------------------------------------

@pytest.mark.parametrize("name", ["SyncObserver", "ImpactPlant"])
def test_a_step_beyond_the_stated_bound_is_refused_at_once(native, driver, name):
    d = driver(native[name], name)
    d.initialize()
    q = d.get_many(["q[1]", "q[2]"])
    for step in ((MAX_STEPS_PER_DOSTEP + 1) * H, 1e6):
        with pytest.raises(FMICallException, match="status 3"):
            d.step(0.0, step)
    assert f"at most {MAX_STEPS_PER_DOSTEP} internal steps" in d.log_text()
    np.testing.assert_array_equal(d.get_many(["q[1]", "q[2]"]), q)  # nothing moved
    d.step(0.0, H)  # and a step within the bound goes on


# -- 4. counters beyond the FMI Integer range ---------------------------------------------------------------------

def _counter_file(tmp_path, value):
    path = tmp_path / "big.csv"
    path.write_text(f"t,F,chi,collisions\n0,0,0,0\n5e-05,0,1,1\n0.0001,0,0,{value}\n0.00015,0,0,{value}\n")
    return path


def test_a_counter_beyond_int32_is_refused_by_the_reader_with_file_line_and_column(tmp_path):
    assert read_csv(_counter_file(tmp_path, 2147483647)).collisions[-1, 0] == 2147483647
    path = _counter_file(tmp_path, 2147483648)
    with pytest.raises(MeasurementFileError, match=r"big\.csv.*line 4.*collisions.*2147483647"):
        read_csv(path)


def test_a_counter_beyond_int32_is_refused_by_the_replay_fmu(native, driver, tmp_path):
    path = _counter_file(tmp_path, 2147483648)
    d = driver(native["MeasurementReplay"])
    d.fmu.setupExperiment(startTime=0.0)
    d.fmu.enterInitializationMode()
    d.set(file=str(path))
    with pytest.raises(FMICallException, match="status 3"):
        d.fmu.exitInitializationMode()
    assert "line 4" in d.log_text() and "2147483647" in d.log_text()
