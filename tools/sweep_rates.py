#!/usr/bin/env python3
"""The sweep's 500 Hz physics against 1 kHz (manreg paper's), flight by flight: the table of
docs/sweep.md "Physics at 500 Hz". 450 flights at each rate: 5 trajectories x 5 time laws x
3 wind speeds (0, 2, 4 m/s) x 2 hold lengths (0, 5 s) x 3 seeds, gusts 0.3 m/s, 2 mm mocap
noise; markdown on stdout.

    PYTHONPATH=<build>/pkg python tools/sweep_rates.py [--threads N]
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from manreg_core import sweep

METRICS = (("peak_speed", "peak speed (m/s)"), ("max_path_distance", "max distance from the path (m)"),
           ("mean_path_distance", "mean distance from the path (m)"), ("peak_tilt", "peak tilt (rad)"),
           ("peak_thrust", "peak thrust (N)"), ("final_tau", "final tau (s)"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=0)
    args = ap.parse_args()
    tables = {}
    for rate in (500.0, 1000.0):
        spec = sweep.SweepSpec(trajectories=sweep.ANALYTIC_TRAJECTORIES,
                               laws=tuple(sweep.TIME_LAWS), grid={"wind_speed": [0.0, 2.0, 4.0],
                                                                  "hold_time": [0.0, 5.0]},
                               fixed={"gust": 0.3, "position_noise": 0.002}, seeds=(0, 1, 2),
                               physics_rate=rate)
        tables[rate] = sweep.run_sweep(spec, threads=args.threads)
    coarse, fine = tables[500.0], tables[1000.0]
    print(f"{len(coarse)} flights, 500 Hz against 1 kHz\n")
    print("| metric | median value | median difference | 95th percentile | largest |")
    print("|---|---:|---:|---:|---:|")
    for key, label in METRICS:
        pairs = [(a[key], b[key]) for a, b in zip(coarse, fine)
                 if not (math.isnan(a[key]) or math.isnan(b[key]))]
        values = np.array([b for _, b in pairs])
        diff = np.array([abs(a - b) for a, b in pairs])
        print(f"| {label} | {np.median(values):.3g} | {np.median(diff):.1e} | "
              f"{np.percentile(diff, 95):.1e} | {diff.max():.1e} |")
    flags = sum(a["finished"] != b["finished"] or a["crashed"] != b["crashed"] for a, b in zip(coarse, fine))
    moved = [abs(a["finish_time"] - b["finish_time"]) for a, b in zip(coarse, fine)
             if a["finished"] and b["finished"] and a["finish_time"] != b["finish_time"]]
    print(f"\nflights whose finished or crashed flag changes: {flags}; finish times that move: "
          f"{len(moved)}" + (f" (largest {max(moved) * 1e3:.0f} ms)" if moved else ""))


if __name__ == "__main__":
    main()
