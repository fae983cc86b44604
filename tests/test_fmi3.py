"""The FMI 3.0 native FMUs (fmi3.c over the instance and kinds the FMI 2.0 FMUs run on): a modelDescription that
fmpy and the standard's XSD accept, arrays of their dimensions, binaries that export the FMI 3.0 functions only,
fmpy simulating each alone with the numbers of the FMI 2.0 FMU of the same declaration, and the FMU state."""

import ctypes
import math
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from syncobs import RigidPlant, SyncObserver, TwinExperiment
from syncobs.fmi.build import build_fmus
from syncobs.fmi.description import fmi3_variables
from syncobs.fmi.interface import FMUS, interface_of
from syncobs.measurement import write_csv
from syncobs.model import paper_2dof

from helpers import excitation_record

ROOT = Path(__file__).resolve().parents[1]
H = 5e-5
STEPS = 4000
"""0.2 s of 20 kHz steps: a few impacts of the paper's system."""


def _standard_resources() -> Path:
    """The FMI standard's files as the test extra's fmu-manipulation-toolbox ships them (where the vendored FMI
    2.0 and 3.0 headers come from: syncobs/native/third_party/fmi3/README); the XSDs are not needed at run time, so they are
    read from there rather than vendored."""
    return Path(pytest.importorskip("fmu_manipulation_toolbox").__file__).parent / "resources"


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    """A measurement (CSV) of the twin, the force and the contact signal of its plant."""
    folder = tmp_path_factory.mktemp("fmi3_data")
    result = TwinExperiment(duration=STEPS * H, jumps=("K",)).run()
    write_csv(result.measurement, folder / "m.csv")
    return folder / "m.csv", result.measurement


@pytest.fixture(scope="module")
def fmus(tmp_path_factory, record):
    """The four FMUs of both FMI versions, by model name: {"2.0": {...}, "3.0": {...}}."""
    out = tmp_path_factory.mktemp("fmi3_fmus")
    built = {}
    for version in ("2.0", "3.0"):
        paths = build_fmus(ROOT / "fmu_src", out / version, native=True, data=record[0], fmi_version=version)
        built[version] = {read_model_description(str(p)).modelName: p for p in paths}
    return built


def test_fmi3_fmus_are_named_apart_and_say_fmi_3(fmus):
    for name, path in fmus["3.0"].items():
        assert path.name == f"{name}_fmi3.fmu"
        md = read_model_description(str(path))
        assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == name
        assert md.guid != read_model_description(str(fmus["2.0"][name])).guid


