"""A process that ran a pythonfmu 0.7 FMU exits without pythonfmu's teardown touching freed memory.

At ``exit()`` the wrapper's global ``shared_ptr<PyState>`` is destroyed by the C++ exit handlers
and then released again by the library destructor (``onLibraryUnload`` →
``finalizePythonInterpreter``), in freed heap memory: glibc aborts at random
(``corrupted double-linked list``), see :mod:`syncobs.fmi.teardown`. Whether the heap damage
shows depends on the allocator's state, so the tests read it with valgrind, which reports the
access every time; our Python processes call the finalizer from :mod:`atexit`, a C host after
its last ``fmi2FreeInstance`` (tests/c_host/fmu_host.c).
"""

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from syncobs.fmi.build import build_fmus

ROOT = Path(__file__).resolve().parents[1]
VALGRIND = shutil.which("valgrind")
GCC = shutil.which("gcc")
needs_valgrind = pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed")
needs_linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the pythonfmu teardown on Linux")
# memcheck's addressability checks only: an access in freed memory is an "Invalid read/write" either way; the
# definedness tracking and the leak scan at exit (a quarter of the run's time here) report nothing read below
MEMCHECK = ("--num-callers=8", "--undef-value-errors=no", "--leak-check=no")
pytestmark = [pytest.mark.integration, pytest.mark.slow]  # valgrind, and a C host built with gcc


@pytest.fixture(scope="module")
def pythonfmu_fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("exit_fmus")
    paths = build_fmus(ROOT / "fmu_src", out, only=("SyncObserver", "ImpactPlant"))
    return {p.stem: p for p in paths}


def _teardown_errors(valgrind_stderr: str) -> list[str]:
    """The valgrind error records whose stack passes through pythonfmu's finalizer."""
    records = re.split(r"\n==\d+== \n", valgrind_stderr)
    return [r for r in records if "finalizePythonInterpreter" in r and re.search(r"Invalid (read|write)", r)]


def _python_child(fmus, finalize_at_exit: bool) -> str:
    return (
        "import atexit, sys; sys.path.insert(0, %r)\n"
        "from fmu_driver import Driver\n"
        "from syncobs.fmi.teardown import finalize_pythonfmu_libraries\n"
        "if not %r:\n"
        "    atexit.unregister(finalize_pythonfmu_libraries)\n"
        "d = Driver(%r, 'first'); d.initialize(); d.step(0.0, 5e-5); d.close()\n"
        "d = Driver(%r, 'second'); d.initialize(); d.step(0.0, 5e-5); d.close()\n"
        "print('ok')\n"
    ) % (str(ROOT / "tests"), finalize_at_exit, str(fmus["ImpactPlant"]), str(fmus["SyncObserver"]))


@needs_linux
@needs_valgrind
def test_a_python_host_that_ran_pythonfmu_fmus_exits_without_touching_freed_memory(pythonfmu_fmus, tmp_path):
    """With syncobs's atexit finalizer no access in freed memory at exit; without it (the
    control, pythonfmu alone) valgrind sees the wrapper's destructor read the freed PyState."""
    errors = {}
    for finalize in (False, True):
        done = subprocess.run([VALGRIND, *MEMCHECK, sys.executable, "-c", _python_child(pythonfmu_fmus, finalize)],
                              capture_output=True, text=True, timeout=900, cwd=tmp_path,
                              env={**os.environ, "PYTHONMALLOC": "malloc"})
        assert done.returncode == 0 and "ok" in done.stdout, done.stderr[-3000:]
        errors[finalize] = _teardown_errors(done.stderr)
    assert errors[False], "the control run shows no teardown error: valgrind would not see the bug"
    assert any("_dl_fini" in r and "free'd" in r and "__run_exit_handlers" in r for r in errors[False]), errors[False]
    assert errors[True] == [], "\n\n".join(errors[True])


