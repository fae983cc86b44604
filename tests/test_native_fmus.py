"""The native FMUs (C, no Python inside) as other tools see them: portable binaries, clean
modelDescriptions by two checkers, a source FMU that compiles, a host process with nothing of
syncobs, pythonfmu or Python packages, and bad calls that return statuses instead of crashing."""

import ctypes
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from syncobs import RigidPlant, SyncObserver, TwinExperiment
from syncobs.fmi.build import build_fmus

from fmu_driver import Driver
from helpers import comma_locale, excitation_record

ROOT = Path(__file__).resolve().parents[1]
H = 5e-5
NAMES = ("SyncObserver", "ImpactPlant", "MeasurementReplay")
FMI2_CS_FUNCTIONS = [
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
    "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus",
]

MACHO_LINKER_SYMBOLS = {"_mh_dylib_header", "__dso_handle"}
"""What zig's Mach-O linker defines and exports in every dylib (the image's own header; C symbol names without
the leading underscore), not code of ours."""


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    out = tmp_path_factory.mktemp("native")
    return {p.stem: p for p in build_fmus(ROOT / "fmu_src", out, native=True)}


def _binary(fmu: Path, platform: str, tmp_path: Path) -> Path:
    suffix = {"linux64": ".so", "win64": ".dll", "darwin64": ".dylib"}[platform]
    member = f"binaries/{platform}/{fmu.stem}{suffix}"
    with zipfile.ZipFile(fmu) as zf:
        zf.extract(member, tmp_path)
    return tmp_path / member


# -- the binaries ------------------------------------------------------------------------------------------------

def test_linux_binary_needs_no_python_nothing_newer_than_glibc_2_17_and_exports_only_fmi2(native, tmp_path):
    from elftools.elf.elffile import ELFFile

    with open(_binary(native["SyncObserver"], "linux64", tmp_path), "rb") as fh:
        elf = ELFFile(fh)
        needed = [t.needed for t in elf.get_section_by_name(".dynamic").iter_tags() if t.entry.d_tag == "DT_NEEDED"]
        versions = {aux.entry.vna_other: aux.name for _, auxs in elf.get_section_by_name(".gnu.version_r")
                    .iter_versions() for aux in auxs}
        versym = elf.get_section_by_name(".gnu.version")
        dynsym = elf.get_section_by_name(".dynsym")
        undefined = {s.name: versions.get(versym.get_symbol(i)["ndx"]) for i, s in enumerate(dynsym.iter_symbols())
                     if s.name and s["st_shndx"] == "SHN_UNDEF"}
        exported = {s.name for s in dynsym.iter_symbols() if s.name and s["st_shndx"] != "SHN_UNDEF"}
    assert not [lib for lib in needed if "python" in lib], needed
    assert set(needed) <= {"libc.so.6", "libm.so.6"}, needed
    glibc = [v for v in undefined.values() if v and v.startswith("GLIBC_")]
    assert glibc, "the check would be empty"
    too_new = sorted(f"{n}@{v}" for n, v in undefined.items()
                     if v and v.startswith("GLIBC_") and tuple(map(int, v[6:].split("."))) > (2, 17))
    assert not too_new, too_new
    assert exported == set(FMI2_CS_FUNCTIONS)  # nothing of the core


def test_windows_dll_exports_only_the_fmi2_functions_and_imports_only_system_dlls(native, tmp_path):
    import pefile

    pe = pefile.PE(str(_binary(native["SyncObserver"], "win64", tmp_path)), fast_load=True)
    pe.parse_data_directories(directories=[pefile.DIRECTORY_ENTRY["IMAGE_DIRECTORY_ENTRY_EXPORT"],
                                           pefile.DIRECTORY_ENTRY["IMAGE_DIRECTORY_ENTRY_IMPORT"]])
    assert pefile.MACHINE_TYPE[pe.FILE_HEADER.Machine] == "IMAGE_FILE_MACHINE_AMD64"
    exports = {s.name.decode() for s in pe.DIRECTORY_ENTRY_EXPORT.symbols if s.name}
    imports = {e.dll.decode().lower() for e in pe.DIRECTORY_ENTRY_IMPORT}
    assert exports == set(FMI2_CS_FUNCTIONS)  # nothing of the core
    assert all(d == "kernel32.dll" or d.startswith("api-ms-win-crt-") for d in imports), imports