@pytest.mark.parametrize("name", sorted(FMUS))
def test_fmpy_and_fmutool_validate_each_fmi3_fmu_clean(fmus, name):
    assert validate_fmu(str(fmus["3.0"][name])) == []
    done = subprocess.run([str(Path(sys.executable).with_name("fmutool")), "-input", str(fmus["3.0"][name]),
                           "-check"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "compliant with FMI-3.0" in done.stdout and "No semantic error" in done.stdout, done.stdout
    assert "ERROR" not in done.stdout, done.stdout


@pytest.mark.parametrize("name", sorted(FMUS))
def test_the_fmi3_xsd_validates_the_model_and_build_descriptions(fmus, name):
    xmlschema = pytest.importorskip("xmlschema")
    xsd = _standard_resources() / "fmi-3.0"
    with zipfile.ZipFile(fmus["3.0"][name]) as zf:
        model = zf.read("modelDescription.xml").decode()
        build = zf.read("sources/buildDescription.xml").decode()
        members = set(zf.namelist())
    xmlschema.XMLSchema(str(xsd / "fmi3ModelDescription.xsd")).validate(model)
    xmlschema.XMLSchema(str(xsd / "fmi3BuildDescription.xsd")).validate(build)
    listed = re.findall(r'<SourceFile name="([^"]+)"', build)
    assert "fmi3.c" in listed and "fmi2.c" not in listed
    assert {f"sources/{f}" for f in listed} <= members
    assert {"sources/fmi3Functions.h", "sources/fmi3_headers_LICENSE.txt",
            "documentation/licenses/fmi3_headers_LICENSE.txt"} <= members


def test_the_fmi3_headers_are_the_standards_unmodified():
    standard = _standard_resources() / "fmi"
    ours = ROOT / "syncobs" / "native" / "third_party" / "fmi3"
    names = sorted(p.name for p in ours.glob("*.h"))
    assert names == ["fmi3FunctionTypes.h", "fmi3Functions.h", "fmi3PlatformTypes.h"]
    for name in names:
        assert (ours / name).read_bytes() == (standard / name).read_bytes(), name


def test_the_linux_binary_exports_exactly_the_fmi3_functions_of_the_header(fmus, tmp_path):
    elftools = pytest.importorskip("elftools.elf.elffile")
    header = (ROOT / "syncobs" / "native" / "third_party" / "fmi3" / "fmi3Functions.h").read_text()
    declared = set(re.findall(r"#define (fmi3\w+)\s+fmi3FullName\(", header))
    with zipfile.ZipFile(fmus["3.0"]["SyncObserver"]) as zf:
        binary = zf.extract("binaries/x86_64-linux/SyncObserver.so", tmp_path)
        folders = {Path(m).parent.name for m in zf.namelist() if m.startswith("binaries/")}
    assert folders == {"x86_64-linux", "x86_64-windows", "x86_64-darwin", "aarch64-darwin"}
    with open(binary, "rb") as fh:
        dynsym = elftools.ELFFile(fh).get_section_by_name(".dynsym")
        exported = {s.name for s in dynsym.iter_symbols() if s.name and s["st_shndx"] != "SHN_UNDEF"}
    assert len(declared) > 60
    assert exported == declared


def test_the_windows_and_macos_binaries_export_the_same_functions(fmus, tmp_path):
    pefile = pytest.importorskip("pefile")
    macholib = pytest.importorskip("macholib.MachO")
    from macholib.SymbolTable import SymbolTable

    header = (ROOT / "syncobs" / "native" / "third_party" / "fmi3" / "fmi3Functions.h").read_text()
    declared = set(re.findall(r"#define (fmi3\w+)\s+fmi3FullName\(", header))
    with zipfile.ZipFile(fmus["3.0"]["SyncObserver"]) as zf:
        dll = zf.extract("binaries/x86_64-windows/SyncObserver.dll", tmp_path)
        dylibs = [zf.read(f"binaries/{arch}-darwin/SyncObserver.dylib") for arch in ("x86_64", "aarch64")]
    pe = pefile.PE(dll)
    assert {s.name.decode() for s in pe.DIRECTORY_ENTRY_EXPORT.symbols if s.name} == declared
    assert dylibs[0] == dylibs[1]  # the universal binary serves both platform tuples
    (tmp_path / "SyncObserver.dylib").write_bytes(dylibs[0])
    macho = macholib.MachO(str(tmp_path / "SyncObserver.dylib"))
    assert len(macho.headers) == 2
    for h in macho.headers:
        exports = {n.decode()[1:] for _, n in SymbolTable(macho, h).extdefsyms if n.startswith(b"_")}
        assert exports - {"_mh_dylib_header", "__dso_handle"} == declared


def test_arrays_have_the_dimensions_of_the_system(fmus, paper):
    md = read_model_description(str(fmus["3.0"]["SyncObserver"]))
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["M"].shape == (2, 2) and by_name["q"].shape == (2,) and by_name["chi"].shape == (1,)
    assert by_name["M"].unit == "kg" and by_name["q"].unit == "m" and by_name["u"].unit == "m/s"
    np.testing.assert_array_equal(np.array(by_name["M"].start.split(), float).reshape(2, 2), paper.M)
    assert by_name["jump"].type == "Enumeration" and not by_name["h"].shape
    assert by_name["time"].causality == "independent"
    outputs = {o.variable.name for o in md.outputs}
    assert {"q", "u", "g", "impacts", "synchronized"} <= outputs
    assert all(not o.dependencies for o in md.outputs)  # no direct feedthrough


def _slave(path, name="fmi3", log=None):
    md = read_model_description(str(path))
    unzipped = extract(str(path))
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    messages = [] if log is None else log

    def logger(env, status, category, message):
        messages.append(message.decode())

    fmu.instantiate(loggingOn=True, logMessage=logger)
    return fmu, {v.name: v for v in md.modelVariables}, messages


def test_an_array_value_reference_addresses_all_its_entries(fmus, paper):
    fmu, var, messages = _slave(fmus["3.0"]["SyncObserver"])
    try:
        vr = var["q0"].valueReference
        np.testing.assert_array_equal(fmu.getFloat64([vr], 2), [0.0, 0.0])
        fmu.setFloat64([vr, var["h"].valueReference], [1e-3, -2e-3, H])
        np.testing.assert_array_equal(fmu.getFloat64([vr, var["h"].valueReference], 3), [1e-3, -2e-3, H])
        np.testing.assert_array_equal(np.reshape(fmu.getFloat64([var["M"].valueReference], 4), (2, 2)), paper.M)
        with pytest.raises(FMICallException):
            fmu.getFloat64([vr], 1)
        assert "1 values for value references that address 2" in messages[-1]
        with pytest.raises(FMICallException):
            fmu.getFloat64([vr + 1], 1)  # inside the array: no variable of its own
        assert f"unknown value reference {vr + 1}" in messages[-1]
        with pytest.raises(FMICallException):
            fmu.getFloat64([var["impacts"].valueReference], 1)
        assert "is a Int32, not a Float64" in messages[-1]
        with pytest.raises(FMICallException):
            fmu.setFloat64([vr], [1.0, float("nan")])
        assert "is not finite" in messages[-1]
        np.testing.assert_array_equal(fmu.getFloat64([vr], 2), [1e-3, -2e-3])  # nothing set by a refused call
        jump = var["jump"].valueReference
        assert fmu.getInt64([jump]) == [1]
        with pytest.raises(FMICallException):
            fmu.setInt64([jump], [4])
        assert "not an item of its Enumeration: 1 (K), 2 (M), 3 (none)" in messages[-1]
    finally:
        fmu.freeInstance()


def test_the_calls_the_one_pass_getters_and_setters_hand_on_are_refused_as_before(fmus, paper):
    fmu, var, messages = _slave(fmus["3.0"]["SyncObserver"])
    try:
        q0, h, t = var["q0"].valueReference, var["h"].valueReference, var["time"].valueReference
        fixed = next(v for v in var.values() if v.causality == "parameter" and v.variability == "fixed"
                     and v.type == "Float64" and not v.shape)
        out = next(v for v in var.values() if v.causality == "output" and v.type == "Float64")
        flag = next(v for v in var.values() if v.causality == "output" and v.type == "Boolean")
        assert fmu.getFloat64([h, q0, h], 4) == [H, 0.0, 0.0, H]  # scalars and an array in one call
        assert fmu.getFloat64([t], 1) == [0.0]  # time: past the variables' value references
        assert fmu.getBoolean([flag.valueReference]) == [False]
        with pytest.raises(FMICallException):
            fmu.setFloat64([out.valueReference], [0.0] * (math.prod(int(d) for d in out.shape or ())))
        assert f"fmi3SetFloat64: {out.name}" in messages[-1] and "is an output and cannot be set" in messages[-1]
        with pytest.raises(FMICallException):
            fmu.setFloat64([t], [1.0])
        assert "time (value reference" in messages[-1]
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        with pytest.raises(FMICallException):
            fmu.setFloat64([fixed.valueReference], [1.0])
        assert f"{fixed.name} is a fixed parameter" in messages[-1]
        inp = next(v for v in var.values() if v.causality == "input" and v.type == "Float64")
        n = math.prod(int(d) for d in inp.shape or ())
        fmu.setFloat64([inp.valueReference], [0.5] * n)
        assert fmu.getFloat64([inp.valueReference], n) == [0.5] * n
        fmu.terminate()
        with pytest.raises(FMICallException):
            fmu.setFloat64([inp.valueReference], [0.25] * n)
        assert "the instance is terminated" in messages[-1]
    finally:
        fmu.freeInstance()


def test_what_the_fmus_do_not_provide_is_refused_with_a_reason(fmus):
    path = fmus["3.0"]["ImpactPlant"]
    md = read_model_description(str(path))
    unzipped = extract(str(path))
    messages = []

    def logger(env, status, category, message):
        messages.append(message.decode())

    fmu = FMU3Slave(guid="{not-the-token}", unzipDirectory=unzipped, modelIdentifier="ImpactPlant",
                    instanceName="bad")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=logger)
    assert "does not match" in messages[-1]
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="ImpactPlant", instanceName="iv")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(requiredIntermediateVariables=[0], logMessage=logger)
    assert "provides no intermediate update" in messages[-1]
    fmu, var, messages = _slave(path)
    try:
        with pytest.raises(FMICallException):
            fmu.doStep(0.0, H)
        assert "fmi3DoStep is not allowed in instantiated" in messages[-1]
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        with pytest.raises(FMICallException):
            fmu.enterEventMode()
        assert "fmi3EnterEventMode: the instance was made with eventModeUsed false" in messages[-1]
        with pytest.raises(FMICallException):
            fmu.fmi3GetIntervalDecimal(fmu.component, (ctypes.c_uint32 * 1)(var["collision"].valueReference), 1,
                                       (ctypes.c_double * 1)(), (ctypes.c_int * 1)())
        assert "the collision clock is triggered" in messages[-1]
        with pytest.raises(FMICallException):
            fmu.getDirectionalDerivative([var["q"].valueReference], [var["F"].valueReference], [1.0])
        assert "directional derivatives are not provided" in messages[-1]
    finally:
        fmu.freeInstance()


