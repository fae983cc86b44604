"""The system class: validation on construction, the paper preset, the TOML table."""

import numpy as np
import pytest

from syncobs import (
    DefinitenessError,
    DependentConstraintsError,
    NonFiniteError,
    ParameterRangeError,
    ShapeError,
    SymmetryError,
    VibroImpactSystem,
    load_system,
    paper_2dof,
    save_system,
)


def _kwargs(**changes):
    base = dict(
        M=np.diag([1.0, 2.0]), C=np.diag([0.1, 0.2]), K=np.array([[3.0, -1.0], [-1.0, 2.0]]),
        B=np.array([[1.0], [0.0]]), W=np.array([[0.0], [-1.0]]), w=[1e-3], restitution=[0.5],
        W_T=-np.eye(2), mu=[0.1, 0.2], lambda_N=[9.81, 19.62],
    )
    base.update(changes)
    return base


def test_paper_preset_eigenfrequencies_match_closed_form(paper):
    # 2x2 generalized eigenproblem det(K − ω² M) = 0 solved by the quadratic formula
    m1, m2, k1, k2, k3 = 0.76, 0.696, 5283.0, 981.0, 970.0
    a = m1 * m2
    b = -(m1 * (k2 + k3) + m2 * (k1 + k2))
    c = (k1 + k2) * (k2 + k3) - k2**2
    w2 = np.sort([(-b - np.sqrt(b * b - 4 * a * c)) / (2 * a), (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)])
    np.testing.assert_allclose(paper.eigenfrequencies(), np.sqrt(w2) / (2 * np.pi), rtol=1e-12)
    np.testing.assert_allclose(paper.eigenfrequencies(), [7.94, 14.72], atol=5e-3)  # docs/design.md §1
    assert (paper.n, paper.r, paper.m, paper.p) == (2, 1, 1, 2)
    np.testing.assert_allclose(paper.lambda_N, [0.76 * 9.81, 0.696 * 9.81])
    np.testing.assert_allclose(paper.gap([0.0, 2e-3]), [0.0], atol=1e-18)


def test_arrays_are_read_only(paper):
    with pytest.raises(ValueError, match="read-only"):
        paper.M[0, 0] = 2.0


def test_toml_round_trip(tmp_path, paper):
    path = tmp_path / "sys.toml"
    save_system(paper, path)
    back = load_system(path)
    for field in ("M", "C", "K", "B", "W", "w", "restitution", "W_T", "mu", "lambda_N"):
        np.testing.assert_array_equal(getattr(back, field), getattr(paper, field))
    assert back.name == paper.name


def test_toml_without_friction(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[system]\nM = [[1.0]]\nC = [[0.0]]\nK = [[1.0]]\nB = [[1.0]]\nW = [[-1.0]]\n'
                    'w = [0.01]\nrestitution = [0.3]\n')
    s = load_system(path)
    assert s.p == 0 and s.mu.shape == (0,)


@pytest.mark.parametrize(
    "changes, exc, match",
    [
        (dict(M=np.diag([1.0, 2.0, 3.0])), ShapeError, r"C has shape \(2, 2\), expected \(3, 3\)"),
        (dict(B=np.ones((3, 1))), ShapeError, r"B has shape \(3, 1\), expected \(2, ·\)"),
        (dict(w=[1e-3, 2e-3]), ShapeError, r"w has shape \(2,\), expected \(1,\)"),
        (dict(mu=[0.1]), ShapeError, r"mu has shape \(1,\), expected \(2,\)"),
        (dict(K=np.array([[3.0, -1.0], [-0.5, 2.0]])), SymmetryError, "K must be symmetric"),
        (dict(M=np.array([[1.0, 0.2], [0.1, 1.0]])), SymmetryError, "M must be symmetric"),
        (dict(M=np.diag([1.0, -2.0])), DefinitenessError, "M must be positive definite"),
        (dict(M=np.diag([1.0, 0.0])), DefinitenessError, "M must be positive definite"),
        (dict(K=np.diag([1.0, -1.0])), DefinitenessError, "K must be positive semidefinite"),
        (dict(C=np.diag([1.0, -1.0])), DefinitenessError, "C must be positive semidefinite"),
        (dict(W=np.array([[0.0, 0.0], [-1.0, -2.0]]), w=[0.0, 0.0], restitution=[0.1, 0.1]),
         DependentConstraintsError, "columns of W must be linearly independent"),
        (dict(restitution=[1.5]), ParameterRangeError, r"restitution\[1\] = 1.5 is outside \[0, 1\]"),
        (dict(restitution=[-0.1]), ParameterRangeError, r"restitution\[1\] = -0.1 is outside \[0, 1\]"),
        (dict(mu=[0.1, -0.2]), ParameterRangeError, r"mu\[2\] = -0.2 is negative"),
        (dict(lambda_N=[-1.0, 1.0]), ParameterRangeError, r"lambda_N\[1\] = -1 is negative"),
        (dict(K=np.array([[np.nan, 0.0], [0.0, 1.0]])), NonFiniteError, r"K\[1,1\] = nan is not finite"),
        (dict(w=[np.inf]), NonFiniteError, r"w\[1\] = inf is not finite"),
        (dict(W_T=np.array([[0.0, -1.0], [0.0, 0.0]])), ShapeError, "column 1 of W_T is zero"),
        (dict(K=np.array([[3.0, 1.0], [1.0, np.inf]])), NonFiniteError, r"K\[2,2\] = inf is not finite"),
        (dict(M=np.diag([1.0, 1e-13])), DefinitenessError, "M must be positive definite"),
        (dict(W=np.array([[1.0, 1.0], [1.0, 1.0 + 1e-12]]), w=[0.0, 0.0], restitution=[0.1, 0.1]),
         DependentConstraintsError, "2 columns of W must be linearly independent"),
    ],
)
def test_validation_errors(changes, exc, match):
    with pytest.raises(exc, match=match):
        VibroImpactSystem(**_kwargs(**changes))


