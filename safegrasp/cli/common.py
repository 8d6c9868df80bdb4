"""Shared pieces of the CLI: design arguments, output, error handling."""
from __future__ import annotations

import json
import sys

from ..design.design import load_design, parse_set
from ..errors import DesignError, SimulationError, SolverError
from ..util.io import jsonable

__all__ = ["add_design_args", "design_from_args", "emit", "jsonable", "main_guard"]


def add_design_args(p, multiple: bool = False):
    """``DESIGN`` (or ``DESIGN ...``) and repeatable ``--set section.key=value``."""
    if multiple:
        p.add_argument("designs", metavar="DESIGN", nargs="+", help="design file(s) (TOML)")
    else:
        p.add_argument("design", metavar="DESIGN", help="design file (TOML)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a design key, e.g. --set object.com_offset=0.002 (repeatable; "
                        "the value is read as TOML when it is one, else as a string)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")


def overrides_from_args(args) -> dict:
    out = {}
    for text in args.overrides:
        k, v = parse_set(text)
        out[k] = v
    return out


def design_from_args(args, path=None):
    return load_design(path if path is not None else args.design, overrides_from_args(args))


def emit(args, result: dict, lines: list[str]):
    """Print the JSON object (``--json``) or the readable lines."""
    if getattr(args, "json", False):
        sys.stdout.write(json.dumps(jsonable(result), allow_nan=False) + "\n")
    else:
        sys.stdout.write("\n".join(lines) + "\n")
    sys.stdout.flush()


def main_guard(args) -> int:
    """Run a parsed command; map errors to one line on stderr and an exit code."""
    prog = f"safegrasp {args.command}"
    try:
        rc = args.func(args)
        return int(rc or 0)
    except DesignError as e:
        sys.stderr.write(f"{prog}: error: {e}\n")
        return 2
    except (SolverError, SimulationError) as e:
        sys.stderr.write(f"{prog}: failed: {e}\n")
        return 3
    except KeyboardInterrupt:
        sys.stderr.write(f"{prog}: interrupted (finished outputs are kept)\n")
        return 130
    except OSError as e:
        sys.stderr.write(f"{prog}: error: {e.filename or ''}: {e.strerror or e}\n")
        return 2
