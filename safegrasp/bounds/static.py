"""Static minimum-normal-force bounds and the worst case of an uncertainty set.

The least normal force per jaw that holds an object in stick while the jaws
accelerate upward at ``a`` is (docs/physics.md section 2)

    N_min(a, c) = (|F|/mu) * (2|c|/b + sqrt(1 + 4c^2/b^2)),   F = m*(g + a)/2.

It grows with ``m``, ``|g + a|`` and ``|c|`` and falls with ``mu``; it does
not depend on the inertia or the jaw stiffness.  The worst case of an
``[uncertainty]`` box is therefore its corner ``(m_hi, max|c|, mu_lo)`` for
every acceleration at once: derived, not sampled.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, asdict

from ..physics.contact import n_min
from .. import status as st
from ..design.design import Design
from ..design.motion import peak_acceleration

__all__ = ["worst_case", "static_bounds", "StaticBounds", "nominal_scenario"]


def nominal_scenario(design: Design) -> dict:
    """``{"object.mass", "object.com_offset", "contact.friction"}`` of the design itself."""
    return {"object.mass": design.object.mass, "object.com_offset": design.object.com_offset,
            "contact.friction": design.contact.friction}


def worst_case(design: Design) -> dict:
    """The scenario of the uncertainty set that needs the largest ``N_min`` at every acceleration.

    Ranges that are not given stay at the design's value.  Returns
    ``{"object.mass": m_hi, "object.com_offset": c_worst, "contact.friction": mu_lo}``;
    ``c_worst`` is the end of the offset range farthest from 0 (keeping its sign).
    """
    u = design.uncertainty
    sc = nominal_scenario(design)
    if u.mass is not None:
        sc["object.mass"] = u.mass[1]
    if u.friction is not None:
        sc["contact.friction"] = u.friction[0]
    if u.com_offset is not None:
        lo, hi = u.com_offset
        sc["object.com_offset"] = hi if abs(hi) >= abs(lo) else lo
    return sc


@dataclass
class StaticBounds(st.ResultStatus):
    """Static least normal forces per jaw (N).

    Attributes
    ----------
    n_min_static : float
        At rest (``a = 0``), design's own object.
    n_min_peak : float or None
        At the motion's peak acceleration; ``None`` for an ideal velocity step.
    n_min_robust : float or None
        Worst case of the uncertainty set at the peak acceleration.
    n_min_robust_static : float
        Worst case of the uncertainty set at rest.
    peak_acceleration : float
        m/s^2, up +; ``inf`` for an ideal step.
    worst_case : dict
        The scenario behind the robust values.
    note : str or None
        Why a value is ``None``.
    """
    n_min_static: float
    n_min_peak: float | None
    n_min_robust: float | None
    n_min_robust_static: float
    peak_acceleration: float
    worst_case: dict
    note: str | None = None
    status: str = st.COMPLETED

    @property
    def message(self) -> str:
        """One line: the static least forces."""
        peak = "-" if self.n_min_peak is None else f"{self.n_min_peak:.6g} N"
        return f"N_min at rest {self.n_min_static:.6g} N, at the peak acceleration {peak}" + (
            f" ({self.note})" if self.note else "")

    def summary(self) -> dict:
        d = asdict(self)
        d["message"] = self.message
        if not math.isfinite(d["peak_acceleration"]):
            d["peak_acceleration"] = None
        return d


def static_bounds(design: Design) -> StaticBounds:
    """The static bounds of a design (what ``safegrasp bound`` prints without ``--trajectory``)."""
    b, g = design.contact.width, design.sim.gravity
    nom, wc = nominal_scenario(design), worst_case(design)
    a = peak_acceleration(design)

    def nm(sc, acc):
        return float(n_min(acc, sc["object.com_offset"], sc["object.mass"], sc["contact.friction"], b, g))

    note = None
    if math.isfinite(a):
        peak, robust = nm(nom, a), nm(wc, a)
    else:
        peak = robust = None
        note = ("motion.kind = \"velocity_step\" is an ideal step: its acceleration is an impulse, so no finite "
                "normal force holds the object through it without slip (use a profile for a finite bound)")
    return StaticBounds(n_min_static=nm(nom, 0.0), n_min_peak=peak, n_min_robust=robust,
                        n_min_robust_static=nm(wc, 0.0), peak_acceleration=a, worst_case=wc, note=note)
