#!/usr/bin/env python3
"""Fly every Crazyswarm file in a folder with both controllers, from a hover at its start
1 m up, optionally in a wind, and say which ones maneuver regulation did not finish.

    PYTHONPATH=<build>/pkg python tools/fly_all_files.py [--data DIR] [--wind X,Y,Z] [--gust S]
        [--seed N] [--arrival-radius M] [--rejection NAME] [--directions N]

--directions N flies the wind's speed from N headings evenly spread around the compass
(from --wind's heading on) instead of --wind's alone. The wind acts through the simulator's
rotor drag (SimulatorConfig.rotor_drag).

A run lasts the maneuver plus twice its length plus 5 s, so a vehicle that maneuver
regulation slows down (a headwind) still has time to finish. Files whose pieces do not join
(Trajectory.from_crazyswarm_csv's max_gap) are listed and skipped.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

import manreg_core as mc
from manreg_core import scenarios


def main() -> None:
    here = Path(__file__).resolve().parent
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=os.environ.get(
        "MANREG_DATA_DIR", str(here.parent / "tests" / "data" / "crazyswarm")))
    parser.add_argument("--wind", default="0,0,0", help="mean air velocity, m/s NED")
    parser.add_argument("--gust", type=float, default=0.3, help="m/s, std of the gusts")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--arrival-radius", type=float, default=None,
                        help="ControllerConfig.arrival_radius, m (default: its default)")
    parser.add_argument("--rejection", default=None,
                        help="ControllerConfig.disturbance_rejection (default: its default)")
    parser.add_argument("--directions", type=int, default=1)
    args = parser.parse_args()
    base = np.array([float(x) for x in args.wind.split(",")])
    options = {} if args.arrival_radius is None else {"arrival_radius": args.arrival_radius}
    if args.rejection is not None:
        options["disturbance_rejection"] = getattr(mc.DisturbanceRejection, args.rejection)
    speed, heading = float(np.hypot(base[0], base[1])), float(np.arctan2(base[1], base[0]))
    total_unfinished = total_crashed = 0
    for k in range(max(args.directions, 1)):
        a = heading + 2.0 * np.pi * k / max(args.directions, 1)
        wind = base if args.directions <= 1 else np.array([speed * np.cos(a), speed * np.sin(a), base[2]])
        u, c = fly(args, wind, options)
        total_unfinished += u
        total_crashed += c
    if args.directions > 1:
        print(f"all {args.directions} directions: {total_unfinished} not finished, {total_crashed} with a crash")


def fly(args, wind, options):
    """Every file in one wind: (files maneuver regulation did not finish, runs with a crash)."""
    flown = crashed = 0
    unfinished = []
    for path in sorted(Path(args.data).glob("*.csv")):
        try:
            traj = mc.Trajectory.from_crazyswarm_csv(str(path), np.array([0.0, 0.0, -1.0]))
        except ValueError as e:
            print(f"skipped {path.name}: {e}")
            continue
        T = traj.duration
        dist = [mc.Wind(mean=wind, gust_intensity=args.gust, seed=args.seed)] if wind.any() else []
        scen = scenarios.trajectory_scenario(traj, path.stem, settle=2.0 * T + 5.0,
                                             disturbances=dist)
        t, m = (scenarios.run_scenario(scen, c, controller_options=options)
                for c in scenarios.CONTROLLERS)
        flown += 1
        crashed += int(t.crashed or m.crashed)
        if m.log["tau"][-1] < T:
            to_end = float(np.linalg.norm(m.log["p"][-1] - traj.state(T)[:3]))
            unfinished.append((path.name, T, float(m.log["tau"][-1]), m.metrics["max_path_distance"], to_end))
    air = (f"wind {np.round(wind, 3).tolist()} m/s, gusts {args.gust} m/s" if wind.any()
           else "no wind")
    print(f"{air}: {flown} files flown, {crashed} with a crash, maneuver regulation "
          f"finished {flown - len(unfinished)}")
    for name, T, tau, d, to_end in unfinished:
        print(f"  not finished: {name} (tau {tau:.2f} of {T:.2f} s, within {d:.3f} m of the path, "
              f"{to_end:.3f} m from its end)")
    return len(unfinished), crashed


if __name__ == "__main__":
    main()