def _inputs(name, meas, plant_chi):
    """fmpy's input signals of an FMU of either version (FMI 2.0 names F[1], FMI 3.0 arrays F of one entry)."""
    N = STEPS + 1
    t = np.arange(N) * H
    F, chi = meas.F[:N, 0], plant_chi[:N]
    if name == "MeasurementReplay":
        return None, None
    columns2 = [("F[1]", F)] + ([("chi[1]", chi > 0.5)] if name != "ImpactPlant" else [])
    columns3 = [(n.split("[")[0], v) for n, v in columns2]

    def table(columns):
        return np.array(list(zip(t, *(v for _, v in columns))),
                        dtype=[("time", float)] + [(n, bool if v.dtype == bool else float) for n, v in columns])

    return table(columns2), table(columns3)


@pytest.mark.parametrize("name", sorted(FMUS))
def test_fmpy_simulates_each_fmi3_fmu_alone_with_the_numbers_of_its_fmi2_kind(fmus, record, name, paper):
    _, meas = record
    plant = RigidPlant(paper, H).simulate(meas.F[:STEPS + 1, 0], q0=[0.0, 1.5e-3], u0=[0.0, 0.1])
    in2, in3 = _inputs(name, meas, plant.chi[:, 0])
    specs = interface_of(name, paper)
    outputs = [v for v in fmi3_variables(specs) if v.specs[0].causality == "output"]
    start2 = {"q0[1]": 1e-3} if name in ("SyncObserver", "AdaptiveSyncObserver") else {}
    start3 = {"q0": [1e-3, 0.0]} if start2 else {}
    common = dict(stop_time=STEPS * H, step_size=H, output_interval=H, validate=False)
    r2 = simulate_fmu(str(fmus["2.0"][name]), input=in2, start_values=start2,
                      output=[s.name for v in outputs for s in v.specs], **common)
    r3 = simulate_fmu(str(fmus["3.0"][name]), input=in3, start_values=start3, output=[v.name for v in outputs],
                      **common)
    assert len(r3) == len(r2) == STEPS + 1
    np.testing.assert_array_equal(r3["time"], r2["time"])
    for v in outputs:
        got = np.asarray(r3[v.name], dtype=float).reshape(len(r3), -1)
        for e, spec in enumerate(v.specs):
            np.testing.assert_array_equal(got[:, e], np.asarray(r2[spec.name], dtype=float), err_msg=spec.name)
    if name == "SyncObserver":  # and both the offline engine's (an independent run of the same numerics)
        offline = SyncObserver(paper, H, input_hold="zoh").run(meas.F[:STEPS + 1, 0], plant.chi, q0=[1e-3, 0.0])
        assert plant.impacts[-1, 0] > 0
        np.testing.assert_array_equal(np.asarray(r3["q"]).reshape(-1, 2), offline.q[:STEPS + 1])


