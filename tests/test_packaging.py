"""The package as an adopter gets it: a non-editable install that finds its FMU scripts and
scenarios, FMUs that declare what they need and import only that, complete FMU metadata."""

import json
import os
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from syncobs.fmi.build import build_fmus

ROOT = Path(__file__).resolve().parents[1]


def _source_copy(dest: Path) -> Path:
    """The project's files as a clean checkout has them (git's list, or the tree without build output)."""
    try:
        files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
        names = [n for n in files.decode().split("\0") if n]
    except (OSError, subprocess.CalledProcessError):
        names = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file()
                 and not {".venv", ".git", "_build", "__pycache__", "runs", "build"} & set(p.relative_to(ROOT).parts)]
    for name in names:
        if (ROOT / name).is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, dest / name)
    return dest


def _venv_over_this_environment(env_dir: Path) -> Path:
    """A venv without pip whose site-packages also lists this interpreter's site folders (one line each in
    a .pth: the installed wheel's dependencies are this environment's, already resolved by its own install;
    no .pth file of theirs runs, so no editable syncobs either). Returns its bin folder."""
    import sysconfig

    venv.EnvBuilder(with_pip=False).create(env_dir)
    bindir = env_dir / ("Scripts" if os.name == "nt" else "bin")
    site = subprocess.run([str(bindir / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    ours = dict.fromkeys(sysconfig.get_paths()[key] for key in ("purelib", "platlib"))
    (Path(site) / "_this_environment.pth").write_text("\n".join(ours) + "\n", encoding="utf-8")
    return bindir


@pytest.fixture(scope="module")
def installed(dists):
    """The wheel of :func:`dists` installed (not editable) into a fresh venv over this environment's
    dependencies; pip checks that they satisfy what the wheel requires."""
    root, whl, _ = dists
    bindir = _venv_over_this_environment(root / "venv")
    for args in (("install", "-q", "--no-deps", "--no-index", str(whl)), ("check",)):
        proc = _pip("--python", str(bindir / "python"), *args)
        assert proc.returncode == 0, (args, proc.stdout[-2000:] + proc.stderr[-4000:])
    return bindir, root


def _clean_env() -> dict[str, str]:
    """This environment without what would point the installed package back at a source tree."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SYNCOBS_ZIG")}


def _run(bindir: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = _clean_env()
    env["SYNCOBS_FMU_CACHE"] = str(cwd / "fmu-cache")
    return subprocess.run([str(bindir / "syncobs"), *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=1200)


@pytest.mark.integration
@pytest.mark.slow
def test_a_wheel_install_runs_scenarios_builds_fmus_and_says_its_version(installed):
    bindir, root = installed
    work = root / "elsewhere"
    work.mkdir()
    where = subprocess.run([str(bindir / "python"), "-c", "import syncobs.shipped as s; print(s.scenarios_dir())"],
                           cwd=work, env=_clean_env(), capture_output=True, text=True)
    assert where.stdout.startswith(str(root / "venv")) and "site-packages" in where.stdout, where.stdout + where.stderr
    version = _run(bindir, work, "--version")
    assert version.returncode == 0 and version.stdout.startswith("syncobs "), version.stderr
    for args in (("run", "sync_demo", "--stop-time", "0.5", "--quiet"),
                 ("run", "sync_demo", "--stop-time", "0.5", "--quiet", "--native", "--force"),
                 ("build-fmu", "--out", "fmus"), ("build-fmu", "--native", "--out", "native")):
        proc = _run(bindir, work, *args)
        assert proc.returncode == 0, (args, proc.stdout[-2000:], proc.stderr[-4000:])
    assert (work / "runs" / "sync_demo.mcap").is_file()
    for folder in ("fmus", "native"):
        assert sorted(p.name for p in (work / folder).glob("*.fmu")) == [
            "AdaptiveSyncObserver.fmu", "ImpactPlant.fmu", "MeasurementReplay.fmu", "SyncObserver.fmu"]
    sweep = _run(bindir, work, "sweep", "detection_latency", "--samples", "2", "--workers", "1", "--out", "sw")
    assert sweep.returncode == 0, sweep.stderr[-3000:]  # a shipped sweep by its name


@pytest.fixture(scope="module", params=["pythonfmu", "native"])
def built(tmp_path_factory, request):
    out = tmp_path_factory.mktemp(f"meta_{request.param}")
    return request.param, {p.stem: p for p in build_fmus(ROOT / "fmu_src", out, native=request.param == "native")}


def test_every_fmu_declares_its_outputs_experiment_and_variants(built):
    kind, fmus = built
    for name, path in fmus.items():
        md = read_model_description(str(path))
        assert md.defaultExperiment is not None and md.defaultExperiment.stepSize, name
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        assert [u.variable for u in md.outputs] == outputs, name
        assert all(u.dependencies == [] for u in md.outputs), name  # no direct feedthrough, said explicitly
        assert any(v.type == "Enumeration" for v in md.modelVariables), name


@pytest.mark.integration
@pytest.mark.slow
def test_pythonfmu_fmus_list_their_host_requirements_for_pythonfmu_deploy(built, tmp_path):
    kind, fmus = built
    if kind != "pythonfmu":
        pytest.skip("the native FMUs need nothing from the host")
    for name, path in fmus.items():
        with zipfile.ZipFile(path) as zf:
            wanted = zf.read("resources/requirements.txt").decode().split()
        assert wanted[0].startswith("numpy"), name
        assert any(w.startswith("mcap") for w in wanted) == (name == "MeasurementReplay"), name
    # pythonfmu's own deploy command finds the file and installs (here: finds installed) what it lists
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "deploy", "-f", str(fmus["SyncObserver"])],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "numpy" in proc.stdout


def test_the_observer_fmu_imports_only_what_it_uses(built, tmp_path):
    kind, fmus = built
    if kind != "pythonfmu":
        pytest.skip("the native FMU has no Python inside")
    code = (
        "import os, sys\nfrom fmpy import read_model_description, extract\nfrom fmpy.fmi2 import FMU2Slave\n"
        "path = sys.argv[1]\nmd = read_model_description(path)\nbefore = set(sys.modules)\n"
        "fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,"
        " instanceName='o')\nfmu.instantiate()\nfmu.setupExperiment(startTime=0.0)\nfmu.enterInitializationMode()\n"
        "fmu.exitInitializationMode()\nfmu.doStep(0.0, 5e-5)\n"
        "print(' '.join(sorted({m.split('.')[0] for m in set(sys.modules) - before})))\n"
        "sys.stdout.flush()\nos._exit(0)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(fmus["SyncObserver"])], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    loaded = set(proc.stdout.split())
    assert "syncobs" in loaded
    assert not loaded & {"scipy", "matplotlib", "mcap", "zstandard", "google", "fmpy_ssp", "pandas"}, loaded


def test_a_ziglang_without_its_main_module_is_no_compiler(tmp_path, monkeypatch):
    """PyPI's empty ``ziglang`` 0.0.0 imports but cannot run as ``python -m ziglang``: the build says
    "no zig compiler", as for a missing one, instead of failing later in a subprocess."""
    from syncobs.native.build import NativeBuildError, zig_command

    (tmp_path / "ziglang").mkdir()
    (tmp_path / "ziglang" / "__init__.py").write_text("")
    monkeypatch.delenv("SYNCOBS_ZIG", raising=False)
    monkeypatch.syspath_prepend(str(tmp_path))
    for name in [m for m in sys.modules if m == "ziglang" or m.startswith("ziglang.")]:
        monkeypatch.delitem(sys.modules, name)
    with pytest.raises(NativeBuildError, match="no zig compiler"):
        zig_command()
    (tmp_path / "ziglang" / "__main__.py").write_text("")
    for name in [m for m in sys.modules if m == "ziglang" or m.startswith("ziglang.")]:
        monkeypatch.delitem(sys.modules, name)
    assert zig_command()[-2:] == ["-m", "ziglang"]


_FAKE_ZIG = r'''
import json, os, sys
args = sys.argv[1:]
if args == ["version"]:
    print("0.0.0-fake")
    sys.exit(0)
with open(os.environ["FAKE_ZIG_LOG"], "a") as log:
    log.write(json.dumps(args) + "\n")
target = args[args.index("-target") + 1]
head = {"x86_64-macos": b"\xcf\xfa\xed\xfe\x07\x00\x00\x01\x03\x00\x00\x00",
        "aarch64-macos": b"\xcf\xfa\xed\xfe\x0c\x00\x00\x01\x00\x00\x00\x00"}.get(target.rsplit(".", 2)[0], b"bin")
with open(args[args.index("-o") + 1], "wb") as out:
    out.write(head + target.encode())
'''


def test_the_build_compiles_only_the_binaries_whose_inputs_changed(tmp_path, monkeypatch):
    """A stand-in zig records each compile: an unchanged tree compiles nothing; a C file or a header
    only the host library includes recompiles the host library alone; a header every binary includes,
    or a compile flag, recompiles all five compiles (four binaries, darwin64 of two slices)."""
    from syncobs.native import build

    src = tmp_path / "native"
    shutil.copytree(ROOT / "syncobs" / "native", src, ignore=shutil.ignore_patterns("_build", "__pycache__"))
    (src / "host_only.h").write_text("#define SO_HOST_ONLY 1\n")
    loop = src / "loop.c"
    loop.write_text('#include "host_only.h"\n' + loop.read_text())
    (tmp_path / "zig.py").write_text(_FAKE_ZIG)
    calls = tmp_path / "calls.jsonl"
    monkeypatch.setenv("FAKE_ZIG_LOG", str(calls))
    monkeypatch.setenv("SYNCOBS_ZIG", f"{sys.executable} {tmp_path / 'zig.py'}")
    monkeypatch.setattr(build, "HERE", src)
    dest = tmp_path / "out"

    def compiles() -> list[list[str]]:
        build.build_all(dest)
        done = [json.loads(line) for line in calls.read_text().splitlines()] if calls.exists() else []
        calls.unlink(missing_ok=True)
        return done

    def outputs(done) -> list[str]:
        return sorted(Path(c[c.index("-o") + 1]).name + "@" + c[c.index("-target") + 1] for c in done)

    every = ["libsyncobs.so@x86_64-linux-gnu.2.17"] + [
        f"{stem}{ext}@{target}" for stem in ("syncobs_fmu", "syncobs_fmu3")
        for ext, target in ((".dll", "x86_64-windows-gnu"), (".dylib", "aarch64-macos.11.0"),
                            (".dylib", "x86_64-macos.11.0"), (".so", "x86_64-linux-gnu.2.17"))]
    assert outputs(compiles()) == sorted(every)
    manifest = json.loads((dest / "manifest.json").read_text())
    assert manifest["sources"] and len(manifest["binaries"]) == 7  # the two darwin slices make one binary
    assert compiles() == []
    with open(src / "metrics.c", "a") as f:
        f.write("\n/* edited */\n")
    assert outputs(compiles()) == ["libsyncobs.so@x86_64-linux-gnu.2.17"]
    (src / "host_only.h").write_text("#define SO_HOST_ONLY 2\n")
    assert outputs(compiles()) == ["libsyncobs.so@x86_64-linux-gnu.2.17"]
    with open(src / "core.h", "a") as f:
        f.write("\n/* edited */\n")
    assert outputs(compiles()) == sorted(every)
    monkeypatch.setattr(build, "_CFLAGS", build._CFLAGS + ["-DSO_EXTRA"])
    assert outputs(compiles()) == sorted(every)
    (dest / "fmu" / "win64" / "syncobs_fmu.dll").unlink()
    assert outputs(compiles()) == ["syncobs_fmu.dll@x86_64-windows-gnu"]
    fat = (dest / "fmu" / "darwin64" / "syncobs_fmu.dylib").read_bytes()
    assert fat[:8] == bytes.fromhex("cafebabe00000002")


def _wheel_tags(whl: Path) -> tuple[str, set[str], str]:
    """The tag of a wheel's file name, its WHEEL metadata's tags and Root-Is-Purelib."""
    with zipfile.ZipFile(whl) as zf:
        wheel = next(n for n in zf.namelist() if n.endswith(".dist-info/WHEEL"))
        meta = zf.read(wheel).decode().splitlines()
    tags = {line.split(":", 1)[1].strip() for line in meta if line.startswith("Tag:")}
    pure = next(line.split(":", 1)[1].strip() for line in meta if line.startswith("Root-Is-Purelib:"))
    return "-".join(whl.stem.split("-")[-3:]), tags, pure


def _binary_format(data: bytes) -> str:
    """What an external reader says a binary is: ELF machine, PE machine, or the Mach-O architectures."""
    import io

    if data[:4] == b"\x7fELF":
        from elftools.elf.elffile import ELFFile
        return "ELF " + ELFFile(io.BytesIO(data)).header["e_machine"]
    if data[:2] == b"MZ":
        import pefile
        return "PE " + pefile.MACHINE_TYPE[pefile.PE(data=data, fast_load=True).FILE_HEADER.Machine]
    import tempfile

    from macholib.mach_o import CPU_TYPE_NAMES
    from macholib.MachO import MachO
    with tempfile.NamedTemporaryFile(suffix=".dylib", delete=False) as f:
        f.write(data)
    try:
        return "Mach-O " + "+".join(sorted(CPU_TYPE_NAMES[h.header.cputype] for h in MachO(f.name).headers))
    finally:
        os.unlink(f.name)


def _glibc_needs(data: bytes) -> tuple[int, ...]:
    """The newest GLIBC_x.y version an ELF library asks for; every symbol it imports must be versioned
    (an unversioned one is no glibc or libm function: nothing on a manylinux system would provide it)."""
    import io

    from elftools.elf.elffile import ELFFile
    elf = ELFFile(io.BytesIO(data))
    dynsym, versym = elf.get_section_by_name(".dynsym"), elf.get_section_by_name(".gnu.version")
    imported = [(sym.name, versym.get_symbol(i).entry["ndx"]) for i, sym in enumerate(dynsym.iter_symbols())
                if sym.name and sym["st_shndx"] == "SHN_UNDEF" and sym["st_info"]["bind"] != "STB_WEAK"]
    assert imported and all(ndx not in ("VER_NDX_LOCAL", "VER_NDX_GLOBAL", 0, 1) for _, ndx in imported), imported
    needs = [aux.name for _, auxes in elf.get_section_by_name(".gnu.version_r").iter_versions() for aux in auxes]
    return max(tuple(int(x) for x in n.split("_", 1)[1].split(".")) for n in needs if n.startswith("GLIBC_"))


def _pip(*args: str, env_extra: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SYNCOBS_ZIG", "SYNCOBS_WHEEL_PLATFORM")}
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-m", "pip", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=1800)


def _would_install(whl: Path, platform_tag: str) -> bool:
    """pip's own answer (``--target`` only because pip < 24 wants one with ``--platform``; nothing is written)."""
    proc = _pip("install", "--dry-run", "--no-index", "--target", str(whl.parent / "never-written"), "--platform",
                platform_tag, "--only-binary=:all:", "--no-deps", "--python-version", "3.11", str(whl))
    return proc.returncode == 0 and "Would install" in proc.stdout


@pytest.fixture(scope="module")
def dists(tmp_path_factory):
    """From a copy of the tree: its sdist, and ``pip wheel .`` (this machine's wheel)."""
    root = tmp_path_factory.mktemp("dists")
    src = _source_copy(root / "src")
    out = root / "dist"
    proc = _pip("wheel", ".", "--no-deps", "-w", str(out), cwd=src)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    env_dir = root / "sdist-venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    bindir = env_dir / ("Scripts" if os.name == "nt" else "bin")
    proc = _pip("--python", str(bindir / "python"), "install", "-q", "setuptools>=77")
    assert proc.returncode == 0, proc.stderr[-2000:]
    proc = subprocess.run([str(bindir / "python"), "-c", f"from setuptools import build_meta as b; "
                           f"print(b.build_sdist({str(out)!r}))"], cwd=src, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    shutil.rmtree(src)  # nothing of the source tree is left to find
    return root, next(out.glob("*.whl")), out / proc.stdout.split()[-1]


@pytest.mark.integration
@pytest.mark.slow
def test_the_wheel_is_tagged_with_the_platform_of_the_host_library_inside(dists):
    _, whl, _ = dists
    name_tag, tags, pure = _wheel_tags(whl)
    assert name_tag == "py3-none-manylinux2014_x86_64" and tags == {name_tag} and pure == "false"
    with zipfile.ZipFile(whl) as zf:
        names = zf.namelist()
        hosts = [n for n in names if n.startswith("syncobs/native/_build/host/") and not n.endswith("/")]
        assert hosts == ["syncobs/native/_build/host/libsyncobs.so"]
        assert _binary_format(zf.read(hosts[0])) == "ELF EM_X86_64"
        assert _glibc_needs(zf.read(hosts[0])) <= (2, 17)  # manylinux2014's floor
        fmus = {(n.split("/")[-2], n.split("/")[-1].split(".")[0]): _binary_format(zf.read(n))
                for n in names if "/_build/fmu/" in n}
        assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names), names
    formats = {"linux64": "ELF EM_X86_64", "win64": "PE IMAGE_FILE_MACHINE_AMD64", "darwin64": "Mach-O ARM64+x86_64"}
    assert fmus == {(plat, stem): f for plat, f in formats.items() for stem in ("syncobs_fmu", "syncobs_fmu3")}
    assert not _would_install(whl, "win_amd64")
    assert not _would_install(whl, "macosx_11_0_arm64")
    assert _would_install(whl, "manylinux2014_x86_64")


@pytest.mark.integration
@pytest.mark.slow
def test_the_sdist_carries_the_c_sources_the_build_and_the_license_but_no_binaries(dists):
    import tarfile

    _, _, sdist = dists
    with tarfile.open(sdist) as tf:
        names = {n.split("/", 1)[1] for n in tf.getnames() if "/" in n}
    native = {p.name for p in (ROOT / "syncobs" / "native").iterdir() if p.suffix in (".c", ".h", ".py")}
    assert {f"syncobs/native/{n}" for n in native} <= names
    fmi2 = ROOT / "syncobs" / "native" / "third_party" / "fmi2"
    assert {f"syncobs/native/third_party/fmi2/{p.name}" for p in fmi2.glob("*.h")} <= names
    assert {"LICENSE", "pyproject.toml"} <= names
    assert not [n for n in names if "_build" in n or n.endswith((".so", ".dll", ".dylib"))]


@pytest.mark.integration
@pytest.mark.slow
def test_a_cross_built_windows_wheel_from_the_sdist_carries_a_pe_host_library(dists):
    """Cross-built (one more compile of the four binaries, about a minute): SYNCOBS_WHEEL_PLATFORM=win_amd64."""
    root, _, sdist = dists
    out = root / "win"
    proc = _pip("wheel", str(sdist), "--no-deps", "-w", str(out), env_extra={"SYNCOBS_WHEEL_PLATFORM": "win_amd64"})
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    whl = next(out.glob("*.whl"))
    name_tag, tags, pure = _wheel_tags(whl)
    assert name_tag == "py3-none-win_amd64" and tags == {name_tag} and pure == "false"
    with zipfile.ZipFile(whl) as zf:
        hosts = [n for n in zf.namelist() if n.startswith("syncobs/native/_build/host/") and not n.endswith("/")]
        assert hosts == ["syncobs/native/_build/host/libsyncobs.dll"]
        assert _binary_format(zf.read(hosts[0])) == "PE IMAGE_FILE_MACHINE_AMD64"
        fmus = sorted(n.split("/_build/fmu/")[1] for n in zf.namelist() if "/_build/fmu/" in n and not n.endswith("/"))
        assert fmus == [f"{plat}/syncobs_fmu{v}.{ext}" for plat, ext in
                        (("darwin64", "dylib"), ("linux64", "so"), ("win64", "dll")) for v in ("", "3")]
    assert _would_install(whl, "win_amd64")
    assert not _would_install(whl, "manylinux2014_x86_64")


def test_an_unknown_wheel_platform_is_refused_by_name(monkeypatch):
    from syncobs.native.build import NativeBuildError, build_all

    monkeypatch.setenv("SYNCOBS_ZIG", f"{sys.executable} -c pass")
    with pytest.raises(NativeBuildError, match="unknown wheel platform 'win32'"):
        build_all(ROOT / "no-such-build", wheel_platform="win32")


def test_the_package_zig_compiles_with_its_lib_folder_at_a_path_that_does_not_change(tmp_path, monkeypatch):
    """zig keys its cache of libc parts by its lib folder's path, which pip's build environments change at
    every install: the build points ``ZIG_LIB_DIR`` at one copy per zig version in zig's global cache
    (hard links of the package's files), made once and found complete the next time."""
    from syncobs.native import build

    monkeypatch.delenv("SYNCOBS_ZIG", raising=False)
    monkeypatch.delenv("ZIG_LIB_DIR", raising=False)
    monkeypatch.setenv("ZIG_GLOBAL_CACHE_DIR", str(tmp_path / "zig-cache"))
    zig = build.zig_command()
    env = build._zig_env(zig)
    version = build._zig_version(zig)
    stable = tmp_path / "zig-cache" / "syncobs" / f"zig-lib-{version}"
    assert env is not None and env["ZIG_LIB_DIR"] == str(stable)
    package_lib = build._zig_settings(zig)["lib_dir"]
    assert "ziglang" in package_lib.parts
    some = next(p for p in sorted(package_lib.rglob("*.h")))
    copy = stable / some.relative_to(package_lib)
    assert copy.read_bytes() == some.read_bytes()
    marker = stable / ".syncobs-complete"
    made = marker.stat().st_mtime_ns
    assert build._zig_env(zig)["ZIG_LIB_DIR"] == str(stable) and marker.stat().st_mtime_ns == made
    assert not list(stable.parent.glob("*.part"))
    monkeypatch.setenv("SYNCOBS_ZIG", " ".join(zig))
    assert build._zig_env(zig) is None  # a zig command of the user's own: its own settings
