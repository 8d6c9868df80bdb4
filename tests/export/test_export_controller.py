"""safegrasp.Controller: the simulator's controller as a Python object, equal to it on every call."""
from __future__ import annotations

import math

import numpy as np
import pytest
from export_cases import SHIPPED, load, matrix

import safegrasp as sg
from safegrasp.errors import DesignError
from safegrasp.export import Controller, controller_period
from safegrasp.physics.controllers import STATE_FIELDS, STATE_SIZE

CASES = SHIPPED + matrix()


@pytest.mark.parametrize("cid,path,ov", CASES, ids=[c[0] for c in CASES])
def test_step_equals_the_simulator_on_every_call_bit_for_bit(cid, path, ov):
    d = load(path, ov)
    r = sg.simulate(d)
    L = r.controller_log
    c = Controller.from_design(d)
    u = [c.step(t, N, F, M) for t, N, F, M in zip(L["t"], L["N_meas"], L["F_meas"], L["M_o_meas"])]
    assert len(u) == len(L["u"]) > 1
    assert np.array_equal(u, L["u"])
    assert c.calls == len(u)
    # the history's controller rows hold the same calls (the log's first call is at t = 0, before row 1)
    every = round(c.period / d.sim.dt)
    rows = slice(every - 1, None, every)
    n = len(r.t[rows])
    for key in ("t", "N_meas", "F_meas", "M_o_meas", "u"):
        assert np.array_equal(getattr(r, key)[rows], L[key][1:n + 1]), key
    # reset() starts again from the same state: replay gives the same commands
    assert np.array_equal(c.replay(L["t"], L["N_meas"], L["F_meas"], L["M_o_meas"]), L["u"])


def test_the_object():
    d = load("gripper_1khz.toml", SHIPPED[-1][2])
    c = sg.Controller.from_design(d)
    assert sg.Controller is Controller
    assert c.kind == "preview" and c.estimator == "limit_surface (com moment)"
    assert c.period == pytest.approx(1e-3) and controller_period(d) == c.period
    assert c.max_speed == 0.05
    assert list(c.estimates) == list(STATE_FIELDS) and c.state.shape == (STATE_SIZE,)
    before = c.state
    c.step(0.0, 18.0, 4.9, 0.0049)
    assert not np.array_equal(c.state, before)
    c.reset()
    assert np.array_equal(c.state, before) and c.calls == 0
    assert "preview" in repr(c) and "gripper_1khz" in repr(c)
    assert abs(c.step(0.0, 18.0, 4.9, 0.0049)) <= c.max_speed
    paper = Controller.from_design(load("paper_stationary.toml", {}))
    assert paper.period == pytest.approx(1e-5) and math.isinf(paper.max_speed)


def test_constant_grip_has_no_controller():
    d = load("lift.toml", {"controller.kind": "constant", "controller.normal_force": 20.0})
    with pytest.raises(DesignError, match='controller.kind = "constant"'):
        Controller.from_design(d)
    with pytest.raises(DesignError, match="must be a Design"):
        Controller.from_design("designs/lift.toml")
    with pytest.raises(ValueError, match="same length"):
        Controller.from_design(load("lift.toml", {})).replay([0.0, 1.0], [1.0], [1.0], [1.0])
