"""An experiment's summary table (summary.csv and summary.parquet), one row per run, written without pandas.

pandas costs 0.35-0.4 s of imports, more than a short run itself, and a sweep's driver or a one-run
`repro run` otherwise never needs it. The table is what `pandas.DataFrame(rows)` makes of the rows, in
the same files: the CSV byte for byte what `DataFrame.to_csv(index=False)` writes, and the parquet read
back by `pandas.read_parquet` as the same frame (tests/test_summary_table.py compares both with pandas).
A column whose values are not plain bool / int / float / str / None (pandas' own inference is then the
definition) is written by pandas.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

SUMMARY_TABLES = ("summary.csv", "summary.parquet")
_FLATTENED = ("terrain", "axes", "traceback", "conditions")
_INT64_LIMIT = 2**63  # an int of this size or more (either sign) is left to pandas, which may keep it as an object


def table_rows(summaries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One flat row per run, in a stable order (by run id, independent of completion order)."""
    rows = []
    for s in summaries:
        row = {k: v for k, v in s.items() if k not in _FLATTENED}
        for k, v in (s.get("conditions") or {}).items():
            row[f"cond_{k}"] = v
        for k, v in (s.get("terrain") or {}).items():
            row[f"terrain_{k}"] = v
        for k, v in (s.get("axes") or {}).items():
            row[f"axis_{k}"] = v if not isinstance(v, (list, dict)) else str(v)
        rows.append(row)
    return sorted(rows, key=lambda r: r["run_id"])


def write_summary_tables(rows: list[dict[str, Any]], folder: Path) -> None:
    """summary.csv and summary.parquet of the rows in `folder`, each replaced atomically."""
    columns = _columns(rows)
    if columns is None:  # values pandas infers on its own terms, or no rows at all
        csv_bytes, parquet = _by_pandas(rows)
    else:
        csv_bytes, parquet = _csv(columns, len(rows)), _parquet(columns, len(rows))
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in zip(SUMMARY_TABLES, (csv_bytes, parquet)):
        tmp = folder / f".{name}.tmp-{os.getpid()}"
        tmp.write_bytes(data)
        os.replace(tmp, folder / name)


Kind = Literal["bool", "object_bool", "int", "float", "str", "null"]


class _Column(NamedTuple):
    """A column as pandas types it: bool, bool with gaps (objects), int64, float64, str, or all gaps."""

    kind: Kind
    values: list[Any]


def _columns(rows: list[dict[str, Any]]) -> dict[str, _Column] | None:
    if not rows:
        return None
    names = list(dict.fromkeys(k for row in rows for k in row))  # pandas: keys in order of first appearance
    out = {}
    for name in names:
        values = [row.get(name) for row in rows]  # a missing key is a gap, as None is
        if (kind := _kind(values)) is None:
            return None
        out[name] = _Column(kind, values)
    return out


def _kind(values: list[Any]) -> Kind | None:
    """pandas' dtype for these values: ints with a gap become floats, bools with a gap stay objects;
    None for what this module leaves to pandas."""
    types = {type(v) for v in values if v is not None}
    gaps = any(v is None for v in values)
    if not types:
        return "null"
    if types == {bool}:
        return "object_bool" if gaps else "bool"
    if int in types and any(abs(v) >= _INT64_LIMIT for v in values if type(v) is int):
        return None
    if types == {int}:
        return "float" if gaps else "int"
    if types <= {int, float}:
        return "float"
    if types == {str}:
        return "str"
    return None


def _csv(columns: dict[str, _Column], n: int) -> bytes:
    """As to_csv: floats in numpy's shortest repr ('3.0', '1e-05'), a gap or NaN as '', bools True/False."""
    cells = []
    for col in columns.values():
        if col.kind == "float":
            cells.append(["" if v is None or v != v else str(np.float64(v)) for v in col.values])
        elif col.kind in ("int", "bool", "object_bool", "str"):
            cells.append(["" if v is None else str(v) for v in col.values])
        else:  # null
            cells.append([""] * n)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(list(columns))
    writer.writerows(zip(*cells))
    return buf.getvalue().encode()


def _parquet(columns: dict[str, _Column], n: int) -> bytes:
    """Arrow columns built from buffers (pa.array would import pandas to check its input), types as
    pandas' to_parquet gives them: double with nulls for NaN, large_string, bool, int64, null."""
    arrays = [_arrow(col, n) for col in columns.values()]
    sink = pa.BufferOutputStream()
    pq.write_table(pa.Table.from_arrays(arrays, names=list(columns)), sink)
    return sink.getvalue().to_pybytes()


def _arrow(col: _Column, n: int) -> pa.Array:
    if col.kind == "null":
        return pa.nulls(n)
    if col.kind == "float":
        present = [v is not None and not math.isnan(v) for v in col.values]
        data = np.array([v if ok else 0.0 for v, ok in zip(col.values, present)], dtype=np.float64)
        return pa.Array.from_buffers(pa.float64(), n, [_validity(present), pa.py_buffer(data)])
    if col.kind == "int":
        return pa.Array.from_buffers(pa.int64(), n, [None, pa.py_buffer(np.array(col.values, dtype=np.int64))])
    present = [v is not None for v in col.values]
    if col.kind in ("bool", "object_bool"):
        bits = np.packbits(np.array([bool(v) for v in col.values]), bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), n, [_validity(present), pa.py_buffer(bits)])
    encoded = [v.encode() if v is not None else b"" for v in col.values]  # str
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum([len(b) for b in encoded], out=offsets[1:])
    return pa.Array.from_buffers(pa.large_string(), n, [_validity(present), pa.py_buffer(offsets),
                                                         pa.py_buffer(b"".join(encoded))])  # fmt: skip


def _validity(present: list[bool]) -> pa.Buffer | None:
    return None if all(present) else pa.py_buffer(np.packbits(np.array(present, dtype=bool), bitorder="little"))


def _by_pandas(rows: list[dict[str, Any]]) -> tuple[bytes, bytes]:
    import pandas as pd

    df = pd.DataFrame(rows)
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return df.to_csv(index=False).encode(), buf.getvalue()
