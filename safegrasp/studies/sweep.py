"""Monte Carlo and grid sweeps of exact simulations, chunked and resumable.

:func:`sweep` runs a design over many scenarios -- independent uniform
samples of its ``[uncertainty]`` box (a seeded :class:`numpy.random.Generator`)
or a Cartesian grid over any numeric keys -- with
:func:`safegrasp.simulate_batch`, chunk by chunk, and summarises the
outcome: the fraction held with a Wilson 95 % interval and quantiles of the
final slip, rotation and peak normal force.

With a directory the sweep is resumable: a manifest records the arguments,
each finished chunk is written atomically (:mod:`safegrasp.util.io`) as
``chunks/chunk-NNNNN.parquet`` (or ``.csv`` without pyarrow), a rerun with
the same arguments skips the finished chunks, and an interrupt loses
nothing that was finished.  The scenarios are drawn up front from the seed,
so the numbers do not depend on the chunking, the workers or the scheduler.

Chunks run in local processes (:class:`concurrent.futures.ProcessPoolExecutor`)
by default, in this process with ``workers=0``, or on an existing
dask.distributed cluster with ``scheduler=ADDRESS`` (optional extra
``safegrasp[cluster]``).  Only the main process writes files, so the
cluster's workers need safegrasp but no shared file system.
"""
from __future__ import annotations

import io as _io
import json
import math
import multiprocessing
import os
import signal
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from statistics import NormalDist

import numpy as np

from .. import status as st
from ..design.design import Design
from ..design.schema import SCHEMA, split_key
from ..errors import DesignError, SolverError
from ..simulation.batch import TABLE_COLUMNS, check_scenarios, simulate_batch, with_noise_seeds
from ..util.io import atomic_write_bytes, atomic_write_json, read_csv, write_csv
from ..util.progress import Progress
from ..version import __version__

__all__ = ["sweep", "SweepResult", "parse_grid", "monte_carlo_scenarios", "grid_scenarios", "wilson_interval",
           "run_chunk", "read_table", "QUANTILE_LEVELS"]

#: Quantile levels reported for slip, rotation and peak normal force.
QUANTILE_LEVELS = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)
_STR_COLS = ("final_mode", "stopped")
_BOOL_COLS = ("held", "crushed")
_INT_COLS = ("scenario", "steps", "status", "slip_events", "sensor.seed")
DEFAULT_CHUNK = 250


# --------------------------------------------------------------------------
# scenarios and statistics
# --------------------------------------------------------------------------

def parse_grid(text: str) -> tuple[str, float, float, int]:
    """Parse ``KEY=LO:HI:N`` (e.g. ``object.com_offset=0:0.005:11``)."""
    key, sep, rng = str(text).partition("=")
    parts = rng.split(":")
    if not sep or len(parts) != 3:
        raise DesignError(f"--grid {text}: must be written KEY=LO:HI:N, e.g. object.com_offset=0:0.005:11")
    key = key.strip()
    split_key(key, rng)
    sec, k = key.split(".")
    if SCHEMA[sec][k].kind != "number":
        raise DesignError(f"--grid {key} = {rng}: only numeric keys can be gridded")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise DesignError(f"--grid {key} = {rng}: LO and HI must be numbers and N a whole number") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or n < 1:
        raise DesignError(f"--grid {key} = {rng}: LO and HI must be finite and N >= 1")
    return key, lo, hi, n


def grid_scenarios(grid) -> dict[str, np.ndarray]:
    """The Cartesian product of ``[(key, lo, hi, n), ...]`` (first key varies slowest)."""
    keys = [g[0] for g in grid]
    if len(set(keys)) != len(keys):
        raise DesignError(f"--grid {', '.join(keys)}: each key may be gridded once")
    axes = [np.linspace(lo, hi, n) for _, lo, hi, n in grid]
    mesh = np.meshgrid(*axes, indexing="ij")
    return {k: m.ravel() for k, m in zip(keys, mesh)}


