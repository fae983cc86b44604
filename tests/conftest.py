"""Shared fixtures: the paper preset with and without friction."""

import pytest

from syncobs import paper_2dof


@pytest.fixture(scope="session")
def paper():
    return paper_2dof()


@pytest.fixture(scope="session")
def paper_frictionless():
    return paper_2dof(mu1=0.0, mu2=0.0)
