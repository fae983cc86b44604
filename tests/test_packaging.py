"""The package as an adopter gets it: a non-editable install that finds its FMU scripts and
scenarios, FMUs that declare what they need and import only that, complete FMU metadata."""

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


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv with ``pip install .`` of a copy of the project (not editable)."""
    root = tmp_path_factory.mktemp("wheel")
    src = _source_copy(root / "src")
    env_dir = root / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    bindir = env_dir / ("Scripts" if os.name == "nt" else "bin")
    proc = subprocess.run([str(bindir / "python"), "-m", "pip", "install", "-q", str(src)], capture_output=True,
                          text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    shutil.rmtree(src)  # nothing of the source tree is left to find
    return bindir, root


def _run(bindir: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SYNCOBS_ZIG")}
    env["SYNCOBS_FMU_CACHE"] = str(cwd / "fmu-cache")
    return subprocess.run([str(bindir / "syncobs"), *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=1200)


def test_a_wheel_install_runs_scenarios_builds_fmus_and_says_its_version(installed):
    bindir, root = installed
    work = root / "elsewhere"
    work.mkdir()
    where = subprocess.run([str(bindir / "python"), "-c", "import syncobs.shipped as s; print(s.scenarios_dir())"],
                           cwd=work, capture_output=True, text=True)
    assert "site-packages" in where.stdout, where.stdout + where.stderr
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
