"""Data out (syncobs.mcaplog.export): a short co-simulation exported to CSV, Parquet and a pandas
DataFrame, each read back by other readers (numpy.loadtxt, pyarrow.parquet, pandas, polars and
DuckDB with their defaults, printf formatting) and compared with read_run bit for bit; the types and
units against the FMUs' declarations (syncobs.fmi.interface); the selection of instances, and the
refusals."""

import csv
import json
import re
import sys

import numpy as np
import pytest

from syncobs.cosim import load_scenario, run_scenario
from syncobs.exceptions import OutputError
from syncobs.mcaplog import RunWriter, read_run
from syncobs.mcaplog.export import ExportError, TimeGridError, export_run, run_dataframe, units_path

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


def _spec(value, whole):
    """The CSV text of a value as the export documents it: an integer in a whole column, else
    printf's %.17g with ".0" after an integer-looking text, NaN for a NaN."""
    if whole:
        return str(int(value))
    if np.isnan(value):
        return "NaN"
    text = "%.17g" % value
    return text + ".0" if re.fullmatch(r"-?[0-9]+", text) else text


def _spec_lines(rows, whole):
    return [",".join(_spec(v, w) for v, w in zip(row, whole)) for row in rows]


def _declared(path):
    """Column → the VariableSpec that syncobs.fmi.interface declares for it (the FMU of each instance
    from the run's metadata, sized for the paper preset the shipped scenarios use)."""
    from syncobs.fmi.interface import interface_of
    from syncobs.model import paper_2dof

    run = read_run(path)
    fmus = json.loads(run.metadata["instances"])
    return {f"{name}.{spec.name}": spec for name, fmu in fmus.items()
            for spec in interface_of(fmu, paper_2dof())}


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
    # every number is printf's %.17g of the logged double (".0" after a whole one), or an integer
    # in the columns of the FMUs' Integers and Booleans
    declared = _declared(log)
    whole = [name != "t" and declared[name].type in ("Integer", "Boolean", "Enumeration") for name in header]
    assert sum(whole) >= 5 and whole[header.index("observer.chi[1]")] and not whole[header.index("observer.q[1]")]
    lines = out.read_text().splitlines()[1:]
    assert lines == _spec_lines(np.column_stack(want).tolist(), whole)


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
    # no modelDescription in this log: every column is a float one
    assert lines[1:] == _spec_lines(np.column_stack([t, cols]).tolist(), [False] * 8)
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
    declared = _declared(log)
    for name, col in zip(want_header, want):
        values = table.column(name).to_numpy()
        spec = declared.get(name)
        if spec is not None and spec.type in ("Integer", "Boolean", "Enumeration"):
            assert values.dtype == np.int64, name  # χ, the counters: integers
            np.testing.assert_array_equal(values.astype(np.float64), col, err_msg=name)
        else:
            assert values.dtype == np.float64, name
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


