"""Comparison reports: build, blocks (Markdown and HTML), figures, and one module per section."""
from ..plotting import figures  # noqa: F401  (the figures live in safegrasp.plotting; kept importable here)
