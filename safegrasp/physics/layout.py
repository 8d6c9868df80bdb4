"""The layout of the simulator's packed arrays, declared once.

The compiled kernel (:func:`safegrasp.simulation.kernel.run`) reads a design
from two flat vectors and writes what happened into three arrays; the
compiled controller keeps its memory in a fourth.  Each is declared here as
an :class:`enum.IntEnum` whose members are the entries' names and
positions.  numba reads an IntEnum member as a compile-time integer
constant, so ``P[L.P.mu]`` compiles to exactly the code of ``P[4]``
(measured: the same time); the packing (:func:`safegrasp.simulation.kernel.pack`),
the compiled laws, their CasADi twin (:mod:`safegrasp.physics.symbolic_controller`),
the batch simulator's fast keys and the C export all read these
declarations, so an entry is added or moved in one place.

``P``
    float parameters of a run (SI units; one jaw's forces); a custom law's
    initial state and parameters follow the named entries (:data:`LAW_AT`);
``Q``
    integer parameters (codes, step counts, the noise seed);
``S``
    the summary of a run (what :mod:`safegrasp.simulation.summary` turns
    into a result's fields);
``H``
    the rows of the history array (one column per kept row);
``CL``
    the rows of the controller's log (one column per call);
``CS``
    the controller's state (what a caller keeps between calls; the C API's
    ``state`` array).
"""
from __future__ import annotations

from enum import IntEnum

import numpy as np

from ..design.checks import PREVIEW_DELAY_PERIODS

__all__ = ["P", "Q", "S", "H", "CL", "CS", "STATE_SIZE", "RING", "MODE_COUNTS", "LAW_AT", "names", "unpack"]


class P(IntEnum):
    """The float parameter vector of a run."""
    m = 0                   #: object mass (kg)
    I = 1                   #: inertia about the CoM (kg m^2)
    c = 2                   #: CoM offset from the contact line's midpoint (m)
    b = 3                   #: contact line length (m)
    mu = 4                  #: friction coefficient
    k = 5                   #: jaw stiffness (N/m)
    g = 6                   #: gravity (m/s^2)
    k_N = 7                 #: force feedback gain (m/(N s))
    k_mu = 8                #: safety factor on the friction demand
    v = 9                   #: closing speed of eq 16 (m/s)
    normal_force = 10       #: the constant grip (N)
    h = 11                  #: simulator step (s)
    max_slip = 12           #: stop once |slip| exceeds this (m)
    max_rotation = 13       #: stop once |rotation| exceeds this (rad)
    tol = 14                #: incipient tolerance of the grip margin
    N0 = 15                 #: normal force at t = 0 (N)
    max_speed = 16          #: jaw speed limit (m/s; inf: none)
    tau = 17                #: drive lag (s)
    alpha = 18              #: the sensor filter's coefficient exp(-2 pi fc h) (0: no filter)
    max_accel = 19          #: jaw acceleration limit (m/s^2; inf: none)
    max_force = 20          #: drive force limit (N; inf: none)
    noise_force = 21        #: noise on N and F (N, standard deviation)
    noise_moment = 22       #: noise on M_o (N m)
    resolution_force = 23   #: quantisation step of N and F (N)
    resolution_moment = 24  #: quantisation step of M_o (N m)
    contact = 25            #: a sample with N at most this is no evidence of contact (N)
    sigma_F = 26            #: noise of a force sample, quantisation included (N)
    sigma_M = 27            #: noise of a moment sample, quantisation included (N m)
    horizon = 28            #: the preview law's look-ahead (s)
    rate_limit = 29         #: fastest force rise of the drive, k*max_speed (N/s)
    lead = 30               #: the preview law's lead: controller period + drive lag (s)
    period = 31             #: controller period (s)
    m_hi = 32               #: heaviest mass of [uncertainty] (kg)
    c_worst = 33            #: farthest CoM offset of [uncertainty] (m, magnitude)
    mu_lo = 34              #: lowest friction of [uncertainty]
    slip_target = 35        #: slip allowed through an ideal velocity step (m)
    cap = 36                #: the preview law's force cap (N)
    delay = 37              #: sensor delay (s)
    probe = 38              #: the preview law's probe rate (N/s; 0: none)
    mu_hi = 39              #: highest friction of [uncertainty]
    latency = 40            #: a setpoint gripper's latency (s)
    setpoint_step = 41      #: the setpoint's resolution (N; 0: none)
    floor = 42              #: the least force of a closed setpoint grasp, actuator.min_force (N)
    rate_lo = 43            #: the force rate limit k*max_speed at the lowest stiffness of the set (N/s)
    rate_hi = 44            #: ... at the highest (N/s)
    plan_cap = 45           #: the largest setpoint the setpoint laws send (N; a whole step)
    settle = 46             #: time the sensor filter takes to settle after a change of load, 5/(2 pi cutoff) (s)


