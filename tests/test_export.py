"""Data out (syncobs.mcaplog.export): a short co-simulation exported to CSV, Parquet and a pandas
DataFrame, each read back by another reader (numpy.loadtxt, pyarrow.parquet, printf formatting)
and compared with read_run bit for bit; the selection of instances, and the refusals."""

import csv
import sys

import numpy as np
import pytest

from syncobs.cosim import load_scenario, run_scenario
from syncobs.exceptions import OutputError
from syncobs.mcaplog import RunWriter, read_run
from syncobs.mcaplog.export import ExportError, TimeGridError, export_run, run_dataframe

H = 5e-5


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(d)  # the scenario's measurement goes to runs/ under the working folder
        result = run_scenario(load_scenario("sync_demo").with_stop(0.05).with_output(d / "r.mcap"))
    assert result.ok, result.reason
    return d / "r.mcap"


def _expected(path, instances=None):
    """Header and columns as read_run gives them: t, then <instance>.<variable> in the log's order."""
    run = read_run(path)
    names = [name for name in run.data if instances is None or name in instances]
    header, cols = ["t"], [run.data[names[0]]["t"]]
    for name in names:
        for var, values in run.data[name].items():
            if var != "t":
                header.append(f"{name}.{var}")
                cols.append(values)
    return header, cols


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def _read_csv(path):
    with open(path, newline="") as fh:
        header = next(csv.reader(fh))
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_csv_reads_back_to_the_same_bits(log, tmp_path):
    out = export_run(log, tmp_path / "r.csv")
    assert out == tmp_path / "r.csv" and not (tmp_path / "r.csv.part").exists()
    header, values = _read_csv(out)
    want_header, want = _expected(log)
    assert header == want_header
    assert {"observer.q[1]", "observer.chi[1]", "plant.chi[1]", "force.F[1]"} <= set(header)
    assert values.shape == (want[0].size, len(want)) and values.shape[0] == 1001
    for j, col in enumerate(want):
        np.testing.assert_array_equal(_bits(values[:, j]), _bits(col), err_msg=header[j])
    np.testing.assert_array_equal(values[:, 0], np.arange(1001) * H)  # t = t0 + k h
    # every number is printf's %.17g of the logged double
    lines = out.read_text().splitlines()[1:]
    rows = np.column_stack(want).tolist()
    assert lines == [",".join("%.17g" % v for v in row) for row in rows]


def test_csv_of_awkward_values_is_printf_exact(tmp_path):
    # a log written by hand: zeros of both signs, nan, infinities, powers of ten and their
    # neighbours, a rounding tie, subnormals, the extremes; random values of every magnitude
    rng = np.random.default_rng(7)
    p = 10.0 ** np.arange(-30, 31)
    special = np.concatenate([[0.0, -0.0, np.nan, np.inf, -np.inf, 0.1, 0.5, 1.0, -2.0, 2251799813685247.75,
                               1e16, 1e17, 9.999999999999999e16, 1e-4, 1e-5, 9.999999999999999e-5, 123456.789,
                               5e-324, 2.2250738585072014e-308, 1e-300, 1e300, 1.7976931348623157e308, -1e-99,
                               1e99, 1e-98, 9.99e98],
                              p, -p, np.nextafter(p, 0), np.nextafter(p, np.inf)])
    n = 6000
    cols = np.column_stack([rng.normal(size=n) * 10.0 ** rng.integers(-20, 20, n),
                            rng.integers(0, 2, n).astype(float),
                            rng.integers(0, 2 ** 64, n, dtype=np.uint64).view(np.float64),
                            np.resize(special, n)])
    cols[:4096, 2] = rng.normal(size=4096)  # a first part without three-digit exponents
    cols[:4096, 3] = np.resize(special[:10], 4096)
    cols = np.column_stack([cols, cols[:, 0], np.full(n, -0.0), np.full(n, np.nan)])  # a repeat, constants
    path = tmp_path / "awkward.mcap"
    writer = RunWriter(path, H)
    writer.add_instance("sig", ["x", "chi", "bits", "special", "x_again", "minus_zero", "nan"])
    for first in range(0, n, 1000):
        writer.write_block("sig", first, cols[first:first + 1000])
    writer.close({"scenario": "awkward", "ended": "completed", "step": repr(H), "start_time": "0.0"})

    out = export_run(path)
    assert out == tmp_path / "awkward.csv"
    lines = out.read_text().splitlines()
    assert lines[0] == "t,sig.x,sig.chi,sig.bits,sig.special,sig.x_again,sig.minus_zero,sig.nan"
    t = read_run(path)["sig"]["t"]
    assert lines[1:] == [",".join("%.17g" % v for v in row) for row in np.column_stack([t, cols]).tolist()]
    back = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    finite = ~np.isnan(back[:, 1:])
    assert np.array_equal(np.isnan(back[:, 1:]), np.isnan(cols))
    assert np.array_equal(_bits(back[:, 1:])[finite], _bits(cols)[finite])


