"""Report sections, one module each: ``section_<name>(ctx) -> Section``.

Each builder is ``format_<name>(ctx, compute_<name>(ctx))``: the compute step
runs the API and returns a small dataclass with every number the section
shows (``to_json()`` is its part of ``data.json``); the format step turns it
into blocks and draws the figures, with no simulation or solver call.
"""
