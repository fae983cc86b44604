"""Data out: a run log as one table — a pandas DataFrame, a CSV file or a Parquet file.

Every instance of a run is logged on the master's time grid ``t_k = t0 + k h``, so that the
block topics of a log join into one table: a column ``t`` (s) and one column per logged
variable, named ``<instance>.<variable>`` as in the FMUs (``observer.q[1]``, ``plant.chi[1]``),
instances in the order of the log and variables in the order each instance logs them.

The values are the logged doubles bit for bit. A column is *whole* when its variable is an
Integer, Enumeration or Boolean of its FMU (the modelDescription.xml the log carries) and every
logged value is a whole number of magnitude ≤ 2**53 (χ, the collision counters): Parquet then
holds it as int64, the CSV as plain integers (``0``, ``17``). Every other column (the Reals, ``t``)
is float64 in Parquet and, in the CSV, ``'%.17g' % value`` (17 significant digits: it reads back
to the same double) with ``.0`` appended when that text looks like an integer (``-1.0``, ``0.0``,
``-0.0``), ``NaN`` for a NaN: pandas, polars, DuckDB and numpy read such a column as float64 with
their defaults. Units, FMI types and descriptions come from the same modelDescriptions: in the
field metadata of a Parquet file, in a sidecar ``<name>.units.json`` beside a CSV file
(:func:`units_path`). The CSV is written with numpy alone (no pandas); the DataFrame needs
pandas and the Parquet file pyarrow, both optional (``pip install "syncobs[data]"``).
"""

from __future__ import annotations

import csv
import importlib
import io
import itertools
import json
import os
import sys
import xml.etree.ElementTree as ET
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from fractions import Fraction
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Iterable

import numpy as np

from ..outputs import atomic_write, check_output
from .reader import Run, read_run

if TYPE_CHECKING:  # pragma: no cover
    import pandas

__all__ = ["run_dataframe", "export_run", "units_path", "ExportError", "TimeGridError", "FORMATS"]

FORMATS = ("csv", "parquet")
"""The file formats of :func:`export_run`."""

_BLOCK_CELLS = 24_000
"""Values formatted at a time in a CSV export: arrays of a few hundred kB, which stay in the
processor's cache and which malloc reuses (bigger ones are mapped and unmapped each time)."""


class ExportError(ValueError):
    """A run log that cannot be exported as asked: an unknown instance, an unknown format, no data."""


class TimeGridError(ExportError):
    """Instances of a log that are not on one time grid ``t0 + k h`` (so no table joins them)."""


def _optional(module: str, what: str):
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        raise ModuleNotFoundError(f"{what} needs {module.split('.')[0]}, an optional dependency of syncobs: "
                                  f'pip install "syncobs[data]"', name=exc.name) from exc


def _instance_name(topic: str) -> str:
    """``observer``, ``/observer`` and ``/observer/block`` all name the instance ``observer``."""
    name = topic.strip()
    if name.startswith("/"):
        name = name[1:]
    if name.endswith("/block"):
        name = name[:-len("/block")]
    return name


def _requested(topics: str | Iterable[str] | None) -> list[str] | None:
    if topics is None:
        return None
    items = topics.split(",") if isinstance(topics, str) else list(topics)
    names = list(dict.fromkeys(_instance_name(str(item)) for item in items if str(item).strip()))
    if not names:
        raise ExportError("no instances selected (give instance names such as observer, or topics such as "
                          "/observer/block)")
    return names


def _check_known(names: list[str], known: list[str], where: object) -> None:
    unknown = [name for name in names if name not in known]
    if unknown:
        listing = ", ".join(known) if known else "none"
        raise ExportError(f"{where}: no instance {', '.join(repr(u) for u in unknown)} in this log; "
                          f"its instances are: {listing} (topics /<instance>/block)")


def _step(run: Run, t: np.ndarray) -> float | None:
    try:
        h = float(run.metadata["step"])
    except (KeyError, ValueError):
        h = float(np.median(np.diff(t[:1000]))) if t.size > 1 else 0.0
    return h if np.isfinite(h) and h > 0 else None


