"""Comparison reports: build, blocks (Markdown and HTML), figures, and one module per section."""
