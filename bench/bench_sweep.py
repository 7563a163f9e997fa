"""Sweep throughput: twenty-second flights per second per core (metrics in C++ while flying,
no log), the speed-up from one thread to every core, and the Crazyswarm sweep (every bundled
file that loads x 4 time laws x 5 wind speeds x 3 seeds).

    PYTHONPATH=build/dev/pkg python bench/bench_sweep.py [--repeats 5] [--flights 64]
        [--skip-crazyswarm] [--crazyswarm-rate 500]

Every rate is a median over repeats (min-max beside it), the one-thread baseline measured in
the same run. On a shared machine, flights per CPU-second is what one core delivers; the CPU
time per flight on N threads over that on one thread shows the threads' overhead whatever the
load (1.00: none), the wall-clock speed-up only on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

from manreg_core import _core, sweep

TARGET_PER_CORE = 300.0  # flights/s per core (issue 14)
TARGET_CRAZYSWARM = 60.0  # s


def measure(specs, threads: int, repeats: int):
    """(wall flights/s median, min, max; flights per CPU-second, median)."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        _core.fly_batch(specs, threads)
        wall.append(len(specs) / (time.perf_counter() - t0))
        cpu.append(len(specs) / (time.process_time() - c0))
    return statistics.median(wall), min(wall), max(wall), statistics.median(cpu)


def twenty_second_specs(law: str, n: int, physics_rate: float, metrics_rate: float):
    """n seeds of the circle for 20 s in a 0.5 m/s wind with 0.2 m/s gusts and 1 mm noise."""
    spec = sweep.SweepSpec(trajectories=["circle"], laws=[law], seeds=list(range(n)),
                           fixed={"wind_speed": 0.5, "gust": 0.2, "position_noise": 0.001},
                           duration=20.0, physics_rate=physics_rate, metrics_rate=metrics_rate)
    return [sweep.flight_spec(c) for c in sweep.cells(spec)]


CONFIGS = (  # law, physics Hz, metrics Hz; the first three are the sweep's default rates
    ("clock", 500.0, 500.0), ("projection", 500.0, 500.0), ("update_law", 500.0, 500.0),
    ("clock", 1000.0, 500.0), ("projection", 1000.0, 500.0), ("clock", 500.0, 100.0),
)


def dask_overhead(workers: int) -> None:
    """The paper-robustness preset on local threads, then on a local Dask cluster (started
    first, not timed): the difference is Dask's cost (tasks, pickling, each worker's caches)."""
    spec = sweep.preset("paper-robustness", sweep.default_data_dir())
    t0 = time.perf_counter()
    ref = sweep.run_sweep(spec, threads=workers)
    threaded = time.perf_counter() - t0
    client = sweep.connect(workers=workers)
    try:
        t0 = time.perf_counter()
        rows = sweep.run_sweep(spec, client=client)
        dask = time.perf_counter() - t0
    finally:
        client.close()
    def text(table):  # NaN != NaN: compare the serialized tables, as tests/python/test_sweep.py
        return json.dumps(table, sort_keys=True)
    same = "the same table" if text(rows) == text(ref) else "A DIFFERENT TABLE"
    print(f"\npaper-robustness ({len(rows)} flights): {threaded:.1f} s on {workers} threads, {dask:.1f} s on "
          f"{workers} Dask workers ({same})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--flights", type=int, default=64)
    ap.add_argument("--skip-crazyswarm", action="store_true")
    ap.add_argument("--crazyswarm-rate", type=float, default=sweep.SweepSpec().physics_rate,
                    help="physics rate of the Crazyswarm sweep (default: the sweep's)")
    ap.add_argument("--dask-workers", type=int, default=0,
                    help="also time the paper-robustness preset on threads and on a local Dask cluster")
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    print(f"cores {cores}; load average at start {os.getloadavg()[0]:.2f}; sweep default physics "
          f"{sweep.SweepSpec().physics_rate:.0f} Hz, metrics {sweep.SweepSpec().metrics_rate:.0f} Hz")
    print(f"\n| 20 s flights (circle, wind 0.5 m/s, gusts 0.2 m/s) | physics | metrics "
          f"| 1 thread: flights/s wall | per CPU-second | {cores} threads: flights/s wall "
          f"| speed-up | CPU per flight, {cores} threads / 1 |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    default_rates = []
    for law, rate, metrics_rate in CONFIGS:
        specs = twenty_second_specs(law, args.flights, rate, metrics_rate)
        one = measure(specs, 1, args.repeats)
        row = (f"| {law} | {rate:.0f} Hz | {metrics_rate:.0f} Hz | {one[0]:.0f} ({one[1]:.0f}-{one[2]:.0f}) "
               f"| {one[3]:.0f} |")
        if cores > 1:
            many = measure(specs, cores, args.repeats)
            row += f" {many[0]:.0f} ({many[1]:.0f}-{many[2]:.0f}) | {many[0] / one[0]:.2f}x | {one[3] / many[3]:.2f} |"
        else:
            row += " | | |"
        print(row, flush=True)
        if (rate, metrics_rate) == (sweep.SweepSpec().physics_rate, sweep.SweepSpec().metrics_rate):
            default_rates.append(one[3])
    per_core = min(default_rates) if default_rates else float("nan")
    print(f"\nper core at the sweep's default rates: {per_core:.0f} flights per CPU-second, slowest law "
          f"(target {TARGET_PER_CORE:.0f}: {'met' if per_core >= TARGET_PER_CORE else 'not met'})")
    print(f"load average now {os.getloadavg()[0]:.2f}")
    if args.dask_workers > 0:
        dask_overhead(args.dask_workers)
    if args.skip_crazyswarm:
        return
    spec = sweep.preset("crazyswarm-wind", sweep.default_data_dir())
    spec.physics_rate = args.crazyswarm_rate
    n = len(sweep.cells(spec))
    load = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    rows = sweep.run_sweep(spec, threads=0, chunk_size=64)
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    flown = sum(r["duration"] for r in rows)
    files = len(sweep._trajectory_names(spec))
    print(f"\ncrazyswarm-wind at {spec.physics_rate:.0f} Hz: {n} flights ({files} files that load x 4 laws"
          f" x 5 winds x 3 seeds, {flown / 3600:.1f} h flown) in {elapsed:.1f} s on {cores} threads"
          f" ({n / elapsed:.0f} flights/s), {cpu:.1f} CPU-s (all cores: {cpu / cores:.1f} s);"
          f" target {TARGET_CRAZYSWARM:.0f} s: {'met' if elapsed < TARGET_CRAZYSWARM else 'not met'};"
          f" load average {load:.2f} before, {os.getloadavg()[0]:.2f} after")
    print(sweep.format_ranking(sweep.ranking(rows)))


if __name__ == "__main__":
    main()
