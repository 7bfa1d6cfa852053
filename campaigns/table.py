"""Rows to a tidy Arrow table and Parquet, with column types that do not depend on the rows' order.

A column's type is decided from all its values: text -> string, all booleans -> bool, all
integers -> int64, otherwise float64 (None is null in any of them; a column of nulls only is
float64). So a shard of runs that all failed and one whose runs did not (``failed_at`` null or a
number) have the same schema, and the whole table is the same however the rows were chunked.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..atomic import atomic_path


def _column_type(values: list) -> pa.DataType:
    present = [v for v in values if v is not None]
    if any(isinstance(v, str) for v in present):
        return pa.string()
    if present and all(isinstance(v, bool) for v in present):
        return pa.bool_()
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.int64()
    return pa.float64()


def _cell(value, kind: pa.DataType):
    if value is None:
        return None
    if kind == pa.float64():
        return float(value)
    if kind == pa.string():
        return str(value)
    return value


def to_table(rows: Iterable[dict], metadata: dict | None = None) -> pa.Table:
    """One row per dict; columns in the order they first appear.

    Parameters
    ----------
    rows : iterable of dict
    metadata : dict, optional
        JSON-ready values stored in the schema's metadata under ``twip``.

    Returns
    -------
    pyarrow.Table
    """
    rows = list(rows)
    names = list(dict.fromkeys(name for row in rows for name in row))
    columns = {}
    for name in names:
        values = [row.get(name) for row in rows]
        kind = _column_type(values)
        columns[name] = pa.array([_cell(v, kind) for v in values], type=kind)
    table = pa.table(columns) if columns else pa.table({})
    if metadata is not None:
        table = table.replace_schema_metadata({"twip": json.dumps(metadata, sort_keys=True)})
    return table


def write_parquet(table: pa.Table, path: Path) -> Path:
    """`table` as a Parquet file at `path`, written atomically."""
    with atomic_path(path) as temporary:
        pq.write_table(table, temporary)
    return Path(path)


def read_rows(path: Path) -> list[dict]:
    """The rows of a Parquet file as dicts."""
    return pq.read_table(path).to_pylist()


def read_metadata(path: Path) -> dict:
    """The ``twip`` metadata of a Parquet file written by `write_parquet` ({} when none)."""
    raw = (pq.read_schema(path).metadata or {}).get(b"twip")
    return json.loads(raw) if raw else {}


def columns(table: pa.Table) -> dict[str, list]:
    """Column name -> its values as a list."""
    return {name: table.column(name).to_pylist() for name in table.column_names}


def same_rows(a: pa.Table, b: pa.Table) -> bool:
    """The same columns and values, NaN equal to NaN (for the determinism checks)."""
    def equal(x, y):
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            return True
        return x == y and type(x) is type(y)

    if a.column_names != b.column_names or a.num_rows != b.num_rows:
        return False
    return all(equal(x, y) for name in a.column_names
               for x, y in zip(a.column(name).to_pylist(), b.column(name).to_pylist()))