def _table(run: Run, instances: Iterable[str] | None
           ) -> tuple[np.ndarray, list[str], list[np.ndarray], list[tuple[str, str]]]:
    """The shared time column, the named columns of ``run`` (see :func:`run_dataframe`) and the
    (instance, variable) of each."""
    names = _requested(instances)
    if names is not None:
        _check_known(names, list(run.data), run.path)
    selected = [name for name in run.data if names is None or name in names]
    if not selected:
        raise ExportError(f"{run.path}: no block data in this log (nothing to export)")
    t = run.data[selected[0]]["t"]
    off = [name for name in selected[1:] if not np.array_equal(run.data[name]["t"], t)]
    if off:
        def span(name):
            tt = run.data[name]["t"]
            return f"{name} ({tt.size} samples, t = {tt[0]!r} … {tt[-1]!r} s)" if tt.size else f"{name} (no samples)"
        raise TimeGridError(f"{run.path}: instances {', '.join(span(n) for n in [selected[0]] + off)} are not on "
                            "one time grid, so no table joins them (an unfinished log?); export them one at a time")
    h = _step(run, t)
    if t.size > 1 and h is not None:
        k = np.rint((t - t[0]) / h)
        if not np.all(np.diff(k) == 1.0):
            bad = int(np.flatnonzero(np.diff(k) != 1.0)[0])
            raise TimeGridError(f"{run.path}: instances {', '.join(selected)} are not sampled at every step of "
                                f"t0 + k·h (h = {h!r} s): samples at t = {t[bad]!r} and {t[bad + 1]!r} s follow "
                                "each other")
    columns, arrays, keys = [], [], []
    for name in selected:
        for var, values in run.data[name].items():
            if var != "t":
                columns.append(f"{name}.{var}")
                arrays.append(values)
                keys.append((name, var))
    return t, columns, arrays, keys


_WHOLE_TYPES = ("Integer", "Enumeration", "Boolean")
"""FMI 2.0 types whose values are whole numbers (logged as doubles)."""
_WHOLE_MAX = 2.0 ** 53
"""Whole numbers up to this magnitude are doubles exactly (and int64s)."""
_MODEL_DESCRIPTION = "/modelDescription.xml"
"""Suffix of the attachment ``<instance>/modelDescription.xml`` of a run log."""


@dataclass(frozen=True)
class _Declared:
    """What an FMU's modelDescription declares of a variable."""

    fmi_type: str = "Real"
    unit: str | None = None
    description: str = ""


_TIME = _Declared("Real", "s", "time t = t0 + k h")


def _model_variables(name: str, xml: bytes) -> dict[str, _Declared]:
    """The ScalarVariables of a modelDescription.xml: name → type, unit (FMI 2.0: the ``unit`` of the
    typed element, else of its ``declaredType``) and description."""
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise ExportError(f"attachment {name}: not a readable modelDescription.xml ({exc})") from None
    simple = {}
    for st in root.iter("SimpleType"):
        typed = next(iter(st), None)
        if typed is not None:
            simple[st.get("name")] = typed.get("unit")
    out = {}
    for sv in root.iter("ScalarVariable"):
        typed = next((child for child in sv if child.tag in ("Real", "Integer", "Boolean", "Enumeration", "String")),
                     None)
        if typed is None:
            continue
        unit = typed.get("unit") or simple.get(typed.get("declaredType"))
        out[sv.get("name")] = _Declared(typed.tag, unit, sv.get("description", ""))
    if root.get("fmiVersion", "").startswith("3."):
        out.update(_fmi3_variables(root, simple))
    return out


def _fmi3_variables(root: ET.Element, simple: dict[str, str | None]) -> dict[str, _Declared]:
    """The variables of an FMI 3.0 modelDescription, an array by its entries as the master logs them
    (``q[1]``, ``M[1,2]``; :func:`syncobs.cosim.fmi3.scalar_variables`), each by its FMI 2.0 type name."""
    from ..cosim.fmi3 import TYPE_NAMES, index_names

    variables = root.find("ModelVariables")
    out = {}
    for v in variables if variables is not None else ():
        if v.tag not in TYPE_NAMES or v.get("name") is None:
            continue
        shape = tuple(int(d.get("start", "0")) for d in v.iter("Dimension"))
        declared = _Declared(TYPE_NAMES[v.tag], v.get("unit") or simple.get(v.get("declaredType")),
                             v.get("description", ""))
        out.update(dict.fromkeys(index_names(v.get("name"), shape), declared))
    return out