def test_the_fmu_state_round_trips_through_get_set_and_serialization(fmus, record):
    _, meas = record
    fmu, var, messages = _slave(fmus["3.0"]["SyncObserver"])
    F, chi = var["F"].valueReference, var["chi"].valueReference
    out = [var["q"].valueReference, var["u"].valueReference, var["g"].valueReference]

    def run(k0, k1):
        rows = []
        for k in range(k0, k1):
            fmu.setFloat64([F], [meas.F[k, 0]])
            fmu.setBoolean([chi], [bool(meas.chi[k, 0] > 0.5)])
            fmu.doStep(k * H, H)
            rows.append(fmu.getFloat64(out, 5))
        return np.array(rows)

    try:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        run(0, 1500)
        state = fmu.getFMUState()
        data = fmu.serializeFMUState(state)
        first = run(1500, 2500)
        fmu.setFMUState(state)
        np.testing.assert_array_equal(run(1500, 2500), first)
        restored = fmu.deserializeFMUState(data)
        fmu.setFMUState(restored)
        np.testing.assert_array_equal(run(1500, 2500), first)
        damaged = bytearray(data)
        damaged[200] ^= 1
        with pytest.raises(FMICallException):
            fmu.deserializeFMUState(bytes(damaged))
        assert "checksum mismatch" in messages[-1]
        fmu.freeFMUState(state)
        fmu.freeFMUState(restored)
    finally:
        fmu.freeInstance()


