"""A bound for a new object: how hard must the jaws squeeze a light cup during a quick lift?

Describe the object and the motion in a design (here as a dict; a TOML file
works the same), then ask for the static least forces and the least normal
force trajectory that keeps the cup from slipping anywhere on the lift.

Run: ``python examples/bound_new_object.py [--plot bound.png]``.
"""
import argparse

import safegrasp

CUP = {
    "object": {"mass": 0.25, "inertia": 4e-4, "com_offset": 0.004},        # kg, kg m^2, m (CoM 4 mm off)
    "contact": {"width": 0.05, "friction": 0.6, "stiffness": 5e3},         # m, -, N/m
    # rest 50 ms, accelerate up at 3 m/s^2 for 100 ms, cruise, brake, rest
    "motion": {"kind": "profile", "segments": [[0.05, 0.0], [0.1, 3.0], [0.1, 0.0], [0.1, -3.0], [0.05, 0.0]]},
    "controller": {"kind": "constant", "normal_force": 5.0},
    "actuator": {"max_speed": 0.05},                                       # m/s: the force can rise 250 N/s
    "uncertainty": {"com_offset": [-0.006, 0.006], "mass": [0.2, 0.3], "friction": [0.5, 0.7]},
    "sim": {"duration": 0.4, "dt": 1e-3},
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plot", metavar="FILE", help="save the bound's figure (.png or .svg)")
    args = ap.parse_args()
    design = safegrasp.design_from_dict(CUP, name="cup")
    static = safegrasp.static_bounds(design)
    print(f"least normal force per jaw at rest:          {static.n_min_static:.3f} N")
    print(f"... at the peak acceleration:                 {static.n_min_peak:.3f} N")
    print(f"... worst case of the uncertainty set:        {static.n_min_robust:.3f} N")
    bound = safegrasp.no_slip_bound(design, solver="cvxpy")          # robust: the worst case of [uncertainty]
    print(f"no-slip trajectory bound: mean {bound.mean_normal_force:.3f} N, peak {bound.peak_normal_force:.3f} N "
          f"({bound.status}, {bound.solver})")
    run = safegrasp.simulate(design)                                  # does the constant 5 N grip hold?
    print(f"constant 5 N grip: {run.message}; slip {run.summary()['slip'] * 1e3:.3f} mm")
    if args.plot:
        bound.plot().savefig(args.plot)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