def test_a_log_of_many_blocks_exports_every_sample(tmp_path):
    # the CSV is formatted in blocks of _BLOCK_CELLS values, eight in flight at a time: a log of
    # more than 20 such blocks, each sample numbered, must come out whole (it once lost the 9th)
    from syncobs.mcaplog.export import _BLOCK_CELLS

    width, n = 299, 2500
    assert n > 20 * max(16, _BLOCK_CELLS // (width + 1))
    path = tmp_path / "wide.mcap"
    writer = RunWriter(path, H)
    writer.add_instance("w", [f"x[{i}]" for i in range(1, width + 1)])
    values = np.arange(n, dtype=float)[:, None] + np.linspace(0.0, 0.5, width)[None, :]
    for first in range(0, n, 1000):
        writer.write_block("w", first, values[first:first + 1000])
    writer.close({"scenario": "wide", "ended": "completed", "step": repr(H), "start_time": "0.0"})
    samples = read_run(path)["w"]["t"].size
    assert samples == n

    header, back = _read_csv(export_run(path))
    assert len(header) == width + 1 and back.shape == (samples, width + 1)
    np.testing.assert_array_equal(back[:, 1:], values)
    np.testing.assert_array_equal(back[:, 0], np.arange(n) * H)
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(export_run(path, fmt="parquet"))
    assert table.num_rows == samples
    np.testing.assert_array_equal(table.column("w.x[299]").to_numpy(), values[:, -1])


def _parquet_columns(path):
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(path)
    return {name: table.column(name).to_numpy() for name in table.column_names}


def _same(got, want, name):
    assert got.dtype == want.dtype, (name, got.dtype, want.dtype)
    if want.dtype == np.float64:
        np.testing.assert_array_equal(_bits(got), _bits(want), err_msg=name)
    else:
        np.testing.assert_array_equal(got, want, err_msg=name)


@pytest.mark.parametrize("reader", ["duckdb", "polars", "pandas"])
def test_csv_read_with_defaults_equals_the_parquet(log, tmp_path, reader):
    # each reader's defaults type the columns: float64 for the Reals (never an integer because a
    # value happens to be whole, as t_collision = -1 until a collision), int64 for χ and the counters,
    # the same numbers bit for bit as the Parquet file holds
    csv_path = export_run(log, tmp_path / "r.csv")
    parquet = _parquet_columns(export_run(log, tmp_path / "r.parquet", fmt="parquet"))
    if reader == "duckdb":
        duckdb = pytest.importorskip("duckdb")
        got = duckdb.sql(f"SELECT * FROM read_csv('{csv_path}')").fetchnumpy()
    elif reader == "polars":
        pl = pytest.importorskip("polars")
        got = {name: series.to_numpy() for name, series in pl.read_csv(csv_path).to_dict().items()}
    else:
        pd = pytest.importorskip("pandas")
        frame = pd.read_csv(csv_path)
        got = {name: frame[name].to_numpy() for name in frame.columns}
    assert list(got) == list(parquet)
    t_collision = parquet["plant.t_collision[1]"]  # -1 until the first collision, then its time
    assert t_collision[0] == -1.0 and np.any(t_collision != np.rint(t_collision))
    for name, want in parquet.items():
        _same(np.asarray(got[name]), want, name)


def test_csv_round_trip_through_readers_is_bit_exact(tmp_path):
    # awkward doubles (whole ones, ±0, NaN, ±inf, subnormals, every magnitude) through the parsers
    # of polars, DuckDB and pandas, with their defaults: the same bits back
    rng = np.random.default_rng(11)
    n = 4000
    cols = np.column_stack([rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, n),
                            rng.integers(-3, 3, n).astype(float),
                            rng.integers(0, 2 ** 63, n, dtype=np.uint64).view(np.float64),
                            np.resize([0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, 1e16, 2.0 ** 53, 0.1], n)])
    path = tmp_path / "odd.mcap"
    writer = RunWriter(path, H)
    writer.add_instance("s", ["x", "whole", "bits", "special"])
    for first in range(0, n, 1000):
        writer.write_block("s", first, cols[first:first + 1000])
    writer.close({"scenario": "odd", "ended": "completed", "step": repr(H), "start_time": "0.0"})
    out = export_run(path)
    pl = pytest.importorskip("polars")
    duckdb = pytest.importorskip("duckdb")
    pd = pytest.importorskip("pandas")
    frame = pl.read_csv(out)
    table = duckdb.sql(f"SELECT * FROM read_csv('{out}')").fetchnumpy()
    df = pd.read_csv(out)
    for j, name in enumerate(["s.x", "s.whole", "s.bits", "s.special"]):
        want = cols[:, j]
        for got in (frame[name].to_numpy(), np.asarray(table[name]), df[name].to_numpy()):
            assert got.dtype == np.float64, name
            nan = np.isnan(want)
            assert np.array_equal(np.isnan(got), nan), name
            np.testing.assert_array_equal(_bits(got[~nan]), _bits(want[~nan]), err_msg=name)