def _declarations(run: Run, keys: list[tuple[str, str]]) -> list[_Declared]:
    """The declaration of each (instance, variable) from the log's modelDescriptions (a Real without
    unit for an instance whose log carries none)."""
    by_instance = {name[:-len(_MODEL_DESCRIPTION)]: data for name, data in run.attachments.items()
                   if name.endswith(_MODEL_DESCRIPTION)}
    parsed: dict[str, dict[str, _Declared]] = {}
    out = []
    for instance, var in keys:
        if instance not in parsed:
            xml = by_instance.get(instance)
            parsed[instance] = _model_variables(instance + _MODEL_DESCRIPTION, xml) if xml is not None else {}
        out.append(parsed[instance].get(var, _Declared()))
    return out


def _whole(declared: _Declared, values: np.ndarray) -> bool:
    """Whether a column is written as integers: declared Integer, Enumeration or Boolean, and every
    value a whole number of magnitude ≤ 2**53 (else it stays float64: nothing is rounded)."""
    if declared.fmi_type not in _WHOLE_TYPES:
        return False
    with np.errstate(invalid="ignore"):
        return bool(np.all(np.isfinite(values) & (np.abs(values) <= _WHOLE_MAX) & (values == np.rint(values))))


def units_path(out: str | os.PathLike) -> Path:
    """The sidecar of a CSV export: ``run.csv`` → ``run.units.json``.

    A JSON object ``{"table": "run.csv", "source": "run.mcap", "columns": [...]}``, one entry per
    CSV column in its order: ``{"name": "observer.q[1]", "dtype": "float64", "fmi_type": "Real",
    "unit": "m", "description": "..."}`` (``dtype`` ``int64`` for a whole column; ``unit`` null
    where the FMU declares none, e.g. for a Boolean).
    """
    return Path(out).with_suffix(".units.json")


def run_dataframe(run: Run | str | os.PathLike, instances: Iterable[str] | None = None) -> pandas.DataFrame:
    """A run as a pandas DataFrame: index ``t`` (s), one column per logged variable.

    Parameters
    ----------
    run : Run or path-like
        A run read by :func:`syncobs.mcaplog.read_run`, or the path of its log.
    instances : iterable of str, optional
        Instances to include, by name (``observer``) or block topic (``/observer/block``);
        default all. Columns keep the order of the log whatever the order given here.

    Returns
    -------
    pandas.DataFrame
        Indexed by ``t`` (float64, s); columns ``<instance>.<variable>`` (``observer.q[1]``), the
        logged arrays with their dtypes and bits unchanged (float64 for every signal the writer
        logs, Boolean and Integer ones included, as 0.0/1.0 and whole numbers).

    Raises
    ------
    ModuleNotFoundError
        pandas is not installed (``pip install "syncobs[data]"``).
    ExportError
        An instance that is not in the log (the message lists those that are), or a log without block data.
    TimeGridError
        The instances are not on one time grid ``t0 + k h`` (a log cut short in one of them).
    """
    pd = _optional("pandas", "run_dataframe")
    if not isinstance(run, Run):
        run = read_run(run)
    t, columns, arrays, _ = _table(run, instances)
    return pd.DataFrame(dict(zip(columns, arrays)), index=pd.Index(t, name="t"))


