"""Keep numba's on-disk cache honest across modules.

numba keys a cached function on the source file it is defined in, but a
compiled function carries the machine code of every jitted function it
calls.  ``simulation.kernel.run`` embeds ``physics.contact.prox_step`` and the controller
laws, so after an edit to ``contact.py`` alone the cached ``run`` would
silently keep the old physics.  :func:`refresh` fingerprints the sources
of every compiled module of the package and empties a module's cache index
when the fingerprint changes.
"""
from __future__ import annotations

import hashlib
import sys
from pathlib import Path

from numba.core.registry import CPUDispatcher

from .errors import SimulationError

__all__ = ["refresh", "fingerprint", "JIT_MODULES", "JIT", "INNER", "STAGE", "PUBLIC_STAGE", "CompiledOnly"]

#: The options of every compiled function of the package.  ``error_model="numpy"``: a float division by
#: zero gives inf or NaN as in numpy instead of a Python exception, so the compiled code carries no
#: zero test per division and the small physics functions inline into the simulator's loop (measured:
#: ~0.3 ms of a 30 000-step run); the simulator checks every step for a non-finite state instead.
#: ``no_cfunc_wrapper``: numba would also compile a C-callable wrapper of every function, which nothing of the
#: package calls (Python calls go through the CPython wrapper, compiled code calls the function itself); leaving
#: it out saves about a quarter of each small function's first compile (issue 22).
#: ``forceinline=False`` set, not left to its default: numba passes an unset one down from the caller.
JIT = dict(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True, forceinline=False)

#: The options of a function that only compiled code calls: no CPython wrapper either, which is another
#: quarter of a small function's first compile.  A call from Python would find no entry point, so
#: :func:`refresh` makes such a dispatcher refuse one with a :class:`~safegrasp.errors.SimulationError`
#: (:class:`CompiledOnly`).
INNER = dict(JIT, no_cpython_wrapper=True)

#: The options of a stage of the simulator's loop (the drive's regulation and stall, the sensor's filter, the
#: tally, the stop test): numba compiles it once, as a function of its own, and LLVM inlines its machine code
#: into every caller (``forceinline``), so the loop runs as if it were written out.  numba's own inlining
#: (``inline="always"``) would type and lower the stage again inside every caller: the contact step was
#: compiled twice, and the simulator's first compile took ~25 % longer (issue 22).  Only compiled code calls
#: a stage, as for :data:`INNER`.
STAGE = dict(INNER, forceinline=True)

#: A stage that Python calls too (the contact step, the drive's step, the setpoint drive's step): with the
#: CPython wrapper.
PUBLIC_STAGE = dict(JIT, forceinline=True)

#: Modules of the package that hold cached numba functions.
JIT_MODULES = ("jitcache.py", "physics/contact.py", "physics/estimators.py", "physics/preview.py", "physics/reflex.py",
               "physics/controllers.py", "physics/drive.py", "physics/setpoint.py",
               "physics/sensing.py", "simulation/law_stage.py", "simulation/record.py", "simulation/kernel.py",
               "simulation/batch.py")

_PACKAGE = Path(__file__).resolve().parent


def fingerprint() -> str:
    """SHA-1 of the numba version and the sources of :data:`JIT_MODULES`."""
    import numba
    h = hashlib.sha1(numba.__version__.encode())
    for name in JIT_MODULES:
        p = _PACKAGE / name
        if p.exists():
            h.update(p.read_bytes())
    return h.hexdigest()


class CompiledOnly(CPUDispatcher):
    """The dispatcher of a function compiled with :data:`INNER`: compiled code calls it, Python may not."""

    def __call__(self, *args, **kwargs):
        raise SimulationError(f"{self.py_func.__module__}.{self.py_func.__qualname__} is compiled for compiled "
                              "callers only (safegrasp.jitcache.INNER: it has no Python wrapper)")


def refresh(module_name: str) -> None:
    """Flush the cache of every dispatcher of ``module_name`` if the sources changed.

    Called once at the end of every module of :data:`JIT_MODULES`, it is also where a dispatcher compiled
    with :data:`INNER` becomes a :class:`CompiledOnly` (before any call could reach its missing entry point).
    """
    from .util.io import atomic_write_text
    mod = sys.modules[module_name]
    stamp = fingerprint()
    short = module_name.rsplit(".", 1)[-1]
    for name, obj in list(vars(mod).items()):
        if type(obj) is CPUDispatcher and obj.targetoptions.get("no_cpython_wrapper"):
            obj.__class__ = CompiledOnly
        cache = getattr(obj, "_cache", None)
        where = getattr(cache, "cache_path", None)
        if where is None or getattr(obj, "__module__", None) != module_name:
            continue
        f = Path(where) / f"{short}.{name}.deps"
        try:
            if f.read_text() == stamp:
                continue
        except OSError:
            pass
        cache.flush()
        try:
            atomic_write_text(f, stamp)
        except OSError:  # read-only install: numba cannot cache there either
            pass