def test_units_and_types_come_from_the_fmus_declarations(log, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    declared = _declared(log)
    schema = pq.read_schema(export_run(log, tmp_path / "r.parquet", fmt="parquet"))
    out = export_run(log, tmp_path / "r.csv")
    sidecar = json.loads((tmp_path / "r.units.json").read_text(encoding="utf-8"))
    assert sidecar["table"] == "r.csv" and sidecar["source"] == log.name
    header, _ = _read_csv(out)
    assert [c["name"] for c in sidecar["columns"]] == header == schema.names
    assert sidecar["columns"][0]["unit"] == "s" and schema.field("t").metadata[b"unit"] == b"s"
    units = 0
    for column in sidecar["columns"][1:]:
        spec = declared[column["name"]]
        field = schema.field(column["name"])
        meta = field.metadata or {}
        whole = spec.type in ("Integer", "Boolean", "Enumeration")
        assert column["fmi_type"] == spec.type and meta[b"fmi_type"] == spec.type.encode()
        assert column["unit"] == spec.unit and meta.get(b"unit") == (spec.unit.encode() if spec.unit else None)
        assert column["description"] == spec.description
        assert column["dtype"] == ("int64" if whole else "float64") == str(field.type).replace("double", "float64")
        units += spec.unit is not None
    assert units >= 15
    assert next(c for c in sidecar["columns"] if c["name"] == "observer.q[1]")["unit"] == "m"
    assert next(c for c in sidecar["columns"] if c["name"] == "force.F[1]")["unit"] == "N"


def test_the_units_sidecar_is_not_overwritten_without_force(log, tmp_path):
    kept = tmp_path / "r.units.json"
    kept.write_text("mine\n")
    with pytest.raises(OutputError, match=r"units sidecar .*r\.units\.json exists"):
        export_run(log, tmp_path / "r.csv")
    assert kept.read_text() == "mine\n" and not (tmp_path / "r.csv").exists()
    export_run(log, tmp_path / "r.csv", force=True)
    assert json.loads(kept.read_text())["table"] == "r.csv"


def _described_log(path, xml, values):
    writer = RunWriter(path, H)
    writer.add_instance("sig", ["x", "n"])
    writer.attach("sig/modelDescription.xml", xml, "application/xml")
    writer.write_block("sig", 0, values)
    writer.close({"scenario": "described", "ended": "completed", "step": repr(H), "start_time": "0.0"})
    return path


_XML = b"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Sig" guid="{0}">
  <TypeDefinitions><SimpleType name="Length"><Real unit="m"/></SimpleType></TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output"><Real declaredType="Length"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="1" causality="output" description="a counter"><Integer/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>
"""


def test_an_integer_that_holds_a_fraction_stays_float_and_a_bad_description_is_named(tmp_path):
    values = np.column_stack([np.linspace(0.0, 1.0, 5), [0.0, 1.0, 2.0, 2.0, 3.0]])
    out = export_run(_described_log(tmp_path / "ok.mcap", _XML, values))
    assert out.read_text().splitlines()[1:3] == ["0.0,0.0,0", "5.0000000000000002e-05,0.25,1"]
    side = json.loads(units_path(out).read_text())["columns"]
    assert side[1] == {"name": "sig.x", "dtype": "float64", "fmi_type": "Real", "unit": "m", "description": ""}
    assert side[2]["dtype"] == "int64" and side[2]["description"] == "a counter"

    values[2, 1] = 2.5  # never rounded: the column is written as the doubles it holds
    out = export_run(_described_log(tmp_path / "frac.mcap", _XML, values))
    assert [line.split(",")[2] for line in out.read_text().splitlines()[1:]] == ["0.0", "1.0", "2.5", "2.0", "3.0"]
    assert json.loads(units_path(out).read_text())["columns"][2]["dtype"] == "float64"

    bad = _described_log(tmp_path / "bad.mcap", b"<fmiModelDescription", values)
    with pytest.raises(ExportError, match=r"attachment sig/modelDescription\.xml: not a readable modelDescription"):
        export_run(bad)
    assert not (tmp_path / "bad.csv").exists() and not (tmp_path / "bad.units.json").exists()
