"""The measurement CSV of docs/design.md §8 (syncobs/native/csv.c through read_csv, write_csv and
native.csv_write): lossless round trip, refused bad files with their exact messages, and the
numbers read and written checked bit for bit against independent implementations — the reader
against numpy.loadtxt (or, where numpy cannot read a file, the values written in it by hand), the
writer against numpy.savetxt with %.17g."""

import decimal
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from syncobs import Measurement, MeasurementFileError, native, read_csv, write_csv
from syncobs.measurement import column_names

from helpers import comma_locale


def _meas(N=50, with_state=True):
    rng = np.random.default_rng(0)
    t = np.arange(N) * 5e-5
    return Measurement(t=t, F=rng.normal(size=(N, 1)), chi=(rng.uniform(size=(N, 1)) > 0.7).astype(np.int8),
                       q=rng.normal(size=(N, 2)) * 1e-3 if with_state else None,
                       u=rng.normal(size=(N, 2)) if with_state else None)


def _file(folder, name, text):
    """A file with exactly these bytes (no newline translation)."""
    p = folder / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return p


def _bits_equal(a, b):
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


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


def test_wrong_number_of_coordinates(tmp_path):
    write_csv(_meas(), tmp_path / "m.csv")
    with pytest.raises(MeasurementFileError, match=r"expected columns q1…q3"):
        read_csv(tmp_path / "m.csv", n=3)


