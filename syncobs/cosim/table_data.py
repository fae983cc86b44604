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
    """

    def __init__(self, path: Path, columns: dict[str, dict[str, list[int]]], models: dict[str, str]) -> None:
        self.path = Path(path)
        self.metadata: dict[str, str] = {}
        self._columns = columns
        self._models = models
        self._blocks: dict[str, list[np.ndarray]] = {name: [] for name in columns}
        self._wanted = {name: [j for vector in TABLE_VECTORS for j in cols[vector]] for name, cols in columns.items()}
        self._vectors: dict[tuple[str, str], np.ndarray] = {}

    @classmethod
    def of_plan(cls, path: Path, units, compare: dict) -> TableData | None:
        """The collector of a run's ``compare`` instances (``units``: the plan's, with their block columns
        ``logged`` and the kept ``log_columns``; ``system``), or None where the log has to be read back for
        the table: no ``[compare]`` table, or an estimate without its model or an instance without the
        vectors in its log (the log's reader then names what is missing)."""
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
        return cls(path, columns, models)

    def add(self, rows: dict[str, np.ndarray]) -> None:
        """The rows of one flush: ``rows[instance]`` of shape (n, its block width)."""
        for name, blocks in self._blocks.items():
            blocks.append(rows[name][:, self._wanted[name]])

    def finish(self, metadata: dict) -> None:
        """Join the blocks into the vectors; ``metadata`` the record the log closed with (values as text)."""
        self.metadata = {key: str(value) for key, value in metadata.items()}
        for name, blocks in self._blocks.items():
            width = sum(len(self._columns[name][vector]) for vector in TABLE_VECTORS)
            joined = np.concatenate(blocks) if blocks else np.zeros((0, width))
            blocks.clear()
            start = 0
            for vector in TABLE_VECTORS:
                k = len(self._columns[name][vector])
                self._vectors[name, vector] = np.ascontiguousarray(joined[:, start:start + k])
                start += k

    def vector(self, instance: str, name: str) -> np.ndarray:
        """``name[1]``, ``name[2]`` … of an instance, shape (N, k), as :meth:`syncobs.mcaplog.Run.vector`."""
        try:
            return self._vectors[instance, name]
        except KeyError:
            raise KeyError(f"{instance} has no variable {name}[1] held for the table") from None

    def model_table(self, instance: str) -> dict:
        """The ``[system]`` table an instance ran with, as :meth:`syncobs.mcaplog.Run.model_table` reads it."""
        return tomllib.loads(self._models[instance])["system"]