def monte_carlo_scenarios(design: Design, samples: int, seed: int = 0) -> dict[str, np.ndarray]:
    """``samples`` independent uniform draws from the design's ``[uncertainty]`` box.

    One :func:`numpy.random.default_rng` stream seeded with ``seed``; the keys
    are drawn in the fixed order of :meth:`UncertaintySpec.ranges`, so the
    same seed always gives the same scenarios.
    """
    ranges = design.uncertainty.ranges()
    if not ranges:
        raise DesignError("uncertainty = (empty): --samples needs ranges in [uncertainty] "
                          "(com_offset, mass, friction, inertia, stiffness); or use --grid")
    if not isinstance(samples, (int, np.integer)) or samples < 1:
        raise DesignError(f"samples = {samples}: must be a whole number >= 1")
    rng = np.random.default_rng(seed)
    return {k: rng.uniform(lo, hi, size=int(samples)) for k, (lo, hi) in ranges.items()}


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k/n``.

    ``(p + z^2/2n -+ z*sqrt(p(1 - p)/n + z^2/4n^2)) / (1 + z^2/n)`` with
    ``z`` the two-sided normal quantile; unlike the normal approximation it
    stays inside ``[0, 1]`` and is not degenerate at ``k = 0`` or ``k = n``.
    """
    if n <= 0:
        raise ValueError("wilson_interval needs n >= 1")
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # at k = 0 (k = n) the lower (upper) end is exactly 0 (1); say so rather than leave round-off
    return (0.0 if k == 0 else max(0.0, centre - half)), (1.0 if k == n else min(1.0, centre + half))


def _quantiles(x: np.ndarray) -> list:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return [None] * len(QUANTILE_LEVELS)
    return [float(v) for v in np.quantile(x, QUANTILE_LEVELS)]


# --------------------------------------------------------------------------
# chunks and tables
# --------------------------------------------------------------------------

def run_chunk(design: Design, scenarios: dict, first: int, parallel: bool = False) -> dict:
    """Simulate one chunk; its table with global scenario numbers from ``first``."""
    cols = simulate_batch(design, scenarios, parallel=parallel).table()
    cols["scenario"] = cols["scenario"] + first
    return cols


def _have_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def _write_table(path: Path, cols: dict, fmt: str) -> Path:
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq
        tab = pa.table({k: pa.array(list(v) if k in _STR_COLS else np.asarray(v)) for k, v in cols.items()})
        buf = _io.BytesIO()
        pq.write_table(tab, buf)
        return atomic_write_bytes(path, buf.getvalue())
    num = {k: np.asarray(v, dtype=float) for k, v in cols.items() if k not in _STR_COLS}
    return write_csv(path, num, extra={k: list(cols[k]) for k in _STR_COLS if k in cols})


def read_table(path: str | Path, columns: list | None = None) -> dict[str, np.ndarray]:
    """Read a sweep table (``.parquet`` or ``.csv``) into ``{column: array}``."""
    p = Path(path)
    if p.suffix == ".parquet":
        import pyarrow.parquet as pq
        t = pq.read_table(p)
        out = {k: (np.array(t.column(k).to_pylist(), dtype=object) if k in _STR_COLS
                   else t.column(k).to_numpy()) for k in t.column_names}
    else:
        out = read_csv(p)
        for k in _STR_COLS:
            if k in out:
                out[k] = np.asarray(out[k], dtype=object)
        for k in _BOOL_COLS:
            if k in out:
                out[k] = out[k] != 0
        for k in _INT_COLS:
            if k in out:
                out[k] = out[k].astype(np.int64)
    if columns is None:  # CSV stores strings last: restore the order of BatchResult.table
        first = [k for k in out if k == "scenario"] + [k for k in out if k != "scenario" and k not in TABLE_COLUMNS]
        columns = first + [k for k in TABLE_COLUMNS if k in out]
    return {k: out[k] for k in columns}


def _concat(parts: list[dict]) -> dict:
    keys = list(parts[0])
    return {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in keys}


# --------------------------------------------------------------------------
# the sweep
# --------------------------------------------------------------------------

@dataclass
class SweepResult(st.ResultStatus):
    """Outcome of a sweep.

    Attributes
    ----------
    table : dict of str to ndarray
        One row per scenario: ``scenario``, the varied keys, every summary
        field (:meth:`safegrasp.simulation.batch.BatchResult.table`).
    samples : int
    held_fraction : float
    held_interval : tuple of float
        Wilson 95 % interval of the held fraction.
    crushed_fraction : float
        Fraction whose peak normal force exceeded ``object.max_normal_force``.
    crushed_interval : tuple of float
        Its Wilson 95 % interval.
    quantiles : dict
        ``levels`` and the quantiles of ``slip`` (m), ``rotation`` (rad) and
        ``peak_normal_force`` (N) at those levels.
    directory : Path or None
        Where the manifest, chunks, ``results.*`` and ``summary.json`` are.
    computed_chunks, skipped_chunks : int
        Chunks run now and chunks found finished from an earlier run.
    """
    table: dict = field(repr=False)
    samples: int
    held_fraction: float
    held_interval: tuple
    crushed_fraction: float
    crushed_interval: tuple
    quantiles: dict
    keys: list
    mode: str
    seed: int | None
    chunks: int
    computed_chunks: int
    skipped_chunks: int
    directory: Path | None = None
    status: str = st.COMPLETED

    @property
    def message(self) -> str:
        """One line: the held fraction with its interval."""
        lo, hi = self.held_interval
        return (f"held {self.held_fraction:.4g} of {self.samples} scenarios (95 % interval {lo:.4g} to {hi:.4g}); "
                f"{self.computed_chunks} chunks computed, {self.skipped_chunks} resumed")

    def summary(self) -> dict:
        """JSON-serialisable summary (what ``safegrasp sweep --json`` prints)."""
        t = self.table
        return {
            "status": self.status, "message": self.message, "samples": self.samples, "held": int(np.sum(t["held"])), "held_fraction": self.held_fraction,
            "held_interval": list(self.held_interval), "crushed": int(np.sum(t["crushed"])),
            "crushed_fraction": self.crushed_fraction, "crushed_interval": list(self.crushed_interval),
            "confidence": 0.95, "quantiles": self.quantiles,
            "stopped": {c: int(np.sum(t["stopped"] == c)) for c in ("slip", "rotation", "non-finite")},
            "mode": self.mode, "seed": self.seed, "keys": self.keys, "chunks": self.chunks,
            "computed_chunks": self.computed_chunks, "skipped_chunks": self.skipped_chunks,
            "directory": str(self.directory) if self.directory is not None else None,
        }


def _ignore_sigint():  # worker processes: Ctrl-C is the parent's to handle
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _connect(scheduler, timeout: float):
    try:
        from distributed import Client
    except ImportError:
        raise DesignError(f"scheduler = {scheduler!s}: needs dask.distributed; install it with "
                          "pip install 'safegrasp[cluster]'") from None
    if isinstance(scheduler, Client):
        return scheduler, False
    try:
        return Client(scheduler, timeout=timeout, set_as_default=False), True
    except (OSError, TimeoutError) as e:
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise DesignError(f"scheduler = {scheduler}: cannot connect to a dask scheduler ({first})") from None


def _executed(design, todo, chunk, workers, scheduler, timeout):
    """Yield ``(index, columns)`` of the chunks in ``todo`` as they finish.

    ``chunk(i)`` gives ``(scenarios, first)`` of chunk ``i``.
    """
    if scheduler is not None:
        client, own = _connect(scheduler, timeout)
        from distributed import as_completed as dask_completed
        futs = {}
        try:
            for i in todo:
                futs[client.submit(run_chunk, design, *chunk(i), False, pure=False)] = i
            for f in dask_completed(list(futs), loop=client.loop):
                yield futs[f], f.result()
        finally:
            client.cancel(list(futs))
            if own:
                client.close()
        return
    if workers == 0 or not todo:
        for i in todo:
            yield i, run_chunk(design, *chunk(i), parallel=True)
        return
    ex = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=multiprocessing.get_context("spawn"),
                             initializer=_ignore_sigint)
    try:
        futs = {ex.submit(run_chunk, design, *chunk(i), False): i for i in todo}
        for f in as_completed(futs):
            try:
                cols = f.result()
            except BrokenProcessPool as e:
                raise SolverError(f"sweep: a worker process died ({e}); when calling sweep() from a script, "
                                  "guard it with if __name__ == '__main__'", status="worker_died") from None
            yield futs[f], cols
    except BaseException:
        stop = getattr(ex, "terminate_workers", None)  # Python >= 3.14
        if stop is not None:
            stop()
        else:
            for p in list(getattr(ex, "_processes", {}).values()):
                p.terminate()
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


def sweep(design: Design, samples: int | None = None, seed: int = 0, grid=None, *, chunk_size: int = DEFAULT_CHUNK,
          workers: int | None = None, scheduler=None, directory: str | Path | None = None, fmt: str = "auto",
          progress: bool | None = None, on_chunk=None, timeout: float = 10.0) -> SweepResult:
    """Run a Monte Carlo or grid sweep of exact simulations.

    Parameters
    ----------
    design : Design
    samples : int, optional
        Monte Carlo: this many independent uniform samples of ``[uncertainty]``.
    seed : int
        Seed of the Monte Carlo generator (same seed, same numbers).
    grid : list of ``"KEY=LO:HI:N"`` or ``(key, lo, hi, n)``, optional
        A Cartesian grid instead of samples.
    chunk_size : int
        Scenarios per chunk (the unit of work, of writing and of resuming).
    workers : int, optional
        Local worker processes (default: all cores), each running its
        chunks in one thread; ``0`` runs in this process (the batch kernel
        then spreads a chunk over numba's threads).  The processes are
        spawned, so a script calling :func:`sweep` must guard its entry
        point with ``if __name__ == "__main__":`` (as for any
        ``ProcessPoolExecutor``).
    scheduler : str or distributed.Client, optional
        Address of an existing dask.distributed scheduler (or a client) to
        run the chunks on instead.
    directory : path, optional
        Write ``manifest.json``, ``chunks/``, ``results.parquet|csv`` and
        ``summary.json`` here, and resume from it.  Without it nothing is
        written.
    fmt : {"auto", "parquet", "csv"}
        Table format; ``auto`` is Parquet when pyarrow is installed.
    progress : bool, optional
        Progress bar on stderr (default: when stderr is a terminal).
    on_chunk : callable, optional
        ``on_chunk(index, columns)`` after each chunk is finished (and written).

    Returns
    -------
    SweepResult

    Raises
    ------
    DesignError
        Bad arguments, a scenario value the design does not allow, a
        directory holding a sweep with other arguments, or an unreachable
        scheduler.
    """
    _check_arguments(samples, grid, chunk_size, workers, fmt)
    mode, gridspec, scen, seed = _scenarios(design, samples, seed, grid)
    n = len(next(iter(scen.values())))
    # every scenario's noise stream from its global number: the same on any number of workers or chunks
    scen = with_noise_seeds(design, n, scen)
    # validate every scenario now (fast), before any process starts
    check_scenarios(design, scen)
    n_chunks = -(-n // chunk_size)

    def chunk(i):
        s = slice(i * chunk_size, min(n, (i + 1) * chunk_size))
        return {k: v[s] for k, v in scen.items()}, i * chunk_size

    fmt = ("parquet" if _have_pyarrow() else "csv") if fmt == "auto" else fmt
    d = Path(directory) if directory is not None else None
    parts: dict[int, dict] = {}
    if d is not None:
        args = json.loads(json.dumps({"design": design.values, "mode": mode, "samples": samples, "seed": seed,
                                      "grid": gridspec, "chunk_size": int(chunk_size)}))
        fmt = _open_directory(d, args, fmt, {"samples": n, "chunks": n_chunks, "keys": list(scen),
                                             "design_name": design.name})
        parts = _finished_chunks(d, fmt, n_chunks, chunk)
    skipped = len(parts)
    todo = [i for i in range(n_chunks) if i not in parts]
    with Progress(n, f"sweep {design.name}", enabled=progress) as bar:
        if skipped:
            bar.update(sum(len(p["scenario"]) for p in parts.values()), note=f"{skipped} chunks resumed")
        w = (os.cpu_count() or 1) if workers is None else int(workers)
        # closing(): an exception here (an interrupt) stops the workers at once, not at garbage collection
        with closing(_executed(design, todo, chunk, w, scheduler, timeout)) as finished:
            for i, cols in finished:
                if d is not None:
                    _write_table(d / "chunks" / f"chunk-{i:05d}.{fmt}", cols, fmt)
                parts[i] = cols
                bar.update(len(cols["scenario"]))
                if on_chunk is not None:
                    on_chunk(i, cols)
    table = _concat([parts[i] for i in range(n_chunks)])
    res = _result(table, list(scen), mode, seed, n_chunks, len(todo), skipped, d)
    if d is not None:
        _write_table(d / f"results.{fmt}", table, fmt)
        atomic_write_json(d / "summary.json", res.summary())
    return res


def _check_arguments(samples, grid, chunk_size, workers, fmt):
    if (samples is None) == (not grid):
        raise DesignError("sweep: give either samples (Monte Carlo over [uncertainty]) or a grid, not both")
    if not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise DesignError(f"chunk_size = {chunk_size}: must be a whole number >= 1")
    if workers is not None and (not isinstance(workers, (int, np.integer)) or workers < 0):
        raise DesignError(f"workers = {workers}: must be a whole number >= 0")
    if fmt not in ("auto", "parquet", "csv"):
        raise DesignError(f'fmt = "{fmt}": must be "auto", "parquet" or "csv"')
    if fmt == "parquet" and not _have_pyarrow():
        raise DesignError("fmt = \"parquet\": needs pyarrow; install it with pip install 'safegrasp[parquet]'")


def _scenarios(design, samples, seed, grid):
    """``(mode, grid spec, scenario columns, seed)``: Monte Carlo draws or the Cartesian grid."""
    if samples is not None:
        return "monte_carlo", None, monte_carlo_scenarios(design, samples, int(seed)), seed
    gridspec = [parse_grid(g) if isinstance(g, str) else (str(g[0]), float(g[1]), float(g[2]), int(g[3]))
                for g in grid]
    return "grid", gridspec, grid_scenarios(gridspec), None


def _open_directory(d: Path, args: dict, fmt: str, info: dict) -> str:
    """Check or write the manifest of a sweep directory; returns the table format of its chunks."""
    man = d / "manifest.json"
    if not man.exists():
        atomic_write_json(man, {"safegrasp_sweep": 1, "safegrasp_version": __version__, "arguments": args,
                                "format": fmt, **info})
        return fmt
    old = json.loads(man.read_text(encoding="utf-8"))
    if old.get("arguments") != args:
        diff = [k for k in args if old.get("arguments", {}).get(k) != args[k]]
        raise DesignError(f"directory = {d}: holds a sweep with other arguments ({', '.join(diff)}); "
                          "rerun with the same arguments to resume, or choose another -o DIR")
    fmt = old.get("format", fmt)
    if fmt == "parquet" and not _have_pyarrow():
        raise DesignError(f"directory = {d}: its chunks are Parquet and pyarrow is not installed "
                          "(pip install 'safegrasp[parquet]')")
    return fmt


def _finished_chunks(d: Path, fmt: str, n_chunks: int, chunk) -> dict:
    """The chunks an earlier run finished (readable and holding exactly the scenarios of that chunk)."""
    parts = {}
    for i in range(n_chunks):
        p = d / "chunks" / f"chunk-{i:05d}.{fmt}"
        if p.exists():
            try:
                cols = read_table(p)
                want = chunk(i)[0]
                if all(np.array_equal(cols[k], want[k]) for k in want):
                    parts[i] = cols
            except Exception:  # unreadable (not ours): compute it again
                pass
    return parts


def _result(table, keys, mode, seed, n_chunks, computed, skipped, d) -> SweepResult:
    n = len(table["scenario"])
    k = int(np.sum(table["held"]))
    kc = int(np.sum(table["crushed"]))
    return SweepResult(table=table, samples=n, held_fraction=k / n, held_interval=wilson_interval(k, n),
                       crushed_fraction=kc / n, crushed_interval=wilson_interval(kc, n),
                       quantiles={"levels": list(QUANTILE_LEVELS), "slip": _quantiles(table["slip"]),
                                  "rotation": _quantiles(table["rotation"]),
                                  "peak_normal_force": _quantiles(table["peak_normal_force"])},
                       keys=keys, mode=mode, seed=seed, chunks=n_chunks, computed_chunks=computed,
                       skipped_chunks=skipped, directory=d)