def test_parquet_reads_back_to_the_same_bits(log, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    out = export_run(log, tmp_path / "r.parquet", fmt="parquet")
    table = pq.read_table(out)
    want_header, want = _expected(log)
    assert table.column_names == want_header
    for name, col in zip(want_header, want):
        values = table.column(name).to_numpy()
        assert values.dtype == np.float64
        np.testing.assert_array_equal(_bits(values), _bits(col), err_msg=name)
    assert b"syncobs" in table.schema.metadata


def test_dataframe_columns_and_values(log):
    pytest.importorskip("pandas")
    df = run_dataframe(read_run(log))
    want_header, want = _expected(log)
    assert df.index.name == "t" and list(df.columns) == want_header[1:]
    assert df.columns[0] == "force.F[1]" and "observer.q[1]" in df.columns and "plant.chi[1]" in df.columns
    assert set(df.dtypes) == {np.dtype(np.float64)}
    np.testing.assert_array_equal(_bits(df.index.to_numpy()), _bits(want[0]))
    for name, col in zip(want_header[1:], want[1:]):
        np.testing.assert_array_equal(_bits(df[name].to_numpy()), _bits(col), err_msg=name)
    same = read_run(log).to_dataframe()
    assert list(same.columns) == list(df.columns) and same.equals(df)
    part = run_dataframe(log, instances=["/observer/block"])
    assert list(part.columns) == [c for c in want_header if c.startswith("observer.")]
    with pytest.raises(ExportError, match=r"no instance 'nope'.*force, plant, observer"):
        run_dataframe(log, instances=["nope"])


def test_topics_select_instances_in_the_logs_order(log, tmp_path):
    out = export_run(log, tmp_path / "sel.csv", topics=["observer", "/plant/block"])
    header, values = _read_csv(out)
    want_header, want = _expected(log, instances={"plant", "observer"})
    assert header == want_header and header[1].startswith("plant.")  # plant comes before observer in the log
    assert not any(h.startswith("force.") for h in header)
    for j, col in enumerate(want):
        np.testing.assert_array_equal(_bits(values[:, j]), _bits(col), err_msg=header[j])
    again = export_run(log, tmp_path / "sel2.csv", topics="/plant/block,observer")
    assert again.read_bytes() == out.read_bytes()


def test_unknown_topic_lists_the_known_instances(log, tmp_path):
    with pytest.raises(ExportError, match=r"no instance 'nope'.*its instances are: force, plant, observer"):
        export_run(log, tmp_path / "x.csv", topics=["observer", "/nope/block"])
    assert not (tmp_path / "x.csv").exists()
    with pytest.raises(ValueError, match="no instance 'nope'"):  # an ExportError is a ValueError
        export_run(log, tmp_path / "x.csv", topics="nope")
    with pytest.raises(ExportError, match="choose one of csv, parquet"):
        export_run(log, tmp_path / "x.xlsx", fmt="xlsx")


def test_existing_output_is_refused_without_force(log, tmp_path):
    target = tmp_path / "kept.csv"
    target.write_text("precious\n")
    with pytest.raises(OutputError, match="exists"):
        export_run(log, target)
    assert target.read_text() == "precious\n" and not (tmp_path / "kept.csv.part").exists()
    assert export_run(log, target, force=True) == target
    assert target.read_text().startswith("t,force.F[1],")
    with pytest.raises(OutputError, match="input"):
        export_run(log, log, force=True)  # never over the log itself


def test_default_output_is_next_to_the_log(log, tmp_path):
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(log.read_bytes())
    assert export_run(copy) == tmp_path / "copy.csv"
    with pytest.raises(OutputError):
        export_run(copy)


def test_csv_needs_neither_pandas_nor_pyarrow(log, tmp_path, monkeypatch):
    for name in ("pandas", "pyarrow", "pyarrow.parquet"):
        monkeypatch.setitem(sys.modules, name, None)  # import fails as if not installed
    out = export_run(log, tmp_path / "plain.csv")
    assert out.read_text().startswith("t,")
    with pytest.raises(ModuleNotFoundError, match=r'pip install "syncobs\[data\]"'):
        export_run(log, tmp_path / "r.parquet", fmt="parquet")
    with pytest.raises(ModuleNotFoundError, match=r'pip install "syncobs\[data\]"'):
        run_dataframe(log)
    assert not (tmp_path / "r.parquet").exists()


def _two_instances(path, steps_a, steps_b):
    writer = RunWriter(path, H)
    writer.add_instance("a", ["x"])
    writer.add_instance("b", ["y"])
    for name, blocks in (("a", steps_a), ("b", steps_b)):
        for first, rows in blocks:
            writer.write_block(name, first, np.arange(rows, dtype=float)[:, None])
    writer.close({"scenario": "grid", "ended": "completed", "step": repr(H), "start_time": "0.0"})
    return path


def test_instances_on_different_time_grids_are_refused(tmp_path):
    path = _two_instances(tmp_path / "uneven.mcap", [(0, 10)], [(0, 6)])
    with pytest.raises(TimeGridError, match=r"a \(10 samples.*b \(6 samples"):
        export_run(path)
    assert issubclass(TimeGridError, ValueError) and not (tmp_path / "uneven.csv").exists()
    assert export_run(path, topics="b").read_text().splitlines()[0] == "t,b.y"  # one at a time is fine

    gap = _two_instances(tmp_path / "gap.mcap", [(0, 5), (10, 5)], [(0, 5), (10, 5)])
    with pytest.raises(TimeGridError, match="every step"):
        export_run(gap)
