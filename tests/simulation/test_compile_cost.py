"""What keeps the first compile of the simulator short (issue 22), and that it changes no number.

* the functions only compiled code calls are compiled without a Python wrapper (``jitcache.INNER``, and the
  loop's stages ``jitcache.STAGE``): a call from Python refuses (a ``SimulationError``) instead of crashing the
  interpreter; the stages Python calls keep theirs (``jitcache.PUBLIC_STAGE``);
* the plain variant of ``kernel.run`` (a built-in law, an ideal sensor, a speed-driven gripper)
  compiles none of the code of the hardware sensor, the setpoint gripper or a custom law;
* no callee is compiled twice for one signature because a caller passed a literal (numba types ``0`` or
  ``False`` as a literal first and compiles the callee for it, then again for the unified type);
* a run that stops early keeps its last row, once.
"""
from __future__ import annotations

import importlib
import math
import os
import subprocess
import sys
import tempfile

import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

import safegrasp as sg
from safegrasp import jitcache
from safegrasp.errors import SimulationError

MODULES = [m.removesuffix(".py").replace("/", ".") for m in jitcache.JIT_MODULES if m != "jitcache.py"]


def _dispatchers():
    for name in MODULES:
        mod = importlib.import_module(f"safegrasp.{name}")
        for attr, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == mod.__name__:
                yield f"{mod.__name__}.{attr}", obj


def test_every_compiled_only_function_refuses_a_python_call():
    inner = [(n, d) for n, d in _dispatchers() if d.targetoptions.get("no_cpython_wrapper")]
    assert len(inner) >= 15, [n for n, _ in inner]
    for name, d in inner:
        assert isinstance(d, jitcache.CompiledOnly), name
        with pytest.raises(SimulationError, match="compiled callers only"):
            d(1.0)


def test_a_compiled_only_call_from_python_does_not_crash_a_fresh_process():
    # without the guard numba would jump to a missing entry point (a segmentation fault)
    code = ("from safegrasp.errors import SimulationError\n"
            "from safegrasp.simulation.record import log_call\n"
            "try:\n    log_call(None, 0, 0.0, 0.0, 0.0, 0.0, 0.0)\n"
            "except SimulationError as e:\n    print('refused', e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("refused safegrasp.simulation.record.log_call is compiled for compiled"), out


def test_public_kernels_keep_their_python_wrapper():
    from safegrasp.physics.contact import n_req_kernel
    from safegrasp.physics.estimators import update_estimate_kernel
    from safegrasp.simulation.kernel import jaw_velocity_grid, log_in_history
    assert n_req_kernel(1.0, 0.0, 0.5, 0.02) == pytest.approx(1.0 / 0.5)
    assert np.isfinite(update_estimate_kernel(0, 0.4, 1.0, 0.0, 3.0, 0.02, 0.4, 0.0, 0.0, 0.0))
    assert jaw_velocity_grid(np.zeros(1), np.ones(1), np.zeros(1), 1e-3, 3).tolist() == [1.0] * 4
    assert log_in_history(1, 1) in (True, False)
    # the stages Python calls (tests, the tuner's smooth model): a free fall for one step, the drive's steps
    from safegrasp.physics.contact import prox_step
    from safegrasp.physics.drive import jaw_step, setpoint_step
    w, om, F, T, mode = prox_step(-1e-3 * 9.81, 0.0, 0.0, 0.1, 1e-4, 0.5, 0.02, 0.0, 1e-3, 1e-12)
    assert (w, om, F, T) == (pytest.approx(-1e-3 * 9.81), 0.0, 0.0, 0.0)
    assert jaw_step(0.0, 0.0, 0.01, 1e-3, 0.0, 0.0, math.inf) == (pytest.approx(1e-5), pytest.approx(0.01))
    assert np.isfinite(setpoint_step(1.0, 2.0, 1e-3, 0.01, math.exp(-0.1), 100.0))
    from safegrasp.simulation.record import stop_code, tally
    for stage in (stop_code, tally):
        assert isinstance(stage, jitcache.CompiledOnly), stage


def test_the_plain_variant_compiles_no_hardware_setpoint_or_custom_code():
    """A fresh process runs the paper's design: the sensor's, the setpoint gripper's and a custom law's
    functions stay uncompiled (numba pruned their branches from kernel.run before typing)."""
    code = """
import safegrasp as sg
from safegrasp.physics import sensing, setpoint, drive
from safegrasp.simulation import kernel
d = sg.load_design("paper_stationary", overrides={"sim.duration": 0.01})
P, Q, _ = kernel.pack(d)
assert kernel.variant(P, Q) == (None, None, None, None), kernel.variant(P, Q)
r = sg.simulate(d)
from safegrasp.physics import contact, controllers
for f in (sensing.sensor_start, sensing.sensor_refill, sensing.noise_key, sensing.measure, drive.setpoint_target,
          drive.setpoint_step, setpoint.setpoint_law, setpoint.setpoint_reset, controllers.controller_reset):
    assert not f.overloads, f.py_func.__name__
# the loop's stages are compiled once each (jitcache.STAGE), the contact step too, though run steps it twice
for f in (contact.prox_step, drive.jaw_step, drive.stall, sensing.sensor_filter):
    assert len(f.overloads) == 1, (f.py_func.__name__, list(f.overloads))
print("ok", r.summary()["steps"])
"""
    with tempfile.TemporaryDirectory() as cache:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                             env=dict(os.environ, NUMBA_CACHE_DIR=cache))
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip() == "ok 1000"


