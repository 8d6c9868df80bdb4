"""The mechanics, written once: the friction law of a line contact, the controller and estimator laws,
their closed forms, and the symbolic CasADi twin (:mod:`.symbolic`, loaded on use) held equal to the
numeric law by the tests.  See ``docs/physics.md``.
"""
from .closed_form import settled_force, stick_pole
from .contact import (MODES, friction_wrench, grip_margin, in_limit_set, limit_moment, mu_from_wrench, n_min, n_req,
                      proximal_step)
from .controllers import CONTROLLERS, PAPER_GAINS, closing_speed, force_demand
from .estimators import ESTIMATORS, update_estimate

__all__ = ["MODES", "friction_wrench", "grip_margin", "in_limit_set", "limit_moment", "mu_from_wrench", "n_min",
           "n_req", "proximal_step", "CONTROLLERS", "PAPER_GAINS", "closing_speed", "force_demand", "ESTIMATORS",
           "update_estimate", "settled_force", "stick_pole"]