@needs_linux
def test_the_finalizer_is_called_in_every_pythonfmu_library_still_mapped(pythonfmu_fmus, tmp_path):
    """The wrappers found are those /proc/self/maps shows: the first one loaded stays mapped
    after dlclose (NODELETE), a second one is unloaded by dlclose; both while instantiated."""
    code = (
        "import sys; sys.path.insert(0, %r)\n"
        "from fmu_driver import Driver\n"
        "from syncobs.fmi.teardown import finalize_pythonfmu_libraries, loaded_pythonfmu_libraries\n"
        "def mapped():\n"
        "    names = set()\n"
        "    for line in open('/proc/self/maps'):\n"
        "        path = ' '.join(line.split()[5:]).removesuffix(' (deleted)')\n"
        "        if '/binaries/linux64/' in path:\n"
        "            names.add(path)\n"
        "    return sorted(names)\n"
        "assert loaded_pythonfmu_libraries() == [] == mapped()\n"
        "first = Driver(%r, 'first'); first.initialize()\n"
        "second = Driver(%r, 'second'); second.initialize()\n"
        "both = sorted(loaded_pythonfmu_libraries())\n"
        "assert both == mapped() and len(both) == 2, (both, mapped())\n"
        "first.close(); second.close()\n"
        "left = loaded_pythonfmu_libraries()\n"
        "assert left == mapped() and len(left) == 1 and left[0].endswith('ImpactPlant.so'), (left, mapped())\n"
        "assert finalize_pythonfmu_libraries() == 1\n"
        "print('ok')\n"
    ) % (str(ROOT / "tests"), str(pythonfmu_fmus["ImpactPlant"]), str(pythonfmu_fmus["SyncObserver"]))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0 and "ok" in done.stdout, done.stderr[-3000:]


# ---- a plain C host (tests/c_host/fmu_host.c) with two instances of one FMU ----


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    if GCC is None:
        pytest.skip("gcc is not installed: cannot build the C host")
    exe = tmp_path_factory.mktemp("exit_host") / "fmu_host"
    done = subprocess.run([GCC, "-O2", "-Wall", "-Wextra", "-o", str(exe), str(ROOT / "tests" / "c_host" / "fmu_host.c"),
                           "-ldl"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return exe


@pytest.fixture(scope="module")
def host_args(pythonfmu_fmus, tmp_path_factory):
    fmu = pythonfmu_fmus["SyncObserver"]
    dest = tmp_path_factory.mktemp("exit_SyncObserver")
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(dest)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return [str(dest), md.coSimulation.modelIdentifier, md.guid,
            *(str(vr[name]) for name in ("F[1]", "chi[1]", "q[1]", "q[2]")), "200"]


def _host_env() -> dict:
    """The host's whole environment: libpython preloaded, the venv's packages (see test_fmu_c_host)."""
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    paths = sysconfig.get_paths()
    return {"LD_PRELOAD": str(libpython), "PYTHONPATH": os.pathsep.join(dict.fromkeys([paths["purelib"],
                                                                                        paths["platlib"]]))}


def _values(stdout: str) -> list[tuple[float, float]]:
    """(q[1], q[2]) of every instance, in instance order."""
    first = {m[1]: float(m[2]) for m in re.finditer(r"^(q\[\d\])=(\S+)$", stdout, re.M)}
    rest = [(float(a), float(b)) for a, b in re.findall(r"^instance \d+: q\[1\]=(\S+) q\[2\]=(\S+)$", stdout, re.M)]
    return [(first["q[1]"], first["q[2]"]), *rest]


def test_a_c_host_with_two_instances_that_follows_the_recipe_exits_cleanly(host, host_args):
    """Free every instance, then call finalizePythonInterpreter() once: exit status 0 every time."""
    for _ in range(3):
        done = subprocess.run([str(host), "--instances", "2", *host_args], env=_host_env(), capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, f"exit status {done.returncode}\n{done.stderr[-3000:]}"
        values = _values(done.stdout)
        assert len(values) == 2 and values[0] == values[1] and values[0][1] != 0.0, done.stdout


@needs_valgrind
def test_a_c_host_that_skips_the_finalizer_releases_freed_memory_at_exit(host, host_args):
    """valgrind: without the finalizer, the wrapper's destructor (in _dl_fini) reads the PyState
    the exit handlers freed; with it, no access through the finalizer touches freed memory."""
    errors = {}
    for options in (["--no-finalize"], []):
        argv = [VALGRIND, *MEMCHECK, str(host), "--instances", "2", *options, *host_args[:-1], "20"]
        done = subprocess.run(argv, env={**_host_env(), "PYTHONMALLOC": "malloc"}, capture_output=True, text=True,
                              timeout=900)
        assert "q[1]=" in done.stdout, done.stderr[-3000:]
        errors[bool(options)] = _teardown_errors(done.stderr)
    assert any("_dl_fini" in r and "__run_exit_handlers" in r for r in errors[True]), errors[True]
    assert errors[False] == [], "\n\n".join(errors[False])
