#!/usr/bin/env python3
"""How often the warm projection falls back to the global search in flight: every bundled
Crazyswarm file that loads flown with the projection law in the simulator (mocap noise 1 mm, 1 cm/s),
2 s past its end, the statuses counted at the controller's steps.

    PYTHONPATH=build/dev/pkg python tools/crazyswarm_fallbacks.py [--warm-window S] [--top N]
"""
import argparse
import glob
import os

import numpy as np

import manreg_core as m

BITS = {"fallback": 0x40, "at rest": 0x200, "arrived": 0x800, "degenerate": 0x20,
        "not converged": 0x80}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--warm-window", type=float, default=0.0, help="s, 0: the default")
    ap.add_argument("--top", type=int, default=5, help="files with the most fallbacks shown")
    args = ap.parse_args()
    data = os.path.join(os.path.dirname(__file__), "..", "tests", "data", "crazyswarm")
    totals = dict.fromkeys(BITS, 0)
    steps, skipped, per_file = 0, 0, []
    for path in sorted(glob.glob(os.path.join(data, "*.csv"))):
        try:
            traj = m.Trajectory.from_crazyswarm_csv(path, np.array([0.0, 0.0, -1.0]))
        except ValueError:  # a jump in position between pieces: refused by default
            skipped += 1
            continue
        config = m.ControllerConfig()
        config.time_source = m.TimeSource.projection
        config.projector.warm_window = args.warm_window
        sim_config = m.SimulatorConfig()
        sim_config.position_noise, sim_config.velocity_noise = 0.001, 0.01
        sim = m.Simulator(traj, config, sim_config)
        every = int(round(sim_config.physics_rate / sim_config.controller_rate))
        status = sim.run(traj.duration + 2.0).as_dict()["status"][::every].astype(np.int64)
        steps += len(status)
        for name, bit in BITS.items():
            totals[name] += int(((status & bit) != 0).sum())
        per_file.append((int(((status & BITS["fallback"]) != 0).sum()), len(status),
                         os.path.basename(path)))
    print(f"{len(per_file)} files ({skipped} refused: jumps), {steps} controller steps")
    for name, n in totals.items():
        print(f"  {name:14s} {n:7d}  {100.0 * n / steps:5.2f} %")
    for fallbacks, n, name in sorted(per_file, reverse=True)[:args.top]:
        print(f"  {fallbacks:5d} of {n:5d}  {name}")


if __name__ == "__main__":
    main()