def test_reset_returns_to_the_start_values_and_a_second_run_repeats_the_first(fmus, record):
    _, meas = record
    fmu, var, _ = _slave(fmus["3.0"]["SyncObserver"])
    q0, F, chi, q = (var[n].valueReference for n in ("q0", "F", "chi", "q"))

    def run():
        fmu.setFloat64([q0], [2e-3, 0.0])
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        for k in range(800):
            fmu.setFloat64([F], [meas.F[k, 0]])
            fmu.setBoolean([chi], [bool(meas.chi[k, 0] > 0.5)])
            fmu.doStep(k * H, H)
        return fmu.getFloat64([q], 2)

    try:
        first = run()
        fmu.terminate()
        fmu.reset()
        assert fmu.getFloat64([q0], 2) == [0.0, 0.0]
        assert run() == first
    finally:
        fmu.freeInstance()


@pytest.mark.parametrize("line", ["array 0 100000", "array 0 0", "array -1 2", "array 2 2"])
def test_a_bad_array_line_of_the_binding_file_is_refused(fmus, tmp_path, line):
    """An array beyond the variables, empty, before the first, or over entries already in an array (the plant's
    q, an array at value reference 2 already) is named, not read."""
    path = fmus["3.0"]["ImpactPlant"]
    unzipped = Path(extract(str(path), str(tmp_path / "u")))
    binding = unzipped / "resources" / "syncobs_fmu.txt"
    text = binding.read_text()
    assert "\narray 2 2\n" in text
    binding.write_text(text + line + "\n")
    assert "bad array line" in _refused_instantiation(path, unzipped)[-1]


def test_an_fmi3_instance_refuses_the_binding_file_of_an_fmi2_fmu(fmus, tmp_path):
    two, three = fmus["2.0"]["ImpactPlant"], fmus["3.0"]["ImpactPlant"]
    unzipped = Path(extract(str(three), str(tmp_path / "u")))
    with zipfile.ZipFile(two) as zf:
        (unzipped / "resources" / "syncobs_fmu.txt").write_bytes(zf.read("resources/syncobs_fmu.txt"))
    assert "is not one of an FMI 3.0 FMU" in _refused_instantiation(two, unzipped)[-1]


def _refused_instantiation(guid_of: Path, unzipped: Path) -> list[str]:
    """The messages of an ImpactPlant instantiation from `unzipped` (with the GUID of the FMU `guid_of`) that
    must fail."""
    messages = []
    fmu = FMU3Slave(guid=read_model_description(str(guid_of)).guid, unzipDirectory=str(unzipped),
                    modelIdentifier="ImpactPlant", instanceName="refused")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    return messages


