#!/usr/bin/env python3
"""How the hold-circle ratio (tracking's peak speed after the release over maneuver
regulation's) moves with the modelling choices the paper leaves open, with other gain sets
Crazyflies fly with, and what it would take to reach the issue's 10x. One change at a time
from the defaults of `manreg paper`; the gains are the same for both controllers.

    PYTHONPATH=<build>/pkg python tools/hold_sensitivity.py     (or with manreg installed)
"""
from __future__ import annotations

import math

import numpy as np

import manreg_core as mc
from manreg_core import scenarios


def vehicle(**fields):
    v = mc.VehicleParams()
    for k, x in fields.items():
        setattr(v, k, x)
    return v


def gains(kp, kd, ki):
    g = mc.Gains()
    g.kp, g.kd, g.ki = np.array(kp, float), np.array(kd, float), np.array(ki, float)
    return g


def scaled_bandwidth(s):
    """The default gains with every closed-loop pole moved s times farther out."""
    g = mc.Gains()
    return gains(np.asarray(g.kp) * s**2, np.asarray(g.kd) * s, np.asarray(g.ki) * s**3)


def mellinger_for_mass(mass):
    """The firmware's Mellinger gains (N/m units) divided by another vehicle mass."""
    return gains(np.array([0.4, 0.4, 1.25]) / mass, np.array([0.2, 0.2, 0.4]) / mass,
                 np.full(3, 0.05) / mass)


def stiff_hand(angular_damping):
    h = scenarios.get_scenario("hold-circle").build().disturbances[0]
    return [mc.Hold(start=h.start, end=h.end, angular_damping=angular_damping)]


CASES = [
    ("defaults (manreg paper)", {}),
    ("tilt limit 60 deg", {"vehicle": vehicle(max_tilt=math.radians(60))}),
    ("tilt limit 89 deg", {"vehicle": vehicle(max_tilt=math.radians(89))}),
    ("mocap latency 20 ms", {"sim": {"latency": 0.02}}),
    ("tilt 89 deg + latency 20 ms", {"vehicle": vehicle(max_tilt=math.radians(89)),
                                     "sim": {"latency": 0.02}}),
    ("motor lag 30 ms", {"sim": {"motor_time_constant": 0.03}}),
    ("attitude loop 100 Hz + 20 ms", {"sim": {"attitude_rate": 100.0, "latency": 0.02}}),
    ("mass 31 g (hover 0.304 N)", {"vehicle": vehicle(mass=0.031)}),
    ("0.31 N as the motors' ceiling", {"vehicle": vehicle(motor_thrust_max=0.0775)}),
    ("hand 50x stiffer in rotation", {"disturbances": stiff_hand(1e-2)}),
    # Other gains Crazyflies fly with.
    ("PD gains (ki = 0)", {"gains": gains((12.5, 12.5, 39.0625), (6.25, 6.25, 12.5), (0, 0, 0))}),
    ("Lee gains (kp 7, kd 4)", {"gains": gains((7, 7, 7), (4, 4, 4), (0, 0, 0))}),
    ("Mellinger for 27 g (pybullet)", {"gains": mellinger_for_mass(0.027)}),
    ("rotorpy SE3 (kp 6.5, kd 4)", {"gains": gains((6.5, 6.5, 15), (4, 4, 9), (0, 0, 0))}),
    # What it would take: outside the defaults (5 s hold) or the gain sets above.
    ("take: hold 7 s", {"hold_time": 7.0}),
    ("take: bandwidth x1.25", {"gains": scaled_bandwidth(1.25)}),
    ("take: bandwidth x2", {"gains": scaled_bandwidth(2.0)}),
]


def main() -> None:
    print(f"{'case':32} {'tracking peak':>13} {'fell':>5} {'MR peak':>8} {'ratio':>6}")
    for name, options in CASES:
        paper = {**scenarios.PAPER_SETUP, **options,  # manreg paper's law and model
                 "sim": {**scenarios.PAPER_SETUP["sim"], **options.get("sim", {})}}
        r = {c: scenarios.run_scenario("hold-circle", c, **paper).metrics
             for c in ("tracking", "maneuver-regulation")}
        t, m = r["tracking"], r["maneuver-regulation"]
        print(f"{name:32} {t['peak_speed']:10.3f} m/s {'yes' if t['crashed'] else 'no':>5} "
              f"{m['peak_speed']:8.3f} {t['peak_speed'] / m['peak_speed']:6.1f}")


if __name__ == "__main__":
    main()