def test_macos_binary_is_universal_and_exports_only_the_fmi2_functions(native, tmp_path):
    from macholib.MachO import MachO
    from macholib.SymbolTable import SymbolTable
    from macholib.mach_o import CPU_TYPE_NAMES

    macho = MachO(str(_binary(native["SyncObserver"], "darwin64", tmp_path)))
    archs = {}
    for header in macho.headers:
        exports = {n.decode()[1:] for _, n in SymbolTable(macho, header).extdefsyms if n.startswith(b"_")}
        dylibs = [d.rstrip(b"\0").decode() for lc, _, d in header.commands if lc.get_cmd_name() == "LC_LOAD_DYLIB"]
        archs[CPU_TYPE_NAMES.get(header.header.cputype)] = (exports, dylibs)
    assert set(archs) == {"x86_64", "ARM64"}
    for exports, dylibs in archs.values():
        assert exports - MACHO_LINKER_SYMBOLS == set(FMI2_CS_FUNCTIONS)  # nothing of the core
        assert dylibs == ["/usr/lib/libSystem.B.dylib"]


def test_the_host_library_still_exports_every_function_python_calls():
    from elftools.elf.elffile import ELFFile

    from syncobs import native as native_core
    from syncobs.native import declarations

    if not sys.platform.startswith("linux"):
        pytest.skip("reads the ELF dynamic symbols of the host library")
    with open(native_core.lib()._name, "rb") as fh:
        dynsym = ELFFile(fh).get_section_by_name(".dynsym")
        exported = {s.name for s in dynsym.iter_symbols() if s.name and s["st_shndx"] != "SHN_UNDEF"}
    called = set(declarations.DECLARATIONS)
    assert {n for n in called if n.startswith("so_")} and all(n.startswith(("so_", "fmi2")) for n in called)
    assert called <= exported, sorted(called - exported)


def test_macos_slices_load_on_macos_11(native, tmp_path):
    """Both slices declare minimum macOS 11.0 (LC_BUILD_VERSION minos, nibbles xxxx.yy.zz), not zig's
    default of the newest macOS."""
    from macholib.MachO import MachO

    from syncobs.native.build import MACOS_MIN

    macho = MachO(str(_binary(native["SyncObserver"], "darwin64", tmp_path)))
    floors = []
    for header in macho.headers:
        versions = [cmd.minos for lc, cmd, _ in header.commands if lc.get_cmd_name() == "LC_BUILD_VERSION"]
        assert len(versions) == 1
        floors.append((versions[0] >> 16, (versions[0] >> 8) & 0xFF, versions[0] & 0xFF))
    major, minor = (int(x) for x in MACOS_MIN.split("."))
    assert floors == [(major, minor, 0)] * 2


