"""Shared fixtures: the paper preset with and without friction, FMU drivers; a safe exit."""

import os
import sys

import pytest
from fmpy.fmi1 import FMICallException

from syncobs import paper_2dof

from fmu_driver import Driver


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
