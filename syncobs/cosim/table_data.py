"""The comparison table's inputs of a run, held in memory while it runs (docs/design.md §6, §9).

:func:`syncobs.report.table.comparison_table` of a logged run reads back, of the instances of its
``[compare]`` table, the vectors ``q`` and ``u`` (:data:`~syncobs.report.table.TABLE_VECTORS`), the
estimates' models (``<instance>/model.toml``) and the run's metadata. :class:`TableData` gathers the
same from the rows the master logs, block by block, so that ``syncobs run`` prints the table of the run it
just made without decompressing its log again: the columns are those the log keeps (float64, copied as
logged), the models the TOML text attached, the metadata the record the log closed with.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from ..report.table import TABLE_VECTORS

__all__ = ["TableData"]


class TableData:
    """The vectors, models and metadata :func:`~syncobs.report.table.comparison_table` reads of a run.

    It stands in for the :class:`~syncobs.mcaplog.Run` read back (``path``, ``metadata``, ``vector``,
    ``model_table``). Build it with :meth:`of_plan`; :meth:`add` each block's rows; :meth:`finish` with the
    closing metadata.

    Parameters
    ----------
    path : Path
        The run's log.
    columns : dict of str to dict of str to list of int
        ``columns[instance][name]``: the instance's block columns of ``name[1]``, ``name[2]`` …, those the
        log keeps, in that order.
    models : dict of str to str
        The ``[system]`` TOML text the log attaches as ``<instance>/model.toml``.
    rows : int
        The rows the run will log (its steps + 1): each vector is allocated at that length once, shape
        (rows, k), and filled block by block.
    """

    def __init__(self, path: Path, columns: dict[str, dict[str, list[int]]], models: dict[str, str],
                 rows: int) -> None:
        self.path = Path(path)
        self.metadata: dict[str, str] = {}
        self._models = models
        self._filled = 0
        self._vectors = {(name, vector): np.empty((max(int(rows), 0), len(cols[vector])))
                         for name, cols in columns.items() for vector in TABLE_VECTORS}
        self._sources = {(name, vector): _columns_of(cols[vector]) for name, cols in columns.items()
                         for vector in TABLE_VECTORS}

    @classmethod
    def of_plan(cls, path: Path, units, compare: dict, rows: int) -> TableData | None:
        """The collector of a run's ``compare`` instances (``units``: the plan's, with their block columns
        ``logged`` and the kept ``log_columns``; ``system``) for ``rows`` rows, or None where the log has to
        be read back for the table: no ``[compare]`` table, an estimate without its model or an instance
        without the vectors in its log (the log's reader then names what is missing), or no memory for them."""
        if not compare:
            return None
        by_name = {unit.name: unit for unit in units}
        names = list(dict.fromkeys([compare["measurement"], *compare.get("estimates", [])]))
        columns, models = {}, {}
        for name in names:
            unit = by_name.get(name)
            if unit is None:
                return None
            kept = {unit.logged[j]: j for j in unit.log_columns}
            columns[name] = {}
            for vector in TABLE_VECTORS:
                found, i = [], 1
                while f"{vector}[{i}]" in kept:
                    found.append(kept[f"{vector}[{i}]"])
                    i += 1
                if not found:
                    return None
                columns[name][vector] = found
            if name in compare.get("estimates", []):
                if unit.system is None:
                    return None
                models[name] = unit.system.to_toml()
        try:
            return cls(path, columns, models, rows)
        except MemoryError:
            return None

    def add(self, rows: dict[str, np.ndarray]) -> None:
        """The rows of one flush: ``rows[instance]`` of shape (n, its block width), the next n of the run."""
        n = next(iter(rows.values())).shape[0] if rows else 0
        start, end = self._filled, self._filled + n
        for key, source in self._sources.items():
            held = self._vectors[key]
            if end > held.shape[0]:  # more rows than planned
                held = self._vectors[key] = np.concatenate([held[:start], np.empty((end - start, held.shape[1]))])
            held[start:end] = rows[key[0]][:, source]
        self._filled = end

    def finish(self, metadata: dict) -> None:
        """The vectors cut to the rows added; ``metadata`` the record the log closed with (values as text)."""
        self.metadata = {key: str(value) for key, value in metadata.items()}
        self._vectors = {key: held[:self._filled] for key, held in self._vectors.items()}

    def vector(self, instance: str, name: str) -> np.ndarray:
        """``name[1]``, ``name[2]`` … of an instance, shape (N, k), as :meth:`syncobs.mcaplog.Run.vector`."""
        try:
            return self._vectors[instance, name]
        except KeyError:
            raise KeyError(f"{instance} has no variable {name}[1] held for the table") from None

    def model_table(self, instance: str) -> dict:
        """The ``[system]`` table an instance ran with, as :meth:`syncobs.mcaplog.Run.model_table` reads it."""
        return tomllib.loads(self._models[instance])["system"]


def _columns_of(columns: list[int]) -> slice | list[int]:
    """Block columns as a slice where they are consecutive (a view, one copy into the vector), else the list."""
    if columns == list(range(columns[0], columns[0] + len(columns))):
        return slice(columns[0], columns[0] + len(columns))
    return columns