# -- two checkers, and the source FMU ----------------------------------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_fmpy_and_fmutool_find_nothing_to_complain_about(native, name, tmp_path):
    assert validate_fmu(str(native[name])) == []
    done = subprocess.run([str(Path(sys.executable).with_name("fmutool")), "-input", str(native[name]), "-check"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "No semantic error" in done.stdout and "ERROR" not in done.stdout, done.stdout


@pytest.mark.parametrize("name", NAMES)
def test_model_description_is_honest(native, name):
    md = read_model_description(str(native[name]))
    cs = md.coSimulation
    assert cs.needsExecutionTool is False and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert md.defaultExperiment is not None and md.defaultExperiment.stepSize is not None
    from xml.etree.ElementTree import fromstring
    with zipfile.ZipFile(native[name]) as zf:
        root = fromstring(zf.read("modelDescription.xml"))
        sources = [f.get("name") for f in root.iter("File")]
        assert sources and all(f.endswith(".c") and f"sources/{f}" in zf.namelist() for f in sources)
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [u.variable for u in md.outputs] == outputs
    assert all(u.dependencies == [] for u in md.outputs)  # dependencies="": no direct feedthrough


@pytest.mark.slow
def test_source_fmu_compiles_with_fmpys_helper_and_gives_the_same_numbers(native, tmp_path, paper, monkeypatch):
    if shutil.which("gcc") is None and shutil.which("cc") is None:
        pytest.skip("no C compiler on this machine")
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")  # cmake
    from fmpy.build import build_platform_binary

    unzipped = tmp_path / "source_fmu"
    with zipfile.ZipFile(native["SyncObserver"]) as zf:
        zf.extractall(unzipped)
    shutil.rmtree(unzipped / "binaries")  # a source FMU: no binary at all
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipped, build_dir=tmp_path / "build")
    assert (unzipped / "binaries" / "linux64" / "SyncObserver.so").is_file()
    F = excitation_record(0.3, H)
    plant = RigidPlant(paper, H).simulate(F, q0=[0.0, 1.5e-3], u0=[0.0, 0.1])
    rows = {}
    for label, path, where in (("compiled here", native["SyncObserver"], unzipped),
                               ("shipped", native["SyncObserver"], None)):
        d = Driver(path, label, unzipdir=where)
        d.initialize(**{"q0[1]": 1e-3})
        out = []
        for k in range(F.size - 1):
            d.set_value("F[1]", F[k])
            d.set_value("chi[1]", plant.chi[k, 0])
            d.step(k * H, H)
            out.append(d.get_many(["q[1]", "q[2]", "u[1]", "u[2]"]))
        d.close()
        rows[label] = np.array(out)
    assert plant.impacts[-1, 0] > 0
    np.testing.assert_allclose(rows["compiled here"], rows["shipped"], rtol=1e-12, atol=1e-15)


# -- hosts with nothing of ours ----------------------------------------------------------------------------------

def _fmpy_only_python(tmp_path: Path) -> Path:
    """A venv whose site-packages hold fmpy and its requirements only (links into this one): no syncobs,
    no pythonfmu, no scipy."""
    venv = tmp_path / "fmpy_only"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    site = Path(sysconfig.get_paths(vars={"base": str(venv), "platbase": str(venv)})["purelib"])
    ours = Path(sysconfig.get_paths()["purelib"])
    from importlib.metadata import distribution, requires

    wanted, seen = ["fmpy"], set()
    while wanted:
        name = wanted.pop()
        if name.lower() in seen:
            continue
        seen.add(name.lower())
        dist = distribution(name)
        for f in dist.files or []:
            top = Path(str(f)).parts[0]
            if (ours / top).exists() and not (site / top).exists():
                (site / top).symlink_to(ours / top)
        for req in requires(name) or []:
            if "extra ==" not in req:
                wanted.append(req.split(";")[0].split("[")[0].split("<")[0].split(">")[0].split("=")[0]
                              .split("!")[0].split("~")[0].strip())
    python = venv / "bin" / "python"
    probe = subprocess.run([str(python), "-c", "import fmpy\nfor m in ('syncobs', 'pythonfmu', 'scipy'):\n"
                            "    try:\n        __import__(m); print('has', m)\n    except ImportError:\n"
                            "        pass"], capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"}, cwd=tmp_path)
    assert probe.returncode == 0, probe.stderr
    assert probe.stdout.strip() == "", probe.stdout
    return python


def test_native_observer_runs_under_fmpy_in_a_venv_with_only_fmpy(native, tmp_path, paper):
    python = _fmpy_only_python(tmp_path)
    F = excitation_record(0.5, H)
    plant = RigidPlant(paper, H).simulate(F, q0=[0.0, 1.5e-3], u0=[0.0, 0.1])
    np.save(tmp_path / "inputs.npy", np.column_stack([F, plant.chi[:, 0]]))
    code = (
        "import sys, numpy as np\n"
        "from fmpy import simulate_fmu\n"
        "u = np.load(sys.argv[2])\n"
        "t = np.arange(u.shape[0]) * 5e-5\n"
        "inp = np.array(list(zip(t, u[:, 0], u[:, 1] > 0.5)), dtype=[('time', float), ('F[1]', float),"
        " ('chi[1]', bool)])\n"
        "r = simulate_fmu(sys.argv[1], stop_time=t[-1], step_size=5e-5, output_interval=5e-5, input=inp,"
        " start_values={'q0[1]': 1e-3}, output=['q[1]', 'q[2]', 'u[1]', 'u[2]'])\n"
        "np.save(sys.argv[3], np.column_stack([r[n] for n in ('q[1]', 'q[2]', 'u[1]', 'u[2]')]))\n"
    )
    done = subprocess.run([str(python), "-c", code, str(native["SyncObserver"]), str(tmp_path / "inputs.npy"),
                           str(tmp_path / "out.npy")], capture_output=True, text=True, timeout=300,
                          env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    got = np.load(tmp_path / "out.npy")
    offline = SyncObserver(paper, H, input_hold="zoh").run(F, plant.chi, q0=[1e-3, 0.0])  # fmpy holds F
    assert plant.impacts[-1, 0] > 0
    np.testing.assert_array_equal(got, offline.x[:got.shape[0]])


def test_native_observer_in_a_plain_c_host_without_any_python_environment(native, tmp_path, paper):
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc is not installed: cannot build the C host")
    exe = tmp_path / "fmu_host"
    built = subprocess.run([gcc, "-O2", "-Wall", "-o", str(exe), str(ROOT / "tests" / "c_host" / "fmu_host.c"), "-ldl"],
                           capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    unzipped = tmp_path / "SyncObserver"
    with zipfile.ZipFile(native["SyncObserver"]) as zf:
        zf.extractall(unzipped)
    md = read_model_description(str(native["SyncObserver"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [str(unzipped), md.coSimulation.modelIdentifier, md.guid,
            *(str(vr[n]) for n in ("F[1]", "chi[1]", "q[1]", "q[2]")), "2000", repr(H), "100"]
    # the host's step sequence, offline: F = 2, chi toggling every 100 steps
    chi = ((np.arange(2001) // 100) % 2 == 1).astype(float)
    ref = SyncObserver(paper, H).run(np.full(2001, 2.0), chi).q[-1]
    for _ in range(10):
        done = subprocess.run([str(exe), *args], env={}, capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, f"{done.returncode}\n{done.stdout}\n{done.stderr}"
        values = dict(line.split("=") for line in done.stdout.split() if "=" in line)
        assert float(values["q[1]"]) == ref[0] and float(values["q[2]"]) == ref[1]


# -- the same numbers as the offline engine and the pythonfmu FMUs, over a twin record -------------------------

@pytest.mark.slow
def test_native_and_pythonfmu_fmus_equal_the_offline_engine_on_a_2s_twin(native, tmp_path_factory, tmp_path):
    python_kind = {p.stem: p for p in build_fmus(ROOT / "fmu_src", tmp_path_factory.mktemp("py"))}
    result = TwinExperiment(duration=2.0, jumps=("K",)).run()
    meas = result.measurement
    from syncobs.measurement import write_csv
    write_csv(meas, tmp_path / "m.csv")
    offline_obs = result.estimates["observer (K)"]
    offline_sim = result.estimates["simulation"]
    N = len(meas)
    records = {}
    for kind, fmus in (("native", native), ("pythonfmu", python_kind)):
        replay, obs, sim = (Driver(fmus[n], f"{kind}-{n}") for n in ("MeasurementReplay", "SyncObserver",
                                                                        "ImpactPlant"))
        replay.initialize(file=str(tmp_path / "m.csv"))
        obs.initialize()
        sim.initialize(contact="rigid")
        rec = {"replay": np.empty((N, 6)), "observer": np.empty((N, 4)), "simulation": np.empty((N, 4))}
        for k in range(N):
            rec["replay"][k] = replay.get_many(["F[1]", "chi[1]", "q[1]", "q[2]", "u[1]", "u[2]"])
            rec["observer"][k] = obs.get_many(["q[1]", "q[2]", "u[1]", "u[2]"])
            rec["simulation"][k] = sim.get_many(["q[1]", "q[2]", "u[1]", "u[2]"])
            if k == N - 1:
                break
            F, chi = rec["replay"][k, 0], rec["replay"][k, 1]
            rate = replay.get("F_rate[1]")
            for d in (obs, sim):
                d.set_value("F[1]", F)
                d.set_value("F_rate[1]", rate)
            obs.set_value("chi[1]", bool(chi))
            for d in (replay, obs, sim):
                d.step(k * H, H)
        for d in (replay, obs, sim):
            d.close()
        records[kind] = rec
    for kind, rec in records.items():
        np.testing.assert_array_equal(rec["replay"], np.column_stack([meas.F, meas.chi, meas.q, meas.u]), kind)
        np.testing.assert_array_equal(rec["observer"], offline_obs.x, kind)
        np.testing.assert_array_equal(rec["simulation"], offline_sim.x, kind)
    assert offline_obs.impacts[-1, 0] > 5


# -- bad calls: statuses, never a crash --------------------------------------------------------------------------

def test_bad_calls_return_errors_and_the_instance_goes_on(native, paper):
    d = Driver(native["SyncObserver"], "bad")
    fmu = d.fmu
    with pytest.raises(FMICallException, match="status 3"):
        fmu.doStep(0.0, H)  # before initialization
    d.initialize()
    vr = {name: d.vr(name) for name in ("F[1]", "M[1,1]", "q[1]")}
    with pytest.raises(FMICallException, match="status 3"):
        fmu.setReal([vr["F[1]"]], [float("nan")])
    with pytest.raises(FMICallException, match="status 3"):
        fmu.setReal([vr["F[1]"]], [float("inf")])
    with pytest.raises(FMICallException, match="status 3"):
        fmu.doStep(0.0, 3e-5)  # not a multiple of h
    with pytest.raises(FMICallException, match="status 3"):
        fmu.doStep(1.0, H)  # not the FMU's time
    with pytest.raises(FMICallException, match="status 3"):
        fmu.setReal([vr["M[1,1]"]], [1.0])  # a fixed parameter after initialization
    with pytest.raises(FMICallException, match="status 3"):
        fmu.setReal([vr["q[1]"]], [1.0])  # an output
    with pytest.raises(FMICallException, match="status 3"):
        fmu.getReal([10_000])  # an unknown value reference
    state = fmu.getFMUstate()
    blob = bytearray(fmu.serializeFMUstate(state))
    for corrupt in (bytes(blob[:40]), bytes(b ^ 0xFF for b in blob[:8]) + bytes(blob[8:]), bytes(len(blob))):
        with pytest.raises(FMICallException, match="status 3"):
            fmu.deSerializeFMUstate(corrupt)
    assert "F[1] = nan is not finite" in d.log_text()
    assert "M[1,1] is a fixed parameter" in d.log_text()
    assert "q[1] is an output and cannot be set" in d.log_text()
    fmu.setReal([vr["F[1]"]], [1.0])
    fmu.doStep(0.0, H)  # and then a good call works
    assert fmu.getReal([vr["q[1]"]])[0] != 0.0
    fmu.freeFMUstate(state)
    d.close()


def test_instantiate_refuses_null_and_wrong_arguments_without_crashing(native, tmp_path):
    unzipped = tmp_path / "SyncObserver"
    with zipfile.ZipFile(native["SyncObserver"]) as zf:
        zf.extractall(unzipped)
    md = read_model_description(str(native["SyncObserver"]))
    lib = ctypes.CDLL(str(unzipped / "binaries" / "linux64" / "SyncObserver.so"))
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_void_p,
                                    ctypes.c_int, ctypes.c_int]
    resources = (unzipped / "resources").as_uri().encode()
    guid = md.guid.encode()
    assert lib.fmi2Instantiate(None, 1, guid, resources, None, 0, 0) is None  # NULL instance name
    assert lib.fmi2Instantiate(b"x", 0, guid, resources, None, 0, 0) is None  # model exchange
    assert lib.fmi2Instantiate(b"x", 1, b"{wrong}", resources, None, 0, 0) is None
    assert lib.fmi2Instantiate(b"x", 1, guid, b"file:///nonexistent", None, 0, 0) is None
    assert lib.fmi2Instantiate(b"x", 1, guid, None, None, 0, 0) is None
    assert lib.fmi2Instantiate(b"x", 1, None, resources, None, 0, 0) is None
    good = lib.fmi2Instantiate(b"x", 1, guid, resources, None, 0, 0)
    assert good is not None
    for name in ("fmi2DoStep", "fmi2Terminate", "fmi2ExitInitializationMode"):
        getattr(lib, name).restype = ctypes.c_int
    lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    assert lib.fmi2DoStep(None, 0.0, H, 1) == 3  # a NULL instance
    assert lib.fmi2DoStep(ctypes.c_void_p(good), 0.0, H, 1) == 3  # not initialized
    lib.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
    lib.fmi2FreeInstance(ctypes.c_void_p(good))
    lib.fmi2FreeInstance(None)


# -- FMUs that link anywhere: the standard headers, FMI2_FUNCTION_PREFIX, licenses -----------------------------

def test_the_fmi2_headers_are_the_standards_unmodified():
    standard = Path(pytest.importorskip("fmu_manipulation_toolbox").__file__).parent / "resources" / "fmi"
    ours = ROOT / "syncobs" / "native" / "third_party" / "fmi2"
    names = sorted(p.name for p in ours.glob("*.h"))
    assert names == ["fmi2FunctionTypes.h", "fmi2Functions.h", "fmi2TypesPlatform.h"]
    for name in names:
        assert (ours / name).read_bytes() == (standard / name).read_bytes(), name


def _c_compiler() -> tuple[list[str], list[str]]:
    """zig cc (no system compiler needed), else gcc; and the warning flags it takes."""
    from syncobs.native.build import NativeBuildError, zig_command

    strict = ["-Wall", "-Wextra", "-Wpedantic", "-Werror"]
    try:
        return zig_command() + ["cc"], strict
    except NativeBuildError:
        if shutil.which("gcc"):
            return [shutil.which("gcc")], strict
    pytest.skip("neither zig (the ziglang package) nor gcc: cannot compile the source FMUs")


def _prefixed_sources(fmu: Path, prefix: str, folder: Path) -> list[Path]:
    """The source FMU's C files, each wrapped in a file that defines FMI2_FUNCTION_PREFIX first (what an
    importer's -DFMI2_FUNCTION_PREFIX=<prefix> does for that FMU's files only)."""
    from xml.etree.ElementTree import fromstring

    src = folder / f"{prefix}src"
    with zipfile.ZipFile(fmu) as zf:
        for member in zf.namelist():
            if member.startswith("sources/"):
                zf.extract(member, folder / f"{prefix}fmu")
        names = [f.get("name") for f in fromstring(zf.read("modelDescription.xml")).iter("File")]
    (folder / f"{prefix}fmu" / "sources").rename(src)
    wrappers = []
    for name in names:
        wrapper = folder / f"{prefix}{name}"
        wrapper.write_text(f'#define FMI2_FUNCTION_PREFIX {prefix}\n#include "{src / name}"\n', encoding="utf-8")
        wrappers.append(wrapper)
    return wrappers


@pytest.mark.slow
def test_two_source_fmus_link_into_one_program_with_fmi2_function_prefix(native, tmp_path):
    """SyncObserver (A_) and ImpactPlant (B_) from their sources/ into one executable with a C host calling both
    prefixed APIs: it links (no symbol of one FMU collides with the other's: the FMI functions are renamed by
    the standard header, the core's by so_prefix.h) and both give the numbers of their shipped binaries."""
    cc, strict = _c_compiler()
    fmus = {"A_": native["SyncObserver"], "B_": native["ImpactPlant"]}
    sources = [f for prefix, fmu in fmus.items() for f in _prefixed_sources(fmu, prefix, tmp_path)]
    exe = tmp_path / "two_fmus"
    built = subprocess.run(cc + ["-std=c99", "-O2", "-ffp-contract=off", *strict, "-I", str(tmp_path / "A_src"),
                                 str(ROOT / "tests" / "c_host" / "two_fmus.c"), *map(str, sources), "-o", str(exe),
                                 "-lm"], capture_output=True, text=True, cwd=tmp_path, timeout=900)
    assert built.returncode == 0, ("a symbol of the core missing from syncobs/native/so_prefix.h?\n"
                                   + built.stderr[-4000:])
    steps, toggle, every = 1200, 100, 200
    args, drivers = [], {}
    for prefix, fmu in fmus.items():
        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        unzipped = tmp_path / f"{prefix}unzipped"
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(unzipped)
        args += [(unzipped / "resources").as_uri(), md.guid, str(vr["F[1]"]),
                 str(vr["chi[1]"]) if md.modelName == "SyncObserver" else "-1", str(vr["q[1]"]), str(vr["q[2]"])]
        drivers[prefix] = Driver(fmu, f"shipped-{prefix}")
    done = subprocess.run([str(exe), *args, str(steps), repr(H), str(toggle), str(every)], env={},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, f"{done.returncode}\n{done.stdout}\n{done.stderr}"
    linked = {"A_": [], "B_": []}
    for line in done.stdout.split("\n"):
        if line:
            label, k, q1, q2 = line.split()
            linked[label + "_"].append((int(k), float(q1), float(q2)))
    shipped = {"A_": [], "B_": []}
    for d in drivers.values():
        d.initialize()
    for k in range(steps):
        for prefix, d in drivers.items():
            d.set_value("F[1]", 2.0 + (k // toggle) % 2)
            if prefix == "A_":
                d.set_value("chi[1]", (k // toggle) % 2 == 1)
            d.step(k * H, H)
            if (k + 1) % every == 0:
                shipped[prefix].append((k + 1, *d.get_many(["q[1]", "q[2]"])))
    for d in drivers.values():
        d.close()
    for prefix in fmus:
        assert len(linked[prefix]) == steps // every
        np.testing.assert_allclose(np.array(linked[prefix]), np.array(shipped[prefix]), rtol=1e-12, atol=1e-15,
                                   err_msg=prefix)
    assert not np.allclose(np.array(linked["A_"])[:, 1:], np.array(linked["B_"])[:, 1:])  # two different FMUs


def test_every_fmu_carries_the_license_and_the_native_ones_the_fmi_headers_license(native, tmp_path):
    python_kind = build_fmus(ROOT / "fmu_src", tmp_path)
    ours = (ROOT / "LICENSE").read_bytes()
    headers = ROOT / "syncobs" / "native" / "third_party" / "fmi2"
    headers_license = (headers / "LICENSE.txt").read_bytes()
    assert b"MIT License" in ours and b"2-Clause BSD License" in headers_license
    assert b"Modelica Association" in (headers / "fmi2Functions.h").read_bytes()
    fmus = [*native.values(), *python_kind]
    assert len(fmus) == 2 * 4
    for fmu in fmus:
        with zipfile.ZipFile(fmu) as zf:
            assert zf.read("documentation/licenses/LICENSE") == ours, fmu
            if fmu in native.values():
                assert any(n.startswith("sources/fmi2") and n.endswith(".h") for n in zf.namelist())
                assert zf.read("sources/fmi2_headers_LICENSE.txt") == headers_license, fmu


_START_VALUES_IN_LOCALE = r"""
import json, locale, sys
locale.setlocale(locale.LC_ALL, sys.argv[1])
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
md = read_model_description(sys.argv[2])
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(sys.argv[2]), modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="comma")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
reals = [v for v in md.modelVariables if v.type == "Real" and v.causality == "parameter" and v.start is not None]
print(json.dumps({v.name: [float(v.start), fmu.getReal([v.valueReference])[0]] for v in reals}))
fmu.terminate()
fmu.freeInstance()
"""


@pytest.mark.slow
def test_a_host_with_a_decimal_comma_locale_gets_the_start_values_of_the_model_description(native, tmp_path):
    found = comma_locale(tmp_path)
    if found is None:
        pytest.skip("no locale with a decimal comma installed, and localedef cannot make one")
    name, env = found
    done = subprocess.run([sys.executable, "-c", _START_VALUES_IN_LOCALE, name, str(native["ImpactPlant"])],
                          capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    values = json.loads(done.stdout)
    assert values["M[1,1]"][0] != int(values["M[1,1]"][0])   # a value a decimal comma would cut short
    assert {k: v[1] for k, v in values.items()} == {k: v[0] for k, v in values.items()}
