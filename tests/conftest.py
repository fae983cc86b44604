"""Shared fixtures: the paper preset with and without friction, FMU drivers; a safe exit."""

import os
import sys
import warnings

# One BLAS thread per test process (set before numpy loads; the FMUs and children inherit it): the tests'
# matrices are tiny, and OpenBLAS's spinning threads on a busy machine cost up to 40x the work (the exact
# event-driven reference: 0.3 s of CPU with one thread, 10-15 s with two at load 12); parallelism is xdist's.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
if "numpy" in sys.modules:
    warnings.warn("numpy was loaded before tests/conftest.py: its BLAS keeps its own thread count", stacklevel=1)

import pytest  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402

from syncobs import paper_2dof  # noqa: E402

from fmu_driver import Driver  # noqa: E402


@pytest.fixture(scope="session")
def paper():
    return paper_2dof()


@pytest.fixture(scope="session")
def paper_frictionless():
    return paper_2dof(mu1=0.0, mu2=0.0)


@pytest.fixture
def driver():
    """A maker of FMU drivers (tests/fmu_driver.py), each closed after the test."""
    made = []

    def make(path, name="instance"):
        d = Driver(path, name)
        made.append(d)
        return d

    yield make
    for d in made:
        try:
            d.close()
        except FMICallException:
            pass


# pythonfmu 0.7's library teardown (onLibraryUnload → finalizePythonInterpreter) runs after
# the C++ exit handlers have destroyed the object it resets: a process that loaded a pythonfmu
# FMU can abort at exit ("corrupted double-linked list"), after every test has passed. Leave
# the test process with the session's status without running the exit handlers.
_SESSION = {}


def pytest_sessionfinish(session, exitstatus):
    _SESSION["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if "status" in _SESSION and "pythonfmu" in sys.modules:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_SESSION["status"])
