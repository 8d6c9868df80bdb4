"""From design to gripper: the designed controller as a Python object and as C code.

* :class:`Controller` -- the exact simulator's controller, one :meth:`~Controller.step` per period;
* :func:`controller_function` -- the same law as a CasADi function (its symbolic twin);
* :func:`export_sources` -- C99 source through CasADi code generation (``safegrasp export``);
* :func:`verify_export` -- compile it and replay an exact closed-loop run through it.

The CasADi parts load on first use: :class:`Controller` needs only the compiled law.
"""
from .controller import Controller, controller_period, reset_state

_LAZY = {"ExportedController": "codegen", "controller_function": "codegen", "design_sha256": "codegen",
         "export_sources": "codegen", "Verification": "verify", "find_compiler": "verify",
         "verify_export": "verify"}

__all__ = ["Controller", "controller_period", "reset_state", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'safegrasp.export' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
