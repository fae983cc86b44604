"""The SyncObserver FMU run from a plain C host (tests/c_host/fmu_host.c), no Python in the
host: same numbers as through fmpy in-process.

How to run the syncobs FMUs from a non-Python host (Linux)
=========================================================

The FMU binary ``binaries/linux64/<modelIdentifier>.so`` embeds CPython (pythonfmu 0.7) but is
not linked against libpython, and the FMU bundles only the syncobs package (in ``resources/``),
not its dependencies (numpy, scipy, numba). With ``PY`` the Python of the environment those are
installed in (here the project venv, ``.venv/bin/python``)::

    PY=.venv/bin/python
    LIBPYTHON=$($PY -c "import os, sysconfig as s; print(os.path.join(s.get_config_var('LIBDIR'), s.get_config_var('INSTSONAME')))")
    SITE=$($PY -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
    unzip -q SyncObserver.fmu -d SyncObserver
    LD_PRELOAD=$LIBPYTHON PYTHONPATH=$SITE ./fmu_host SyncObserver SyncObserver <guid> 0 1 2 3

(here: ``LD_PRELOAD=/root/.pyenv/versions/3.11.7/lib/libpython3.11.so.1.0
PYTHONPATH=/work/main/.venv/lib/python3.11/site-packages``; ``<guid>`` and the value
references of F[1], chi[1], q[1], q[2] come from modelDescription.xml). Nothing else is needed:
the test runs the host with exactly these two variables and no other environment at all (no
PATH, no HOME). Found by leaving each out:

- ``LD_PRELOAD`` (libpython) is required: without it ``dlopen()`` of the FMU fails with
  ``undefined symbol: _Py_NoneStruct``. A host can instead ``dlopen(libpython, RTLD_NOW |
  RTLD_GLOBAL)`` itself before loading the FMU (``fmu_host --libpython $LIBPYTHON ...``); then
  only ``PYTHONPATH`` is needed in the environment.
- ``PYTHONPATH`` (the venv's site-packages) is required: the embedded interpreter starts from
  the base installation (``sys.prefix == sys.base_prefix``, its own site-packages) and does not
  see the venv, so instantiation fails with ``Fatal py exception encountered: [ctor]
  findClass ... ModuleNotFoundError("No module named 'numba'")`` (the base install here happens
  to have numpy and scipy, not numba) and ``fmi2Instantiate`` returns NULL. Without a venv
  (dependencies installed into the base interpreter) it is not needed.
- ``PYTHONHOME`` is not needed: libpython finds its standard library from the prefix compiled
  into it (``sysconfig.get_config_var('prefix')``, equal to ``sys.base_prefix`` unless the
  installation was moved; only then set ``PYTHONHOME=$($PY -c "import sys;
  print(sys.base_prefix)")``). Setting it changes nothing here; a wrong one kills the host
  process (``init_fs_encoding: failed to get the Python codec``, exit status 1).

One more thing, for the host code rather than the environment: call the FMU's exported
``finalizePythonInterpreter()`` after the last ``fmi2FreeInstance`` (or leave with
``_exit()``). Otherwise pythonfmu finalizes the interpreter from inside ``exit()`` and then
releases its already-destroyed global ``shared_ptr<PyState>`` a second time; with
numpy/scipy/numba loaded the process then dies at exit (SIGSEGV or ``free(): corrupted unsorted
chunks``) in most runs (SyncObserver: 52 of 82 here), after all results were printed. See
the comment at the top of fmu_host.c; ``fmu_host --no-finalize`` shows it. Python hosts
(fmpy), where pythonfmu neither starts nor finalizes the interpreter, still get the second
release of the freed ``shared_ptr`` (an abort now and then); syncobs's processes call the
finalizer at exit (syncobs.fmi.teardown, tested in test_pythonfmu_exit.py).
"""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from syncobs.fmi.build import build_fmus

from fmu_driver import Driver

ROOT = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.integration, pytest.mark.slow]  # a C host built with gcc
HOST_SOURCE = ROOT / "tests" / "c_host" / "fmu_host.c"

N_STEPS = 2000
DT = 5e-5
TOGGLE_EVERY = 100
FORCE = 2.0


def _libpython() -> Path:
    return Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")


def _site_packages() -> str:
    paths = sysconfig.get_paths()
    return os.pathsep.join(dict.fromkeys([paths["purelib"], paths["platlib"]]))