# ---------------------------------------------------------------------------- bad files
# (name, content, n, the exact message with {p} for the path). Content None: no such file;
# "DIR": a directory. Line numbers are physical lines of the file.
H = "t,F,chi\n"
BAD = [
    # the header
    ("empty", "", None, "{p}, line 1: empty file, expected the header t,F,chi,…"),
    ("blank_header", "\n0,0,0\n", None, "{p}, line 1: empty file, expected the header t,F,chi,…"),
    ("white_header", "  \r\n0,0,0\n", None, "{p}, line 1: empty file, expected the header t,F,chi,…"),
    ("dup", "t,F,chi,F\n0,0,0,0\n", None, "{p}, line 1: a column name appears twice in 't,F,chi,F'"),
    ("dup_quoted", 't, F ,chi,"chi"  \n0,0,0,0\n', None,
     "{p}, line 1: a column name appears twice in 't, F ,chi,\"chi\"'"),
    ("dup_apostrophe", "t,F,chi,it's,it's\n0,0,0,0,0\n", None,
     "{p}, line 1: a column name appears twice in \"t,F,chi,it's,it's\""),
    ("no_t", "F,chi\n0,1\n", None, "{p}, line 1: missing column 't'"),
    ("no_F", "t,chi\n0,1\n", None, "{p}, line 1: missing column 'F'"),
    ("no_chi", "t,F\n0,1\n", None, "{p}, line 1: missing column 'chi'"),
    ("no_chi_F0", "t,F0,chi_1\n0,1,0\n", None, "{p}, line 1: missing column 'chi'"),
    ("n_mismatch", "t,F,chi,q1,q2,u1,u2\n0,0,0,0,0,0,0\n", 3,
     "{p}, line 1: expected columns q1…q3, found ['q1', 'q2']"),
    ("n_mismatch3", "t,F,chi,q2,q1,q3,u1,u2,u3\n0,0,0,0,0,0,0,0,0\n", 1,
     "{p}, line 1: expected columns q1…q1, found ['q1', 'q2', 'q3']"),
    ("n_zero", "t,F,chi,q1,u1\n0,0,0,0,0\n", 0, "{p}, line 1: expected columns q1…q0, found ['q1']"),
    ("no_u2", "t,F,chi,q1,q2,u1\n0,0,0,0,0,0\n", None, "{p}, line 1: missing column 'u2'"),
    ("no_q2", "t,F,chi,q1,q3,u1,u2\n0,0,0,0,0,0,0\n", None, "{p}, line 1: missing column 'q2'"),
    ("coll_missing", "t,F,chi1,chi2,collisions1\n0,0,0,0,0\n1,0,0,0,0\n", None,
     "{p}, line 1: missing column 'collisions2'"),
    ("coll_missing_single", "t,F,chi,collisions1\n0,0,0,0\n1,0,0,0\n", None,
     "{p}, line 1: missing column 'collisions'"),
    ("tcoll_missing", "t,F,chi1,chi2,collisions1,collisions2,t_collision2\n0,0,0,0,0,0,0\n1,0,0,0,0,0,0\n", None,
     "{p}, line 1: missing column 't_collision1'"),
    # line by line: the count of values, numbers, finiteness (the first error in file order)
    ("few_values", H + "0,0,0\n1e-3,0\n", None, "{p}, line 3: 2 values, the header has 3 columns"),
    ("many_values", H + "0,0,0\n1e-3,0,0,5\n", None, "{p}, line 3: 4 values, the header has 3 columns"),
    ("trailing_comma", H + "0,0,0,\n", None, "{p}, line 2: 4 values, the header has 3 columns"),
    ("count_before_number", H + "0,0,0\nx,y\n", None, "{p}, line 3: 2 values, the header has 3 columns"),
    ("abc", H + "0,0,0\n1e-3,abc,0\n", None, "{p}, line 3, column 2 (F): 'abc' is not a number"),
    ("empty_value", H + "0,,0\n", None, "{p}, line 2, column 2 (F): '' is not a number"),
    ("1e", H + "0,0,0\n1e,0,0\n", None, "{p}, line 3, column 1 (t): '1e' is not a number"),
    ("hex", H + "0,0x10,0\n", None, "{p}, line 2, column 2 (F): '0x10' is not a number"),
    ("underscore", H + "0,1_0,0\n", None, "{p}, line 2, column 2 (F): '1_0' is not a number"),
    ("quote_in_value", H + "0,it's,0\n", None, "{p}, line 2, column 2 (F): \"it's\" is not a number"),
    ("two_numbers", H + "0,1.5 2,0\n", None, "{p}, line 2, column 2 (F): '1.5 2' is not a number"),
    ("stripped_text", H + "0,0,0\n1e-3, abc ,0\n", None, "{p}, line 3, column 2 (F): 'abc' is not a number"),
    ("crlf_abc", (H + "0,0,0\n1e-3,abc,0\n").replace("\n", "\r\n"), None,
     "{p}, line 3, column 2 (F): 'abc' is not a number"),
    ("no_final_newline", H + "0,0,0\n1e-3,0,zz", None, "{p}, line 3, column 3 (chi): 'zz' is not a number"),
    ("physical_line_abc", H + "# c\n0,0,0\n1e-3,0,abc\n", None, "{p}, line 4, column 3 (chi): 'abc' is not a number"),
    ("nan", H + "0,0,0\n1e-3,nan,0\n", None, "{p}, line 3, column 2 (F): nan is not finite"),
    ("inf", H + "0,0,0\n1e-3,0,inf\n", None, "{p}, line 3, column 3 (chi): inf is not finite"),
    ("-Infinity", H + "0,0,0\n1e-3, -Infinity ,0\n", None, "{p}, line 3, column 2 (F): -inf is not finite"),
    ("overflow", H + "0,0,0\n1e-3,1e999,0\n", None, "{p}, line 3, column 2 (F): inf is not finite"),
    ("nan_in_extra", "t,F,chi,extra\n0,0,0,nan\n1,0,0,0\n", None, "{p}, line 2, column 4 (extra): nan is not finite"),
    ("first_error_in_file_order", H + "0,0,0\n1e-3,nan,0\n2e-3,abc,0\n", None,
     "{p}, line 3, column 2 (F): nan is not finite"),
    # no data line, one data line
    ("no_data", H, None, "{p}: no data lines after the header"),
    ("no_data_comments", H + "# a\n\n#b\n", None, "{p}: no data lines after the header"),
    ("one_row", H + "0,0,0\n", None, "{p}: only one data line; at least two are needed for the sample period"),
    # over all rows: time increases, then time uniform
    ("not_increasing", H + "0,0,0\n1e-3,0,0\n1e-3,0,0\n", None,
     "{p}, line 4, column 1 (t): time 0.001 does not increase (previous 0.001)"),
    ("decreasing_repr", "F,chi,t\n0,0,0.1\n0,0,0.30000000000000004\n0,0,0.2\n", None,
     "{p}, line 4, column 3 (t): time 0.2 does not increase (previous 0.30000000000000004)"),
    ("increase_before_uniform", H + "0,0,0\n1,0,0\n5,0,0\n4,0,0\n", None,
     "{p}, line 5, column 1 (t): time 4.0 does not increase (previous 5.0)"),
    ("big_times", H + "1e16,0,0\n2e16,0,0\n1.5e16,0,0\n", None,
     "{p}, line 4, column 1 (t): time 1.5e+16 does not increase (previous 2e+16)"),
    ("not_uniform", H + "0,0,0\n1e-3,0,0\n3e-3,0,0\n", None,
     "{p}, line 3, column 1 (t): not uniformly sampled (step 0.001 s, mean step 0.0015 s)"),
    ("not_uniform_slightly", H + "0,0,0\n0.0010000015,0,0\n0.002,0,0\n", None,
     "{p}, line 3, column 1 (t): not uniformly sampled (step 0.0010000015 s, mean step 0.001 s)"),
    # chi 0 or 1
    ("chi2", H + "0,0,0\n1e-3,0,2\n", None, "{p}, line 3, column 3 (chi): chi must be 0 or 1, got 2.0"),
    ("chi_half", H + "0,0,0.5\n1e-3,0,2\n", None, "{p}, line 2, column 3 (chi): chi must be 0 or 1, got 0.5"),
    ("chi_multi", "t,F2,F1,chi2,chi1\n0,0,0,0,0\n1,0,0,-1,1\n2,0,0,0,3\n", None,
     "{p}, line 3, column 4 (chi2): chi must be 0 or 1, got -1.0"),
    ("chi_multi_order", "t,F,chi2,chi1\n0,0,0,0\n1,0,3,7\n", None,
     "{p}, line 3, column 4 (chi1): chi must be 0 or 1, got 7.0"),
    ("physical_line_comment", H + "# comment\n0,0,0\n\n1e-3,0,0\n2e-3,0,5\n", None,
     "{p}, line 6, column 3 (chi): chi must be 0 or 1, got 5.0"),
    # collisions whole and >= 0, then non-decreasing; t_collision <= t, then non-decreasing
    ("coll_fraction", "t,F,chi,collisions\n0,0,0,0\n1,0,1,1.5\n", None,
     "{p}, line 3, column 4 (collisions): collisions must be a whole number >= 0, got 1.5"),
    ("coll_negative", "t,F,chi,collisions\n0,0,0,-1\n1,0,1,1\n", None,
     "{p}, line 2, column 4 (collisions): collisions must be a whole number >= 0, got -1.0"),
    ("coll_decreases", "t,F,chi1,chi2,collisions1,collisions2\n0,0,0,0,0,3\n1,0,1,0,1,3\n2,0,1,0,1,2\n", None,
     "{p}, line 4, column 6 (collisions2): collisions decreases from 3 to 2"),
    ("tcoll_late", "t,F,chi,t_collision\n0,0,0,-1\n0.5,0,1,0.5\n1,0,1,1.0000001\n", None,
     "{p}, line 4, column 4 (t_collision): t_collision 1.0000001 is later than t = 1.0"),
    ("tcoll_decreases", "t,F,chi,t_collision\n0,0,0,-1\n0.5,0,1,0.5\n1,0,1,0.25\n", None,
     "{p}, line 4, column 4 (t_collision): t_collision decreases from 0.5 to 0.25"),
    # not a file
    ("missing_file", None, None, "{p}: no such file"),
    ("a_directory", "DIR", None, "{p}: no such file"),
]


