"""The FMU registry (syncobs.fmi.interface.FMUS) against the C FMI layer and fmu_src/: each record's kind is a
kind of the C layer, each declared variable has its C field's causality (checked when the binding is written,
and by fmi2.c when it is read), and each record has its script."""

import ast
import re
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from syncobs import VibroImpactSystem
from syncobs.exceptions import InterfaceError
from syncobs.fmi.build import _stage_resources
from syncobs.fmi.description import BINDING_FILE, check_binding
from syncobs.fmi.instance import FMUError, NativeInstance, kind_fields
from syncobs.fmi.interface import FMUS, interface_of, record_of

ROOT = Path(__file__).resolve().parents[1]


def two_stops():
    """Two masses, two stops, friction on both: every field of every kind has entries."""
    return VibroImpactSystem(M=np.diag([1.0, 2.0]), C=np.diag([0.1, 0.2]), K=np.array([[300.0, -100.0],
                             [-100.0, 200.0]]), B=np.array([[1.0], [0.0]]), W=np.array([[1.0, 0.0], [0.0, -1.0]]),
                             w=[1e-3, 2e-3], restitution=[0.5, 0.6], W_T=-np.eye(2), mu=[0.1, 0.1],
                             lambda_N=[9.81, 19.62], name="two_stops")


@pytest.mark.parametrize("name", list(FMUS))
def test_every_variable_has_the_causality_of_its_c_field_and_every_c_field_is_bound(name, paper):
    fields = kind_fields(FMUS[name].kind)  # the table of fmu_<kind>.c, read from the library
    for system in (paper, two_stops()):
        specs = interface_of(name, system)
        check_binding(name, specs, fields)
        assert {s.field: s.causality for s in specs} == fields


def test_a_variable_whose_causality_differs_from_its_fields_is_refused_when_the_binding_is_written(paper):
    specs = interface_of("SyncObserver", paper)
    flipped = [dataclasses.replace(s, causality="input") if s.name == "q[1]" else s for s in specs]
    with pytest.raises(InterfaceError, match=r"SyncObserver: q\[1\] is declared input but field q of the C observer "
                                             r"kind is output"):
        check_binding("SyncObserver", flipped, kind_fields("observer"))
    renamed = [dataclasses.replace(s, field="q_hat") if s.name == "q[1]" else s for s in specs]
    with pytest.raises(InterfaceError, match=r"q\[1\] is bound to field 'q_hat', which the C observer kind does not"):
        check_binding("SyncObserver", renamed, kind_fields("observer"))


@pytest.mark.parametrize("name, variable, causality", [("SyncObserver", "q[1]", "input"),
                                                        ("AdaptiveSyncObserver", "F[1]", "output"),
                                                        ("ImpactPlant", "h", "output")])
def test_read_binding_refuses_a_variable_whose_causality_differs_from_its_fields(name, variable, causality,
                                                                                 paper, tmp_path):
    _stage_resources(tmp_path, name, "native", paper, None)
    path = tmp_path / BINDING_FILE
    lines = path.read_text(encoding="utf-8").splitlines()
    (row,) = [i for i, line in enumerate(lines) if line.startswith("var ") and line.split()[5] == variable]
    words = lines[row].split(" ")
    field, declared = words[6], words[3]
    words[3] = causality
    lines[row] = " ".join(words)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    message = f"line {row + 1}: {variable} is declared {causality} but field {field} of the {FMUS[name].kind} kind is "
    with pytest.raises(FMUError, match=re.escape(message + declared)):
        NativeInstance(tmp_path, "x")


def test_an_unknown_kind_or_fmu_is_refused_by_name():
    with pytest.raises(ValueError, match="the C FMI layer has no kind 'observers'"):
        kind_fields("observers")
    with pytest.raises(ValueError, match="unknown FMU 'Observer'; known: SyncObserver, ImpactPlant"):
        record_of("Observer")


def test_each_record_has_its_script_and_each_script_its_record():
    folder = ROOT / "fmu_src"
    scripts = {p.name for p in folder.glob("syncobs_*_fmu.py")}
    assert scripts == {r.script for r in FMUS.values()}
    for record in FMUS.values():
        tree = ast.parse((folder / record.script).read_text(encoding="utf-8"))
        classes = [node for node in tree.body if isinstance(node, ast.ClassDef)]
        assert [c.name for c in classes] == [record.model_name]
        (assign,) = [node for node in classes[0].body if isinstance(node, ast.Assign)]
        assert assign.targets[0].id == "model_name" and assign.value.value == record.model_name