def export_run(path: str | os.PathLike, out: str | os.PathLike | None = None, fmt: str = "csv",
               topics: str | Iterable[str] | None = None, *, force: bool = False) -> Path:
    """Write a run log as one table, CSV or Parquet.

    Parameters
    ----------
    path : path-like
        The run log (MCAP) written by ``syncobs run``; an unfinished one (``<file>.part``) is read as
        far as it is complete.
    out : path-like, optional
        The file to write; default ``path`` with the suffix ``.csv`` or ``.parquet``. It is written
        as ``<out>.part`` and renamed into place when complete (so is a CSV's sidecar).
    fmt : {"csv", "parquet"}
        ``csv``: a header ``t,observer.q[1],…`` then one line per sample: a whole column (an
        Integer, Enumeration or Boolean of its FMU holding whole numbers: χ, the counters) as
        integers, every other value as ``'%.17g'`` (17 significant digits: it reads back to the
        same double) with ``.0`` appended where that looks like an integer (``-1.0``), ``NaN``,
        ``inf``, ``-inf``; beside it the sidecar :func:`units_path` (units, types, descriptions).
        Needs numpy only. ``parquet``: one column per variable, ``t`` first, float64 (int64 for a
        whole column), each field's metadata ``unit``, ``fmi_type`` and ``description`` where
        declared, zstd-compressed, the run's metadata as JSON under the key ``syncobs`` of the
        file's metadata. Needs pyarrow.
    topics : str or iterable of str, optional
        Instances to include, by name (``observer``) or block topic (``/observer/block``), as a
        list or one comma-separated string; default all. Columns keep the order of the log.
    force : bool
        Replace ``out`` if it exists.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    OutputError
        ``out`` (or a CSV's sidecar) exists (without ``force``), is a folder, or is the run log itself.
    RunFileError
        ``path`` is not a readable run log.
    ExportError
        An unknown format, an instance that is not in the log (the message lists those that are),
        a log without block data, or an unreadable modelDescription attachment.
    TimeGridError
        The instances are not on one time grid ``t0 + k h``.
    ModuleNotFoundError
        ``fmt="parquet"`` without pyarrow installed (``pip install "syncobs[data]"``).
    """
    fmt = str(fmt).lower()
    if fmt not in FORMATS:
        raise ExportError(f"export format {fmt!r}: choose one of {', '.join(FORMATS)}")
    path = Path(path)
    out = Path(out) if out is not None else path.with_suffix(f".{fmt}")
    check_output(out, inputs=[path], force=force)
    sidecar = units_path(out) if fmt == "csv" else None
    if sidecar is not None:
        check_output(sidecar, inputs=[path], force=force, what="units sidecar")
    pa = pq = None
    if fmt == "parquet":
        pa = _optional("pyarrow", "export to Parquet")
        pq = _optional("pyarrow.parquet", "export to Parquet")
    names = _requested(topics)
    run = read_run(path, instances=names)
    if names is not None:
        known = [topic[1:-len("/block")] for topic in run.channels
                 if topic.startswith("/") and topic.endswith("/block")]
        if not known:  # no message statistics in the log: read all of it to know its instances
            run = read_run(path)
            known = list(run.data)
        _check_known(names, known, path)
    t, columns, arrays, keys = _table(run, names)
    declared = [_TIME] + _declarations(run, keys)
    columns, arrays = ["t", *columns], [t, *arrays]
    whole = [_whole(d, a) for d, a in zip(declared, arrays)]
    if fmt == "csv":
        info = {"table": out.name, "source": path.name, "columns": [
            {"name": name, "dtype": "int64" if w else "float64", "fmi_type": d.fmi_type, "unit": d.unit,
             "description": d.description} for name, d, w in zip(columns, declared, whole)]}
        with atomic_write(out, "wb") as fh:  # the table is renamed into place after its sidecar
            _write_csv(fh, columns, arrays, whole)
            with atomic_write(sidecar, "w") as side:
                side.write(json.dumps(info, indent=1, ensure_ascii=False) + "\n")
    else:
        fields, data = [], []
        for name, d, w, values in zip(columns, declared, whole, arrays):
            meta = {key: value for key, value in (("unit", d.unit), ("fmi_type", d.fmi_type),
                                                  ("description", d.description)) if value}
            fields.append(pa.field(name, pa.int64() if w else pa.float64(), metadata=meta))
            data.append(pa.array(values.astype(np.int64) if w else _float64_column(values)))
        info = json.dumps({"source": path.name, "metadata": run.metadata})
        table = pa.Table.from_arrays(data, schema=pa.schema(fields, metadata={"syncobs": info}))
        with atomic_write(out, "wb") as fh:
            pq.write_table(table, fh, compression="zstd")
    return out


# --- CSV ------------------------------------------------------------------------------------------

def _float64_column(values: np.ndarray) -> np.ndarray:
    """A column as float64: floats as they are, Booleans and integers up to 2**53 as their float64
    values (the same numbers)."""
    if values.dtype == np.float64:
        return values
    if values.dtype.kind == "f" or values.dtype.kind == "b" or (
            values.dtype.kind in "iu" and (values.size == 0 or np.abs(values).max() <= 2 ** 53)):
        return values.astype(np.float64)
    raise ExportError(f"a column of dtype {values.dtype} cannot be written exactly as float64")