@pytest.mark.parametrize("text, n, expected", [pytest.param(*case[1:], id=case[0]) for case in BAD])
def test_bad_files_are_refused_with_line_and_column(tmp_path, text, n, expected):
    p = tmp_path / "bad.csv"
    if text == "DIR":
        p.mkdir()
    elif text is not None:
        _file(tmp_path, p.name, text)
    with pytest.raises(MeasurementFileError) as info:
        read_csv(p, n=n)
    assert str(info.value) == expected.format(p=p)


def test_lines_past_the_first_read_blocks_are_named_by_their_physical_line(tmp_path):
    # 3.7 MB (the reader takes 1 MB blocks) of rows with white and comment lines between them: the line
    # of a late error is the one Python counts, for an error in a line and for one found over all rows
    lines = ["t,F,chi"]
    for k in range(120_000):
        lines += [f"{k * 1e-3!r},{k % 7 * 0.25!r},0"] + ["   "] * (k % 5 == 0) + ["# note"] * (k % 977 == 0)
    for bad, expected in (("3", "chi must be 0 or 1, got 3.0"), ("abc", "'abc' is not a number")):
        text = lines.copy()
        at = 1 + next(i for i, line in enumerate(text) if line.startswith(f"{110_000 * 1e-3!r},"))
        text[at - 1] = text[at - 1][:-1] + bad
        p = _file(tmp_path, f"long_{bad}.csv", "\n".join(text) + "\n")
        with pytest.raises(MeasurementFileError) as info:
            read_csv(p)
        assert str(info.value) == f"{p}, line {at}, column 3 (chi): {expected}"


