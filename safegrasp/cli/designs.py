"""``safegrasp designs [--json]``: the shipped designs, one line each."""
from __future__ import annotations

from .common import emit


def add_parser(sub):
    p = sub.add_parser("designs", help="list the shipped designs (usable by name as DESIGN)",
                       description="List the designs shipped with safegrasp. Every command takes a shipped "
                                   "design's name (e.g. paper_stationary) wherever it takes a design file.")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    p.set_defaults(func=run)
    return p


def run(args):
    from ..design.design import load_design
    from ..design.shipped import describe, shipped_designs
    rows = []
    for name, path in shipped_designs().items():
        d = load_design(path)
        rows.append({"name": name, "path": str(path), "controller": d.controller.kind, "motion": d.motion.kind,
                     "description": describe(path)})
    width = max([len(r["name"]) for r in rows] + [4])
    lines = [f"{r['name']:<{width}}  {r['description']}" for r in rows] or ["no shipped designs found"]
    emit(args, {"designs": rows}, lines)
    return 0
