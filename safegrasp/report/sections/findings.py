"""Report section (last): the findings of all earlier sections, beside the paper's claims."""
from __future__ import annotations

from dataclasses import dataclass

from ..blocks import Bullets, Heading, Section, Table, Text

__all__ = ["section_findings", "compute_findings", "format_findings", "FindingsData"]


@dataclass
class FindingsData:
    """The earlier sections' findings: those set against a paper claim, and the rest (in section order)."""
    claims: list
    rest: list


def compute_findings(ctx) -> FindingsData:
    """The findings of every earlier section, split by whether they answer a paper claim."""
    return FindingsData(claims=[f for f in ctx.findings if f.claim], rest=[f for f in ctx.findings if not f.claim])


def format_findings(ctx, data: FindingsData) -> Section:
    """The findings section's blocks from :func:`compute_findings` (its sentences are in ``data.json`` already)."""
    blocks = [Text("Short statements, each with its number, all computed by this run.")]
    if data.claims:
        blocks.append(Table(["the paper says", "the toolkit measured"],
                            [[f'"{f.claim}"', f.text] for f in data.claims], caption="The paper's claims"))
    if data.rest:
        blocks.append(Heading("Further findings"))
        blocks.append(Bullets([f.text for f in data.rest]))
    return Section("findings", "Findings", blocks, [], {}, [])


def section_findings(ctx) -> Section:
    """Section: the findings of every earlier section, paper claims beside the measurements."""
    return format_findings(ctx, compute_findings(ctx))