def test_a_line_longer_than_the_read_block_is_read_whole(tmp_path):
    names = [f"x{j}" for j in range(300_000)]   # 2.2 MB header, 1.2 MB rows
    rows = ["0,0.5," + "1," * len(names) + "0", "1,-0.5," + "2," * len(names) + "1"]
    p = _file(tmp_path, "wide.csv", ",".join(["t", "F", *names, "chi"]) + "\n" + "\n".join(rows) + "\n")
    back = read_csv(p)
    assert back.F.tolist() == [[0.5], [-0.5]] and back.chi.tolist() == [[0], [1]] and back.t.tolist() == [0, 1]
    _file(tmp_path, "wide.csv", p.read_text()[:-4] + "\n")   # the last line one value short
    with pytest.raises(MeasurementFileError) as info:
        read_csv(p)
    assert str(info.value) == f"{p}, line 3: {len(names) + 2} values, the header has {len(names) + 3} columns"


CLEAN = H + "0,0,0\n1e-3,0,0\n"


@pytest.mark.parametrize("text", [
    pytest.param(H + "0,0,0\n   \n1e-3,0,0\n\t\n", id="white_line"),
    pytest.param(H + "0,0,0\n   # c\n1e-3,0,0\n", id="indented_comment"),
    pytest.param(H + "  # x\n0,0,0\n   # c\n1e-3,0,0\n", id="indented_comments"),
    pytest.param("\ufeff" + CLEAN, id="bom"),
])
def test_odd_but_accepted_files_read_like_their_clean_version(tmp_path, text):
    # white lines and indented comments (which numpy.loadtxt refuses) are skipped, a UTF-8 BOM too
    clean = read_csv(_file(tmp_path, "clean.csv", CLEAN))
    odd = read_csv(_file(tmp_path, "odd.csv", text))
    for f in ("t", "F", "chi"):
        assert _bits_equal(getattr(odd, f), getattr(clean, f)), f
    assert odd.chi.dtype == np.int8
    assert odd.q is odd.u is odd.collisions is odd.t_collision is None
    assert odd.h == clean.h == 1e-3


# ---------------------------------------------------------------------------- good files

def _random_meas(N, r, m, n, seed, with_state=True):
    rng = np.random.default_rng(seed)
    t = np.arange(N) * 5e-5 + 1.25
    F = rng.normal(size=(N, r)) * 10.0 ** rng.integers(-30, 30, size=(N, r))
    chi = (rng.uniform(size=(N, m)) > 0.7).astype(np.int8)
    q = rng.normal(size=(N, n)) * 1e-3 if with_state else None
    u = rng.normal(size=(N, n)) if with_state else None
    if with_state:   # awkward doubles: signed zero, subnormal, big integers, extremes, short decimals
        q[:10, 0] = [-0.0, 5e-324, 1e16, 1e17, 123456789012345678.0, 2.2250738585072014e-308,
                     1.7976931348623157e308, 0.1, 1e-5, 9.999999999999999e-5]
    return Measurement(t=t, F=F, chi=chi, q=q, u=u)


def _loadtxt_columns(p):
    """The file's columns by (stripped, unquoted) header name, as numpy.loadtxt reads them."""
    header = [h.strip().strip('"') for h in p.read_text(encoding="utf-8-sig").splitlines()[0].split(",")]
    data = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2, comments="#")
    assert data.shape[1] == len(header)
    return {name: data[:, j] for j, name in enumerate(header)}


def _names(base, width, columns):
    return [base] if width == 1 and base in columns else [f"{base}{j + 1}" for j in range(width)]


def _assert_matches_loadtxt(p, back):
    """Every column read by read_csv is, bit for bit, the one numpy.loadtxt reads."""
    cols = _loadtxt_columns(p)
    assert _bits_equal(back.t, cols["t"])
    for f in ("F", "chi", "q", "u"):
        a = getattr(back, f)
        if a is None:
            assert not any(k.startswith(f) and k[len(f):].isdigit() for k in cols), f
            continue
        want = np.column_stack([cols[name] for name in _names(f, a.shape[1], cols)])
        assert _bits_equal(a, want), f


@pytest.mark.parametrize("N, r, m, n, with_state", [
    (500, 1, 1, 2, True), (300, 2, 3, 4, True), (200, 1, 1, 1, False), (2000, 3, 2, 1, True)])
