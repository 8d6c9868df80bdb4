"""critical: several points per round in one batch, the same bracket semantics as bisection."""
import math

import pytest

import safegrasp as sg
from safegrasp.studies.critical import PARALLEL_STEPS, bisect_change, points_per_round, section_change


@pytest.mark.parametrize("points", [1, 2, 3, 7])
def test_section_change_brackets_the_first_change(points):
    x0 = 0.3141592653589793
    calls = []

    def same(xs):
        calls.append(len(xs))
        return xs < x0

    a, b, n = section_change(same, 0.0, 1.0, 1e-9, points)
    assert a < x0 <= b and b - a <= 1e-9 and n == sum(calls)
    assert max(calls) <= points
    # each full round shrinks the bracket (points + 1) times
    assert len(calls) <= math.ceil(math.log(1e9) / math.log(points + 1)) + 1


def test_one_point_is_bisection():
    x0 = 0.7
    a1, b1, n1 = section_change(lambda xs: xs < x0, 0.0, 1.0, 1e-6, 1)
    a2, b2, n2 = bisect_change(lambda x: x < x0, 0.0, 1.0, 1e-6)
    assert (a1, b1, n1) == (a2, b2, n2)


def test_first_change_when_not_monotone():
    # outcome flips at 0.2 and back at 0.6: the first change going up from a is the one found
    a, b, _ = section_change(lambda xs: ~((xs >= 0.2) & (xs < 0.6)), 0.0, 1.0, 1e-6, 5)
    assert a < 0.2 <= b


def test_points_per_round_follows_the_run_length():
    short = sg.load_design("paper_stationary", {"sim.dt": 1e-4})
    assert short.sim.n_steps < PARALLEL_STEPS and points_per_round(short) == 1
    long = sg.load_design("paper_stationary")
    assert long.sim.n_steps >= PARALLEL_STEPS and points_per_round(long) >= 1


def test_parallel_rounds_agree_with_bisection():
    d = sg.load_design("paper_stationary", {"sim.dt": 1e-4, "controller.kind": "constant",
                                            "controller.normal_force": 12.5})
    one = sg.critical_value(d, tol=1e-7, points=1, progress=False)
    three = sg.critical_value(d, tol=1e-7, points=3, progress=False)
    assert one.status == three.status == "fails_above"
    for r in (one, three):
        assert r.bracket[1] - r.bracket[0] <= 1e-7
        assert r.bracket[0] - 1e-12 <= r.analytic <= r.bracket[1] + 1e-12
    # 3 points a round: a quarter of the rounds of bisection's halvings
    assert three.simulations - three.scan_values.size <= 3 * math.ceil((one.simulations - one.scan_values.size) / 2)
    with pytest.raises(sg.DesignError):
        sg.critical_value(d, points=0)


def test_progress_is_shown_when_asked(capsys):
    d = sg.load_design("paper_stationary", {"sim.dt": 1e-4, "controller.kind": "constant",
                                            "controller.normal_force": 12.5})
    sg.critical_value(d, tol=1e-5, progress=True)
    err = capsys.readouterr().err
    assert "critical object.com_offset" in err and "bracket" in err