def _text(value: float, whole: bool) -> str:
    """The CSV text of one value: ``'%d'`` in a whole column, else ``'%.17g'`` with ``.0`` appended
    where that looks like an integer, and ``NaN`` (the definition :func:`_format_rows` follows)."""
    if whole:
        return "%d" % value
    if value != value:
        return "NaN"
    text = "%.17g" % value
    return text if any(ch in text for ch in ".en") else text + ".0"


def _write_csv(fh, columns: list[str], arrays: list[np.ndarray], whole: list[bool]) -> None:
    header = io.StringIO()
    csv.writer(header, lineterminator="\n").writerow(columns)
    fh.write(header.getvalue().encode("utf-8"))
    cols = [_float64_column(a) for a in arrays]
    integral = np.array(whole, dtype=bool)
    n, c = cols[0].size, len(cols)
    rows = max(16, _BLOCK_CELLS // c)

    def block(start: int) -> bytes:
        stop = min(start + rows, n)
        m = np.empty((stop - start, c))
        for j, col in enumerate(cols):
            m[:, j] = col[start:stop]
        return _format_rows(m, integral)

    _tables()
    starts = iter(range(0, n, rows))
    with ThreadPoolExecutor(max_workers=max(1, min(2, os.cpu_count() or 1))) as pool:
        window = deque(pool.submit(block, s) for s in itertools.islice(starts, 8))
        while window:
            data = window.popleft().result()
            s = next(starts, None)
            if s is not None:
                window.append(pool.submit(block, s))
            fh.write(data)


# '%.17g' of many doubles with numpy. A double a (1e-98 ≤ |a| < 1e99) is 17 digits N (an int64,
# 10**16 ≤ N < 10**17) and an exponent E, N = round(|a| · 10**(16 − E)), the product computed in
# double-double arithmetic (Dekker) so that N is the correctly rounded one (as C's printf gives it).
# The text of each value is built in a slot of 24 bytes (three uint64 words, little-endian): sign at
# byte 0, the digits from byte 1 (with the point inserted, "0.000" in front for −4 ≤ E < 0, the
# exponent at bytes 19…22 for the E-notation of %g, ".0" after the digits of a value of a float
# column that has no fraction), the separator at byte 23, every unused byte 0; the zero bytes are
# then dropped. Which bytes hold what depends only on (E, number of digits left after the trailing
# zeros are dropped, sign, whole column or not): three tables of masks and fixed characters.

_SPLIT = 134217729.0  # 2**27 + 1: Dekker's split of a double into two halves of 26 bits
_EMAX = 98  # |E| ≤ _EMAX + 1 here (two exponent digits); other values go through '%' formatting
_ZEROS = np.uint64(0x3030303030303030)  # eight ASCII '0'
_U8, _U16, _U32, _U48, _U56, _U64 = (np.uint64(b) for b in (8, 16, 32, 48, 56, 64))
_KMIN = 16 - _EMAX - 2


def _slot_index(e, nd, neg, whole):
    """The entry of the tables of :func:`_tables` for exponent ``e``, ``nd`` digits, the sign and a
    whole column or not (scalars or arrays)."""
    return (((e + _EMAX + 1) * 18 + nd) * 2 + neg) * 2 + whole


@cache
def _tables():
    ks = range(_KMIN, 16 + _EMAX + 3)
    hi = [float(Fraction(10) ** k) for k in ks]
    lo = [float(Fraction(10) ** k - Fraction(h)) for k, h in zip(ks, hi)]
    hi, lo = np.array(hi), np.array(lo)
    c = _SPLIT * hi
    hh = c - (c - hi)
    pow10 = (hi, lo, hh, hi - hh)  # 10**k = hi + lo exactly enough; hi = hh + hl split
    digits4 = np.frombuffer(b"".join(f"{i:04d}".encode() for i in range(10000)), "<u4").astype(np.uint64)
    emax = _EMAX + 1
    size = (2 * emax + 1) * 18 * 2 * 2 * 24
    keep, moved, fixed = bytearray(size), bytearray(size), bytearray(size)
    for e, nd, neg, whole in itertools.product(range(-emax, emax + 1), range(18), (0, 1), (0, 1)):
        if -4 <= e < 0:  # 0.000ddd: the digits shifted right by -e bytes, the point after the 0
            s, p, kept, point = -e, 2, -e + nd, True
        elif 0 <= e < 17:  # ddd.ddd, or ddd without fraction
            s, p, kept, point = 0, 2 + e, max(nd, e + 1), nd > e + 1
        else:  # d.ddde±XX
            s, p, kept, point = 0, 2, nd, nd > 1
        end = 1 + kept + point
        base = _slot_index(e, nd, neg, whole) * 24
        keep[base:base + min(p, end)] = b"\xff" * min(p, end)
        moved[base + p + 1:base + end] = b"\xff" * max(0, end - p - 1)
        if neg:
            fixed[base] = 0x2D
        if point:
            fixed[base + p] = 0x2E
        elif 0 <= e < 17 and not whole:  # a float that has no fraction: ".0" after its digits
            fixed[base + p:base + p + 2] = b".0"
        if s:
            fixed[base + 1] = 0x30
            fixed[base + 3:base + s + 2] = b"0" * (s - 1)
        if not -4 <= e < 17:
            fixed[base + 19:base + 23] = f"e{'-' if e < 0 else '+'}{abs(e):02d}".encode()
    masks = tuple(np.ascontiguousarray(np.frombuffer(bytes(b), "<u8").reshape(-1, 3).T) for b in (keep, moved, fixed))
    return pow10, digits4, masks


def _scaled(a: np.ndarray, k: np.ndarray) -> np.ndarray:
    """round(a · 10**k) as int64, the product in double-double arithmetic (error ≪ 1/2)."""
    hi, lo, hh, hl = _tables()[0]
    j = k - _KMIN
    ph, bh, bl = hi.take(j), hh.take(j), hl.take(j)
    p = a * ph
    c = _SPLIT * a
    ah = c - (c - a)
    al = a - ah
    s = (((ah * bh - p) + ah * bl + al * bh) + al * bl) + a * lo.take(j)
    pf = np.floor(p)
    return pf.astype(np.int64) + np.rint((p - pf) + s).astype(np.int64)


def _top_byte(x: np.ndarray) -> np.ndarray:
    """Index of the highest non-zero byte of each uint64 whose bytes are all < 16 (−1 for 0)."""
    return (np.frexp(x.astype(np.float64))[1] - 1) >> 3


def _format_rows(m: np.ndarray, whole: np.ndarray) -> bytes:
    """The rows of ``m`` (float64, shape (r, c)) as CSV lines, each value exactly its :func:`_text`
    (``whole``, shape (c,): the columns written as integers, whose values are whole numbers).

    A column that is constant over the block (a Boolean, a counter) is formatted once, and one
    that repeats an earlier column (an input logged by several instances) is not formatted again.
    """
    r, c = m.shape
    a = np.abs(m)
    if (sys.byteorder != "little" or np.any(np.isfinite(a) & (a >= 10.0 ** (_EMAX + 1)))
            or np.any((a < 10.0 ** -_EMAX) & (a != 0))):  # exponents of three digits (not in the tables)
        flags = whole.tolist()
        return "".join(",".join(_text(v, w) for v, w in zip(row, flags)) + "\n" for row in m.tolist()).encode()
    bits = m.view(np.uint64)
    first = bits[0]
    constant = np.flatnonzero((bits == first).all(axis=0))
    varying, source = [], {}  # column → the earlier column it repeats
    for j in np.flatnonzero((bits != first).any(axis=0)).tolist():
        same = next((i for i in varying if first[i] == first[j] and whole[i] == whole[j]
                     and np.array_equal(bits[:, i], bits[:, j])), None)
        if same is None:
            varying.append(j)
        else:
            source[j] = same
    slots = _slots(np.concatenate([m[:, varying].T.reshape(-1), m[0, constant]]),
                   np.concatenate([np.repeat(whole[varying], r), whole[constant]]))
    out = np.empty((r, c, 3), np.uint64)
    if varying:
        out[:, varying] = slots[:r * len(varying)].reshape(len(varying), r, 3).transpose(1, 0, 2)
    out[:, constant] = slots[r * len(varying):]
    for j, i in source.items():
        out[:, j] = out[:, i]
    sep = np.full(c, ord(","), np.uint64)
    sep[-1] = ord("\n")
    out[:, :, 2] |= sep << _U56
    flat = out.view(np.uint8).reshape(-1)
    return flat[flat != 0].tobytes()


def _slots(x: np.ndarray, whole: np.ndarray) -> np.ndarray:
    """The :func:`_text` of each value of ``x`` (1e-98 ≤ |x| < 1e99, 0, nan or ±inf; a whole number
    where ``whole``, of the same shape) in its slot of 24 bytes, shape (n, 3) uint64, the separator
    byte left 0 (see the comment above)."""
    a = np.abs(x)
    finite = np.isfinite(a)
    neg = np.signbit(x)
    fast = finite & (a != 0)
    all_fast = bool(fast.all())
    if not all_fast:
        a = np.where(fast, a, 1.5)  # placeholders, their text is set below
    e = np.floor(np.log10(a)).astype(np.int64)
    n = _scaled(a, 16 - e)
    bad = np.flatnonzero((n < 10 ** 16) | (n >= 10 ** 17))  # log10 one off at a power of ten
    if bad.size:
        e[bad] += np.where(n[bad] >= 10 ** 17, 1, -1)
        n[bad] = _scaled(a[bad], 16 - e[bad])
    edge = np.flatnonzero(n == 10 ** 16)  # 10**E, or a value just below it that rounded up
    if edge.size:
        n2 = _scaled(a[edge], 17 - e[edge])
        below = n2 < 10 ** 17
        e[edge[below]] -= 1
        n[edge[below]] = n2[below]
    _, digits4, (keep, moved, fixed) = _tables()
    hi9 = n // 10 ** 8
    lo8 = n - hi9 * 10 ** 8
    d0 = hi9 // 10 ** 8
    a8 = hi9 - d0 * 10 ** 8
    a4 = a8 // 10 ** 4
    b4 = lo8 // 10 ** 4
    wa = digits4.take(a4) | (digits4.take(a8 - a4 * 10 ** 4) << _U32)  # digits 1…8 as ASCII
    wb = digits4.take(b4) | (digits4.take(lo8 - b4 * 10 ** 4) << _U32)  # digits 9…16
    zb = wb ^ _ZEROS
    nd = np.where(zb != 0, 10 + _top_byte(zb), 2 + _top_byte(wa ^ _ZEROS))  # digits up to the last non-zero
    idx = _slot_index(e, nd, neg, whole)
    y0 = ((d0.astype(np.uint64) + _U48) << _U8) | (wa << _U16)
    y1 = (wa >> _U48) | (wb << _U16)
    y2 = wb >> _U48
    small = (e < 0) & (e >= -4)
    if small.any():  # 0.000ddd: the digits move right by −E bytes
        sh = (np.where(small, -e, 0) * 8).astype(np.uint64)
        rs = _U64 - sh  # a shift by 64 gives 0 in numpy
        y2 = (y2 << sh) | (y1 >> rs)
        y1 = (y1 << sh) | (y0 >> rs)
        y0 = y0 << sh
    out = np.empty((x.size, 3), np.uint64)
    out[:, 0] = (y0 & keep[0].take(idx)) | ((y0 << _U8) & moved[0].take(idx)) | fixed[0].take(idx)
    out[:, 1] = (y1 & keep[1].take(idx)) | (((y1 << _U8) | (y0 >> _U56)) & moved[1].take(idx)) | fixed[1].take(idx)
    out[:, 2] = (y2 & keep[2].take(idx)) | (((y2 << _U8) | (y1 >> _U56)) & moved[2].take(idx)) | fixed[2].take(idx)
    if not all_fast:
        rows = np.flatnonzero(~fast)
        xr, nr = x[rows], neg[rows]
        word = np.where(np.isnan(xr), 0x4E614E, np.where(nr, 0x666E692D, 0x666E69))  # NaN, -inf, inf
        word = np.where(xr == 0, np.where(whole[rows], 0x30, np.where(nr, 0x302E302D, 0x302E30)), word)  # 0, -0.0, 0.0
        out[rows] = 0
        out[rows, 0] = word.astype(np.uint64)
    return out