def test_files_written_by_write_csv_read_like_numpy_loadtxt(tmp_path, N, r, m, n, with_state):
    meas = _random_meas(N, r, m, n, seed=N, with_state=with_state)
    p = tmp_path / "good.csv"
    write_csv(meas, p)
    back = read_csv(p, n=n if with_state else None)
    _assert_matches_loadtxt(p, back)
    for f in ("t", "F", "chi", "q", "u"):   # and lossless
        a, b = getattr(back, f), getattr(meas, f)
        assert (a is None) == (b is None), f
        assert a is None or _bits_equal(a, b), f
    assert back.h == (meas.t[-1] - meas.t[0]) / (N - 1)


_DIGITS = ["1.00000000000000011102230246251565404236316680908203125", "123456789012345678901234567890",
           "0.000000000000000000000000001", "9007199254740993", "4.9406564584124654e-324", "-0", "1e-400",
           "2.2250738585072011e-308", "1.7976931348623157e308", "7.2057594037927933e+16"]

GOOD = {
    "spaces": "t , F, chi\n 0 , -1.5e-3 ,0\n\t1e-3,\t+2.5\t, 1\n2E-3,.5,1.\n",
    "crlf_no_final_newline": "t,F,chi\r\n0,1,0\r\n1,2,1\r\n2,3,0",
    "comments": "t,F,chi\n# c\n0,1,0\n\n1,2,1 # trailing\n#x\n2,3,0\n",
    "extra_columns_and_order": "x,chi,F,t,y\n9,0,1,0,8\n7,1,2,1,6\n",
    "F10_sorted": ("t," + ",".join(f"F{j}" for j in range(10, 0, -1)) + ",chi\n"
                   + "0," + ",".join(str(j) for j in range(10, 0, -1)) + ",0\n"
                   + "1," + ",".join(str(j * 10) for j in range(10, 0, -1)) + ",1\n"),
    "quoted_header": '"t","F","chi"\n0,1,0\n1,2,1\n',
    "many_digits": "t,F,chi\n" + "\n".join(f"{k * 0.25!r},{v},0" for k, v in enumerate(_DIGITS)) + "\n",
}

# the same files, by hand: t, F (N, r), chi (N, m)
BY_HAND = {
    "spaces": ([0, 1e-3, 2e-3], [[-1.5e-3], [2.5], [0.5]], [[0], [1], [1]]),
    "crlf_no_final_newline": ([0, 1, 2], [[1], [2], [3]], [[0], [1], [0]]),
    "comments": ([0, 1, 2], [[1], [2], [3]], [[0], [1], [0]]),
    "extra_columns_and_order": ([0, 1], [[1], [2]], [[0], [1]]),
    "F10_sorted": ([0, 1], [list(range(1, 11)), [10 * j for j in range(1, 11)]], [[0], [1]]),
    "quoted_header": ([0, 1], [[1], [2]], [[0], [1]]),
    "many_digits": ([k * 0.25 for k in range(len(_DIGITS))], [[float(v)] for v in _DIGITS], [[0]] * len(_DIGITS)),
}


@pytest.mark.parametrize("name", list(GOOD))
def test_hand_made_files_read_like_numpy_loadtxt(tmp_path, name):
    p = _file(tmp_path, name + ".csv", GOOD[name])
    back = read_csv(p)
    _assert_matches_loadtxt(p, back)
    t, F, chi = BY_HAND[name]
    assert _bits_equal(back.t, t)
    assert _bits_equal(back.F, F)   # Python's float(): correctly rounded, like numpy
    assert back.chi.tolist() == chi and back.chi.dtype == np.int8
    assert back.q is back.u is back.collisions is back.t_collision is None
    assert back.h == (t[-1] - t[0]) / (len(t) - 1)


def test_collision_columns_read(tmp_path):
    text = ("t,F,chi1,chi2,collisions1,collisions2,t_collision1,t_collision2,q1,u1\n"
            "0,1,0,0,0,0,-1,-1,0.5,0.25\n"
            "0.5,2,1,0,1,0,0.5,-1,0.5,0.25\n"
            "1,3,1,1,1,1,0.5,1.0000000005,0.5,0.25\n")   # within the 1e-9 slack
    back = read_csv(_file(tmp_path, "coll.csv", text))
    assert back.collisions.tolist() == [[0, 0], [1, 0], [1, 1]] and back.collisions.dtype == np.int64
    assert back.t_collision.tolist() == [[-1, -1], [0.5, -1], [0.5, 1.0000000005]]
    assert back.chi.tolist() == [[0, 0], [1, 0], [1, 1]]
    assert back.F.tolist() == [[1], [2], [3]] and back.q.tolist() == [[0.5]] * 3 and back.u.tolist() == [[0.25]] * 3
    assert back.chi.shape[1] == 2 and back.q.shape[1] == 1 and back.h == 0.5


