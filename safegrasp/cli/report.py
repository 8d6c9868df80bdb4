"""``safegrasp report DESIGN [DESIGN ...] -o reports/NAME [--quick] [--set K=V ...] [--json]``."""
from __future__ import annotations

from .common import add_design_args, emit, overrides_from_args


def add_parser(sub):
    p = sub.add_parser("report", help="comparison report of one or more designs (HTML, Markdown, data.json)",
                       description="Build a report: the designs, the paper reproduction, the limit set, the "
                                   "CoM-offset study and the findings. Writes OUT/index.html (self-contained), "
                                   "OUT/report.md, OUT/figures/*.png|svg and OUT/data.json, atomically.")
    add_design_args(p, multiple=True)
    p.add_argument("-o", "--output", metavar="DIR", required=True, help="report directory, e.g. reports/paper")
    p.add_argument("--quick", action="store_true", help="coarser sweeps (fewer offsets and masses), for tests")
    p.set_defaults(func=run)
    return p


def run(args):
    from ..design.design import load_design
    from ..report.build import build_report
    ov = overrides_from_args(args)
    designs = [load_design(p, ov) for p in args.designs]
    res = build_report(designs, args.output, quick=args.quick, progress=not args.json)
    s = res.summary()
    lines = [f"wrote {args.output}/index.html, report.md, data.json and {len(res.files) - 3} figure files "
             f"in {res.seconds:.1f} s" + (" (quick)" if args.quick else ""),
             "findings:"] + [f"  - {f}" for f in s["findings"]]
    emit(args, s, lines)
    return 0
