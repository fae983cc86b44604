"""Units of the FMU variables and their FMI 2.0 UnitDefinitions.

pythonfmu writes no units; :func:`unit_definitions` makes the
``<UnitDefinitions>`` element from the SI base-unit exponents below.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

__all__ = ["SI_UNITS", "unit_definitions"]

SI_UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "kg": {"kg": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/s": {"kg": 1, "m": 1, "s": -3},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
}
"""Unit name → exponents of the SI base units (FMI 2.0 BaseUnit attributes)."""


def unit_definitions(names) -> Element:
    """``<UnitDefinitions>`` for the given unit names (each must be in :data:`SI_UNITS`)."""
    root = Element("UnitDefinitions")
    for name in sorted(set(names)):
        unit = SubElement(root, "Unit", {"name": name})
        SubElement(unit, "BaseUnit", {k: str(v) for k, v in SI_UNITS[name].items()})
    return root