# ---------------------------------------------------------------------------- writer

def test_writer_random_doubles_bytes_equal_savetxt(tmp_path):
    rng = np.random.default_rng(7)
    bits = rng.integers(0, 2 ** 63, size=(20000, 4), dtype=np.int64).view(np.uint64)
    bits[::2] |= np.uint64(1) << np.uint64(63)
    x = bits.view(np.float64)
    x[~np.isfinite(x)] = 1.0
    x[5, 0], x[6, 1], x[7, 2], x[8, 3] = np.nan, -np.nan, np.inf, -np.inf
    x[9, :] = [1e16, 1e17, 1e-5, 1e-4]
    x[10, :] = [-0.0, 5e-324, 2.2250738585072009e-308, 1.7976931348623157e308]
    t = np.arange(len(x)) * 0.1
    chi = np.zeros((len(x), 1))
    pc, pn = tmp_path / "rnd_c.csv", tmp_path / "rnd_np.csv"
    native.csv_write(pc, t, x, chi)
    np.savetxt(pn, np.hstack([t[:, None], x, chi]), delimiter=",", header="t,F1,F2,F3,F4,chi", comments="",
               fmt=["%.17g"] * 5 + ["%d"])
    assert pc.read_bytes() == pn.read_bytes()
    with pytest.raises(MeasurementFileError) as info:   # written, but not read back
        read_csv(pc)
    assert str(info.value) == f"{pc}, line 7, column 2 (F1): nan is not finite"
    x[5:9] = 0.0
    native.csv_write(pc, t, x, chi)
    back = read_csv(pc)
    assert _bits_equal(back.F, x) and _bits_equal(back.t, t)


def test_writer_collisions_bytes_equal_savetxt(tmp_path):
    N = 50
    rng = np.random.default_rng(3)
    t = np.arange(N) * 0.01
    F = rng.normal(size=(N, 1))
    chi = (rng.uniform(size=(N, 2)) > 0.5).astype(float)
    coll = np.cumsum(chi, axis=0)
    tc = np.where(coll > 0, t[:, None] - 0.005, -1.0)
    tc = np.maximum.accumulate(tc, axis=0)
    q, u = rng.normal(size=(N, 2)), rng.normal(size=(N, 2))
    pc, pm, pn = tmp_path / "coll_c.csv", tmp_path / "coll_meas.csv", tmp_path / "coll_np.csv"
    native.csv_write(pc, t, F, chi, q, u, collisions=coll, t_collision=tc)
    write_csv(Measurement(t=t, F=F, chi=chi.astype(np.int8), q=q, u=u, collisions=coll.astype(np.int64),
                          t_collision=tc), pm)
    names = "t,F,chi1,chi2,collisions1,collisions2,t_collision1,t_collision2,q1,q2,u1,u2"
    np.savetxt(pn, np.hstack([t[:, None], F, chi, coll, tc, q, u]), delimiter=",", header=names, comments="",
               fmt=["%.17g", "%.17g", "%d", "%d", "%d", "%d"] + ["%.17g"] * 6)
    assert pc.read_bytes() == pn.read_bytes()
    assert pm.read_bytes() == pn.read_bytes()
    assert column_names(1, 2, 2, collisions=True, t_collision=True) == names.split(",")
    assert column_names(1, 1, None) == ["t", "F", "chi"] and column_names(3, 1, 1)[:6] == ["t", "F1", "F2", "F3", "chi", "q1"]
    back = read_csv(pc, n=2)
    assert _bits_equal(back.collisions, coll) and _bits_equal(back.t_collision, tc)
    assert _bits_equal(back.chi, chi) and _bits_equal(back.q, q) and _bits_equal(back.u, u)


def test_writer_refuses_nan_chi_and_bad_path(tmp_path):
    t = np.arange(3.0)
    p = tmp_path / "nanchi.csv"
    with pytest.raises(native.CsvError) as info:
        native.csv_write(p, t, np.zeros((3, 1)), np.array([[0.0], [np.nan], [1.0]]))
    assert str(info.value) == f"{p}: sample 1, chi = nan cannot be written as an integer"
    assert sorted(tmp_path.iterdir()) == []   # neither the file nor its temporary nanchi.csv.part
    with pytest.raises(MeasurementFileError) as info:   # the same through write_csv
        write_csv(Measurement(t=t, F=np.zeros((3, 1)), chi=np.zeros((3, 1), np.int8),
                              collisions=np.array([[0.0], [np.nan], [1.0]]), t_collision=np.zeros((3, 1))), p)
    assert str(info.value) == f"{p}: sample 1, collisions = nan cannot be written as an integer"
    assert sorted(tmp_path.iterdir()) == []
    bad = tmp_path / "no_dir" / "x.csv"
    with pytest.raises(native.CsvError) as info:
        native.csv_write(bad, t, np.zeros((3, 1)), np.zeros((3, 1)))
    assert str(info.value) == f"{bad}.part: cannot be created"
    assert sorted(tmp_path.iterdir()) == []


