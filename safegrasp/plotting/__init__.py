"""Figures of plain arrays (:mod:`~safegrasp.plotting.figures`), the slip episodes a history figure zooms
into (:mod:`~safegrasp.plotting.episodes`) and the ``plot()`` of every result
(:mod:`~safegrasp.plotting.results`).

It sits just above :mod:`safegrasp.physics`: the simulation, bounds, studies and
report all draw with it, and it imports none of them.
"""