def _env(preload=True, pythonpath=True, **extra) -> dict:
    """The whole environment of the host process: only what the recipe says."""
    env = {}
    if preload:
        env["LD_PRELOAD"] = str(_libpython())
    if pythonpath:
        env["PYTHONPATH"] = _site_packages()
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc is not installed: cannot build the C host")
    exe = tmp_path_factory.mktemp("c_host") / "fmu_host"
    done = subprocess.run([gcc, "-O2", "-Wall", "-Wextra", "-o", str(exe), str(HOST_SOURCE), "-ldl"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return exe


@pytest.fixture(scope="module")
def observer_fmu(tmp_path_factory):
    out = tmp_path_factory.mktemp("c_host_fmus")
    paths = build_fmus(ROOT / "fmu_src", out, only=("SyncObserver",))
    return {p.stem: p for p in paths}["SyncObserver"]


@pytest.fixture(scope="module")
def unzipped(observer_fmu, tmp_path_factory):
    dest = tmp_path_factory.mktemp("SyncObserver_unzipped")
    with zipfile.ZipFile(observer_fmu) as zf:
        zf.extractall(dest)
    return dest


@pytest.fixture(scope="module")
def host_args(observer_fmu, unzipped):
    """Positional arguments of fmu_host, the GUID and value references read from the modelDescription."""
    md = read_model_description(str(observer_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert md.coSimulation is not None
    return [str(unzipped), md.coSimulation.modelIdentifier, md.guid,
            *(str(vr[name]) for name in ("F[1]", "chi[1]", "q[1]", "q[2]")),
            str(N_STEPS), repr(DT), str(TOGGLE_EVERY)]


@pytest.fixture(scope="module")
def reference(observer_fmu):
    """The same step sequence as fmu_host.c, through fmpy in this process."""
    d = Driver(observer_fmu, "reference")
    try:
        d.initialize()
        for k in range(N_STEPS):
            d.set_value("F[1]", FORCE)
            d.set_value("chi[1]", (k // TOGGLE_EVERY) % 2 == 1)
            d.step(k * DT, DT)
        return {"q[1]": d.get("q[1]"), "q[2]": d.get("q[2]")}
    finally:
        d.close()


def _run(host, options, args, env):
    return subprocess.run([str(host), *options, *args], env=env, capture_output=True, text=True, timeout=300)


def _parse(stdout):
    values = {}
    for line in stdout.splitlines():
        name, sep, value = line.partition("=")
        if sep:
            values[name] = float(value)
    return values


@pytest.mark.parametrize("how", ["LD_PRELOAD", "host dlopens libpython", "LD_PRELOAD and PYTHONHOME"])
def test_c_host_gives_the_fmpy_numbers(host, host_args, reference, how):
    options = []
    if how == "LD_PRELOAD":
        env = _env()
    elif how == "host dlopens libpython":
        env = _env(preload=False)
        options = ["--libpython", str(_libpython())]
    else:
        env = _env(PYTHONHOME=sys.base_prefix)
    done = _run(host, options, host_args, env)
    # a clean exit too: the host shuts the interpreter down before exit() (finalizePythonInterpreter)
    assert done.returncode == 0, f"exit status {done.returncode}\n{done.stdout}\n{done.stderr}"
    got = _parse(done.stdout)
    assert set(got) == {"q[1]", "q[2]"}, done.stdout
    assert reference["q[1]"] != 0.0 and reference["q[2]"] != 0.0
    for name, value in reference.items():
        assert got[name] == pytest.approx(value, rel=1e-12, abs=0.0), name


def test_without_libpython_the_fmu_does_not_load(host, host_args):
    done = _run(host, [], host_args, _env(preload=False))
    assert done.returncode == 3, done.stderr
    assert "undefined symbol: _Py" in done.stderr


def test_without_pythonpath_the_venv_is_not_seen(host, host_args, reference):
    """Without PYTHONPATH the embedded interpreter sees only the base installation's packages."""
    base_python = Path(sys.base_prefix) / "bin" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    base_has_all = subprocess.run([str(base_python), "-c", "import numpy, scipy"], env={},
                                  capture_output=True).returncode == 0
    done = _run(host, [], host_args, _env(pythonpath=False))
    if sys.prefix == sys.base_prefix or base_has_all:
        assert done.returncode == 0, done.stderr
        assert _parse(done.stdout)["q[1]"] == pytest.approx(reference["q[1]"], rel=1e-12, abs=0.0)
    else:
        assert done.returncode == 4, done.stderr
        assert "ModuleNotFoundError" in done.stderr and "fmi2Instantiate failed" in done.stderr
