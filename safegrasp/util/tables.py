"""Column tables (``{name: 1-D array}``) as Parquet (with pyarrow) or CSV files, written atomically.

Parquet keeps every dtype; CSV (:func:`safegrasp.util.io.write_csv`) stores
floats with 17 significant digits, so numbers read back bit-identical, and
the caller names the string, boolean and integer columns to restore.
"""
from __future__ import annotations

import io
from pathlib import Path
from typing import Iterable

import numpy as np

from .io import atomic_write_bytes, read_csv, write_csv

__all__ = ["have_pyarrow", "write_table", "read_table", "concat_tables", "table_bytes_per_row"]


def have_pyarrow() -> bool:
    """Whether pyarrow (and its Parquet module) can be imported."""
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def write_table(path: str | Path, cols: dict, fmt: str, str_cols: Iterable[str] = ()) -> Path:
    """Write ``cols`` to ``path`` as ``fmt`` (``"parquet"`` or ``"csv"``) atomically; returns the path."""
    str_cols = tuple(str_cols)
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq
        tab = pa.table({k: pa.array(list(v) if k in str_cols else np.asarray(v)) for k, v in cols.items()})
        buf = io.BytesIO()
        pq.write_table(tab, buf)
        return atomic_write_bytes(path, buf.getvalue())
    num = {k: np.asarray(v, dtype=float) for k, v in cols.items() if k not in str_cols}
    return write_csv(path, num, extra={k: list(cols[k]) for k in str_cols if k in cols})


def read_table(path: str | Path, str_cols: Iterable[str] = (), bool_cols: Iterable[str] = (),
               int_cols: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """Read a table written by :func:`write_table` (``.parquet`` or ``.csv``), in the file's column order."""
    p = Path(path)
    str_cols = tuple(str_cols)
    if p.suffix == ".parquet":
        import pyarrow.parquet as pq
        t = pq.read_table(p)
        return {k: (np.array(t.column(k).to_pylist(), dtype=object) if k in str_cols
                    else t.column(k).to_numpy()) for k in t.column_names}
    out = read_csv(p)
    for k in str_cols:
        if k in out:
            out[k] = np.asarray(out[k], dtype=object)
    for k in bool_cols:
        if k in out:
            out[k] = out[k] != 0
    for k in int_cols:
        if k in out:
            out[k] = out[k].astype(np.int64)
    return out


def concat_tables(parts: list[dict]) -> dict:
    """The tables one after the other (same columns)."""
    keys = list(parts[0])
    return {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in keys}


def table_bytes_per_row(n_columns: int, n_str_columns: int = 0) -> int:
    """Memory of one row in memory (bytes): 8 per numeric column, a pointer and a small string per string column."""
    return 8 * n_columns + 64 * n_str_columns
