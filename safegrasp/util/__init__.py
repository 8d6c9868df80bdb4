"""Helpers with no domain knowledge: atomic output, progress, the numba cache guard, caches, the refine loop."""
