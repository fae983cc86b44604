"""The measurement CSV of DESIGN §8: lossless round trip and refused bad files."""

import numpy as np
import pytest

from syncobs import Measurement, MeasurementFileError, read_csv, write_csv


def _meas(N=50, with_state=True):
    rng = np.random.default_rng(0)
    t = np.arange(N) * 5e-5
    return Measurement(t=t, F=rng.normal(size=(N, 1)), chi=(rng.uniform(size=(N, 1)) > 0.7).astype(np.int8),
                       q=rng.normal(size=(N, 2)) * 1e-3 if with_state else None,
                       u=rng.normal(size=(N, 2)) if with_state else None)


def test_round_trip_is_lossless(tmp_path):
    m = _meas()
    write_csv(m, tmp_path / "m.csv")
    assert (tmp_path / "m.csv").read_text().splitlines()[0] == "t,F,chi,q1,q2,u1,u2"
    back = read_csv(tmp_path / "m.csv", n=2)
    for f in ("t", "F", "chi", "q", "u"):
        np.testing.assert_array_equal(getattr(back, f), getattr(m, f))
    assert back.h == pytest.approx(5e-5)


def test_q_and_u_may_be_absent(tmp_path):
    write_csv(_meas(with_state=False), tmp_path / "m.csv")
    back = read_csv(tmp_path / "m.csv", n=2)
    assert back.q is None and back.u is None


def _write(tmp_path, text):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, match",
    [
        ("t,F\n0,1\n", r"bad.csv, line 1: missing column 'chi'"),
        ("t,chi\n0,1\n", r"bad.csv, line 1: missing column 'F'"),
        ("F,chi\n0,1\n", r"bad.csv, line 1: missing column 't'"),
        ("t,F,chi,q1,q2,u1\n0,0,0,0,0,0\n", r"line 1: missing column 'u2'"),
        ("t,F,chi\n0,0,0\n1e-3,nan,0\n", r"bad.csv, line 3, column 2 \(F\): nan is not finite"),
        ("t,F,chi\n0,0,0\n1e-3,abc,0\n", r"bad.csv, line 3, column 2 \(F\): 'abc' is not a number"),
        ("t,F,chi\n0,0,0\n1e-3,0\n", r"bad.csv, line 3: 2 values, the header has 3 columns"),
        ("t,F,chi\n0,0,0\n1e-3,0,0\n1e-3,0,0\n", r"bad.csv, line 4, column 1 \(t\): time 0.001 does not increase"),
        ("t,F,chi\n0,0,0\n1e-3,0,0\n3e-3,0,0\n", r"line 3, column 1 \(t\): not uniformly sampled"),
        ("t,F,chi\n0,0,0\n1e-3,0,2\n", r"bad.csv, line 3, column 3 \(chi\): chi must be 0 or 1, got 2.0"),
        ("", r"bad.csv, line 1: empty file"),
        ("t,F,chi\n", r"bad.csv: no data lines"),
    ],
)
def test_bad_files_are_refused_with_line_and_column(tmp_path, text, match):
    with pytest.raises(MeasurementFileError, match=match):
        read_csv(_write(tmp_path, text))


def test_wrong_number_of_coordinates(tmp_path):
    write_csv(_meas(), tmp_path / "m.csv")
    with pytest.raises(MeasurementFileError, match=r"expected columns q1…q3"):
        read_csv(tmp_path / "m.csv", n=3)


def test_missing_file(tmp_path):
    with pytest.raises(MeasurementFileError, match="no such file"):
        read_csv(tmp_path / "nope.csv")
