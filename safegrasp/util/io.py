"""Atomic output: nothing a user had is lost if a run fails or is interrupted.

Every file is written to a temporary file in the same directory, flushed
and fsync'ed, then moved over the target with :func:`os.replace` (atomic on
POSIX).  Directories a command writes (``-o DIR``) are
:class:`safegrasp.util.outdir.OutputDirectory`: built in a staging directory
inside the target and moved in file by file, replacing only the files the
command wrote before (never renaming or deleting a user's directory).
"""
from __future__ import annotations

import io
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

__all__ = ["atomic_write_text", "atomic_write_bytes", "atomic_write_json", "write_csv", "read_csv",
           "jsonable", "finite_or_none"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path.

    The file gets the usual permissions (``0666 & ~umask``), not the private
    ``0600`` of a temporary file.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return p


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically; returns the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj) -> Path:
    """Write ``obj`` as indented JSON atomically (NaN and inf are refused)."""
    return atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def write_csv(path: str | Path, columns: Mapping[str, Sequence[float]],
              extra: Mapping[str, Sequence[str]] | None = None) -> Path:
    """Write equal-length numeric columns (and optional string columns) as CSV, atomically.

    Floats are written with 17 significant digits so that they read back
    bit-identical.
    """
    names = list(columns)
    arrs = [np.asarray(columns[k], dtype=float) for k in names]
    xs = list((extra or {}).items())
    n = len(arrs[0]) if arrs else (len(xs[0][1]) if xs else 0)
    buf = io.StringIO()
    buf.write(",".join(names + [k for k, _ in xs]) + "\n")
    if arrs:
        body = np.column_stack(arrs)
        lines = [",".join(f"{v:.17g}" for v in row) for row in body]
    else:
        lines = [""] * n
    for r in range(n):
        parts = [lines[r]] if arrs else []
        parts += [str(col[r]) for _, col in xs]
        buf.write(",".join(parts) + "\n")
    return atomic_write_text(path, buf.getvalue())


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a CSV written by :func:`write_csv` into ``{column: array}`` (strings stay strings)."""
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
        rows = [ln.rstrip("\n").split(",") for ln in f if ln.strip()]
    out = {}
    for j, name in enumerate(header):
        col = [r[j] for r in rows]
        try:
            out[name] = np.array([float(v) for v in col])
        except ValueError:
            out[name] = np.array(col)
    return out


def finite_or_none(x):
    """``float(x)``, or None for None, NaN and inf (strict JSON has no non-finite numbers)."""
    return None if x is None or not math.isfinite(x) else float(x)


def jsonable(obj):
    """Recursively make ``obj`` strict-JSON: numpy scalars and arrays to Python, inf/nan to None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
