"""Sweep throughput: twenty-second flights per second per core (metrics in C++, no log), the
speed-up over the cores, and the Crazyswarm sweep (every bundled file x 4 time laws x 5 wind
speeds x 3 seeds).

    PYTHONPATH=build/dev/pkg python bench/bench_sweep.py [--repeats 5] [--skip-crazyswarm]

Medians and spreads over repeats; the baseline (one thread) is measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from manreg_core import _core, sweep


def flights_per_second(specs, threads: int, repeats: int):
    """Wall-clock flights/s (median, min, max) and flights per CPU-second (median): on a
    shared machine the second is what one core gives."""
    rates, cpu_rates = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        _core.fly_batch(specs, threads)
        rates.append(len(specs) / (time.perf_counter() - t0))
        cpu_rates.append(len(specs) / (time.process_time() - c0))
    return statistics.median(rates), min(rates), max(rates), statistics.median(cpu_rates)


def twenty_second_specs(law: str, n: int, physics_rate: float = 1000.0, metrics_rate: float = 500.0):
    spec = sweep.SweepSpec(trajectories=["circle"], laws=[law], seeds=list(range(n)),
                           fixed={"wind_speed": 0.5, "gust": 0.2, "position_noise": 0.001},
                           duration=20.0, physics_rate=physics_rate, metrics_rate=metrics_rate)
    return [sweep.flight_spec(c) for c in sweep.cells(spec)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--flights", type=int, default=64)
    ap.add_argument("--skip-crazyswarm", action="store_true")
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    print(f"cores {cores}, load average at start {os.getloadavg()[0]:.2f}")
    print("| flights (20 s, circle, wind 0.5 m/s) | metrics | threads | flights/s wall, median (min-max) | per CPU-second |")
    print("|---|---|---|---|---|")
    for law in ("clock", "projection", "update_law"):
        for rate, metrics_rate in ((1000.0, 500.0), (1000.0, 100.0), (500.0, 100.0)):
            specs = twenty_second_specs(law, args.flights, rate, metrics_rate)
            one = flights_per_second(specs, 1, args.repeats)
            name = f"{law}, physics {rate:.0f} Hz"
            print(f"| {name} | {metrics_rate:.0f} Hz | 1 | {one[0]:.0f} ({one[1]:.0f}-{one[2]:.0f}) | {one[3]:.0f} |")
            if cores > 1:
                many = flights_per_second(specs, cores, args.repeats)
                print(f"| {name} | {metrics_rate:.0f} Hz | {cores} | {many[0]:.0f} ({many[1]:.0f}-{many[2]:.0f}), "
                      f"speed-up {many[0] / one[0]:.2f}x | {many[3]:.0f} |")
    if args.skip_crazyswarm:
        return
    data = sweep.default_data_dir()
    spec = sweep.preset("crazyswarm-wind", data)
    n = len(sweep.cells(spec))
    t0, c0 = time.perf_counter(), time.process_time()
    rows = sweep.run_sweep(spec, threads=0, chunk_size=64)
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    flown = sum(r["duration"] for r in rows)
    files = len(sweep._trajectory_names(spec))
    print(f"\ncrazyswarm-wind: {n} flights ({files} files that load x 4 laws x 5 winds"
          f" x 3 seeds, {flown / 3600:.1f} h flown) in {elapsed:.1f} s on {cores} threads"
          f" ({n / elapsed:.0f} flights/s; {cpu:.1f} CPU-s); load average now {os.getloadavg()[0]:.2f}")
    print(sweep.format_ranking(sweep.ranking(rows)))


if __name__ == "__main__":
    main()
