"""Draws from declared distributions: sample i of a set of parameters, independent of every other
sample and of the order they are drawn in (sweeps, the twin's identification uncertainty).

A parameter's distribution is a one-entry table: ``uniform = [a, b]``, ``loguniform = [a, b]``,
``normal = [mean, sd]``, ``choice = [v1, …]`` or ``grid = [v1, …]`` (grids laid out full-factorially
over the sample index). Sample i draws from ``numpy.random.default_rng([seed, i])``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["sample_values"]


def sample_values(sweep: dict[str, Any], i: int) -> dict[str, float]:
    """The parameter values of sample ``i`` of ``{"seed": …, "parameters": {name: distribution}}``."""
    rng = np.random.default_rng([sweep["seed"], i])
    values = {}
    radix = i
    for name, spec in sweep["parameters"].items():  # grids: mixed radix over the sample index
        kind, v = next(iter(spec.items()))
        if kind == "grid":
            values[name] = v[radix % len(v)]
            radix //= len(v)
    for name, spec in sweep["parameters"].items():
        kind, v = next(iter(spec.items()))
        if kind == "uniform":
            values[name] = float(rng.uniform(v[0], v[1]))
        elif kind == "loguniform":
            values[name] = float(math.exp(rng.uniform(math.log(v[0]), math.log(v[1]))))
        elif kind == "normal":
            values[name] = float(rng.normal(v[0], v[1]))
        elif kind == "choice":
            values[name] = float(v[int(rng.integers(len(v)))])
    return values