def test_writer_replaces_existing_file(tmp_path):
    p = tmp_path / "replace.csv"
    p.write_text("old content that is longer than the new one " * 100)
    native.csv_write(p, np.arange(2.0), np.zeros((2, 1)), np.zeros((2, 1)))
    assert p.read_text() == "t,F,chi\n0,0,0\n1,0,0\n"
    assert [f.name for f in tmp_path.iterdir()] == ["replace.csv"]


# ---------------------------------------------------------------------------- numbers: properties
# The conversions are the C library's (strtod_l, snprintf): checked against Python's own, which is
# independent of it (David Gay's correctly rounded dtoa in CPython, not the C library).

def _decimal_strings():
    """Decimal texts of Python's float() grammar: short and long digit strings, any exponent; the
    hardest ones, exactly halfway between two doubles or a hair beside; the 15 to 19 digits of a double
    (what writers write), the last one moved by one; and halfway points of 17 to 19 digits."""
    digits = st.text("0123456789", min_size=1, max_size=40)
    plain = st.builds(lambda s, a, point, e: s + (a[:point] + "." + a[point:] if point is not None else a) + e,
                      st.sampled_from(["", "-", "+"]), digits, st.one_of(st.none(), st.integers(0, 40)),
                      st.one_of(st.just(""), st.integers(-360, 330).map(lambda e: f"e{e}")))

    def halfway(x, side):
        with decimal.localcontext() as ctx:
            ctx.prec = 1200
            mid = (decimal.Decimal(x) + decimal.Decimal(math.nextafter(x, math.inf))) / 2
            return str(mid if side == 0 else mid.next_plus() if side > 0 else mid.next_minus())

    def nudged(x, p, last):
        text = "%.*g" % (p, x)
        mantissa, e, exponent = text.partition("e")
        return mantissa[:-1] + str((int(mantissa[-1]) + last) % 10) + e + exponent if mantissa[-1].isdigit() else text

    def short_tie(D, j):   # (2D + 1) / 2^j: exactly between two doubles, in 16 + j digits
        with decimal.localcontext() as ctx:
            ctx.prec = 60
            return str(decimal.Decimal(2 * D + 1) / 2 ** j)

    doubles = st.floats(min_value=1e-300, max_value=1e300)
    return st.one_of(plain, st.builds(halfway, doubles, st.sampled_from([-1, 0, 1])),
                     st.builds(nudged, st.floats(min_value=1e-13, max_value=1e18), st.integers(15, 19),
                               st.sampled_from([-1, 0, 1])),
                     st.builds(short_tie, st.integers(2 ** 52, 2 ** 53 - 1), st.integers(1, 5)))


@settings(max_examples=80, deadline=None)
@given(st.lists(_decimal_strings(), min_size=1, max_size=30))
def test_decimal_strings_read_as_python_float_reads_them(texts):
    texts = [s for s in texts if math.isfinite(float(s))]
    with tempfile.TemporaryDirectory() as folder:
        p = Path(folder) / "decimals.csv"
        p.write_text("t,F,chi\n" + "".join(f"{k},{s},0\n" for k, s in enumerate(texts + ["0", "0"])))
        back = read_csv(p)
    assert _bits_equal(back.F[:, 0], [float(s) for s in texts] + [0.0, 0.0])


@settings(max_examples=80, deadline=None)
@given(st.lists(st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.floats(min_value=1e-13, max_value=1e18),
                          st.floats(min_value=-1e18, max_value=-1e-13)), min_size=2, max_size=50))
def test_doubles_written_as_python_formats_them_read_back_to_the_same_bits(values):
    x = np.array(values)[:, None]
    with tempfile.TemporaryDirectory() as folder:
        p = Path(folder) / "doubles.csv"
        native.csv_write(p, np.arange(len(x)), x, np.zeros_like(x))
        lines = p.read_text().splitlines()
        back = read_csv(p)
    assert [line.split(",")[1] for line in lines[1:]] == ["%.17g" % v for v in values]
    assert _bits_equal(back.F, x)