class Q(IntEnum):
    """The integer parameter vector of a run."""
    controller = 0          #: index into safegrasp.physics.controllers.CONTROLLERS
    estimator = 1           #: index into safegrasp.physics.estimators.ESTIMATORS
    sample_every = 2        #: simulator steps per controller call
    n_steps = 3             #: steps of the run
    sensor_every = 4        #: simulator steps per sensor sample
    delay_samples = 5       #: sensor delay in samples
    seed = 6                #: noise seed
    record_every = 7        #: keep every this many rows of the history
    com = 8                 #: index into safegrasp.physics.controllers.COM_ESTIMATORS
    interface = 9           #: index into safegrasp.design.schema.INTERFACES (0 velocity, 1 setpoint)
    latency_steps = 10      #: a setpoint gripper's latency in simulator steps
    closes = 11             #: 1: a setpoint grasp closes at its first setpoint (no initial force given)
    law_states = 12         #: a custom law's state size (0 for the built-in laws)
    law_params = 13         #: a custom law's parameter count (0 for the built-in laws)


#: Where a custom law's numbers start in ``P``, after the named entries: ``P[LAW_AT:]`` holds its initial
#: state ``x0`` (``Q[law_states]`` entries), then its parameters ``p`` (``Q[law_params]``, in the sorted name
#: order of the ``names`` of :class:`safegrasp.custom.CustomLaw`).  A built-in law's ``P`` ends at ``LAW_AT``.
LAW_AT = len(P)


class S(IntEnum):
    """The summary vector of a run (what the kernel writes; :mod:`safegrasp.simulation.summary` reads)."""
    status = 0              #: 0 finite throughout, 1 a state became non-finite, 2 a custom law's output did
    stopped = 1             #: 0 not stopped, 1 on slip, 2 on rotation
    rows = 2                #: steps taken
    final_N = 3             #: normal force at the last step (N)
    peak_N = 4              #: largest normal force (N)
    slip = 5                #: final slip (m, up +)
    rotation = 6            #: final rotation (rad)
    last_slide_row = 7      #: last step in a sliding mode (0: none)
    final_mode = 8          #: index into safegrasp.physics.contact.MODES
    mean_N = 9              #: time-mean normal force (N)
    final_mu_hat = 10       #: the controller's last friction estimate
    n_stick = 11            #: steps in each of the five modes, in the order of MODES
    n_inc_trans = 12
    n_inc_rot = 13
    n_trans = 14
    n_rot = 15
    max_abs_slip = 16       #: largest |slip| (m)
    max_abs_rotation = 17   #: largest |rotation| (rad)
    final_w = 18            #: final relative velocity (m/s)
    final_om = 19           #: final relative angular velocity (rad/s)
    mean_N2 = 20            #: time-mean of N^2 (N^2)
    final_F = 21            #: final friction resultant (N)
    final_M_o = 22          #: final friction moment about o (N m)
    slip_events = 23        #: times the object slid again after having stuck
    final_c_hat = 24        #: the controller's last CoM-offset estimate (m)
    episodes = 25           #: slip episodes the preview law's reflex opened
    first_episode = 26      #: time the first one opened (s; meaningful if episodes > 0)
    needed_force = 27       #: the largest force the preview law needed above its cap (N; 0: never)


#: Where the mode counts start in ``S``: the count of mode ``j`` is ``S[MODE_COUNTS + j]``.
MODE_COUNTS = int(S.n_stick)


class H(IntEnum):
    """The rows of a run's history array (column 0: the state at t = 0, then every kept row)."""
    t = 0                   #: time (s)
    N = 1                   #: normal force (N)
    F = 2                   #: friction resultant (N, up +)
    M_o = 3                 #: friction moment about o (N m)
    w = 4                   #: relative velocity (m/s)
    om = 5                  #: relative angular velocity (rad/s)
    slip = 6                #: relative displacement (m)
    rotation = 7            #: relative rotation (rad)
    x = 8                   #: jaw closing displacement (m)
    mu_hat = 9              #: the friction estimate used in the step
    mode = 10               #: friction mode
    jaw_velocity = 11       #: planned jaw velocity (m/s)
    command = 12            #: the command that acted during the step (m/s)
    N_meas = 13             #: measurement read by the controller (N)
    F_meas = 14             #: (N)
    M_o_meas = 15           #: (N m)
    u = 16                  #: the command after the controller's call (m/s)
    c_hat = 17              #: the CoM-offset estimate (m)
    jaw_speed = 18          #: the jaws' closing speed (m/s)