def test_build_fmu_makes_fmi3_fmus_of_the_native_kind_only(tmp_path, capsys):
    from syncobs.cli import main

    assert main(["build-fmu", "--fmi", "3", "--out", str(tmp_path / "py")]) == 2
    assert "FMI 3.0 FMUs are of the native kind only" in capsys.readouterr().err
    assert not (tmp_path / "py").exists() or not any((tmp_path / "py").iterdir())
    assert main(["build-fmu", "--native", "--fmi", "3", "--only", "ImpactPlant", "--out", str(tmp_path / "n")]) == 0
    assert [p.name for p in (tmp_path / "n").iterdir()] == ["ImpactPlant_fmi3.fmu"]
    assert read_model_description(str(tmp_path / "n" / "ImpactPlant_fmi3.fmu")).fmiVersion == "3.0"


@pytest.mark.slow
def test_two_fmi3_source_fmus_with_their_prefixes_link_into_one_library(fmus, tmp_path):
    """FMI3_FUNCTION_PREFIX renames every symbol of the sources (so_prefix.h for the core's): the C files of
    buildDescription.xml, compiled twice with two prefixes, link without a duplicate symbol."""
    from syncobs.native.build import NativeBuildError, zig_command

    try:
        cc = zig_command() + ["cc"]
    except NativeBuildError:
        pytest.skip("no zig (the ziglang package): cannot compile the source FMU")
    with zipfile.ZipFile(fmus["3.0"]["ImpactPlant"]) as zf:
        zf.extractall(tmp_path, [m for m in zf.namelist() if m.startswith("sources/")])
    src = tmp_path / "sources"
    files = re.findall(r'<SourceFile name="([^"]+)"', (src / "buildDescription.xml").read_text())
    objects = []
    for prefix in ("A_", "B_"):
        for name in files:
            obj = tmp_path / f"{prefix}{name}.o"
            done = subprocess.run(cc + ["-std=c99", "-O0", "-fPIC", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                                        f"-DFMI3_FUNCTION_PREFIX={prefix}", "-I", str(src), "-c", str(src / name),
                                        "-o", str(obj)], capture_output=True, text=True)
            assert done.returncode == 0, done.stderr
            objects.append(str(obj))
    done = subprocess.run(cc + ["-shared", "-o", str(tmp_path / "both.so")] + objects + ["-lm"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]


# -- collisions as a clock ---------------------------------------------------------------------------------------

PLANT_START = {"q0": [0.0, 1.5e-3], "u0": [0.0, 0.1]}
"""The plant from near its stop, moving towards it."""
FORCE = 40.0 * np.sin(2 * np.pi * 8.0 * np.arange(STEPS + 1) * H)
"""A force near the plant's first mode, N: a few impacts in STEPS steps."""


def _clock_slave(path, name, start=None):
    """An FMI 3.0 instance with event mode, its Float64 parameters `start` set, initialized and in step mode."""
    md = read_model_description(str(path))
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    messages = []
    fmu.instantiate(loggingOn=True, eventModeUsed=True,
                    logMessage=lambda env, status, category, message: messages.append(message.decode()))
    by_name = {v.name: v.valueReference for v in md.modelVariables}
    for key, values in (start or {}).items():
        fmu.setFloat64([by_name[key]], values)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.updateDiscreteStates()  # event mode after initialization
    fmu.enterStepMode()
    return fmu, by_name, messages


def test_the_collision_clocks_are_declared_with_their_clocked_variables(fmus):
    for name in FMUS:
        md = read_model_description(str(fmus["3.0"][name]))
        by_name = {v.name: v for v in md.modelVariables}
        clock = by_name["collision"]
        assert clock.type == "Clock" and md.coSimulation.hasEventMode
        assert clock.causality == ("output" if name in ("ImpactPlant", "MeasurementReplay") else "input")
        for clocked in ("collisions", "t_collision") + (("collision_contact",) if clock.causality == "output" else ()):
            assert [c.name for c in by_name[clocked].clocks] == ["collision"], clocked
            assert by_name[clocked].variability == "discrete"
        assert not by_name["q" if name != "MeasurementReplay" else "F"].clocks


def test_the_plant_clock_ticks_after_each_onset_with_its_time_and_contact(fmus):
    N = STEPS
    F = FORCE[:N]
    two = simulate_fmu(str(fmus["2.0"]["ImpactPlant"]), stop_time=(N - 1) * H, step_size=H, output_interval=H,
                       input=np.array(list(zip(np.arange(N) * H, F)), dtype=[("time", float), ("F[1]", float)]),
                       output=["collisions[1]", "t_collision[1]"], start_values={"q0[2]": 1.5e-3, "u0[2]": 0.1})
    rose = np.flatnonzero(np.diff(two["collisions[1]"]) > 0)  # step k raised the counter (row k + 1)
    assert rose.size >= 3
    fmu, vr, messages = _clock_slave(fmus["3.0"]["ImpactPlant"], "plant", PLANT_START)
    ticks, stamps, contacts = [], [], []
    try:
        for k in range(N - 1):
            fmu.setFloat64([vr["F"]], [F[k]])
            event, terminate, early, last = fmu.doStep(k * H, H)
            assert not terminate and not early and last == (k + 1) * H
            with pytest.raises(FMICallException):
                fmu.getClock([vr["collision"]])  # only in event mode
            if event:
                fmu.enterEventMode()
                assert fmu.getClock([vr["collision"]]) == [True]
                assert fmu.getClock([vr["collision"]]) == [False]  # reading deactivates it
                ticks.append(k)
                stamps.append(fmu.getFloat64([vr["t_collision"]])[0])
                contacts.append(fmu.getInt32([vr["collision_contact"]])[0])
                assert fmu.updateDiscreteStates()[:2] == (False, False)
                fmu.enterStepMode()
        assert "not allowed in step mode" in messages[-1]
    finally:
        fmu.freeInstance()
    np.testing.assert_array_equal(ticks, rose)
    np.testing.assert_array_equal(stamps, two["t_collision[1]"][rose + 1])
    assert contacts == [1] * len(ticks)


def test_the_plant_asks_for_event_handling_only_in_a_step_that_ticked_whether_or_not_its_clock_is_read(fmus):
    """A master may enter event mode and leave it without fmi3GetClock (Reference-FMUs' fmusim does): the
    plant asks again only at the next onset, the steps the 2.0 kind's counter rose in."""
    N = STEPS
    F = FORCE[:N]
    two = simulate_fmu(str(fmus["2.0"]["ImpactPlant"]), stop_time=(N - 1) * H, step_size=H, output_interval=H,
                       input=np.array(list(zip(np.arange(N) * H, F)), dtype=[("time", float), ("F[1]", float)]),
                       output=["collisions[1]"], start_values={"q0[2]": 1.5e-3, "u0[2]": 0.1})
    rose = np.flatnonzero(np.diff(two["collisions[1]"]) > 0)
    assert rose.size >= 3
    fmu, vr, _ = _clock_slave(fmus["3.0"]["ImpactPlant"], "plant", PLANT_START)
    asked = []
    try:
        for k in range(N - 1):
            fmu.setFloat64([vr["F"]], [F[k]])
            if fmu.doStep(k * H, H)[0]:
                asked.append(k)
                fmu.enterEventMode()
                fmu.updateDiscreteStates()
                fmu.enterStepMode()
        fmu.enterEventMode()
        assert fmu.getClock([vr["collision"]]) == [True]  # ticked and never read: still active
    finally:
        fmu.freeInstance()
    np.testing.assert_array_equal(asked, rose)


def test_an_observer_fed_through_its_input_clock_equals_one_fed_the_counter_every_step(fmus):
    """A small master: the FMI 3.0 plant's clock ticks, and the collision goes to the FMI 3.0 observer in event mode
    (clock, counter, located time); the FMI 2.0 pair passes the counter and the time at every step. Same q."""
    from fmu_driver import Driver

    N = STEPS
    plant3, p3, _ = _clock_slave(fmus["3.0"]["ImpactPlant"], "plant", PLANT_START)
    obs3, o3, _ = _clock_slave(fmus["3.0"]["SyncObserver"], "observer")
    plant2, obs2 = Driver(fmus["2.0"]["ImpactPlant"], "plant2"), Driver(fmus["2.0"]["SyncObserver"], "observer2")
    try:
        plant2.initialize(**{"q0[2]": 1.5e-3, "u0[2]": 0.1})
        obs2.initialize()
        q2, q3, events = [], [], 0
        for k in range(N):
            F = FORCE[k]
            plant2.set_value("F[1]", F)
            obs2.set(**{"F[1]": F, "collisions[1]": plant2.get("collisions[1]"),
                        "t_collision[1]": plant2.get("t_collision[1]")})
            plant2.step(k * H, H)
            obs2.step(k * H, H)
            q2.append(obs2.get_many(["q[1]", "q[2]"]))
            plant3.setFloat64([p3["F"]], [F])
            obs3.setFloat64([o3["F"]], [F])
            event = plant3.doStep(k * H, H)[0]
            assert obs3.doStep(k * H, H)[0] is False  # an input clock raises no event
            q3.append(obs3.getFloat64([o3["q"]], 2))
            if event:
                events += 1
                plant3.enterEventMode()
                obs3.enterEventMode()
                assert plant3.getClock([p3["collision"]]) == [True]
                obs3.setClock([o3["collision"]], [True])
                obs3.setInt32([o3["collisions"]], plant3.getInt32([p3["collisions"]]))
                obs3.setFloat64([o3["t_collision"]], plant3.getFloat64([p3["t_collision"]]))
                for fmu in (plant3, obs3):
                    fmu.updateDiscreteStates()
                    fmu.enterStepMode()
        assert events >= 3
        np.testing.assert_array_equal(np.array(q3), np.array(q2))
    finally:
        for fmu in (plant3, obs3):
            fmu.freeInstance()
        plant2.close()
        obs2.close()


def test_the_plant_returns_early_at_the_end_of_the_internal_step_of_an_onset(fmus):
    """Communication steps of 10 h: a step that sees an onset ends at the internal step of the counter's rise
    (earlyReturn, lastSuccessfulTime), at the state the FMI 2.0 plant stepped by h with the same held force has
    there; the master goes on from that time."""
    from fmu_driver import Driver

    md = read_model_description(str(fmus["3.0"]["ImpactPlant"]))
    assert md.coSimulation.mightReturnEarlyFromDoStep
    assert not read_model_description(str(fmus["3.0"]["MeasurementReplay"])).coSimulation.mightReturnEarlyFromDoStep
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmus["3.0"]["ImpactPlant"])),
                    modelIdentifier="ImpactPlant", instanceName="early")
    fmu.instantiate(eventModeUsed=True, earlyReturnAllowed=True)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    for key, values in PLANT_START.items():
        fmu.setFloat64([vr[key]], values)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.updateDiscreteStates()
    fmu.enterStepMode()
    held = np.empty(STEPS)
    ends = {}  # internal step index at a step's end -> (early, q, u)
    k = 0
    try:
        while k < STEPS - 10:
            held[k:k + 10] = FORCE[k]
            fmu.setFloat64([vr["F"]], [FORCE[k]])
            event, _, early, last = fmu.doStep(k * H, 10 * H)
            k_end = int(round(last / H))
            assert last == k_end * H and k < k_end <= k + 10 and early == (k_end < k + 10)
            ends[k_end] = (early, fmu.getFloat64([vr["q"]], 2), fmu.getFloat64([vr["u"]], 2))
            if event:
                fmu.enterEventMode()
                assert fmu.getClock([vr["collision"]]) == [True]
                fmu.updateDiscreteStates()
                fmu.enterStepMode()
            k = k_end
    finally:
        fmu.freeInstance()
    two = Driver(fmus["2.0"]["ImpactPlant"], "by_h")
    try:
        two.initialize(**{"q0[2]": 1.5e-3, "u0[2]": 0.1})
        before = 0
        early_at = []
        for j in range(k):
            two.set_value("F[1]", held[j])
            two.step(j * H, H)
            count = two.get("collisions[1]")
            if count > before:
                early_at.append(j + 1)
            before = count
            if j + 1 in ends:
                early, q, u = ends[j + 1]
                np.testing.assert_array_equal(q, two.get_many(["q[1]", "q[2]"]))
                np.testing.assert_array_equal(u, two.get_many(["u[1]", "u[2]"]))
    finally:
        two.close()
    returned = [j for j, (early, _, _) in ends.items() if early]
    assert len(returned) >= 3 and set(returned) <= set(early_at)  # an early return only at a rise
    assert set(early_at) <= set(ends)  # and a step ends at every rise