def test_no_callee_is_compiled_again_for_a_literal_argument():
    """A fresh process runs the paper's design (plain variant) and ``gripper_1khz_preview`` (the preview law,
    the noisy, delayed sensor): no safegrasp function is compiled twice for argument types that differ only in
    literalness (the tally with its counters' initial ``0``/``False``, the noise deviates of ``t = 0``, a word
    of the noise stream); and the preview law's variant without a setpoint gripper leaves its setpoint schedule
    (the planner) out."""
    code = """
from collections import defaultdict
from numba.core import event, types
import safegrasp as sg
seen = defaultdict(list)
class Compiles(event.Listener):
    def on_start(self, e):
        f = e.data["dispatcher"].py_func
        if f.__module__.startswith("safegrasp"):
            seen[f.__module__ + "." + f.__qualname__].append(tuple(types.unliteral(a) for a in e.data["args"]))
    def on_end(self, e):
        pass
event.register("numba:compile", Compiles())
sg.simulate(sg.load_design("paper_stationary", overrides={"sim.duration": 0.01}))
sg.simulate(sg.load_design("gripper_1khz_preview"))
twice = {f: sigs for f, sigs in seen.items() if len(set(sigs)) < len(sigs)}
assert not twice, twice
assert {"safegrasp.simulation.record.tally", "safegrasp.physics.sensing.keyed_deviate",
        "safegrasp.physics.sensing.fill_deviates", "safegrasp.physics.controllers._preview",
        "safegrasp.physics.controllers.law_step"} <= set(seen), sorted(seen)
from safegrasp.physics import setpoint
assert not setpoint.setpoint_law.overloads and not setpoint.plan_setpoint.overloads
print("ok", len(seen))
"""
    with tempfile.TemporaryDirectory() as cache:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                             env=dict(os.environ, NUMBA_CACHE_DIR=cache))
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.startswith("ok ")


@pytest.mark.parametrize("record_every", [1, 7])
def test_a_run_that_stops_keeps_its_last_row_once(record_every):
    d = sg.load_design("paper_stationary", overrides={"object.com_offset": 0.08, "sim.duration": 0.05,
                                                      "sim.max_rotation": 0.01, "sim.record_every": record_every})
    r = sg.simulate(d)
    assert r.summary()["stopped"] is not None
    assert np.all(np.diff(r.t) > 0)                     # no row twice
    assert abs(r.rotation[-1]) > 0.01                   # the last row is the one that stopped the run
    assert np.all(np.abs(r.rotation[:-1]) <= 0.01)
    assert r.t[-1] < 0.05
    rows = np.rint(r.t / d.sim.dt).astype(int)
    assert np.all(rows[1:-1] % record_every == 0)       # the kept rows before it, on the grid


def test_run_refuses_a_scenario_its_variant_lacks_and_the_callers_raise():
    """A preview-law scenario given to the plain variant: nothing stepped, ``S[status] = NO_VARIANT``, and
    ``check_variant`` (which simulate and simulate_batch call) raises one line."""
    from safegrasp.physics import layout as L
    from safegrasp.simulation import kernel
    d = sg.load_design("gripper_1khz_preview")
    P, Q, seg = kernel.pack(d)
    assert kernel.variant(P, Q)[0] is True
    n, every, rec = int(Q[L.Q.n_steps]), int(Q[L.Q.sample_every]), int(Q[L.Q.record_every])
    H, CL, S = kernel.new_history(n, rec), kernel.new_controller_log(n, every, rec), kernel.new_summary()
    rows = kernel.run(P, Q, *seg, kernel.NO_SCHEDULE, False, H, CL, S, 0, None, None, None, None)
    assert rows == 0 and S[L.S.status] == kernel.NO_VARIANT and S[L.S.rows] == 0
    with pytest.raises(SimulationError, match="scenario 0 needs code compiled out of this variant"):
        kernel.check_variant(S)
    kernel.check_variant(np.zeros((3, len(L.S))))       # all stepped: nothing to say


def test_the_layouts_plain_int_entries_are_the_enums():
    from safegrasp.physics import layout as L
    for layout in (L.P, L.Q, L.S, L.H, L.CL, L.CS):
        for entry in layout:
            value = getattr(L, f"{layout.__name__}_{entry.name}")
            assert type(value) is int and value == int(entry), (layout.__name__, entry.name)
