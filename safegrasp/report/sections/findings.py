"""Report section (last): the findings of all earlier sections, beside the paper's claims."""
from __future__ import annotations

from ..blocks import Bullets, Heading, Section, Table, Text

__all__ = ["section_findings"]


def section_findings(ctx) -> Section:
    """Section: the findings of every earlier section, paper claims beside the measurements."""
    claims = [f for f in ctx.findings if f.claim]
    rest = [f for f in ctx.findings if not f.claim]
    blocks = [Text("Short statements, each with its number, all computed by this run.")]
    if claims:
        blocks.append(Table(["the paper says", "the toolkit measured"], [[f'"{f.claim}"', f.text] for f in claims],
                            caption="The paper's claims"))
    if rest:
        blocks.append(Heading("Further findings"))
        blocks.append(Bullets([f.text for f in rest]))
    return Section("findings", "Findings", blocks, [], {}, [])