class CL(IntEnum):
    """The rows of a run's controller log (one column per call, from t = 0).

    A custom law's log has one more row per state entry after these: the
    state ``x`` the call read (``x_0, x_1, ...`` of ``controller.csv``), and
    ``u`` is the law's own command (the drive limits it to ``max_speed``).
    """
    t = 0
    N_meas = 1
    F_meas = 2
    M_o_meas = 3
    u = 4


class CS(IntEnum):
    """The controller's state vector (units: safegrasp.physics.preview.update_estimates)."""
    u = 0                   #: the last command (m/s)
    mu_hat = 1              #: friction estimate
    c_hat = 2               #: CoM-offset estimate (m)
    sum_F2 = 3              #: sum of F^2 over stick samples (N^2)
    sum_MF = 4              #: sum of M_o*F (N^2 m)
    n_mass = 5              #: stick samples folded into the mass estimate
    sum_m = 6               #: sum of the per-sample masses (kg)
    c_req = 7               #: the offset the law plans for (m)
    m_req = 8               #: the mass it plans for (kg)
    mu_req = 9              #: the friction it plans for
    E = 10                  #: the envelope it tracks (N)
    probe_done = 11         #: 1 once the friction probe has ended
    probe_target = 12       #: the probe's current force (N; 0: not probing)
    N_plan = 13             #: the setpoint law's force when its next setpoint takes effect (N; < 0: not closed yet)
    slip_seen = 14          #: 1 once a slip was detected: the friction is then the slip's, not the set's
    ref_F = 15              #: the slip detector's reference load |F| (N)
    ref_var = 16            #: its variance over one sample's (-)
    ref_n = 17              #: samples in the reference (0: none, restart)
    plan = 18               #: the planned motion at the last sample: 0 steady, 1 changing, 2 a planned slip
    m_lb = 19               #: the mass the measured load proves at least (kg)
    floor = 20              #: the reflex's floor under the envelope (N; 0: none)
    episode = 21            #: 1 while a slip episode is open
    t_raise = 22            #: when the episode opened or its floor was last raised (s)
    n_confirm = 23          #: stick samples since the episode opened
    seg_a = 24              #: the planned acceleration the floor belongs to (m/s^2)
    probe_end = 25          #: when the probe ended by itself (s; 0: it has not)
    jaw_speed = 26          #: the law's model of the jaws' closing speed (m/s)
    episodes = 27           #: slip episodes opened
    first_episode = 28      #: when the first one opened (s)
    needed = 29             #: the largest force needed above the cap (N; 0: never)
    ring = 30               #: first of RING entries: the jaws' modelled displacement over each of the last
                            #: periods, newest first (m): what the delayed sample has not seen yet


# Every entry also as a plain int, ``P_mu`` for ``P.mu`` (and ``Q_...``, ``S_...``, ``H_...``, ``CL_...``,
# ``CS_...``), for the compiled code (the simulator, the controllers).  The machine code is the same as with the enum's member,
# the compile is not: numba types each use of an IntEnum member through its conversion rules, and
# ``kernel.run`` indexes these vectors ~150 times (measured: ~9 % of its first compile, issue 22), while a
# module's int is a constant to numba.
for _layout in (P, Q, S, H, CL, CS):
    globals().update({f"{_layout.__name__}_{_entry.name}": int(_entry) for _entry in _layout})

#: Controller periods of jaw motion the preview law remembers (``CS.ring`` onwards): the sensor delay it
#: can see through, in periods (a longer delay is refused for the preview law).
RING = PREVIEW_DELAY_PERIODS
#: Length of the controller's state vector: the entries of :class:`CS`, the ring, and room for three more,
#: so that a law that needs a little more memory does not change the exported C API's size.
STATE_SIZE = int(CS.ring) + RING + 3


def names(layout) -> tuple:
    """The entries' names of a layout enum, in order (e.g. ``names(P)``)."""
    return tuple(layout.__members__)


def unpack(layout, vector) -> dict:
    """``{name: value}`` of a packed vector (the inverse of the packing; ints stay ints)."""
    v = np.asarray(vector)
    return {f.name: v[f].item() for f in layout}