_IN_LOCALE = r"""
import ctypes, json, locale, sys
import numpy as np
locale.setlocale(locale.LC_ALL, sys.argv[1])
libc = ctypes.CDLL(None)
libc.strtod.restype, libc.strtod.argtypes = ctypes.c_double, [ctypes.c_char_p, ctypes.c_void_p]
assert libc.strtod(b"1.5", None) == 1.0, "the locale's decimal point is not a comma"
from syncobs import MeasurementFileError, native, read_csv
folder, values, texts = sys.argv[2], json.loads(sys.argv[3]), json.loads(sys.argv[4])
x = np.array([float.fromhex(v) for v in values])[:, None]
native.csv_write(folder + "/w.csv", np.arange(len(x)), x, np.zeros_like(x))
with open(folder + "/h.csv", "w") as fh:
    fh.write("t,F,chi\n" + "".join(f"{k},{s},0\n" for k, s in enumerate(texts)))
try:
    read_csv(folder + "/bad.csv")
except MeasurementFileError as exc:
    message = str(exc)
print(json.dumps({"read": [v.hex() for v in read_csv(folder + "/w.csv").F[:, 0]],
                  "hand": [v.hex() for v in read_csv(folder + "/h.csv").F[:, 0]], "message": message}))
"""


@pytest.mark.slow
def test_a_host_with_a_decimal_comma_locale_changes_nothing(tmp_path):
    found = comma_locale(tmp_path)
    if found is None:
        pytest.skip("no locale with a decimal comma installed, and localedef cannot make one")
    name, env = found
    values = [0.1, -2.5e-7, 5e-324, 2.2250738585072009e-308, 1.7976931348623157e308, 1e16, 123.456]
    texts = ["0.1234567890123456789012345", "1.5", "-7.25e-3", "4.9406564584124654e-324", "1e-400"]
    _file(tmp_path, "bad.csv", H + "0,0,0\n1e-3,0,0\n1e-3,0,0\n")
    proc = subprocess.run([sys.executable, "-c", _IN_LOCALE, name, str(tmp_path), json.dumps([v.hex() for v in values]),
                           json.dumps(texts)], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    lines = (tmp_path / "w.csv").read_text().splitlines()[1:]
    assert [line.split(",")[1] for line in lines] == ["%.17g" % v for v in values]
    assert got["read"] == [v.hex() for v in values]
    assert got["hand"] == [float(s).hex() for s in texts]
    assert got["message"] == f"{tmp_path}/bad.csv, line 4, column 1 (t): time 0.001 does not increase (previous 0.001)"


# ---------------------------------------------------------------------------- the MCAP format's collision channels

def _twin_measurement():
    """A twin's measured record with its DAQ's collision channels (the sensors' counter and time stamps)."""
    from syncobs.twin import TwinExperiment
    return TwinExperiment(duration=8.0).measure()[1]


def test_an_mcap_measurement_keeps_the_collision_channels_the_csv_keeps(tmp_path):
    from syncobs.measurement import read_measurement, write_measurement
    meas = _twin_measurement()
    assert meas.collisions is not None and meas.collisions[-1].sum() > 0  # the record has collisions to keep
    write_measurement(meas, tmp_path / "m.mcap")
    write_csv(meas, tmp_path / "m.csv")
    from_mcap, from_csv = read_measurement(tmp_path / "m.mcap"), read_csv(tmp_path / "m.csv")
    for name in ("t", "F", "chi", "q", "u", "collisions", "t_collision"):
        assert _bits_equal(getattr(from_mcap, name), getattr(meas, name)), name
        assert _bits_equal(getattr(from_mcap, name), getattr(from_csv, name)), name
    assert from_mcap.collisions.dtype == np.int64


@pytest.mark.parametrize("spoil, message", [
    (lambda c: c[5:].__isub__(c[5:] * 0 + 1), "collisions must not decrease"),
    (lambda c: c.__iadd__(0.5), "collisions must be whole counts"),
])
def test_an_mcap_measurement_with_bad_collision_counts_is_refused(tmp_path, spoil, message):
    from syncobs.measurement import read_measurement, write_measurement
    N = 20
    collisions = np.zeros((N, 1))
    collisions[3:] = 1.0
    spoil(collisions)
    meas = Measurement(t=np.arange(N) * 1e-3, F=np.zeros((N, 1)), chi=np.zeros((N, 1), np.int8),
                       collisions=collisions, t_collision=np.full((N, 1), -1.0))
    write_measurement(meas, tmp_path / "bad.mcap")
    with pytest.raises(MeasurementFileError, match=message):
        read_measurement(tmp_path / "bad.mcap")