def test_the_fmus_refuse_what_the_class_refuses(paper):
    # the class and the integrator (an FMU's model) make the one check of the core: same fault, same text
    with pytest.raises(ParameterRangeError, match=r"restitution\[1\] = 1.5 is outside \[0, 1\]"):
        VibroImpactSystem(**_kwargs(restitution=[1.5]))
    import ctypes

    from syncobs import native

    dims = native.dims_array(2, 1, 1, 2)
    layout = native.Layout("model", dims)
    block = layout.new()
    for name, view in layout.views(block).items():
        view[:] = np.ravel(getattr(paper, name))
    layout.view(block, "restitution")[:] = 1.5
    options = native.Layout("options", dims).new()
    err = ctypes.create_string_buffer(256)
    assert not native.lib().so_integrator_new(native.pointer(dims, ctypes.c_int32), native.pointer(block),
                                              native.pointer(options), err, len(err))
    assert err.value.decode() == "restitution[1] = 1.5 is outside [0, 1]"


def test_the_fields_are_the_cores():
    # the dataclass, its TOML table and the FMU parameters come from the core's SO_MODEL_TABLE: read the
    # header itself (an independent reader) and compare
    import dataclasses
    import re
    from pathlib import Path

    import syncobs.native
    from syncobs.fmi.interface import model_parameters
    from syncobs.fmi.units import SI_UNITS

    header = (Path(syncobs.native.__file__).parent / "syncobs.h").read_text()
    table = re.search(r"#define SO_MODEL_TABLE\(Y, X\)(.*?)\n#define", header, re.S).group(1)
    declared = re.findall(r'Y\(X, (\w+), SO_(\w+), "([^"]*)", ([01]), "([^"]*)"\)', table)
    names = [name for name, *_ in declared]
    assert [f.name for f in dataclasses.fields(VibroImpactSystem)] == names + ["name"]
    system = paper_2dof()
    assert list(system.to_table()) == ["name"] + names
    assert all(unit in SI_UNITS for _, _, unit, _, _ in declared)
    optional = [name for name, _, _, flag, _ in declared if flag == "1"]
    assert {"W_T", "mu", "lambda_N"} <= set(optional)  # the friction contacts: omitted, none
    bare = VibroImpactSystem(**{name: getattr(system, name) for name in names if name not in optional})
    assert bare.p == 0 and not any(np.any(getattr(bare, name)) for name in optional)  # omitted: zeros (or none)
    specs = {spec.name: spec for spec in model_parameters(system)}
    for name, size, unit, _, description in declared:
        first = f"{name}[1,1]" if len(size) == 2 else f"{name}[1]"
        assert specs[first].unit == unit and specs[first].description.startswith(description)
        assert specs[first].start == float(np.ravel(getattr(system, name))[0])


def test_validation_errors_are_value_errors():
    with pytest.raises(ValueError):
        VibroImpactSystem(**_kwargs(restitution=[2.0]))


def test_paper_preset_rejects_bad_stop():
    with pytest.raises(ParameterRangeError, match="g0 = -0.001 must be > 0"):
        paper_2dof(g0=-1e-3)


def test_toml_errors_name_file_and_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[system]\nM = [[1.0]]\nC = [[0.0]]\nK = [[1.0]]\nB = [[1.0]]\nW = [[-1.0]]\n'
                    'w = [0.01]\nrestitution = [3.0]\n')
    with pytest.raises(ParameterRangeError, match=r"bad.toml \[system\]: restitution\[1\] = 3 is outside"):
        load_system(path)
    path.write_text('[system]\nM = [[1.0]]\n')
    with pytest.raises(ShapeError, match=r"missing key\(s\) C, K, B, W, w, restitution"):
        load_system(path)
    path.write_text('[system]\nM = [[1.0]]\nC = [[0.0]]\nK = [[1.0]]\nB = [[1.0]]\nW = [[-1.0]]\n'
                    'w = [0.01]\nrestitution = [0.3]\nstiffnes = 3\n')
    with pytest.raises(ShapeError, match="unknown key.*stiffnes"):
        load_system(path)
    with pytest.raises(ShapeError, match=r"no \[plant\] table"):
        load_system(path, key="plant")
    path.write_text("[system\n")
    with pytest.raises(ShapeError, match="not valid TOML"):
        load_system(path)
