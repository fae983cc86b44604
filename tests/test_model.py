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
    np.testing.assert_allclose(paper.eigenfrequencies(), [7.94, 14.72], atol=5e-3)  # DESIGN §1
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
        (dict(restitution=[1.5]), ParameterRangeError, r"restitution\[0\] = 1.5 is outside \[0, 1\]"),
        (dict(restitution=[-0.1]), ParameterRangeError, r"restitution\[0\] = -0.1 is outside \[0, 1\]"),
        (dict(mu=[0.1, -0.2]), ParameterRangeError, r"mu\[1\] = -0.2 is negative"),
        (dict(lambda_N=[-1.0, 1.0]), ParameterRangeError, r"lambda_N\[0\] = -1.0 is negative"),
        (dict(K=np.array([[np.nan, 0.0], [0.0, 1.0]])), NonFiniteError, "K has non-finite entries"),
        (dict(w=[np.inf]), NonFiniteError, "w has non-finite entries"),
        (dict(W_T=np.array([[0.0, -1.0], [0.0, 0.0]])), ShapeError, "column 0 of W_T is zero"),
    ],
)
def test_validation_errors(changes, exc, match):
    with pytest.raises(exc, match=match):
        VibroImpactSystem(**_kwargs(**changes))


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
    with pytest.raises(ParameterRangeError, match=r"bad.toml \[system\]: restitution\[0\] = 3.0"):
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
